# The paper's scene with its bar moving (docs/moving.md): the bar slides back and forth along x
# through the arms' shared workspace, 0.10 m either way of the paper's position every 4 s
# (peak speed 0.157 m/s), its phase drawn per episode. Metres, radians and seconds.
defaults:
  - /arm_type@arm_types.omx3: omx3
  - _self_

name: dual_arm_moving

arms:
  - {name: arm1, type: omx3, pos: [0.0, 0.0, 0.0]}
  - {name: arm2, type: omx3, pos: [0.0, 0.350, 0.0]}

obstacles:
  - name: bar
    center: [0.250, 0.180, 0.500]
    size: [0.050, 0.050, 1.000]
    rpy: [0.0, 0.0, 0.0]
    motion: {kind: sine, axis: [1, 0, 0], amplitude: 0.10, period: 4.0, phase: [0.0, 6.283185307179586]}
  - {name: floor, center: [0.0, 0.0, -0.002], size: [1.6, 1.6, 0.002]}
