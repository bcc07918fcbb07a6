"""The local worker pool of campaigns and the tuner (workbench.campaign.pool).

Source: the environment variables the numerical libraries read when they load
(OpenBLAS's ``OPENBLAS_NUM_THREADS``, OpenMP's ``OMP_NUM_THREADS``, MKL's
``MKL_NUM_THREADS``): a worker must start with one thread each, a value the user set
must be kept, and this process's environment must be as before once the pool is closed.
"""

from __future__ import annotations

import os

from workbench.campaign.pool import SINGLE_THREAD_ENV, worker_pool


def _environment(_):
    return {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}


def test_workers_start_with_one_thread_per_library_and_the_environment_is_restored(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "3")  # the user's choice
    with worker_pool(1) as pool:
        seen = pool.submit(_environment, None).result(timeout=120)
    assert seen == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "3"}
    assert "OPENBLAS_NUM_THREADS" not in os.environ and "OMP_NUM_THREADS" not in os.environ
    assert os.environ["MKL_NUM_THREADS"] == "3"
