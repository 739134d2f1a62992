# @package _global_
# dual_arm_moving: the timed MDP among the moving bar (docs/moving.md), the issue's budget.
train:
  max_wall_time_s: 3600   # 60 minutes on the 2-core machine
eval:
  attempts: 64            # racing rollouts per query (docs/moving.md: chosen on seed 1's stream)
  action_noise: 0.3       # the noise on the mean's moves of all but the mean's rollout
  every_frames: 100000
