# @package _global_
# Table 2 of the paper exactly. Meant for a GPU (device=cuda): 300,000 episodes.
network:
  actor: [800, 500, 400, 400, 300]
  critic: [800, 500, 400, 400, 300]
  activation: relu
  features: [q, goal]     # the paper's input q || q_goal (12-D on dual_arm)
algo:
  lr: 1.0e-4
  tau: 0.005
  gamma: 0.98
replay:
  capacity: 1000000
  batch_size: 512
env:
  alpha: 0.3813
  eta: 0.2
  noise_std: 0.002
  max_steps: 100
her:
  strategy: future
  k: 4
collector:
  num_envs: 1             # the paper runs one episode at a time
  frames_per_batch: 1
  init_random_frames: 0
train:
  utd_ratio: 1.0          # one update per env step (Algorithm 1)
  max_frames: null
  max_episodes: 300000
  max_wall_time_s: null
eval:
  every_frames: 500000
checkpoint:
  every_frames: 500000
