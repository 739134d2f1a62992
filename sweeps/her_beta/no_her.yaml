# @package _global_
# One cell of sweeps/sweep/her_beta.yaml: HER none, fixed temperature beta = 0.2.
her:
  strategy: none
algo:
  beta: 0.2
