# Six 3-DOF OpenMANIPULATOR-X arms (the paper's arm type) on a circle of radius 0.35 m, 60°
# apart, each facing a shared vertical post at the centre: dof 18, the stretch scene.
# Neighbouring bases are 0.35 m apart (the paper's spacing), so every arm shares workspace
# with its two neighbours and reaches the post.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: hex_arm

arms:                                  # base poses (yaw faces the post); all arm-arm pairs checked
  - {name: arm1, type: omx3, pos: [0.35, 0.0, 0.0],                    rpy: [0, 0, 3.141592653589793]}
  - {name: arm2, type: omx3, pos: [0.175, 0.30310889132455354, 0.0],   rpy: [0, 0, -2.0943951023931957]}
  - {name: arm3, type: omx3, pos: [-0.175, 0.30310889132455354, 0.0],  rpy: [0, 0, -1.0471975511965976]}
  - {name: arm4, type: omx3, pos: [-0.35, 0.0, 0.0],                   rpy: [0, 0, 0.0]}
  - {name: arm5, type: omx3, pos: [-0.175, -0.30310889132455354, 0.0], rpy: [0, 0, 1.0471975511965976]}
  - {name: arm6, type: omx3, pos: [0.175, -0.30310889132455354, 0.0],  rpy: [0, 0, 2.0943951023931957]}

obstacles:                             # world boxes, checked against every arm box
  - {name: post,  center: [0.0, 0.0, 0.500],   size: [0.050, 0.050, 1.000]}
  - {name: floor, center: [0.0, 0.0, -0.002],  size: [1.6, 1.6, 0.002]}
