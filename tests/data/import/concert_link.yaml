type: link
kinematics_convention: urdf
kinematics:
    link: {x: 0.0, y: 0.0, z: 0.25, roll: 0.0, pitch: 0.0, yaw: 0.0}
dynamics:
    body_1:
        mass: 1.1
        inertia_tensor: {I_xx: 0.006, I_yy: 0.006, I_zz: 0.0008, I_xy: 0.0, I_xz: 0.0, I_yz: 0.0}
        CoM: {x: 0.0, y: 0.0, z: 0.125}
size: big
