# plugwork default module family: pen_tool
identifier: {type: end_effector, id: 1, size: medium, revision: 1}
name: pen_tool
kind: pen
summary: Magnetic tool exchanger holding a pen; TCP at the pen tip.
escs:
- implemented: [0]
  ports: {0: input}
connectors:
- {name: input, gender: female, type: emi, size: medium}
bodies:
- name: body
  mass: 0.45
  com: [0, 0, 0.04]
  inertia: {ixx: 0.000555, iyy: 0.000555, izz: 0.00036}
  visual:
  - shape:
      cylinder: [0.04, 0.1]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    rgba: [0.9, 0.5, 0.1, 1.0]
  collision:
  - shape:
      cylinder: [0.04, 0.1]
    origin:
      xyz: [0, 0, 0.05]
      rpy: [0, 0, 0]
    rgba: [0.9, 0.5, 0.1, 1.0]
tcp:
  pose:
    xyz: [0, 0, 0.15]
