# plugwork test data: what the ESI file cannot say of each device (the module's mechanics), by device type
modules:
  XD1-40:
    identifier: {type: joint, id: 40, size: medium, revision: 1}
    name: elbow_xd1
    kind: joint
    summary: Elbow joint, medium, with an Example Motion XD1-40 servo drive
    ports: {0: input, 1: output}
    connectors:
    - {name: input, body: proximal, gender: female}
    - name: output
      body: distal
      pose:
        xyz: [0.0, -0.08, 0.0]
        rpy: [1.5707963267948966, 0.0, 0.0]
      gender: male
    bodies:
    - name: proximal
      mass: 1.7
      com: [0.0, 0.0, 0.0405]
      inertia: {ixx: 0.0024331, iyy: 0.0024331, izz: 0.0025713}
      collision:
      - shape:
          cylinder: [0.055, 0.09]
        origin:
          xyz: [0.0, 0.0, 0.045]
        rgba: [0.2, 0.35, 0.7, 1.0]
    - name: distal
      mass: 0.9
      com: [0.0, -0.036, 0.0]
      inertia: {ixx: 0.0011606, iyy: 0.0013613, izz: 0.0011606}
      collision:
      - shape:
          cylinder: [0.055, 0.08]
        origin:
          xyz: [0.0, -0.04, 0.0]
          rpy: [1.5707963267948966, 0.0, 0.0]
        rgba: [0.6, 0.6, 0.62, 1.0]
    joint:
      type: revolute
      origin:
        xyz: [0.0, 0.0, 0.09]
        rpy: [-1.5707963267948966, 0.0, 0.0]
      limits: {lower: -2.6, upper: 2.6, velocity: 3.2, acceleration: 12.0, effort: 90.0}
      rotor_inertia: 1.6e-05
      friction: {viscous: 0.8, coulomb: 0.6}
      home: 0.5
  XD2-80:
    identifier: {type: joint, id: 41, size: large, revision: 1}
    name: straight_xd2
    kind: joint
    summary: Straight joint, large, with an Example Motion XD2-80 servo drive
    ports: {0: input, 1: output}
    cia402: {rated_torque: 0.6, hold: quick_stop}
    connectors:
    - {name: input, body: proximal, gender: female}
    - name: output
      body: distal
      pose:
        xyz: [0.0, 0.0, 0.05]
      gender: male
    bodies:
    - name: proximal
      mass: 2.3
      com: [0.0, 0.0, 0.0405]
      inertia: {ixx: 0.0039819, iyy: 0.0039819, izz: 0.0048588}
      collision:
      - shape:
          cylinder: [0.065, 0.09]
        origin:
          xyz: [0.0, 0.0, 0.045]
        rgba: [0.2, 0.35, 0.7, 1.0]
    - name: distal
      mass: 1.2
      com: [0.0, 0.0, 0.0225]
      inertia: {ixx: 0.0015175, iyy: 0.0015175, izz: 0.002535}
      collision:
      - shape:
          cylinder: [0.065, 0.05]
        origin:
          xyz: [0.0, 0.0, 0.025]
        rgba: [0.6, 0.6, 0.62, 1.0]
    joint:
      type: revolute
      origin:
        xyz: [0.0, 0.0, 0.09]
      limits: {lower: -3.0, upper: 3.0, velocity: 2.6, acceleration: 12.0, effort: 160.0}
      rotor_inertia: 3.4e-05
      friction: {viscous: 1.2, coulomb: 1.0}
