"""The sensing process runs numpy's and OpenCV's BLAS on one thread: with one per core their workers spun in
``sched_yield`` beside the other processes (docs/sensing.md, "One thread per library")."""
from __future__ import annotations

import os
import subprocess
import sys

#: Imports the sensing process's entry module, then reports each loaded OpenBLAS's thread count.
PROBE = """
import ctypes, os, sys
import sensing_cpu.main  # noqa: F401
import cv2, numpy  # noqa: F401
seen = []
for line in open('/proc/self/maps'):
    path = line.split()[-1]
    if 'openblas' in path and path.endswith('.so') and path not in seen:
        seen.append(path)
lib_threads = []
for path in seen:
    lib = ctypes.CDLL(path)
    for name in ('scipy_openblas_get_num_threads64_', 'openblas_get_num_threads'):
        if hasattr(lib, name):
            lib_threads.append(getattr(lib, name)())
print(os.environ['OPENBLAS_NUM_THREADS'], *lib_threads)
"""


def _probe(**env: str) -> list[str]:
    base = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", PROBE], env={**base, **env}, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


def test_the_sensing_process_runs_every_openblas_it_loads_on_one_thread():
    got = _probe()
    assert got[0] == "1", got
    assert len(got) >= 2 and set(got[1:]) == {"1"}, f"OpenBLAS thread counts: {got[1:]}"


def test_a_users_own_blas_thread_count_is_kept():
    got = _probe(OPENBLAS_NUM_THREADS="2")
    assert got[0] == "2" and set(got[1:]) == {"2"}, got
