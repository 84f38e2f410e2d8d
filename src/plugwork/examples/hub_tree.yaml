name: hub_tree
summary: One arm that splits at a hub into a pen branch and a gripper branch (a tree mid-chain).
modules:
  - {name: base, module: base_single}
  - {name: yaw, module: joint_straight_l, parent: base, connector: branch_1}
  - {name: shoulder, module: joint_elbow_l, parent: yaw, connector: output}
  - {name: link, module: link_straight, parent: shoulder, connector: output}
  - {name: hub, module: hub, parent: link, connector: output}
  - {name: pen_joint, module: joint_elbow_m, parent: hub, connector: out_2}
  - {name: pen, module: pen_tool, parent: pen_joint, connector: output}
  - {name: grip_joint, module: joint_elbow_m, parent: hub, connector: out_3}
  - {name: grip_bend, module: link_90, parent: grip_joint, connector: output}
  - {name: gripper, module: gripper, parent: grip_bend, connector: output}
