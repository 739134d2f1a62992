# @package _global_
# dual_arm_moving: the timed MDP among the moving bar (docs/moving.md), the issue's budget.
train:
  max_wall_time_s: 3600   # 60 minutes on the 2-core machine
eval:
  action_noise: 0.5       # retries put a fixed noise on the mean's moves (as dual_arm_layouts); the
                          # planning procedure after training races 64 at 0.3 (docs/moving.md)
  every_frames: 100000
