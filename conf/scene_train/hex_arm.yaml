# @package _global_
# hex_arm (18-D), the stretch scene: a 60-minute default budget instead of 30, and 2,000
# PRM paths to start the replay, as on the other scenes beyond the paper's.
train:
  max_wall_time_s: 3600
demos:
  episodes: 2000
