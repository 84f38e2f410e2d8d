# Test-only module: a hub with two ESCs in the middle of a tree, with unusual port wirings.
identifier: {type: hub, id: 2, size: medium, revision: 1}
name: dual_hub
kind: hub
escs:
  - implemented: [0, 1, 3]
    ports: {0: input, 1: esc1, 3: out_a}
  - implemented: [0, 2]
    ports: {2: out_b}
connectors:
  - {name: input, gender: female}
  - {name: out_a, gender: male, pose: {xyz: [0, 0, 0.1]}}
  - {name: out_b, gender: male, pose: {xyz: [0, 0.05, 0.05], rpy: [-1.5707963267948966, 0, 0]}}
bodies:
  - {name: body, mass: 1.3, com: [0, 0, 0.05], inertia: {ixx: 0.002, iyy: 0.002, izz: 0.0015}}
