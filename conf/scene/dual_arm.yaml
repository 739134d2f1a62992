# The paper's scene (docs/scene.md): two 3-DOF OpenMANIPULATOR-X arms, 35 cm apart along y,
# and a vertical bar between them. Metres and radians.
defaults:                              # Hydra's defaults list; mammrl.scene reads this same subset
  - /arm_type@arm_types.omx3: omx3     # conf/arm_type/omx3.yaml becomes arm_types.omx3
  - _self_                             # then this file's own keys, merged over the arm types

name: dual_arm

arms:                                  # base poses; arm-arm box pairs are all checked
  - {name: arm1, type: omx3, pos: [0.0, 0.0, 0.0]}
  - {name: arm2, type: omx3, pos: [0.0, 0.350, 0.0]}

obstacles:                             # world boxes, checked against every arm box
  - {name: bar,   center: [0.250, 0.180, 0.500], size: [0.050, 0.050, 1.000]}
  - {name: floor, center: [0.0, 0.0, -0.002],    size: [1.6, 1.6, 0.002]}
