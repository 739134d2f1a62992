# @package _global_
# The paper's ablation: SAC, entropy-free SAC and TD3, three seeds each.
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=ablation [+launcher=joblib|slurm]
# Then evaluate the runs against PRM on the same queries and aggregate them:
#   python -m mammrl.evaluate sweep=multirun/ablation hydra.run.dir=multirun/ablation/evaluate
#   python -m mammrl.report multirun/ablation The sweep directory is fixed, so a
# rerun skips the jobs that finished (each writes done.json) and redoes the others.
hydra:
  sweeper:
    params:
      algo: sac,sac_no_entropy,td3
      seed: 0,1,2
  sweep:
    dir: multirun/ablation
    subdir: ${algo.name}/seed${seed}
logger:
  group: ablation
