# Two Universal Robots UR5e (conf/arm_type/ur5e.yaml) side by side on a table, 0.8 m apart,
# both facing +x, with a parts bin between them in front: dof 12. Metres and radians.
# - Spacing 0.8 m: each arm reaches 0.85 m (the UR5e datasheet), so the two workspaces overlap
#   over most of the table in front of them and each arm can reach the other's base.
# - The bin is a VDA KLT 6428 small load carrier, the automotive industry's standard parts bin,
#   600 x 400 x 280 mm (VDA 4500), its long side along x, 0.2 m in front of the bases' line,
#   modelled closed (a solid box).
# - The table top is the floor: wider than both arms' reach, the bases stand on it.
# - Joint ranges: ±π on every joint, the cell's configured limits, as ROS-Industrial's
#   ur_description set them in its joint_limited variant (the robot's own ±2π, elbow ±π, allow
#   two turns of a wrist that the cell's cables would not take); ±2π also leaves two joint-space
#   points for every pose of a joint.
defaults:
  - /arm_type@arm_types.ur5e: ur5e
  - _self_

name: dual_ur5e

arm_types:
  ur5e:
    ranges:
      shoulder_pan_joint: [-3.141592653589793, 3.141592653589793]
      shoulder_lift_joint: [-3.141592653589793, 0.0]
      elbow_joint: [-3.1415, 3.1415]
      wrist_1_joint: [-3.141592653589793, 3.141592653589793]
      wrist_2_joint: [-3.141592653589793, 3.141592653589793]
      wrist_3_joint: [-3.141592653589793, 3.141592653589793]

arms:                                  # base poses; arm-arm box pairs are all checked
  - {name: left,  type: ur5e, pos: [0.0, -0.4, 0.0]}
  - {name: right, type: ur5e, pos: [0.0, 0.4, 0.0]}

obstacles:                             # world boxes, checked against every arm box
  - {name: bin,   center: [0.5, 0.0, 0.14],  size: [0.6, 0.4, 0.28]}
  - {name: table, center: [0.0, 0.0, -0.002], size: [2.6, 2.6, 0.002]}
