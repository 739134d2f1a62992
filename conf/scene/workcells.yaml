# A family of cells (mammrl.scene.workcells, docs/workcells.md): 2 to 6 OpenMANIPULATOR-X arms
# in a row or on a ring around a shared workspace, their bases jittered, 0 to 4 posts and
# beams among them. Every shipped omx3 cell is a member: dual_arm and each layout of
# dual_arm_layouts (rows of two, spacing 0.35), triple_arm and quad_arm (rings of radius
# 0.25), hex_arm (a ring of 0.35). The arms and obstacles below are one member, the nominal
# cell: five arms on a ring of 0.30 m around a post, a beam across it. Metres and radians.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: workcells

arms:                                  # base poses (yaw faces the ring's centre)
  - {name: arm1, type: omx3, pos: [0.3, 0.0, 0.0],                                   rpy: [0, 0, -3.141592653589793]}
  - {name: arm2, type: omx3, pos: [0.09270509831248423, 0.285316954888546, 0.0],     rpy: [0, 0, -1.884955592153876]}
  - {name: arm3, type: omx3, pos: [-0.24270509831248419, 0.17633557568774197, 0.0],  rpy: [0, 0, -0.6283185307179588]}
  - {name: arm4, type: omx3, pos: [-0.24270509831248427, -0.1763355756877419, 0.0],  rpy: [0, 0, 0.6283185307179585]}
  - {name: arm5, type: omx3, pos: [0.09270509831248416, -0.2853169548885461, 0.0],   rpy: [0, 0, 1.8849555921538756]}

obstacles:
  - {name: post,  center: [0.0, 0.0, 0.500],   size: [0.050, 0.050, 1.000]}
  - {name: beam,  center: [0.02, 0.0, 0.450],  size: [0.040, 0.600, 0.040], rpy: [0, 0, 0.4]}
  - {name: floor, center: [0.0, 0.0, -0.002],  size: [1.6, 1.6, 0.002]}

cell:                                  # what a cell of the family may be (uniform draws)
  arm_type: omx3
  arms: [2, 6]                         # how many arms
  row:                                 # bases on a line, all facing across it
    spacing: [0.25, 0.40]              # neighbouring bases (dual_arm: 0.35, the paper's)
    reach: 0.25                        # the workspace's centre in front of the row's middle (dual_arm's bar)
  ring:                                # bases on a circle, each facing its centre
    radius: [0.22, 0.40]               # triple_arm, quad_arm: 0.25; hex_arm: 0.35
  jitter:                              # each base moved and turned by up to
    xy: 0.03                           # metres (a disc)
    yaw: 0.2                           # radians
  boxes: [0, 4]                        # posts and beams besides the floor
  post:                                # vertical, standing on the floor, any yaw
    offset: 0.13                       # its centre from the workspace's centre, at most (dual_arm_layouts: 0.125)
    section: [0.03, 0.08]              # square (dual_arm_layouts' post)
    height: [0.3, 1.0]
  beam:                                # horizontal, any yaw
    offset: 0.13                       # dual_arm_layouts' beam: 0.13
    section: [0.03, 0.06]              # both sides across it
    length: [0.3, 0.8]                 # dual_arm_layouts: 0.70
    z: [0.25, 0.60]                    # its centre's height (dual_arm_layouts')
  clearance: 0.02                      # a box keeps this far from every base box
