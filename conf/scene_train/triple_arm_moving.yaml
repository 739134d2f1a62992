# @package _global_
# triple_arm_moving: the timed MDP around the circling post (docs/moving.md).
demos:
  episodes: 2000          # without them a 60-minute run learned nothing (docs/moving.md): the timed
                          # MDP's own episodes that a straight-at-the-goal policy brings home start the replay
train:
  max_wall_time_s: 3600   # 60 minutes on the 2-core machine
eval:
  action_noise: 0.5       # retries put a fixed noise on the mean's moves (as triple_arm)
  every_frames: 100000
