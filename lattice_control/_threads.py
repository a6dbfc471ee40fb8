"""BLAS threads for loops of many small dense problems.

A loop of small LAPACK calls (a frequency scan of a few hundred states, per-mode roots, a
Taylor step on a small block) gains nothing from several BLAS threads and loses much when
other work shares the cores: each call wakes and synchronises the whole thread pool, which
measured 12 to 57 times slower than one thread on a loaded two-core machine (about 1.3 times
on an idle one).  Such loops run inside :func:`single_threaded_blas`, which limits the BLAS
pool for the loop and restores the user's setting afterwards; large factorisations and
products stay outside it and keep every thread; :func:`blas_threads_for` makes that choice
for one product from its number of multiply-adds (:data:`LARGE_PRODUCT`).

Examples
--------
>>> import numpy as np
>>> from lattice_control._threads import single_threaded_blas
>>> with single_threaded_blas():
...     values = [float(np.linalg.eigvalsh(np.eye(3) * j)[0]) for j in range(3)]
>>> values
[0.0, 1.0, 2.0]
"""

import contextlib
import functools

from threadpoolctl import ThreadpoolController

__all__ = []

#: Multiply-adds of one dense product from which several BLAS threads pay: a product of
#: 2^28 takes tens of milliseconds on one core, long beside the microseconds a thread pool
#: needs to wake and the scheduling delays a loaded machine adds.  Measured on a loaded
#: two-core machine: a 1000 x 1000 by 1000 x 2002 product (2^31) 2.3 times faster with the
#: two threads, a modal response whose largest products (41 x 41 by 41 x 40040) have 2^26
#: 1.4 times slower with them beside a busy process.
LARGE_PRODUCT = 2 ** 28

_controller = None


def _blas_controller():
    # Inspecting the loaded BLAS libraries costs milliseconds: once per session.
    global _controller
    if _controller is None:
        _controller = ThreadpoolController()
    return _controller


def single_threaded_blas():
    """Context manager: one BLAS thread inside, the previous limits restored on exit."""
    return _blas_controller().limit(limits=1, user_api='blas')


def small_dense_loop(function):
    """Decorator: run `function` with one BLAS thread (see the module docstring)."""
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with single_threaded_blas():
            return function(*args, **kwargs)
    return wrapper


def blas_threads_for(multiply_adds):
    """Context manager: every BLAS thread for a product of at least :data:`LARGE_PRODUCT`
    multiply-adds, one thread for a smaller one (a limit set outside is kept either way)."""
    if multiply_adds >= LARGE_PRODUCT:
        return contextlib.nullcontext()
    return single_threaded_blas()
