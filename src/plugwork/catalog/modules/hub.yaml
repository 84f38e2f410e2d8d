# plugwork default module family: hub
identifier: {type: hub, id: 1, size: medium, revision: 1}
name: hub
kind: hub
summary: 'Branching hub, one 4-port ESC: three output connectors (top, left, right).'
escs:
- implemented: [0, 1, 2, 3]
  ports: {0: input, 1: out_1, 2: out_2, 3: out_3}
connectors:
- {name: input, gender: female, type: emi, size: medium}
- name: out_1
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0, 0.12]
    rpy: [0, 0, 0]
- name: out_2
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0.07, 0.06]
    rpy: [-1.5707963267948966, 0, 0]
- name: out_3
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, -0.07, 0.06]
    rpy: [1.5707963267948966, 0, 0]
bodies:
- name: body
  mass: 1.1
  com: [0, 0, 0.06]
  inertia: {ixx: 0.0031167, iyy: 0.00264, izz: 0.0031167}
  visual:
  - shape:
      box: [0.12, 0.14, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.15, 0.15, 0.17, 1.0]
  collision:
  - shape:
      box: [0.12, 0.14, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.15, 0.15, 0.17, 1.0]
