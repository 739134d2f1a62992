# @package _global_
# A Slurm cluster through hydra-submitit-launcher: one GPU job per sweep point.
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=ablation +launcher=slurm \
#       hydra.launcher.partition=<partition> [hydra.launcher.account=<account>] preset=paper device=cuda
defaults:
  - override /hydra/launcher: submitit_slurm
hydra:
  launcher:
    partition: null
    account: null
    qos: null
    timeout_min: 720
    nodes: 1
    tasks_per_node: 1
    cpus_per_task: 8
    gpus_per_node: 1
    mem_gb: 32
    array_parallelism: 32
    submitit_folder: ${hydra.sweep.dir}/.submitit/%j
    additional_parameters: {}
