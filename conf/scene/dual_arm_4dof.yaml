# The paper's dual-arm scene with each arm's wrist joint unlocked (conf/arm_type/omx4.yaml):
# 4 joints per arm, dof 8.
defaults:
  - /arm_type@arm_types.omx4: omx4
  - _self_

name: dual_arm_4dof

arms:                                  # base poses; arm-arm box pairs are all checked
  - {name: arm1, type: omx4, pos: [0.0, 0.0, 0.0]}
  - {name: arm2, type: omx4, pos: [0.0, 0.350, 0.0]}

obstacles:                             # world boxes, checked against every arm box
  - {name: bar,   center: [0.250, 0.180, 0.500], size: [0.050, 0.050, 1.000]}
  - {name: floor, center: [0.0, 0.0, -0.002],    size: [1.6, 1.6, 0.002]}
