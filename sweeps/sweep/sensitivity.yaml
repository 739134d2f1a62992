# @package _global_
# Sensitivity of SAC to the temperature beta and to the number of HER goals k.
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=sensitivity
hydra:
  sweeper:
    params:
      algo: sac
      algo.beta: 0.05,0.1,0.2,0.4
      her.k: 0,2,4,8
      seed: 0,1
  sweep:
    dir: multirun/sensitivity
    subdir: beta${algo.beta}_k${her.k}/seed${seed}
logger:
  group: sensitivity
