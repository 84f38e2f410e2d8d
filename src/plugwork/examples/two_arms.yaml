name: two_arms
summary: Two 4-DOF arms on the two-ESC base (pen on chain A, gripper on chain B).
modules:
  - {name: base, module: base_dual}
  - {name: a_yaw, module: joint_straight_m, parent: base, connector: branch_1}
  - {name: a_shoulder, module: joint_elbow_m, parent: a_yaw, connector: output}
  - {name: a_link, module: link_straight, parent: a_shoulder, connector: output}
  - {name: a_elbow, module: joint_elbow_m, parent: a_link, connector: output}
  - {name: a_wrist, module: joint_elbow_m, parent: a_elbow, connector: output}
  - {name: a_pen, module: pen_tool, parent: a_wrist, connector: output}
  - {name: b_yaw, module: joint_straight_m, parent: base, connector: branch_2}
  - {name: b_shoulder, module: joint_elbow_m, parent: b_yaw, connector: output}
  - {name: b_link, module: link_straight, parent: b_shoulder, connector: output}
  - {name: b_elbow, module: joint_elbow_m, parent: b_link, connector: output}
  - {name: b_wrist, module: joint_elbow_m, parent: b_elbow, connector: output}
  - {name: b_gripper, module: gripper, parent: b_wrist, connector: output}
