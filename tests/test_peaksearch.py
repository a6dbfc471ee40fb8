"""The frequency-peak search: the curvature test at w = 0 and the one singular-triple routine."""

import contextlib
from unittest import mock

import mpmath as mp
import numpy as np
import pytest

import lattice_control as lc
from lattice_control import _peaksearch, _sensitivity

from _mpdirected import platoon_gain


def _dense_gain(L, damping, inputs, outputs, velocity, w):
    """sigma_max of the restricted G(j w) from numpy: inv of the assembled M(w) and SVD."""
    n = L.shape[0]
    M = L - w * w * np.eye(n) + 1j * w * np.diag(damping)
    G = np.linalg.inv(M)
    rows = np.arange(n) if outputs is None else np.asarray(outputs)
    cols = np.arange(n) if inputs is None else np.asarray(inputs)
    gain = np.linalg.svd(G[np.ix_(rows, cols)], compute_uv=False)[0]
    return gain * np.sqrt(1 + w * w) if velocity else gain


def _difference_curvature(gain, h):
    """c of F(w)^2 = F(0)^2 + c w^2 + O(w^4) by Richardson on the differences at h, h/2."""
    f0 = gain(0.0) ** 2
    d = [(gain(x) ** 2 - f0) / (x * x) for x in (h, h / 2)]
    return (4 * d[1] - d[0]) / 3


