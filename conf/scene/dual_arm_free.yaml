# The paper's dual-arm scene without the bar (only the floor and the arms themselves).
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: dual_arm_free

arms:                                  # base poses; arm-arm box pairs are all checked
  - {name: arm1, type: omx3, pos: [0.0, 0.0, 0.0]}
  - {name: arm2, type: omx3, pos: [0.0, 0.350, 0.0]}

obstacles:                             # world boxes, checked against every arm box
  - {name: floor, center: [0.0, 0.0, -0.002],    size: [1.6, 1.6, 0.002]}
