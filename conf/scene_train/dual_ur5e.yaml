# @package _global_
# dual_ur5e (12-D, two UR5e): 60 minutes, the settings of quad_arm, the other 12-D scene
# (docs/scaling.md measures each of them there).
train:
  max_wall_time_s: 3600
demos:
  episodes: 2000      # PRM paths start the replay: HER has successes to relabel from the first update
eval:
  action_noise: 0.5   # the learned temperature shrinks SAC's own samples: a fixed noise escapes obstacles
