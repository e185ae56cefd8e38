"""Where runs execute: this process, local worker processes, or a Dask cluster.

Every executor takes batches of runs (:func:`ehatrack.campaign.task.run_batch`)
and hands back futures; the engine keeps a bounded number in flight, so a
campaign of a million runs holds a few dozen batches in memory and a kill
loses only those.

* :class:`SerialExecutor` — in this process, one batch at a time (tests,
  benchmarks' baseline).
* :class:`LocalExecutor` — worker processes on this machine (all cores by
  default; ``forkserver`` start on Linux with the runtime preloaded, so a
  worker is up in a fraction of a second).
* :class:`DaskExecutor` — an existing Dask distributed scheduler (``tcp://HOST:PORT``
  or a scheduler file from ``dask scheduler --scheduler-file``, dask-jobqueue
  or dask-kubernetes).  Workers need only ``pip install ehatrack`` of the same
  version; the context is scattered to them once.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import queue
from pathlib import Path
from typing import Any

from ehatrack.errors import EhatrackError

__all__ = ["Executor", "SerialExecutor", "LocalExecutor", "DaskExecutor", "make_executor", "worker_version"]

#: Seconds to wait for a Dask scheduler (and for its first worker) before giving up.
CONNECT_TIMEOUT_S = 10.0


def worker_version() -> str:
    """The ehatrack version installed where this runs (asked of every Dask worker)."""
    from ehatrack import __version__

    return __version__


class Executor:
    """Common interface: ``start(ctx)``, ``submit(specs, runs)``, ``wait(pending)``, ``close()``.

    Attributes
    ----------
    slots : int
        Batches it runs at once.
    description : str
        For reports and ``--json``.
    """

    slots = 1
    description = "serial"

    def start(self, ctx) -> None:
        """Deliver the campaign's shared context to the workers."""
        raise NotImplementedError

    def submit(self, specs: dict, runs: list):
        """Queue one batch; returns a future of its rows."""
        raise NotImplementedError

    def wait(self, pending: set) -> set:
        """Block until at least one of ``pending`` is done; return the done ones."""
        done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        return set(done)

    def cancel(self, pending: set) -> None:
        """Drop batches not yet started (on interrupt)."""
        for f in pending:
            f.cancel()

    def close(self) -> None:
        """Release workers and connections."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class SerialExecutor(Executor):
    """Runs each batch in this process when it is submitted."""

    def __init__(self):
        self._ctx: Any = None

    def start(self, ctx) -> None:
        self._ctx = ctx

    def submit(self, specs, runs):
        from ehatrack.campaign.task import run_batch

        fut: cf.Future = cf.Future()
        fut.set_result(run_batch(self._ctx, specs, runs))
        return fut


def _mp_context():
    import multiprocessing as mp

    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        # the fork server imports these once; every worker forks from it ready to run
        ctx.set_forkserver_preload(
            ["ehatrack.campaign.task", "ehatrack.runtime.simulate", "ehatrack.experiment.metrics", "ehatrack.twin"]
        )
        return ctx
    return mp.get_context("spawn")


class LocalExecutor(Executor):
    """Worker processes on this machine.

    Parameters
    ----------
    workers : int, optional
        Processes (all cores if None).
    """

    def __init__(self, workers: int | None = None):
        n = workers if workers is not None else (os.cpu_count() or 1)
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise EhatrackError(f"--workers must be a positive integer, got {workers!r}")
        self.slots = n
        self.description = f"local, {n} worker process{'es' if n > 1 else ''}"
        self._pool: cf.ProcessPoolExecutor | None = None
        self._ctx: Any = None

    def start(self, ctx) -> None:
        from ehatrack.campaign.task import set_context

        if self._pool is not None and self._ctx is not None and ctx.key and ctx.key == self._ctx.key:
            return  # the workers have this context already
        self.close()
        self._ctx = ctx
        self._pool = cf.ProcessPoolExecutor(
            self.slots, mp_context=_mp_context(), initializer=set_context, initargs=(ctx,)
        )

    def submit(self, specs, runs):
        from ehatrack.campaign.task import run_batch_with_context

        assert self._pool is not None, "start() first"
        try:
            return self._pool.submit(run_batch_with_context, specs, runs)
        except cf.process.BrokenProcessPool:
            # a worker died (killed, or a crash in C): a fresh pool for the batches to come
            ctx, self._ctx = self._ctx, None
            self.start(ctx)
            assert self._pool is not None
            return self._pool.submit(run_batch_with_context, specs, runs)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """An existing Dask distributed cluster.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` of the scheduler, or the path of a scheduler file.
    timeout : float
        Seconds to wait for the scheduler and for a worker.

    Raises
    ------
    EhatrackError
        If the scheduler cannot be reached, has no worker within ``timeout``,
        or its workers run another ehatrack (or none).
    """

    def __init__(self, address: str, timeout: float = CONNECT_TIMEOUT_S):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - a dependency of ehatrack
            raise EhatrackError("the Dask executor needs `distributed` (pip install 'dask[distributed]')") from None
        is_file = "://" not in address
        if is_file and not Path(address).is_file():
            raise EhatrackError(f"no Dask scheduler file {address} (give tcp://HOST:PORT or an existing file)")
        self.client: Any = None
        try:
            if is_file:
                self.client = Client(scheduler_file=address, timeout=timeout, set_as_default=False)
            else:
                self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise EhatrackError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
        try:
            self.client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            self.client.close()
            raise EhatrackError(f"the Dask scheduler at {address} has no worker (waited {timeout:g} s)") from None
        self._check_versions(address)
        info = self.client.scheduler_info()
        workers = info.get("workers", {})
        self.slots = max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))
        self.description = f"dask {info.get('address', address)}, {len(workers)} workers, {self.slots} threads"
        self._ctx_future: Any = None
        self._ctx_key = ""
        self._finished: queue.SimpleQueue = queue.SimpleQueue()

    def _check_versions(self, address: str) -> None:
        from ehatrack import __version__

        try:
            versions = self.client.run(worker_version)
        except Exception as exc:  # a worker without ehatrack cannot unpickle the call
            self.client.close()
            raise EhatrackError(
                f"the Dask workers at {address} cannot run ehatrack ({type(exc).__name__}: {exc}); "
                f"install it on them: pip install ehatrack=={__version__}"
            ) from None
        other = {w: v for w, v in versions.items() if v != __version__}
        if other:
            self.client.close()
            raise EhatrackError(
                f"Dask workers run another ehatrack than {__version__}: "
                + ", ".join(f"{w} has {v}" for w, v in sorted(other.items()))
            )

    def start(self, ctx) -> None:
        if self._ctx_future is not None and ctx.key and ctx.key == self._ctx_key:
            return
        self._ctx_future = self.client.scatter(ctx, broadcast=True, hash=False)
        self._ctx_key = ctx.key

    def submit(self, specs, runs):
        from ehatrack.campaign.task import run_batch

        fut = self.client.submit(run_batch, self._ctx_future, specs, runs, pure=False)
        fut.add_done_callback(self._finished.put)
        return fut

    def wait(self, pending: set) -> set:
        # the futures report themselves done into a queue (distributed.wait would need a default client)
        done = {self._finished.get()}
        while not self._finished.empty():
            done.add(self._finished.get_nowait())
        return done & pending

    def cancel(self, pending: set) -> None:
        if pending:
            self.client.cancel(list(pending))

    def close(self) -> None:
        if getattr(self, "client", None) is not None:
            self.client.close()
            self.client = None


def make_executor(scheduler: str | None = None, workers: int | None = None) -> Executor:
    """The executor the CLI options ask for.

    Parameters
    ----------
    scheduler : str, optional
        Dask scheduler address or file; local processes if None.
    workers : int, optional
        Local worker processes (all cores if None); ``0`` runs in this process.
    """
    if scheduler is not None:
        if workers is not None:
            raise EhatrackError("--workers sets local processes; a Dask cluster has its own (drop --workers)")
        return DaskExecutor(scheduler)
    if workers == 0:
        return SerialExecutor()
    return LocalExecutor(workers)
