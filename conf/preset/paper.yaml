# @package _global_
# Table 2 of the paper: what it changes from the defaults. Meant for a GPU (device=cuda):
# 300,000 episodes. The MDP's constants are conf/env/paper.yaml's, as in every preset.
network:
  actor: [800, 500, 400, 400, 300]
  critic: [800, 500, 400, 400, 300]
  features: [q, goal]     # the paper's input q || q_goal (12-D on dual_arm)
algo:
  lr: 1.0e-4
replay:
  batch_size: 512
collector:
  num_envs: 1             # the paper runs one episode at a time
  frames_per_batch: 1
  init_random_frames: 0
train:
  utd_ratio: 1.0          # one update per env step (Algorithm 1)
  max_episodes: 300000
  max_wall_time_s: null
  compile: false
eval:
  every_frames: 500000
  attempts: 1             # the paper's procedure: one deterministic rollout
  lazy_attempts: false
  give_up: 0
  final_approach: false
  exact_moves: false
checkpoint:
  every_frames: 500000
