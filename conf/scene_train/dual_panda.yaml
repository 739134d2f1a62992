# @package _global_
# dual_panda (14-D, two Panda): 50 minutes, the settings of dual_ur5e and quad_arm, the 12-D
# scenes (docs/scaling.md measures each of them there); dual_ur5e's held-out success levels
# off after 20 of its 60 minutes (docs/arms.md).
train:
  max_wall_time_s: 3000
demos:
  episodes: 2000      # PRM paths start the replay: HER has successes to relabel from the first update
eval:
  action_noise: 0.5   # the learned temperature shrinks SAC's own samples: a fixed noise escapes obstacles
