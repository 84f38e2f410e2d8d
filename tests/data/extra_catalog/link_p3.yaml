# Test-only module: a link whose output is served by ESC port 3.
identifier: {type: link, id: 3, size: medium, revision: 1}
name: link_p3
kind: link
escs:
  - implemented: [0, 3]
    ports: {0: input, 3: output}
connectors:
  - {name: input, gender: female}
  - {name: output, gender: male, pose: {xyz: [0, 0, 0.15]}}
bodies:
  - {name: body, mass: 0.6, com: [0, 0, 0.075], inertia: {ixx: 0.0012, iyy: 0.0012, izz: 0.0004}}
