"""The batch's Dask cluster: the user's scheduler, or a quiet local process cluster, and
closing it without a warning per worker."""

import logging

from rigval.base.errors import RigvalError


def connect(workers: int, scheduler: str | None):
    """(client, cluster or None): the user's scheduler, or a local process cluster on 127.0.0.1."""
    from distributed import Client

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except OSError as exc:
            raise RigvalError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    cluster = local_cluster(workers)
    return Client(cluster), cluster


# The batch's local cluster departs from Dask's defaults where they cost the analyses time
# (each measured on the fixtures): the sampling profiler walks the running analysis' stack every
# 10 ms for a dashboard we do not start, and every process wakes 50 times a second to time its
# event loop (~3 % per analysis together; the scheduler's share comes out of the workers' cores);
# MALLOC_TRIM_THRESHOLD_ (None: not set) turns off glibc's adaptive mmap threshold, so every large
# numpy array is fresh zeroed pages from the kernel (~4x the page faults, ~0.15 s more system time
# per analysis). Memory is still returned to the system when a worker closes.
QUIET_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


def local_cluster(workers: int):
    """The batch's Dask cluster on this machine: `workers` one-thread processes on 127.0.0.1."""
    import dask
    from distributed import LocalCluster

    if workers < 1:
        raise RigvalError(f"--workers must be >= 1, got {workers}")
    with dask.config.set(QUIET_CLUSTER_CONFIG):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            preload=["rigval.base.deferred_imports"],  # no asammdf, sympy (~2 s) per worker
        )


def worker_threads(client) -> int:
    """Worker threads in the cluster now (at least 1: a cluster still scaling up gets one task)."""
    return max(1, sum(client.nthreads().values()))


def close_quietly(cluster) -> None:
    """Close our local cluster; a worker slow to exit (interpreter teardown after heavy
    analyses takes seconds on a busy machine) is killed, which needs no warning per worker."""
    nanny_log = logging.getLogger("distributed.nanny")
    level = nanny_log.level
    nanny_log.setLevel(logging.ERROR)
    try:
        cluster.close()
    finally:
        nanny_log.setLevel(level)
