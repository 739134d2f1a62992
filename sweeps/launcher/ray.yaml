# @package _global_
# A Ray cluster (mammrl.training.ray_launcher): one Ray task per sweep point, placed where its
# resources are free. Without an address it starts a cluster on this machine for the sweep:
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=ablation +launcher=ray
# On a cluster (ray start --head on one node, ray start --address=HEAD:6379 on the others,
# the repository on a filesystem they share), from any node:
#   python -m mammrl.train --config-dir sweeps --multirun +sweep=ablation +launcher=ray \
#       hydra.launcher.address=auto hydra.launcher.object_store_memory=null \
#       hydra.launcher.remote.num_cpus=8 hydra.launcher.remote.num_gpus=1 preset=paper device=cuda
defaults:
  - override /hydra/launcher: mammrl_ray
hydra:
  callbacks:
    register_ray_launcher:  # Hydra instantiates launchers from hydra_plugins only: this registers it
      _target_: mammrl.training.ray_launcher.RegisterRayLauncher
