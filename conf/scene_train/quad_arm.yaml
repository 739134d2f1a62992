# @package _global_
# quad_arm, beyond the paper's 6-D cell (docs/scaling.md measures each setting):
demos:
  episodes: 2000      # PRM paths start the replay: HER has successes to relabel from the first update
eval:
  action_noise: 0.5   # the learned temperature shrinks SAC's own samples: a fixed noise escapes obstacles
