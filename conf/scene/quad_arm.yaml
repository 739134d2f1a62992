# Four 3-DOF OpenMANIPULATOR-X arms (the paper's arm type) on a circle of radius 0.25 m, 90°
# apart, each facing a shared vertical post at the centre: dof 12. Neighbouring bases are
# 0.354 m apart (the paper's two arms: 0.35 m), so each arm reaches into its neighbours' and
# the opposite arm's workspace: arm-arm contacts matter as much as the post.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: quad_arm

arms:                                  # base poses (yaw faces the post); all arm-arm pairs checked
  - {name: arm1, type: omx3, pos: [0.25, 0.0, 0.0],  rpy: [0, 0, 3.141592653589793]}
  - {name: arm2, type: omx3, pos: [0.0, 0.25, 0.0],  rpy: [0, 0, -1.5707963267948966]}
  - {name: arm3, type: omx3, pos: [-0.25, 0.0, 0.0], rpy: [0, 0, 0.0]}
  - {name: arm4, type: omx3, pos: [0.0, -0.25, 0.0], rpy: [0, 0, 1.5707963267948966]}

obstacles:                             # world boxes, checked against every arm box
  - {name: post,  center: [0.0, 0.0, 0.500],   size: [0.050, 0.050, 1.000]}
  - {name: floor, center: [0.0, 0.0, -0.002],  size: [1.6, 1.6, 0.002]}
