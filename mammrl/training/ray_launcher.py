"""A Hydra launcher that runs a multirun's jobs as Ray tasks: ``+launcher=ray`` (sweeps/).

Each job is one Ray task running Hydra's ``run_job`` with the job's config, as the joblib and
submitit launchers do, so a job behaves the same under every launcher: a finished job
(``done.json``) is skipped on a rerun, a failing one writes ``failed.json`` and the others
keep their results, and ``mammrl.report`` aggregates the sweep directory.

``address: null`` starts a Ray cluster on this machine for the sweep (``num_cpus`` of its
CPUs; shut down afterwards); ``auto``, ``HOST:PORT`` or ``ray://HOST:10001`` joins a running
cluster (``ray start --head`` on one node, ``ray start --address=HEAD:6379`` on the others),
which is left running. A driver that has already called ``ray.init`` keeps its cluster.
``remote`` holds each job's Ray resources (``num_cpus``, ``num_gpus``, ``memory``, ...): Ray
schedules a job where they are free and sets ``OMP_NUM_THREADS`` to its CPUs.

Jobs run in the driver's working directory, which must exist on every node (a shared
filesystem, as on Slurm), and see the driver's ``WANDB_*``, ``MAMMRL_*`` and ``MUJOCO_GL``.

Hydra only instantiates launchers defined in its ``hydra_plugins`` namespace, and this module
is not installed there (PyPI's hydra-ray-launcher is, but pins ``cloudpickle<3``, which would
downgrade cloudpickle and joblib for the whole stack). So sweeps/launcher/ray.yaml names the
callback :class:`RegisterRayLauncher`, which Hydra creates before the launcher: it registers
:class:`RayLauncher` with Hydra's plugin registry under ``hydra_plugins.mammrl_ray_launcher``.
"""

from __future__ import annotations

import logging
import os
import sys
import types
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, run_job, setup_globals
from hydra.experimental.callback import Callback
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, open_dict

from mammrl.errors import UserError

__all__ = ["PLUGIN_MODULE", "RayLauncher", "RayLauncherError", "RegisterRayLauncher"]

log = logging.getLogger(__name__)

#: the module name Hydra sees the launcher under (its plugins must live in ``hydra_plugins``)
PLUGIN_MODULE = "hydra_plugins.mammrl_ray_launcher"
#: the driver's environment variables every job gets (Ray workers inherit the raylet's)
FORWARDED_ENV = ("WANDB_", "MAMMRL_", "MUJOCO_GL")


class RayLauncherError(UserError):
    """A bad ``hydra.launcher`` value, raised when Hydra creates the launcher: before the sweep
    writes anything (Hydra reports it as a failed instantiation: ``error:``, status 2)."""


def _positive(name: str, value: Any, integer: bool = False) -> None:
    kind = int if integer else (int, float)
    if value is not None and (isinstance(value, bool) or not isinstance(value, kind) or value <= 0):
        what = "a positive integer" if integer else "a positive number"
        raise RayLauncherError(f"hydra.launcher.{name}={value!r} is invalid; expected {what} or null")


def _job_env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k.startswith(FORWARDED_ENV)}


def _run_sweep_job(
    hydra_context: HydraContext,
    sweep_config: DictConfig,
    task_function: TaskFunction,
    singleton_state: dict[str, Any],
    cwd: str,
    env: dict[str, str],
) -> JobReturn:
    """One job, inside a Ray worker: the driver's Hydra state, directory and environment."""
    if not Path(cwd).is_dir():
        import socket

        raise RuntimeError(
            f"the sweep's working directory {cwd!r} does not exist on node {socket.gethostname()!r}: "
            "a Ray sweep needs a filesystem every node shares"
        )
    os.chdir(cwd)
    os.environ.update(env)
    setup_globals()
    Singleton.set_state(singleton_state)
    HydraConfig.instance().set_config(sweep_config)
    return run_job(
        hydra_context=hydra_context,
        task_function=task_function,
        config=sweep_config,
        job_dir_key="hydra.sweep.dir",
        job_subdir_key="hydra.sweep.subdir",
    )


