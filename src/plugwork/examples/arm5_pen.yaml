name: arm5_pen
summary: The 4-DOF pen arm with one more joint module plugged in before the wrist (the paper's 5-DOF arm).
modules:
  - {name: base, module: base_single}
  - {name: yaw, module: joint_straight_l, parent: base, connector: branch_1}
  - {name: shoulder, module: joint_elbow_l, parent: yaw, connector: output}
  - {name: upper_link, module: link_straight, parent: shoulder, connector: output}
  - {name: elbow, module: joint_elbow_m, parent: upper_link, connector: output}
  - {name: fore_link, module: link_straight, parent: elbow, connector: output}
  - {name: extra, module: joint_elbow_m, parent: fore_link, connector: output}
  - {name: wrist, module: joint_elbow_m, parent: extra, connector: output}
  - {name: pen, module: pen_tool, parent: wrist, connector: output}
