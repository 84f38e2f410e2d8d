# Test-only module: a 3-port ESC that branches on ports 2 and 1 (declared in that order).
identifier: {type: link, id: 4, size: medium, revision: 1}
name: tee_link
kind: link
escs:
  - implemented: [0, 1, 2]
    ports: {0: input, 2: left, 1: right}
connectors:
  - {name: input, gender: female}
  - {name: left, gender: male, pose: {xyz: [0, 0.06, 0.05], rpy: [-1.5707963267948966, 0, 0]}}
  - {name: right, gender: male, pose: {xyz: [0, -0.06, 0.05], rpy: [1.5707963267948966, 0, 0]}}
bodies:
  - {name: body, mass: 0.8, com: [0, 0, 0.04], inertia: {ixx: 0.0015, iyy: 0.001, izz: 0.0012}}
