"""Where a campaign's flight jobs run: in this process, on a local process pool (the default)
or on a Dask cluster (``scheduler``: an address or a ``distributed.Client``)."""
from __future__ import annotations

import os

from fgloc.errors import FglocError


class Executor:
    """``map(fn, argument tuples) -> results`` in order, on the chosen backend."""

    def __init__(self, workers: int | None = None, scheduler=None):
        self.backend = "serial"
        self._pool = self._client = None
        self._own_client = False
        if scheduler is not None:
            try:
                from distributed import Client
            except ImportError:
                raise FglocError("--scheduler needs dask.distributed: pip install 'fgloc[cluster]'") from None
            if isinstance(scheduler, str):
                try:
                    self._client = Client(scheduler, timeout="10s")
                except (OSError, TimeoutError) as exc:
                    raise FglocError(f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
                self._own_client = True
            else:
                self._client = scheduler
            self.backend = "dask"
        elif workers is None or workers > 1:
            from fgloc.sweep.runner import default_workers
            n = default_workers() if workers is None else workers
            if n > 1:
                self._pool_workers = n
                self.backend = "pool"
        self.workers = (len(self._client.scheduler_info().get("workers", {})) if self._client is not None
                        else getattr(self, "_pool_workers", 1))

    def _ensure_pool(self):
        if self._pool is None:
            import concurrent.futures as cf
            import multiprocessing as mp

            from fgloc.sweep.runner import _THREAD_VARS, _worker_init
            for v in _THREAD_VARS:
                os.environ.setdefault(v, "1")
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(["fgloc.campaign.flightjob", "fgloc.graph"])
            self._pool = cf.ProcessPoolExecutor(max_workers=self._pool_workers, mp_context=ctx,
                                                initializer=_worker_init, initargs=(os.getpid(),))
        return self._pool

    def map(self, fn, args: list[tuple]) -> list:
        if self.backend == "serial":
            return [fn(*a) for a in args]
        if self.backend == "pool":
            pool = self._ensure_pool()
            futures = [pool.submit(fn, *a) for a in args]
            return [f.result() for f in futures]
        futures = [self._client.submit(fn, *a, pure=False) for a in args]
        try:
            return self._client.gather(futures)
        finally:
            self._client.cancel(futures)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._own_client and self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
