# @package _global_
# submitit's local executor: the Slurm launcher's code path, run on this machine.
defaults:
  - override /hydra/launcher: submitit_local
hydra:
  launcher:
    timeout_min: 60
    cpus_per_task: 2
    nodes: 1
    tasks_per_node: 1
