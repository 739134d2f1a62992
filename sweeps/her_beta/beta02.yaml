# @package _global_
# One cell of sweeps/sweep/her_beta.yaml: HER future, fixed temperature beta = 0.2.
her:
  strategy: future
algo:
  beta: 0.2
