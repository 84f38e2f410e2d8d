# plugwork default module family: joint_elbow_l
identifier: {type: joint, id: 2, size: large, revision: 1}
name: joint_elbow_l
kind: joint
summary: 'Elbow joint, large: 160.0 N m peak, torque sensing; distal connector on ESC port 2.'
escs:
- implemented: [0, 1, 2]
  ports: {0: input, 2: output}
connectors:
- {name: input, gender: female, type: emi, size: medium, body: proximal}
- name: output
  gender: male
  type: emi
  size: medium
  body: distal
  pose:
    xyz: [0, -0.09, 0]
    rpy: [1.5707963267948966, 0, 0]
bodies:
- name: proximal
  mass: 2.4
  com: [0, 0, 0.045]
  inertia: {ixx: 0.004535, iyy: 0.004535, izz: 0.00507}
  visual:
  - shape:
      cylinder: [0.065, 0.1]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    rgba: [0.2, 0.35, 0.7, 1.0]
  collision:
  - shape:
      cylinder: [0.065, 0.1]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    rgba: [0.2, 0.35, 0.7, 1.0]
- name: distal
  mass: 1.3
  com: [0, -0.0405, 0]
  inertia: {ixx: 0.0022506, iyy: 0.0027463, izz: 0.0022506}
  visual:
  - shape:
      cylinder: [0.065, 0.09]
    origin:
      xyz: [0, -0.045, 0]
      rpy: [1.5707963267948966, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
  collision:
  - shape:
      cylinder: [0.065, 0.09]
    origin:
      xyz: [0, -0.045, 0]
      rpy: [1.5707963267948966, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
joint:
  type: revolute
  parent: proximal
  child: distal
  origin:
    xyz: [0, 0, 0.1]
    rpy: [-1.5707963267948966, 0, 0]
  limits: {lower: -2.6, upper: 2.6, velocity: 2.6, acceleration: 12.0, effort: 160.0}
  gear_ratio: 120
  rotor_inertia: 3.4e-05
  friction: {viscous: 1.2, coulomb: 1.0}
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
    torque_noise: 0.04
    torque_offset: 0.15
    torque_gain_error: 0.01
    delay_cycles: 1
    torque_constant_error: 0.03
    stribeck_ratio: 1.3
    stribeck_velocity: 0.05
    coulomb_asymmetry: 0.05
    load_friction: 0.01
    temperature_drift: -0.003
  home: 0.5
