# mammrl's top-level config: python -m mammrl.train [group=option ...] [key=value ...]
# Groups: scene (conf/scene), env (conf/env), algo (conf/algo), preset (conf/preset),
# logger (conf/logger). A preset overrides the values below; command-line overrides win.
defaults:
  - _self_
  - scene: dual_arm
  - env: paper
  - algo: sac
  - logger: wandb
  - preset: fast

seed: 0
device: cpu               # cpu or cuda[:i]: networks, replay and the batched env
resume: null              # a run directory to continue (same counters, weights, optimisers, replay)

network:                  # mammrl.agents.networks.NetworkConfig
  actor: [256, 256, 256]
  critic: [256, 256, 256]
  activation: relu
  features: [q, goal, delta]   # [q, goal] is the paper's 12-D input

collector:
  num_envs: 64            # parallel episodes in the batched env
  frames_per_batch: 1024  # env steps (over all envs) per collected batch
  init_random_frames: 10000   # uniformly random actions first

replay:
  capacity: 1000000       # stored transitions, real and relabelled
  batch_size: 512

her:                      # mammrl.agents.her.HERConfig
  strategy: future        # future | final | episode | none
  k: 4                    # relabelled goals per real transition

train:
  utd_ratio: 0.25         # gradient updates per collected env step
  max_frames: 2000000     # stop after this many env steps ...
  max_episodes: null      # ... or episodes ...
  max_wall_time_s: 1800   # ... or seconds of wall time, whichever comes first
  log_every_frames: 10000
  compile: false          # torch.compile the update (about 1.3x on CPU after ~35 s)

eval:
  num_queries: 1000       # the held-out query set (an evaluation stream of the seed)
  query_file: null        # or an .npz with start/goal arrays (B, dof)
  every_frames: 100000
  noise_std: null         # env noise during evaluation rollouts; null: the env's
  attempts: 1             # 1: the paper's deterministic rollout; k: + k-1 stochastic, shortest valid path
  final_approach: false   # true: step exactly onto the goal once it is within alpha and visible
  exact_moves: false      # true: the planning env checks each move at the validation spacing

checkpoint:
  every_frames: 200000
  save_replay: true       # so that resume continues with the same replay contents

hydra:
  run:
    dir: outputs/${scene.name}/${algo.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
