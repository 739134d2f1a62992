# @package _global_
# hex_arm (18-D), the stretch scene: a 60-minute default budget instead of 30.
train:
  max_wall_time_s: 3600
