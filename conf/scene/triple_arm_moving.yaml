# triple_arm with its post moving (docs/moving.md): the post circles the cell's axis at 0.06 m
# from it every 2 s (peak speed 0.19 m/s), its phase drawn per episode, so the three arms share
# a workspace whose middle is never in the same place twice. Metres, radians and seconds.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: triple_arm_moving

arms:                                  # as triple_arm: on a circle of radius 0.25 m, facing the centre
  - {name: arm1, type: omx3, pos: [0.25, 0.0, 0.0],                  rpy: [0, 0, 3.141592653589793]}
  - {name: arm2, type: omx3, pos: [-0.125, 0.21650635094610965, 0.0],  rpy: [0, 0, -1.0471975511965976]}
  - {name: arm3, type: omx3, pos: [-0.125, -0.21650635094610965, 0.0], rpy: [0, 0, 1.0471975511965976]}

obstacles:
  - name: post
    center: [0.06, 0.0, 0.500]
    size: [0.050, 0.050, 1.000]
    motion: {kind: circle, axis: [0, 0, 1], pivot: [0.0, 0.0, 0.0], period: 2.0, phase: [0.0, 6.283185307179586]}
  - {name: floor, center: [0.0, 0.0, -0.002], size: [1.6, 1.6, 0.002]}
