# @package _global_
# The default: tuned so that training fits a 2-core CPU (30 minutes of wall time).
# Updates, not env steps, are the bottleneck on a CPU (the batched env makes ~5e5 steps/s),
# so the preset buys update throughput: two 256-unit layers, batch 256, one update per 10
# env steps, compiled updates. docs/tuning.md records what was tried and measured.
network:
  actor: [256, 256]
  critic: [256, 256]
  features: [q, goal, delta]
collector:
  num_envs: 64
  frames_per_batch: 1024
  init_random_frames: 10000
replay:
  batch_size: 256
train:
  utd_ratio: 0.1
  compile: true
  max_frames: null
  max_wall_time_s: 1800
  log_every_frames: 20000
eval:
  num_queries: 1000
  every_frames: 100000
  attempts: 4             # + 3 stochastic rollouts per query (docs/tuning.md); 1 = the paper's
  final_approach: true    # the last step lands on the goal (mammrl.planners.policy)
  exact_moves: true       # moves that clip an obstacle between check points are refused
