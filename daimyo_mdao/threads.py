"""BLAS thread limits for the small matrix products of the surrogates and the emulator.

The framework's matrices are small (kriging kernels of a few hundred training
points, 6 x 200 x 8 products per batch of flights), where a multi-threaded BLAS
spends its time starting and synchronising threads; with two MPI ranks on two
cores its threads also compete with the other rank. ``benchmarks/emulator.py
--hf`` measures the emulator both ways.
"""

from __future__ import annotations

import contextlib
from typing import Iterator

__all__ = ["blas_limit"]


@contextlib.contextmanager
def blas_limit(threads: int | None) -> Iterator[None]:
    """Limit BLAS threads within the block (no-op for None).

    Parameters
    ----------
    threads : int or None
        Threads the BLAS may use inside the block; None leaves it alone.
    """
    if threads is None:
        yield
        return
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=threads, user_api="blas"):
        yield
