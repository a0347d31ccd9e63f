"""One BLAS thread for glovesim's small linear algebra.

The estimators fit and apply small matrix products (a few thousand frames by 5 to 20 columns).
OpenBLAS starts one worker thread per core by default, and its workers spin while they wait:
on a busy 2-core machine that made `glovesim estimate` 2.5x slower (benchmarks/io.py), the
pretraining EM seven times slower and a scenario's synthetic calibration about twice as slow
(docs/evaluate.md) as one thread. Every such piece of work runs inside `one_blas_thread()`.
"""

from __future__ import annotations

from threadpoolctl import threadpool_limits

__all__ = ["one_blas_thread"]


def one_blas_thread() -> threadpool_limits:
    """A context manager (or decorator) under which BLAS uses one thread; the previous limits
    are restored on exit, so nesting is harmless."""
    return threadpool_limits(limits=1, user_api="blas")
