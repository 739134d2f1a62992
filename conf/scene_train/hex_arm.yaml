# @package _global_
# hex_arm (18-D), the stretch scene: a 60-minute budget instead of 30, and the settings of the
# other scenes beyond the paper's (docs/scaling.md):
train:
  max_wall_time_s: 3600
demos:
  episodes: 2000      # PRM paths start the replay: HER has successes to relabel from the first update
eval:
  action_noise: 0.5   # the learned temperature shrinks SAC's own samples: a fixed noise escapes obstacles
