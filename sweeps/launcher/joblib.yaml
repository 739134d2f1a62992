# @package _global_
# Parallel local jobs (hydra-joblib-launcher). On a small machine give each job one thread.
defaults:
  - override /hydra/launcher: joblib
hydra:
  launcher:
    n_jobs: 2