def _random_case(rng, n):
    """A grounded M-matrix L with direction-dependent gains (non-normal) and damping."""
    L = np.zeros((n, n))
    for i in range(n - 1):
        L[i, i + 1] = -rng.uniform(0.2, 1.5)
        L[i + 1, i] = -rng.uniform(0.0, 1.5)
    extra = rng.integers(0, n, size=(n // 3, 2))
    for i, j in extra:
        if i != j:
            L[i, j] -= rng.uniform(0.0, 0.5)
    np.fill_diagonal(L, -L.sum(axis=1))
    L[0, 0] += rng.uniform(0.1, 1.0)
    return L, rng.uniform(0.3, 2.0, n)


@pytest.mark.parametrize('seed', range(6))
def test_curvature_at_zero_matches_differences_of_the_dense_gain(seed):
    # Both the explicit (SVD) and the conjugate-gradient path of the correction term, with
    # subsets and velocity outputs, against numpy on the assembled M(w).
    rng = np.random.default_rng([7, seed])
    n = int(rng.integers(6, 14))
    L, damping = _random_case(rng, n)
    inputs = None if seed % 2 else np.sort(rng.choice(n, n // 2 + 1, replace=False))
    outputs = None if seed % 3 else np.sort(rng.choice(n, n // 2 + 2, replace=False))
    velocity = seed in (1, 4)
    dense = lambda w: _dense_gain(L, damping, inputs, outputs, velocity, w)
    for explicit_max in (n, 0):
        response = _peaksearch.SparseResponse(L, damping, inputs, outputs, velocity,
                                              explicit_max=explicit_max)
        gain, c, _ = response.dc_curvature(1e-13)
        assert gain == pytest.approx(dense(0.0), rel=1e-11)
        # The step changes F^2 by about 1e-5 relative: rounding and truncation far below
        # the tolerance (the computed c only picks the step).
        h = min(1e-2, float(np.sqrt(1e-5 * gain ** 2 / abs(c))))
        expected = _difference_curvature(dense, h)
        assert c == pytest.approx(expected, rel=1e-6), explicit_max


def test_curvature_at_zero_of_a_platoon_block():
    # The predecessor platoon's gain depends on |z| only (z = k - w^2 + j w b), and |z|^2 =
    # k^2 + (b^2 - 2 k) w^2 + w^4: the curvature changes sign at k = b^2/2.  The tridiagonal
    # block's value against 40-digit differences of the mpmath gain.
    for k0, b0, sign in ((0.5, 1.2, -1), (0.5, 0.8, 1)):
        lattice = lc.Lattice(31)
        op = lc.Formation(lattice, lc.predecessor_gains(lattice, k0, b0)).axis_operators()[0]
        response = _peaksearch.TridiagonalResponse(op, 0.0, b0)
        gain, c, _ = response.dc_curvature(1e-13)
        with mp.workdps(40):
            h = mp.mpf('1e-6')
            f0 = platoon_gain(30, k0, b0, 0, iterations=600) ** 2
            fh = platoon_gain(30, k0, b0, h, iterations=600) ** 2
            expected = float((fh - f0) / (h * h))
        assert gain == pytest.approx(float(mp.sqrt(f0)), rel=1e-12)
        assert np.sign(c) == sign and c == pytest.approx(expected, rel=1e-6)


def test_peak_at_zero_is_not_refined_toward_zero():
    # At the threshold k0 = b0^2/2 the platoon's norm peaks at w = 0 with zero curvature
    # there: the curvature test ends the search at 0 with the closed form's value, and no
    # root search runs on the derivative (rounding noise near 0).
    lattice = lc.Lattice(3001)
    f = lc.Formation(lattice, lc.predecessor_gains(lattice, 0.5, 1.0))
    with mock.patch.object(_peaksearch, 'refine', wraps=_peaksearch.refine) as refine:
        result = lc.hinfnorm(f, method='structured')
    assert all(call.args[2] != 0 for call in refine.call_args_list)
    assert result.frequency == 0.0
    assert result.gain == pytest.approx(lc.predecessor_hinfnorm(3000, 0.5, 1.0), rel=1e-13)


def test_resonance_just_above_zero_is_still_refined():
    # k0 slightly above b0^2/2: a resonance at w^2 = k0 - b0^2/2 below the first scan point;
    # the curvature is positive, so the root search runs and finds it (40-digit reference).
    k0, b0, n = 0.5 + 2e-6, 1.0, 20
    lattice = lc.Lattice(n + 1)
    f = lc.Formation(lattice, lc.predecessor_gains(lattice, k0, b0))
    w = float(np.sqrt(k0 - b0 * b0 / 2))
    expected = float(platoon_gain(n, k0, b0, w))
    result = lc.hinfnorm(f, method='structured')
    assert result.gain == pytest.approx(expected, rel=1e-10)


def test_sensitivity_triple_is_the_peak_search_routine():
    # The norm gradients take their singular triple from the peak search's routine.
    lattice = lc.Lattice((19, 18), references='x1-')
    rng = np.random.default_rng(1234)
    k = [rng.uniform(0.5, 1.5, lattice.shape) for _ in range(4)]
    f = lc.Formation(lattice, lc.Gains(lattice, k[:2], k[2:], 0.3))
    M = _sensitivity.resolvent(f.laplacian, f.damping, 0.2)
    with mock.patch.object(_peaksearch, 'top_singular_triple',
                           wraps=_peaksearch.top_singular_triple) as shared:
        gamma, v, u = _sensitivity.top_singular_triple(M)
    assert shared.call_count == 1
    dense = np.linalg.inv(M.toarray())
    assert gamma == pytest.approx(np.linalg.svd(dense, compute_uv=False)[0], rel=1e-10)
    assert np.linalg.norm(dense @ v - gamma * u) <= 1e-9 * gamma


def _directed_block(rng, n, triangle):
    """A one-directional axis block of random gains and its assembled matrix."""
    lattice = lc.Lattice(n + 1, references='x1+' if triangle == 'U' else 'x1-')
    gains = rng.choice([0.3, 1.0, 2.5], size=n + 1)
    gains[0 if triangle == 'L' else -1] = 1.0
    forward, backward = (gains, 0.0) if triangle == 'U' else (0.0, gains)
    f = lc.Formation(lattice, lc.Gains(lattice, [forward], [backward], 1.0))
    op = f.axis_operators()[0]
    return op, f.laplacian.toarray()


@pytest.mark.parametrize('seed', range(4))
def test_interval_bound_dominates_the_dense_gain(seed):
    # On every bracket the bound exceeds sigma_max of numpy's inverse of the assembled
    # M(w) = L + mu I - w^2 I + j w b I at 41 frequencies of that bracket.
    rng = np.random.default_rng([11, seed])
    n = int(rng.integers(2, 25))
    triangle = 'U' if seed % 2 else 'L'
    op, L = _directed_block(rng, n, triangle)
    mu, b = float(rng.choice([0.0, 0.2])), float(rng.uniform(0.3, 2.0))
    response = _peaksearch.TridiagonalResponse(op, mu, b)
    grid = np.concatenate([[0.0], np.geomspace(1e-3, 4.0, 12)])
    for low, high in zip(grid[:-1], grid[1:]):
        bound = response.interval_bound(low, high)
        dense = max(_dense_gain(L + mu * np.eye(n), np.full(n, b), None, None, False, w)
                    for w in np.linspace(low, high, 41))
        assert dense <= bound * (1 + 1e-12), (low, high)
    # A two-directional block has no such bound.
    lattice = lc.Lattice(9)
    two_way = lc.Formation(lattice, lc.symmetric_gains(lattice, 1.0, 1.0)).axis_operators()[0]
    assert _peaksearch.TridiagonalResponse(two_way, 0.0, 1.0).interval_bound(0.0, 1.0) is None


@pytest.mark.parametrize('n, k0, b0', [(2000, 0.5, 1.0), (400, 0.3, 1.0), (40, 1.0, 1.3),
                                       (30, 2.0, 1.0)])
def test_bounded_scan_skips_points_and_keeps_the_peak(n, k0, b0):
    # Threshold and below: the closed form 1 / (2 k0 sin(pi / (2 (2n + 1)))) at the threshold,
    # sigma_max of numpy's inverse of the assembled L below it (peak at w = 0); above: the
    # resonance of the mpmath platoon at w^2 = k0 - b0^2/2.  The bounded scan samples fewer
    # points than the whole grid and reports the same peak.
    lattice = lc.Lattice(n + 1)
    f = lc.Formation(lattice, lc.predecessor_gains(lattice, k0, b0))
    if k0 == b0 * b0 / 2:
        expected = 1.0 / (2 * k0 * np.sin(np.pi / (2 * (2 * n + 1))))
    elif k0 < b0 * b0 / 2:
        expected = np.linalg.svd(np.linalg.inv(f.laplacian.toarray()), compute_uv=False)[0]
    else:
        expected = float(platoon_gain(n, k0, b0, np.sqrt(k0 - b0 * b0 / 2)))
    counts = {}
    for bounded in (True, False):
        patch = (contextlib.nullcontext() if bounded else
                 mock.patch.object(_peaksearch.TridiagonalResponse, 'interval_bound',
                                   lambda self, low, high: None))
        original = _peaksearch.TridiagonalResponse.__call__
        with patch, mock.patch.object(_peaksearch.TridiagonalResponse, '__call__',
                                      autospec=True, side_effect=original) as call:
            result = lc.hinfnorm(f, method='structured')
        counts[bounded] = sum(1 for c in call.call_args_list if c.kwargs.get('accurate') is False)
        assert result.gain == pytest.approx(expected, rel=1e-12), bounded
    assert counts[True] < counts[False]


def test_short_lanczos_stops_at_a_certified_residual():
    # A Hermitian matrix with a clear top eigenvalue: with rtol the Ritz value is a lower bound
    # within rtol of numpy's eigvalsh, reached in fewer steps than the cap.
    rng = np.random.default_rng(1234)
    n = 200
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n)))
    spectrum = np.concatenate([[10.0], rng.uniform(0.0, 1.0, n - 1)])
    H = (Q * spectrum) @ Q.conj().T
    top = np.linalg.eigvalsh(H)[-1]
    steps = []
    matvec = lambda x: (steps.append(1), H @ x)[1]
    start = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    workspace = {}
    _, theta = _peaksearch.short_lanczos(matvec, start, 30, rtol=1e-6, workspace=workspace)
    assert theta <= top * (1 + 1e-14) and theta == pytest.approx(top, rel=1e-6)
    assert len(steps) < 30 and list(workspace) == [(30, n)]
