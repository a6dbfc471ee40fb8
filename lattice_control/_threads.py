"""BLAS threads for loops of many small dense problems.

A loop of small LAPACK calls (a frequency scan of a few hundred states, per-mode roots, a
Taylor step on a small block) gains nothing from several BLAS threads and loses much when
other work shares the cores: each call wakes and synchronises the whole thread pool, which
measured 12 to 57 times slower than one thread on a loaded two-core machine (about 1.3 times
on an idle one).  Such loops run inside :func:`single_threaded_blas`, which limits the BLAS
pool for the loop and restores the user's setting afterwards; large factorisations and
products stay outside it and keep every thread.

Examples
--------
>>> import numpy as np
>>> from lattice_control._threads import single_threaded_blas
>>> with single_threaded_blas():
...     values = [float(np.linalg.eigvalsh(np.eye(3) * j)[0]) for j in range(3)]
>>> values
[0.0, 1.0, 2.0]
"""

import functools

from threadpoolctl import ThreadpoolController

__all__ = []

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
