# mammrl's Ray launcher (mammrl.training.ray_launcher); select it with +launcher=ray, which
# also registers it with Hydra (the callback there).
_target_: hydra_plugins.mammrl_ray_launcher.RayLauncher
_convert_: all             # plain dicts for ray.remote and ray.init
address: null             # null: start a cluster on this machine; auto | HOST:6379 | ray://HOST:10001: join one
num_cpus: null            # the local cluster's CPUs (null: all of them)
object_store_memory: 100000000  # bytes, the local cluster's: jobs pass only configs and metrics
remote:                   # each job's Ray task options
  num_cpus: 1
  num_gpus: 0
  max_calls: 1            # a fresh worker process per job (its memory and GPU freed)
init: {}                  # further ray.init arguments
