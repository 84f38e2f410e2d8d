# plugwork default module family: joint_elbow_m_cia402, joint_elbow_m with a CiA 402 drive inside
identifier: {type: joint, id: 12, size: medium, revision: 1}
name: joint_elbow_m_cia402
kind: joint
summary: 'Elbow joint, medium: 90.0 N m peak, torque sensing, a CiA 402 servo drive
  (CoE, cyclic synchronous torque); distal connector on ESC port 2.'
variant_of: joint_elbow_m
escs:
- implemented: [0, 1, 2]
  ports: {0: input, 2: output}
  mailbox: coe
connectors:
- {name: input, gender: female, type: emi, size: medium, body: proximal}
- name: output
  gender: male
  type: emi
  size: medium
  body: distal
  pose:
    xyz: [0, -0.08, 0]
    rpy: [1.5707963267948966, 0, 0]
bodies:
- name: proximal
  mass: 1.7
  com: [0, 0, 0.0405]
  inertia: {ixx: 0.0024331, iyy: 0.0024331, izz: 0.0025713}
  visual:
  - shape:
      cylinder: [0.055, 0.09]
    origin:
      xyz: [0, 0, 0.045]
      rpy: [0, 0, 0]
    rgba: [0.2, 0.35, 0.7, 1.0]
  collision:
  - shape:
      cylinder: [0.055, 0.09]
    origin:
      xyz: [0, 0, 0.045]
      rpy: [0, 0, 0]
    rgba: [0.2, 0.35, 0.7, 1.0]
- name: distal
  mass: 0.9
  com: [0, -0.036, 0]
  inertia: {ixx: 0.0011606, iyy: 0.0013613, izz: 0.0011606}
  visual:
  - shape:
      cylinder: [0.055, 0.08]
    origin:
      xyz: [0, -0.04, 0]
      rpy: [1.5707963267948966, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
  collision:
  - shape:
      cylinder: [0.055, 0.08]
    origin:
      xyz: [0, -0.04, 0]
      rpy: [1.5707963267948966, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
joint:
  type: revolute
  parent: proximal
  child: distal
  origin:
    xyz: [0, 0, 0.09]
    rpy: [-1.5707963267948966, 0, 0]
  limits: {lower: -2.6, upper: 2.6, velocity: 3.2, acceleration: 12.0, effort: 90.0}
  gear_ratio: 100
  rotor_inertia: 1.6e-05
  friction: {viscous: 0.8, coulomb: 0.6}
  # the simulated world's module (sim.plant, realistic profile): typical of torque-controlled joints of this size.
  # Encoder: an 18-20 bit absolute link-side encoder (RLS AksIM-2 class); torque sensor: a strain-gauge
  # ring, noise and offset ~0.1 % of its range (the IIT/CONCERT and KUKA LWR joint sensors); Kt within
  # ±3 % of the datasheet's; harmonic-drive friction: static 1.2-1.5 x Coulomb below ~0.05 rad/s, a
  # load-dependent part of ~1 %, and warming that lowers it by ~10-30 % over the first hour
  # (Bittencourt & Gunnarsson, "Static friction in a robot joint", IEEE T-RO 2012)
  plant:
    encoder_bits: 19
    velocity_filter_hz: 200
    velocity_noise: 0.001
    torque_noise: 0.02
    torque_offset: 0.08
    torque_gain_error: 0.01
    delay_cycles: 1
    torque_constant_error: 0.03
    stribeck_ratio: 1.3
    stribeck_velocity: 0.05
    coulomb_asymmetry: 0.05
    load_friction: 0.01
    temperature_drift: -0.003
  home: 0.5
  drive:
    profile: cia402
    cia402:
      counts_per_revolution: 131072
      rated_torque: 0.3
      hold: halt
      # mapped beyond what torque control needs: the drive's limit and home switches, reported
      # in the state; its own torque limit, sent every cycle (3000 thousandths of 0.3 N m x 100: the effort)
      inputs: [{name: digital_inputs, object: 0x60FD, bits: 32}]
      outputs: [{name: max_torque, object: 0x6072, bits: 16, value: 3000}]
