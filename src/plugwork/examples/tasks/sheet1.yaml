# The paper's first sheet (plugwork demo's SHEET_1): a pen held upright over a horizontal
# sheet of 200 x 180 mm, 0.45 m in front of the base. The 4-DOF pen arm (8 modules) draws on it.
base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
base_module: base_single
tool: pen_tool
payload_kg: 0.0
regions:
  - {origin: [0.45, -0.09, 0.10], x: [0.20, 0, 0], y: [0, 0.18, 0], axis: [0, 0, -1], samples: 20}
obstacles:
  - {box: [0.6, 0.6, 0.05], xyz: [0.6, 0, 0.07]}   # the table the sheet lies on
limits: {max_modules: 9, max_mass_kg: 40, torque_margin: 0.8}
objective: modules
