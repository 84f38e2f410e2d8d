# The paper's second sheet (plugwork demo's SHEET_2): 180 x 180 mm, 0.74 m in front of the
# base, beyond the 4-DOF arm's reach; the 5-DOF arm (9 modules) draws on it.
base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
base_module: base_single
tool: pen_tool
payload_kg: 0.0
regions:
  - {origin: [0.74, -0.09, 0.10], x: [0.18, 0, 0], y: [0, 0.18, 0], axis: [0, 0, -1], samples: 20}
obstacles:
  - {box: [0.6, 0.6, 0.05], xyz: [0.8, 0, 0.07]}   # the table the sheet lies on
limits: {max_modules: 9, max_mass_kg: 40, torque_margin: 0.8}
objective: modules
