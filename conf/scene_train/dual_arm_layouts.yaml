# @package _global_
# dual_arm_layouts: one policy for every layout of the scene's distribution (docs/layouts.md).
train:
  max_wall_time_s: 3600   # the issue's budget: 60 minutes on the 2-core machine
eval:
  action_noise: 0.5       # the learned temperature shrinks SAC's own samples: a fixed noise escapes (as triple_arm)
