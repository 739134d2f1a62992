# mammrl's top-level config: python -m mammrl.train [group=option ...] [key=value ...]
# Groups: scene (conf/scene), env (conf/env: the MDP's constants), algo (conf/algo),
# preset (conf/preset), logger (conf/logger). The values below are the defaults, tuned so that
# training fits a 2-core CPU (docs/tuning.md); a preset holds only what it changes, and
# command-line overrides win. Every key is checked before a run starts (mammrl.training.config).
defaults:
  - _self_
  - scene: dual_arm
  - env: paper
  - algo: sac
  - logger: wandb
  - optional scene_train: ${scene}          # one scene's training settings (conf/scene_train)
  - optional scene_algo: ${scene}_${algo}   # one scene's settings for one algorithm (conf/scene_algo)
  - preset: fast
  - optional preset_algo: ${preset}_${algo}  # what a preset changes for one algorithm (conf/preset_algo)

seed: 0
device: cpu               # cpu or cuda[:i]: networks, replay and the batched env
resume: null              # a run directory to continue (same counters, weights, optimisers, replay)
init_from: null           # a run whose network weights this run starts from (network.arch=arms: any arm count)
curriculum: []            # stages on other scenes first, one learner through them: [{scene, max_wall_time_s, overrides}] (mammrl.training.curriculum)

network:                  # mammrl.agents.networks.NetworkConfig
  actor: [256, 256]
  critic: [256, 256]
  activation: relu
  features: [q, goal, delta]   # [q, goal] is the paper's input (12-D on dual_arm)
  arch: mlp               # mlp: on the concatenated joints; arms: shared per-arm encoder + attention
  arm_embed: 128          # arms: token width
  attention_layers: 2     # arms: attention blocks across the arms
  attention_heads: 4
  obstacle_tokens: false  # arms: the cell's boxes (fixed and drawn) as tokens too

collector:
  num_envs: 64            # parallel episodes in the batched env
  frames_per_batch: 1024  # env steps (over all envs) per collected batch
  init_random_frames: 10240   # uniformly random actions first (a multiple of frames_per_batch)

replay:
  capacity: 1000000       # real transitions (HER relabels when sampling)
  batch_size: 256

her:                      # mammrl.agents.her.HERConfig
  strategy: future        # future | final | episode | none
  k: 4                    # relabelled per real transition: k/(k+1) of each batch

demos:                    # PRM's paths (RRT-Connect's, per drawn layout) written into the replay before training (mammrl.training.demos)
  episodes: 0             # random queries PRM plans; 0: no demonstrations
  n_samples: 35000        # PRM's roadmap (cached under outputs/prm_cache)
  k: 10
  shortcut: false         # true: shorten each path greedily first (docs/scaling.md: it hurt quad_arm)

train:                    # the run stops at the first limit it reaches (null: no such limit)
  utd_ratio: 0.1          # gradient updates per collected env step
  actor_warmup_frames: 0  # the critics alone learn over the run's first frames (a continued learner's critics meet a new scene)
  max_frames: null        # env steps ...
  max_episodes: null      # ... episodes ...
  max_wall_time_s: 1800   # ... or seconds of wall time, totals over the run (also when resumed), its setup and demonstrations included
  log_every_frames: 20000
  compile: true           # torch.compile the loss and its gradient (docs/tuning.md)

eval:
  num_queries: 1000       # the held-out set (the validation stream of the seed): picks checkpoints/best.pt
  queries_per_layout: 10  # scenes with randomised obstacles: held-out layouts of this many queries each
  query_file: null        # or an .npz with start/goal arrays (B, dof)
  every_frames: 100000
  noise_std: null         # env noise during evaluation rollouts; null: the env's
  attempts: 4             # the mean's rollout + 3 that sample while stuck; 1 = the paper's procedure
  lazy_attempts: true     # one attempt after another, the first valid path wins; false: the shortest of all
  give_up: 10             # the mean's rollout ends after 10 steps without progress (samples take over); 0: never
  sample_give_up: 0       # a sampled rollout ends after this many steps without progress; 0: never
  final_approach: true    # the last step lands on the goal once it is within alpha and visible
  exact_moves: true       # moves that clip an obstacle between check points are refused
  action_noise: null      # std of a sampled move's noise on the mean; null: SAC samples its own policy

checkpoint:
  every_frames: 200000
  save_replay: true       # so that resume continues with the same replay contents

hydra:
  run:
    # resume=RUN writes into RUN itself (mammrl.train's resolvers)
    dir: ${mammrl.run_dir:${resume},outputs/${scene.name}/${algo.name}/${now:%Y-%m-%d_%H-%M-%S}}
  output_subdir: ${mammrl.output_subdir:${resume}}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.override_dirname}
  job:
    chdir: false
