"""Where a campaign's work units run: in this process, a local process pool, or a Ray cluster.

Every backend runs the same module-level function on the same tasks; a task's result depends only on the task
(its scenario carries its own seeds), so rows are identical whatever backend or number of workers ran them.
``map(fn, tasks)`` yields results as they finish (any order); the caller sorts.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from typing import Protocol

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class Backend(Protocol):
    def map(self, fn: Callable, tasks: Iterable) -> Iterator: ...


class SerialBackend:
    """Everything in this process, in order (debugging, tests, one core)."""

    def map(self, fn: Callable, tasks: Iterable) -> Iterator:
        for t in tasks:
            yield fn(t)


def _one_thread() -> None:
    # One BLAS thread per worker: the pool already uses every core, and threaded reductions could reorder sums.
    for v in THREAD_VARS:
        os.environ[v] = "1"


def _start_method() -> str:
    import multiprocessing as mp

    return "fork" if "fork" in mp.get_all_start_methods() else "spawn"


class LocalBackend:
    """A pool of ``jobs`` worker processes (default: every core) for each campaign.

    Workers are forked where the OS can (Linux, macOS): a spawned worker re-runs the ``__main__`` module, and
    ``python -m spgc_drone`` has no ``__name__`` guard there. Elsewhere they are spawned.
    """

    def __init__(self, jobs: int | None = None) -> None:
        self.jobs = jobs or os.cpu_count() or 1
        if self.jobs < 1:
            raise ValueError(f"jobs must be >= 1, got {jobs}")

    def map(self, fn: Callable, tasks: Iterable) -> Iterator:
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        tasks = list(tasks)
        if not tasks:
            return
        saved = {v: os.environ.get(v) for v in THREAD_VARS}
        _one_thread()  # inherited by the spawned workers
        try:
            with ProcessPoolExecutor(self.jobs, mp_context=mp.get_context(_start_method())) as pool:
                # Keep a bounded number in flight so results stream back (and get saved) as they finish.
                it = iter(tasks)
                pending = set()
                for t in it:
                    pending.add(pool.submit(fn, t))
                    if len(pending) >= 2 * self.jobs:
                        break
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for f in finished:
                        nxt = next(it, None)
                        if nxt is not None:
                            pending.add(pool.submit(fn, nxt))
                        yield f.result()
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old


class RayBackend:
    """A Ray cluster (``pip install ray``; ``address='auto'`` joins a running one, None starts a local one)."""

    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise RuntimeError("the ray backend needs Ray: pip install 'spgc-drone[ray]' (or pip install ray)") \
                from None
        self.address = address
        self.num_cpus = num_cpus
        # How many workers to cut batches for (the cluster may have more; batches stay <= 256 scenarios).
        self.jobs = num_cpus or os.cpu_count() or 1

    def map(self, fn: Callable, tasks: Iterable) -> Iterator:
        import ray

        if not ray.is_initialized():
            kwargs = {"address": self.address} if self.address else {"num_cpus": self.num_cpus}
            ray.init(runtime_env={"env_vars": {v: "1" for v in THREAD_VARS}}, log_to_driver=False, **kwargs)
        remote = ray.remote(fn)
        pending = [remote.remote(t) for t in tasks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)


def make_backend(name: str, jobs: int | None = None, address: str | None = None) -> Backend:
    """'serial', 'local' (process pool of ``jobs``) or 'ray' (at ``address``)."""
    if name == "serial" or (name == "local" and jobs == 1):
        return SerialBackend()
    if name == "local":
        return LocalBackend(jobs)
    if name == "ray":
        return RayBackend(address, jobs)
    raise ValueError(f"unknown backend {name!r}; expected 'local', 'serial' or 'ray'")