class RayLauncher(Launcher):
    """Launch every job of a batch as a Ray task and wait for all of them.

    Args:
        address: ``None`` to start a local cluster, else the cluster to join (``ray.init``'s).
        num_cpus: CPUs of the local cluster (``None``: all of this machine's).
        object_store_memory: bytes of the local cluster's object store (jobs pass only
            configs and metrics through it).
        remote: Ray's per-task options for each job (``num_cpus``, ``num_gpus``, ``memory``,
            ``max_retries``, ``max_calls``, ...).
        init: further ``ray.init`` keyword arguments.
    """

    def __init__(
        self,
        address: str | None = None,
        num_cpus: int | None = None,
        object_store_memory: int | None = None,
        remote: dict[str, Any] | None = None,
        init: dict[str, Any] | None = None,
    ) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.object_store_memory = object_store_memory
        self.remote = dict(remote or {})
        self.init = dict(init or {})
        self._check()
        self.config: DictConfig | None = None
        self.hydra_context: HydraContext | None = None
        self.task_function: TaskFunction | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.hydra_context = hydra_context
        self.task_function = task_function

    def _check(self) -> None:
        _positive("num_cpus", self.num_cpus, integer=True)
        _positive("object_store_memory", self.object_store_memory, integer=True)
        for key in ("num_cpus", "num_gpus", "memory"):
            value = self.remote.get(key)
            if value is not None and (
                isinstance(value, bool) or not isinstance(value, int | float) or value < 0
            ):
                raise RayLauncherError(
                    f"hydra.launcher.remote.{key}={value!r} is invalid; expected a number >= 0"
                )
        if self.address is not None and (self.num_cpus is not None or self.object_store_memory is not None):
            raise RayLauncherError(
                f"hydra.launcher.num_cpus and object_store_memory size a local cluster (address: null); "
                f"address={self.address!r} joins a running one, whose nodes set their own"
            )

    def _start(self) -> bool:
        """Connect to (or start) the cluster; whether this call started it (and must stop it)."""
        import ray

        if ray.is_initialized():
            log.info("Ray is already initialised in this process: using its cluster")
            return False
        kwargs: dict[str, Any] = {"configure_logging": False, **self.init}
        if self.address is None:
            kwargs.update(address="local", include_dashboard=False)
            if self.num_cpus is not None:
                kwargs["num_cpus"] = self.num_cpus
            if self.object_store_memory is not None:
                kwargs["object_store_memory"] = self.object_store_memory
        else:
            kwargs["address"] = self.address
        ray.init(**kwargs)
        return True

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        import ray

        assert self.config is not None and self.hydra_context is not None and self.task_function is not None
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        Path(str(self.config.hydra.sweep.dir)).mkdir(parents=True, exist_ok=True)
        started = self._start()
        try:
            resources = ray.cluster_resources()
            log.info(
                "Ray launcher: %d jobs on the cluster at %s (%g CPUs, %g GPUs), each with %s",
                len(job_overrides),
                ray.get_runtime_context().gcs_address,
                resources.get("CPU", 0),
                resources.get("GPU", 0),
                self.remote or "Ray's defaults",
            )
            task = ray.remote(**self.remote)(_run_sweep_job) if self.remote else ray.remote(_run_sweep_job)
            state, cwd, env = Singleton.get_state(), os.getcwd(), _job_env()
            pending = []
            for idx, overrides in enumerate(job_overrides, start=initial_job_idx):
                log.info("\t#%d : %s", idx, " ".join(filter_overrides(overrides)))
                sweep_config = self.hydra_context.config_loader.load_sweep_config(
                    self.config, list(overrides)
                )
                with open_dict(sweep_config):
                    sweep_config.hydra.job.id = f"ray_{idx}"
                    sweep_config.hydra.job.num = idx
                ref = task.remote(self.hydra_context, sweep_config, self.task_function, state, cwd, env)
                pending.append((ref, overrides, sweep_config))
            return [self._result(ref, overrides, cfg) for ref, overrides, cfg in pending]
        finally:
            if started:
                ray.shutdown()

    @staticmethod
    def _result(ref: Any, overrides: Sequence[str], sweep_config: DictConfig) -> JobReturn:
        """The job's own return; a job Ray lost (its worker or node died) fails on its own,
        so the other jobs' results are kept and the sweep fails with its error at the end."""
        import ray

        try:
            return ray.get(ref)
        except ray.exceptions.RayError as e:
            log.error("job %s was lost: %s", " ".join(overrides), e)
            return JobReturn(
                overrides=list(overrides),
                cfg=sweep_config,
                hydra_cfg=sweep_config,
                task_name=str(sweep_config.hydra.job.name),
                status=JobStatus.FAILED,
                _return_value=e,
            )


class RegisterRayLauncher(Callback):
    """The Hydra callback sweeps/launcher/ray.yaml names: created before Hydra instantiates the
    launcher, it registers :class:`RayLauncher` as ``hydra_plugins.mammrl_ray_launcher.RayLauncher``."""

    def __init__(self) -> None:
        register()


def register() -> None:
    """Make :class:`RayLauncher` a Hydra launcher plugin (idempotent)."""
    from hydra.core.plugins import Plugins

    module = sys.modules.get(PLUGIN_MODULE)
    if module is None:
        module = types.ModuleType(PLUGIN_MODULE, "mammrl's Ray launcher (mammrl.training.ray_launcher)")
        module.RayLauncher = RayLauncher
        sys.modules[PLUGIN_MODULE] = module
    RayLauncher.__module__ = PLUGIN_MODULE
    Plugins.instance().register(RayLauncher)
