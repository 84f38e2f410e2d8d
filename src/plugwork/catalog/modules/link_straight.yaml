# plugwork default module family: link_straight
identifier: {type: link, id: 1, size: medium, revision: 1}
name: link_straight
kind: link
summary: Straight carbon-aluminium link, 0.25 m; connector on ESC port 2.
escs:
- implemented: [0, 1, 2]
  ports: {0: input, 2: output}
connectors:
- {name: input, gender: female, type: emi, size: medium}
- name: output
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0, 0.25]
    rpy: [0, 0, 0]
bodies:
- name: body
  mass: 0.9
  com: [0, 0, 0.125]
  inertia: {ixx: 0.0051431, iyy: 0.0051431, izz: 0.0009112}
  visual:
  - shape:
      cylinder: [0.045, 0.25]
    origin:
      xyz: [0, 0, 0.125]
      rpy: [0, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
  collision:
  - shape:
      cylinder: [0.045, 0.25]
    origin:
      xyz: [0, 0, 0.125]
      rpy: [0, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
