"""BLAS threads: loops of small dense problems run with one thread, and the limit is restored.

The test session runs with the BLAS threads a user gets (the root conftest sets none), so
these tests see what users see.  Timing tests compare the same call with the default threads
and under ``threadpool_limits(1)`` in one process, interleaved, best of a few repeats: a
ratio, never a bare time.
"""

import os
import time

import numpy as np
import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import lattice_control as lc
from lattice_control import _threads, timeresp
from sweep_functions import blas_threads


def _blas_threads():
    return [info['num_threads'] for info in threadpool_info() if info['user_api'] == 'blas']


def _best_ratio(function, repeats=5):
    """min time with the default threads / min time with one thread, interleaved."""
    function()      # caches (the controller, imports) are not part of either timing
    default, single = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        default.append(time.perf_counter() - start)
        with threadpool_limits(limits=1, user_api='blas'):
            start = time.perf_counter()
            function()
            single.append(time.perf_counter() - start)
    return min(default) / min(single)


def _random_formation(shape, seed=1234):
    # Random per-edge gains: no diagonal scaling symmetrizes L, so 'auto' responses of small
    # formations build a dense eigendecomposition bound and use python-control's solver.
    rng = np.random.default_rng(seed)
    lat = lc.Lattice(shape)
    return lc.Formation(lat, lc.Gains(lat, [rng.uniform(0.008, 0.012, shape) for _ in shape],
                                      [rng.uniform(0.008, 0.012, shape) for _ in shape], 0.05))


# Bound on the default/one-thread ratio.  The guarded failure is 2 to 100 times (measured on a
# loaded two-core machine before the loops were limited: 107x for the dense response below,
# 2.9x for the modal forced response, 1.9x for a design step, 18x for an H-infinity
# sensitivity at 12 x 11); repeats of one call on a
# shared machine scatter by about 30 %, so 1.5 leaves no room for the failure and some for
# the noise.
RATIO_BOUND = 1.5

CASES = {
    'dense response with eigenvector bound': lambda: lc.initial_response(
        _random_formation((12, 11)), np.linspace(0, 1000, 201), 'random', rng=0),
    'modal forced response': lambda: lc.forced_response(
        lc.lattice_formation((41, 40), k0=0.01, b0=0.05), np.linspace(0, 2000, 501),
        np.sin(np.linspace(0, 10, 501))[None], disturbance_vehicles=[0], method='modal'),
    'H-infinity design step': lambda: lc.design_gains((6, 5), 0.01, 0.05, 0.001,
                                                      objective='hinf', maxiter=2),
    'H-infinity gain sensitivity': lambda: lc.gain_sensitivity(
        lc.lattice_formation((7, 6), k0=0.01, b0=0.05, eps=0.001), 'hinf'),
}


@pytest.mark.parametrize('name', list(CASES))
def test_default_threads_not_slower_than_one(name):
    ratio = _best_ratio(CASES[name])
    assert ratio <= RATIO_BOUND, f"{name}: default threads {ratio:.2f} x one thread"


def test_limit_inside_and_restored_after(monkeypatch):
    before = _blas_threads()
    seen = []
    simulate = timeresp.ct.forced_response   # python-control's loop inside method='dense'

    def spy(*args, **kwargs):
        seen.append(_blas_threads())
        return simulate(*args, **kwargs)

    monkeypatch.setattr(timeresp.ct, 'forced_response', spy)
    lc.initial_response(lc.lattice_formation((3, 2), k0=1.0, b0=1.0), np.linspace(0, 5, 11),
                        0.1, method='dense')
    assert seen and all(threads == [1] * len(before) for threads in seen)
    assert _blas_threads() == before


def test_limit_restored_after_an_exception(monkeypatch):
    before = _blas_threads()

    def broken(*args, **kwargs):
        assert _blas_threads() == [1] * len(before)
        raise FloatingPointError("inside the limited loop")

    monkeypatch.setattr(timeresp.ct, 'forced_response', broken)
    with pytest.raises(FloatingPointError, match='inside the limited loop'):
        lc.initial_response(lc.lattice_formation((4, 3), k0=1.0, b0=1.0),
                            np.linspace(0, 5, 11), 0.1, method='dense')
    assert _blas_threads() == before


def test_large_products_keep_every_thread():
    before = _blas_threads()
    with _threads.blas_threads_for(_threads.LARGE_PRODUCT):
        assert _blas_threads() == before
    with _threads.blas_threads_for(_threads.LARGE_PRODUCT - 1):
        assert _blas_threads() == [1] * len(before)
    assert _blas_threads() == before


def test_per_axis_products_match_dense_kronecker_products():
    # _ttm's paths (trail 1, lead 1, the moved axis for few trailing values, batched) against
    # kron(M_0, M_1, M_2) applied to the flattened array.
    rng = np.random.default_rng(1234)
    for shape, chunk in (((7, 5, 3), 2), ((3, 40, 2), 1), ((6, 4, 30), 3)):
        matrices = [rng.standard_normal((n, n)) for n in shape]
        array = rng.standard_normal(shape + (chunk,))
        kron = matrices[0]
        for matrix in matrices[1:]:
            kron = np.kron(kron, matrix)
        expected = np.kron(kron, np.eye(chunk)) @ array.reshape(-1)
        got = timeresp._ttm(array, matrices, 0)
        np.testing.assert_allclose(got.reshape(-1), expected, rtol=1e-12, atol=1e-12)


def test_a_user_limit_is_kept():
    # A limit the user set (one thread here) is what the library restores, not the default.
    with threadpool_limits(limits=1, user_api='blas'):
        with _threads.single_threaded_blas():
            assert _blas_threads() == [1] * len(_blas_threads())
        assert _blas_threads() == [1] * len(_blas_threads())


def test_sweep_workers_share_the_cores():
    # Two worker processes on this machine's CPUs: each may use CPUs // 2 BLAS threads.
    table = lc.sweep(blas_threads, {'x': [0, 1, 2, 3]}, progress=False, max_workers=2)
    expected = max(1, (os.cpu_count() or 1) // 2)
    assert table.column('threads').tolist() == [expected] * 4
