"""One job layer: independent, seeded jobs mapped over a backend.

``run_jobs(fn, jobs; backend="local", address=None, workers=None, progress=True,
desc="jobs", on_result=None) -> list``

A *job* is a dict of keyword arguments for a module-level function ``fn`` (so that it
pickles by reference). Every job carries its own seeds, so its result does not depend
on where or when it runs: the same jobs give bit-identical results on every backend.

Backends:

- ``"local"`` (default): processes on this machine, a ``ProcessPoolExecutor`` with a
  *spawn* context (no fork of a process that holds numba or torch threads); no service.
  A worker ends within a second of its caller's death, however the caller was killed,
  so a killed run leaves no job running beside its ``--resume``.
- ``"ray"``: Ray tasks. Without ``address``, ``ray.init()`` starts a private local Ray
  with ``workers`` CPUs; ``address="auto"`` or ``"HOST:PORT"`` joins a running
  cluster (``ray start --head``). Ray does the scheduling; nothing here re-implements it.

In every worker numba runs on one thread (``numba.set_num_threads(1)``) and torch too:
the parallelism is across jobs, and nested thread pools would oversubscribe the cores.
Results come back to the calling process, which writes them (``on_result``), so a
multi-machine cluster needs no shared filesystem.
"""

from __future__ import annotations

import os
import re
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

BACKENDS = ("local", "ray")
_ADDRESS = re.compile(r"^(auto|local|ray://[^\s:]+:\d{1,5}|[A-Za-z0-9._-]+:\d{1,5})$")


def default_workers() -> int:
    """The CPUs this process may use (``sched_getaffinity``), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(len(os.sched_getaffinity(0)), 1)
    return max(os.cpu_count() or 1, 1)


def check_backend(backend: str, address: str | None, name: str = "backend") -> tuple[str, str | None]:
    """Validate ``(backend, address)``; raise ``ValueError`` with one sentence otherwise.

    ``address`` must be ``None``, ``"auto"``, ``"HOST:PORT"`` or ``"ray://HOST:PORT"``
    and needs ``backend="ray"``.
    """
    from gear_env import _validate as v

    backend = v.choice(name, backend, BACKENDS)
    if address is None or address == "":
        return backend, None
    if backend != "ray":
        raise ValueError(f"`address` = {address!r} needs `{name}` 'ray', got {backend!r}.")
    if not isinstance(address, str) or not _ADDRESS.match(address):
        raise ValueError(f"`address` must be 'auto' or HOST:PORT (e.g. 127.0.0.1:6379), got {address!r}.")
    port = address.rsplit(":", 1)[-1]
    if port.isdigit() and not 0 < int(port) < 65536:
        raise ValueError(f"`address` must have a port between 1 and 65535, got {address!r}.")
    return backend, address


def _single_thread() -> None:
    """Pin numba (and torch, if loaded) to one thread in this worker."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import numba

    numba.set_num_threads(1)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def _worker_init(parent: int) -> None:
    import threading

    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True,
                     name="exit-with-parent").start()


def _exit_with_parent(parent: int, poll: float = 0.5) -> None:
    """End this worker once the process that started it is gone.

    A parent killed by a signal (``kill``, a scheduler's SIGTERM) runs no cleanup, and a
    ``ProcessPoolExecutor`` worker would finish its job regardless, still writing that
    job's files while a ``--resume`` of the same grid writes them too. An orphan is
    re-parented, so ``os.getppid()`` changes; this thread then exits the worker.
    """
    import time

    while os.getppid() == parent:
        time.sleep(poll)
    os._exit(1)


def call_job(fn: Callable[..., Any], kwargs: Mapping[str, Any]) -> Any:
    """Run one job in a worker: one numba thread, then ``fn(**kwargs)``."""
    _single_thread()
    return fn(**kwargs)


