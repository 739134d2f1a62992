# @package _global_
# The default: tuned so that training finishes on a 2-core CPU in 30 minutes
# (see docs/tuning.md for what was tried). Values not set here come from config.yaml.
network:
  actor: [256, 256, 256]
  critic: [256, 256, 256]
  features: [q, goal, delta]
collector:
  num_envs: 64
  frames_per_batch: 1024
  init_random_frames: 10000
replay:
  batch_size: 512
train:
  utd_ratio: 0.25
  max_frames: 2000000
  max_wall_time_s: 1800
