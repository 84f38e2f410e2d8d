name: arm4_cia402
summary: The paper's 4-DOF pen arm with CiA 402 servo drives in its joints (configured through CoE, cyclic synchronous torque).
modules:
  - {name: base, module: base_single}
  - {name: yaw, module: joint_straight_l_cia402, parent: base, connector: branch_1}
  - {name: shoulder, module: joint_elbow_l_cia402, parent: yaw, connector: output}
  - {name: upper_link, module: link_straight, parent: shoulder, connector: output}
  - {name: elbow, module: joint_elbow_m_cia402, parent: upper_link, connector: output}
  - {name: fore_link, module: link_straight, parent: elbow, connector: output}
  - {name: wrist, module: joint_elbow_m_cia402, parent: fore_link, connector: output}
  - {name: pen, module: pen_tool, parent: wrist, connector: output}
