# plugwork default module family: link_90
identifier: {type: link, id: 2, size: medium, revision: 1}
name: link_90
kind: link
summary: '90 degree link: output turned towards +X of the input frame; connector on ESC port 1.'
escs:
- implemented: [0, 1]
  ports: {0: input, 1: output}
connectors:
- {name: input, gender: female, type: emi, size: medium}
- name: output
  gender: male
  type: emi
  size: medium
  pose:
    xyz: [0.09, 0, 0.1]
    rpy: [0, 1.5707963267948966, 0]
bodies:
- name: body
  mass: 0.7
  com: [0.03, 0, 0.06]
  inertia: {ixx: 0.0013125, iyy: 0.00168, izz: 0.0013125}
  visual:
  - shape:
      box: [0.12, 0.09, 0.12]
    origin:
      xyz: [0.03, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
  collision:
  - shape:
      box: [0.12, 0.09, 0.12]
    origin:
      xyz: [0.03, 0, 0.06]
      rpy: [0, 0, 0]
    rgba: [0.6, 0.6, 0.62, 1.0]
