# @package _global_
# The paper's ablation (issue 12): SAC, entropy-free SAC and TD3, five seeds each, 10 minutes each.
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=ablation [+launcher=joblib|slurm]
# The seed is listed first so that the jobs run seed by seed: a sweep cut short has every
# algorithm at the same seeds. Then evaluate the runs with both procedures against PRM and
# the reference on the same queries, and aggregate them:
#   python -m mammrl.evaluate sweep=multirun/ablation queries.num=1000 queries.batched=true \
#       hydra.run.dir=multirun/ablation/evaluate
#   python -m mammrl.evaluate sweep=multirun/ablation queries.num=1000 queries.batched=true \
#       attempts=1 final_approach=false exact_moves=false hydra.run.dir=multirun/ablation/evaluate_paper
#   python -m mammrl.report multirun/ablation
# The sweep directory is fixed, so a rerun skips the jobs that finished (each writes
# done.json) and redoes the others.
hydra:
  sweeper:
    params:
      seed: 0,1,2,3,4
      algo: sac,sac_no_entropy,td3
  sweep:
    dir: multirun/ablation
    subdir: ${algo.name}/seed${seed}
train:
  max_wall_time_s: 600
logger:
  group: ablation
