# @package _global_
# triple_arm_moving: the timed MDP around the circling post (docs/moving.md). PRM's demonstrations
# are static paths, not timed ones, so none start the replay.
train:
  max_wall_time_s: 3600   # 60 minutes on the 2-core machine
eval:
  action_noise: 0.5       # retries put a fixed noise on the mean's moves (as triple_arm)
  every_frames: 100000
