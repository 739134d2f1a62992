# @package _global_
# What HER and the entropy temperature do (issue 12): SAC with HER off and on at the paper's
# beta = 0.2, and with HER at beta = 0.05 and 0.5 (sweeps/her_beta); two seeds each, 5 minutes
# each.
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=her_beta [+launcher=joblib|slurm]
# Evaluate and aggregate it as sweeps/sweep/ablation.yaml says, with multirun/her_beta.
hydra:
  sweeper:
    params:
      seed: 0,1
      +her_beta: no_her,beta005,beta02,beta05   # sweeps/her_beta/<name>.yaml
  sweep:
    dir: multirun/her_beta
    subdir: her_${her.strategy}_beta${algo.beta}/seed${seed}
train:
  max_wall_time_s: 300
logger:
  group: her_beta
