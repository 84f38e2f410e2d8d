# plugwork default module family: base_single
identifier: {type: base, id: 1, size: large, revision: 1}
name: base_single
kind: base
summary: 'Base with one 4-port ESC: port 0 to the master, three branch connectors (top, left, right).'
escs:
- implemented: [0, 1, 2, 3]
  ports: {0: master, 1: branch_1, 2: branch_2, 3: branch_3}
  mailbox: coe  # the base answers SDOs: identity, name, versions, the unit's notes
connectors:
- name: branch_1
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0, 0.12]
    rpy: [0, 0, 0]
- name: branch_2
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0.16, 0.06]
    rpy: [-1.5707963267948966, 0, 0]
- name: branch_3
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, -0.16, 0.06]
    rpy: [1.5707963267948966, 0, 0]
bodies:
- name: body
  mass: 9.5
  com: [0, 0, 0.05]
  inertia: {ixx: 0.0924667, iyy: 0.08265, izz: 0.1523167}
  visual:
  - shape:
      box: [0.3, 0.32, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.15, 0.15, 0.17, 1.0]
  collision:
  - shape:
      box: [0.3, 0.32, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.15, 0.15, 0.17, 1.0]
