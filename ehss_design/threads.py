"""Small linear algebra on one BLAS thread.

Every matrix the toolkit factors, inverts or exponentiates is small (at most
about 20 x 20), and the analyses do it thousands of times (the sampled-data
check alone computes some 500 matrix exponentials). With OpenBLAS's thread pool
on, a 4 x 4 :func:`scipy.linalg.expm` takes about 8 ms instead of 0.01 ms on a
2-core machine: waking and synchronising the threads costs far more than the
arithmetic. :func:`single_blas_thread` limits the BLAS libraries loaded in the
process to one thread while the toolkit computes, and restores the previous
setting afterwards, so a user's own large-matrix work keeps its threads.

It uses :mod:`threadpoolctl`; without it the functions run unchanged.
"""

import contextlib
import functools
import threading

__all__ = ["single_blas_thread", "on_one_blas_thread"]

_lock = threading.Lock()
_active = 0
_limiter = None


@contextlib.contextmanager
def single_blas_thread():
    """Limit the loaded BLAS libraries to one thread inside the ``with`` block (re-entrant, thread-safe)."""
    global _active, _limiter
    with _lock:
        if _active == 0:
            try:
                from threadpoolctl import threadpool_limits
            except ImportError:   # pragma: no cover - threadpoolctl is a dependency
                _limiter = None
            else:
                _limiter = threadpool_limits(limits=1, user_api="blas")
        _active += 1
    try:
        yield
    finally:
        with _lock:
            _active -= 1
            if _active == 0 and _limiter is not None:
                _limiter.restore_original_limits()
                _limiter = None


def on_one_blas_thread(fn):
    """Decorator: run ``fn`` inside :func:`single_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
