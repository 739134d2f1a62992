# The paper's two arms and floor with two obstacle boxes drawn per episode (docs/layouts.md):
# a vertical post and a horizontal beam along y. Metres and radians; size is the full size.
# ``random:`` makes an obstacle part of the layout: each named parameter (x y z sx sy sz roll
# pitch yaw) is drawn uniformly from [low, high] per episode, or equals another one (sy: sx);
# the others keep the values given here (mammrl.scene.layouts). A layout is (K, 9) numbers:
# per randomised obstacle, in this order, centre xyz, size xyz, rpy.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: dual_arm_layouts

arms:
  - {name: arm1, type: omx3, pos: [0.0, 0.0, 0.0]}
  - {name: arm2, type: omx3, pos: [0.0, 0.350, 0.0]}

obstacles:
  - name: post                         # vertical, between the arms
    center: [0.250, 0.175, 0.500]
    size: [0.055, 0.055, 1.000]
    rpy: [0.0, 0.0, 0.0]
    random:
      x: [0.15, 0.35]
      y: [0.10, 0.25]
      sx: [0.03, 0.08]                 # a square section: sy equals sx
      sy: sx
      yaw: [-0.7853981633974483, 0.7853981633974483]   # [-pi/4, pi/4]
  - name: beam                         # horizontal, along y across both arms
    center: [0.250, 0.175, 0.425]
    size: [0.040, 0.700, 0.040]
    rpy: [0.0, 0.0, 0.0]
    random:
      x: [0.12, 0.38]
      z: [0.25, 0.60]
      yaw: [-0.5235987755982988, 0.5235987755982988]   # [-pi/6, pi/6]
  - {name: floor, center: [0.0, 0.0, -0.002], size: [1.6, 1.6, 0.002]}