def _ray_init(address: str | None, workers: int):
    """Start or join Ray; a failed join becomes a one-sentence ``ValueError``."""
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray

    if ray.is_initialized():
        return ray, False
    if address is not None and address != "auto":
        _probe(address)
    try:
        import logging

        if address is None:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False,
                     _node_ip_address="127.0.0.1", logging_level=logging.WARNING)
        else:
            ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, TimeoutError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"`address` = {address!r} does not reach a Ray cluster ({first}).") from None
    return ray, True


def _probe(address: str, timeout: float = 3.0) -> None:
    """Fail fast on a HOST:PORT with nothing listening (Ray itself retries for minutes)."""
    import socket

    host, port = address.removeprefix("ray://").rsplit(":", 1)
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise ValueError(
            f"`address` = {address!r} does not reach a Ray cluster ({exc.strerror or exc}); "
            "expected the HOST:PORT printed by `ray start --head`."
        ) from None


def run_jobs(
    fn: Callable[..., Any],
    jobs: Sequence[Mapping[str, Any]],
    *,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    desc: str = "jobs",
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """Run ``fn(**job)`` for every job and return the results in the jobs' order.

    Args:
        fn: A module-level function (pickled by reference).
        jobs: Keyword arguments, one mapping per job; each carries its own seeds.
        backend: ``"local"`` (processes on this machine) or ``"ray"``.
        address: Ray cluster to join (``"auto"``, ``"HOST:PORT"``); ``None`` starts a
            local Ray. Only with ``backend="ray"``.
        workers: Local processes, or the CPUs of a private local Ray; default all
            CPUs of this process. Ignored when joining a cluster (it has its own).
        progress: A tqdm bar over the jobs as they complete.
        desc: The bar's label.
        on_result: Called in this process as ``on_result(index, result)`` when each
            job finishes (e.g. to write its result file atomically).

    Returns:
        ``[fn(**jobs[0]), fn(**jobs[1]), ...]``.

    Raises:
        ValueError: For a bad backend, address or worker count, or an unreachable cluster.
    """
    from tqdm.auto import tqdm

    from gear_env import _validate as v

    backend, address = check_backend(backend, address)
    workers = default_workers() if workers is None else v.integer_at_least("workers", workers, 1)
    jobs = list(jobs)
    results: list[Any] = [None] * len(jobs)
    if not jobs:
        return results
    bar = tqdm(total=len(jobs), desc=desc, disable=not progress, smoothing=0.05)
    try:
        if backend == "local":
            _run_local(fn, jobs, workers, results, bar, on_result)
        else:
            _run_ray(fn, jobs, address, workers, results, bar, on_result)
    finally:
        bar.close()
    return results


def _run_local(fn, jobs, workers, results, bar, on_result) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    n = min(workers, len(jobs))
    if n == 1:
        # One worker: run in this process. The same seeded jobs give the same results, and
        # a caller's script needs no `if __name__ == "__main__"` guard (spawn does).
        for i, job in enumerate(jobs):
            results[i] = fn(**job)
            if on_result is not None:
                on_result(i, results[i])
            bar.update(1)
        return
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_worker_init,
                             initargs=(os.getpid(),)) as pool:
        pending = {pool.submit(call_job, fn, job): i for i, job in enumerate(jobs)}
        try:
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    results[i] = fut.result()
                    if on_result is not None:
                        on_result(i, results[i])
                    bar.update(1)
        except BaseException:
            for fut in pending:
                fut.cancel()
            raise


def _run_ray(fn, jobs, address, workers, results, bar, on_result) -> None:
    ray, started = _ray_init(address, workers)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(call_job)
        fn_ref = ray.put(fn)
        refs = {remote.remote(fn_ref, job): i for i, job in enumerate(jobs)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = refs[ref]
                try:
                    results[i] = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    # Re-raise what the job raised (e.g. a one-sentence ValueError), as the
                    # local backend does, not Ray's wrapper with the remote traceback.
                    cause = getattr(exc, "cause", None)
                    if isinstance(cause, Exception):
                        raise cause from None
                    raise
                if on_result is not None:
                    on_result(i, results[i])
                bar.update(1)
    finally:
        if started:
            ray.shutdown()


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    import tempfile
    from pathlib import Path

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp's 0600 would hide results from the group
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
