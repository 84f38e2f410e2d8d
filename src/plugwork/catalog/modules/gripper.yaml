# plugwork default module family: gripper
identifier: {type: end_effector, id: 2, size: medium, revision: 1}
name: gripper
kind: gripper
summary: Parallel gripper (fingers driven by the module itself, not a joint of the arm); TCP between the fingers.
escs:
- implemented: [0]
  ports: {0: input}
connectors:
- {name: input, gender: female, type: emi, size: medium}
bodies:
- name: body
  mass: 0.95
  com: [0, 0, 0.055]
  inertia: {ixx: 0.0026917, iyy: 0.0017812, izz: 0.0021929}
  visual:
  - shape:
      box: [0.09, 0.14, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.9, 0.5, 0.1, 1.0]
  collision:
  - shape:
      box: [0.09, 0.14, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.9, 0.5, 0.1, 1.0]
tcp:
  pose:
    xyz: [0, 0, 0.16]
actuation:
  command: width
  output: {object: 0x7000, subindex: 1, bits: 32}  # the width the master asks (REAL, m)
  input: {object: 0x6000, subindex: 1, bits: 32}  # the width the fingers stand at
  stroke: 0.085
  force: 40.0
  speed: 0.05
  fingers:
    origin: {xyz: [0, 0, 0.15]}
    size: [0.02, 0.012, 0.06]
