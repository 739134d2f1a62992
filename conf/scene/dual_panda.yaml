# Two Franka Emika Panda (conf/arm_type/panda.yaml, with the Franka Hand) side by side on a
# table, 0.8 m apart, both facing +x, with a parts bin between them in front: dof 14. Metres
# and radians. The layout is dual_ur5e's (conf/scene/dual_ur5e.yaml), so that the two cells
# compare:
# - Spacing 0.8 m: each arm reaches 0.855 m (the Panda datasheet), so the two workspaces
#   overlap over most of the table in front of them.
# - The bin is a VDA KLT 6428 small load carrier, 600 x 400 x 280 mm (VDA 4500), its long side
#   along x, 0.2 m in front of the bases' line, modelled closed (a solid box).
# - The table top is the floor, wider than both arms' reach. It lies 61 mm below the bases, as
#   if each arm stood on a 61 mm mounting plate: Franka's collision capsule of link1, which the
#   boxes enclose, reaches 60 mm below the base plane, so on a table at the base plane every
#   configuration would collide in the published collision model.
# - Joint ranges: the Panda's own (franka_description), no narrowing.
defaults:
  - /arm_type@arm_types.panda: panda
  - _self_

name: dual_panda

arms:                                  # base poses; arm-arm box pairs are all checked
  - {name: left,  type: panda, pos: [0.0, -0.4, 0.0]}
  - {name: right, type: panda, pos: [0.0, 0.4, 0.0]}

obstacles:                             # world boxes, checked against every arm box
  - {name: bin,   center: [0.5, 0.0, 0.079],  size: [0.6, 0.4, 0.28]}
  - {name: table, center: [0.0, 0.0, -0.062], size: [2.6, 2.6, 0.002]}
