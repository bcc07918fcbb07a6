"""Local worker processes for campaigns and the tuner: spawned, one BLAS thread each.

A worker runs one closed-loop sample at a time, on one core; the numerical libraries it
loads (numpy's, scipy's and CasADi's OpenBLAS, OpenMP) would each start a thread per core
and, with a worker per core, contend for the cores the workers use. The worker processes
are therefore started with :data:`SINGLE_THREAD_ENV` in their environment, as a Dask nanny
starts its workers (``distributed.nanny.pre-spawn-environ``). A variable the user has set
is kept. Measured here (2 shared cores, two workers each timing ``numpy.dot`` of a 30 000-sample
vector 300 times, as a run's metrics did): a median of 24 ms with the libraries' own threads,
0.005 ms with one.

The variables are read by the libraries when they load, that is when the worker starts.
Python spawns the workers of a :class:`~concurrent.futures.ProcessPoolExecutor` when tasks
are submitted, so :func:`worker_pool` sets them in this process's environment for the life
of the pool and restores them when the pool is shut down.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

__all__ = ["SINGLE_THREAD_ENV", "worker_pool"]

#: The environment of a worker process: one thread for each numerical library.
SINGLE_THREAD_ENV = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


@contextlib.contextmanager
def worker_pool(max_workers: int, *, initializer: Callable | None = None,
                initargs: tuple = ()) -> Iterator[ProcessPoolExecutor]:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` of ``max_workers`` spawned
    processes, each with :data:`SINGLE_THREAD_ENV` (module docstring).

    On leaving the ``with`` block the pool is shut down without running its queued tasks
    (an error or a Ctrl-C does not wait for them), then the environment is restored.
    """
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    for k, v in SINGLE_THREAD_ENV.items():
        os.environ.setdefault(k, v)
    try:
        kw = {} if initializer is None else {"initializer": initializer, "initargs": initargs}
        pool = ProcessPoolExecutor(max_workers=max_workers, mp_context=get_context("spawn"), **kw)
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
