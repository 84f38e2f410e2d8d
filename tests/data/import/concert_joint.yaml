type: joint
kinematics_convention: urdf
kinematics:
    joint:
        proximal: {x: 0.0, y: 0.0, z: 0.12, roll: 0.0, pitch: 0.0, yaw: 0.0}
        distal: {x: 0.0, y: -0.06, z: 0.0, roll: 1.5707963267948966, pitch: 0.0, yaw: 0.0}
    link: null
actuator_data:
    zero_offset: 0
    type: revolute
    lower_limit: -2.0
    upper_limit: 2.0
    effort: 120
    velocity: 2.5
    gear_ratio: 120
dynamics:
    body_1:
        mass: 2.2
        inertia_tensor: {I_xx: 0.006, I_yy: 0.0058, I_zz: 0.003, I_xy: 0.0, I_xz: 0.0, I_yz: 0.0001}
        CoM: {x: 0.0, y: 0.0, z: 0.06}
    body_2:
        mass: 0.8
        inertia_tensor: {I_xx: 0.0012, I_yy: 0.0011, I_zz: 0.0013, I_xy: 0.0, I_xz: 0.0, I_yz: 0.0}
        CoM: {x: 0.0, y: -0.03, z: 0.0}
size: big
