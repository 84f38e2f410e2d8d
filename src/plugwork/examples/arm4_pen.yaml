name: arm4_pen
summary: The paper's 4-DOF arm holding a pen (yaw, then three pitch joints).
modules:
  - {name: base, module: base_single}
  - {name: yaw, module: joint_straight_l, parent: base, connector: branch_1}
  - {name: shoulder, module: joint_elbow_l, parent: yaw, connector: output}
  - {name: upper_link, module: link_straight, parent: shoulder, connector: output}
  - {name: elbow, module: joint_elbow_m, parent: upper_link, connector: output}
  - {name: fore_link, module: link_straight, parent: elbow, connector: output}
  - {name: wrist, module: joint_elbow_m, parent: fore_link, connector: output}
  - {name: pen, module: pen_tool, parent: wrist, connector: output}
