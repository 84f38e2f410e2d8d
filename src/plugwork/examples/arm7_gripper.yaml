name: arm7_gripper
summary: A 7-DOF arm (alternating straight and elbow joints) with a gripper.
modules:
  - {name: base, module: base_single}
  - {name: j1, module: joint_straight_l, parent: base, connector: branch_1}
  - {name: j2, module: joint_elbow_l, parent: j1, connector: output}
  - {name: j3, module: joint_straight_l, parent: j2, connector: output}
  - {name: upper_link, module: link_straight, parent: j3, connector: output}
  - {name: j4, module: joint_elbow_m, parent: upper_link, connector: output}
  - {name: j5, module: joint_straight_m, parent: j4, connector: output}
  - {name: fore_link, module: link_straight, parent: j5, connector: output}
  - {name: j6, module: joint_elbow_m, parent: fore_link, connector: output}
  - {name: j7, module: joint_straight_m, parent: j6, connector: output}
  - {name: gripper, module: gripper, parent: j7, connector: output}
