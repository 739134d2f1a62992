# Three 3-DOF OpenMANIPULATOR-X arms (the paper's arm type) on a circle of radius 0.25 m,
# 120° apart, each facing a shared vertical post at the centre: dof 9.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: triple_arm

arms:                                  # base poses (yaw faces the post); all arm-arm pairs checked
  - {name: arm1, type: omx3, pos: [0.25, 0.0, 0.0],                  rpy: [0, 0, 3.141592653589793]}
  - {name: arm2, type: omx3, pos: [-0.125, 0.21650635094610965, 0.0],  rpy: [0, 0, -1.0471975511965976]}
  - {name: arm3, type: omx3, pos: [-0.125, -0.21650635094610965, 0.0], rpy: [0, 0, 1.0471975511965976]}

obstacles:                             # world boxes, checked against every arm box
  - {name: post,  center: [0.0, 0.0, 0.500],      size: [0.050, 0.050, 1.000]}
  - {name: floor, center: [0.0, 0.0, -0.002],    size: [1.6, 1.6, 0.002]}
