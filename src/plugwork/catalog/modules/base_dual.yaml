# plugwork default module family: base_dual
identifier: {type: base, id: 2, size: large, revision: 1}
name: base_dual
kind: base
summary: 'Large base with two ESCs (ESC 1 behind port 3 of ESC 0): five branch connectors.'
escs:
- implemented: [0, 1, 2, 3]
  ports: {0: master, 1: branch_1, 2: branch_2, 3: esc1}
  mailbox: coe  # the base answers SDOs: identity, name, versions, the unit's notes
- implemented: [0, 1, 2, 3]
  ports: {1: branch_3, 2: branch_4, 3: branch_5}
connectors:
- name: branch_1
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0.22, 0.12]
    rpy: [0, 0, 0]
- name: branch_2
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, -0.22, 0.12]
    rpy: [0, 0, 0]
- name: branch_3
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0.2, 0, 0.06]
    rpy: [0, 1.5707963267948966, 0]
- name: branch_4
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, 0.32, 0.06]
    rpy: [-1.5707963267948966, 0, 0]
- name: branch_5
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0, -0.32, 0.06]
    rpy: [1.5707963267948966, 0, 0]
bodies:
- name: body
  mass: 16.0
  com: [0, 0, 0.055]
  inertia: {ixx: 0.5653333, iyy: 0.2325333, izz: 0.7594667}
  visual:
  - shape:
      box: [0.4, 0.64, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.15, 0.15, 0.17, 1.0]
  collision:
  - shape:
      box: [0.4, 0.64, 0.12]
    origin:
      xyz: [0, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.15, 0.15, 0.17, 1.0]
