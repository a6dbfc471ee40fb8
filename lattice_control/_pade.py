"""The error of the Pade approximation of a delay: ``||G_exact - G_pade||_inf`` on a grid.

Both position transfers of a delay formation (:mod:`lattice_control._dynamics`), with the
exact ``e^{-s h}`` and with python-control's Pade approximation of it, are evaluated on a
logarithmic frequency grid and the largest difference is refined between its neighbours:
mode by mode (:func:`_modal_pade_error`) where the modes decouple, from the dense N x N
difference (:func:`_dense_pade_error`) otherwise.  The results are plain tuples
``(error, relative, frequency, how)``; :func:`lattice_control.pade_error` documents them.
"""

import math

import control as ct
import numpy as np

from . import _modal

__all__ = []


def _pade_factor(delay, order, s):
    """The order-`order` Pade approximation of ``e^{-s h}`` at the complex array `s`."""
    num, den = ct.pade(delay, order)
    return np.polyval(num, s) / np.polyval(den, s)


def _frequency_grid(delay, low, high, points_per_decade=80):
    """Frequencies where a delay formation's transfers and the Pade error live.

    From well below the slowest mode and the delay's corner ``1/h`` to well above the
    fastest mode (beyond, both transfers fall as ``1/w^2`` and the Pade factor's error is at
    most 2).
    """
    w_low = 1e-3 * min(1.0 / delay, math.sqrt(max(low, 1e-12)))
    w_high = 1e3 * max(1.0 / delay, math.sqrt(max(high, 1e-12)), 1.0)
    count = int(min(4000, points_per_decade * math.log10(w_high / w_low) + 1))
    return np.geomspace(w_low, w_high, count)


def _modal_errors(modal, delay, order, lam, w):
    """Per mode (rows of `lam`): ``max_w |G - G_pade|`` and ``max_w |G|`` on the grid `w`,
    and the grid index of the former."""
    s = 1j * w[None, :]
    exact_factor = np.exp(-s * delay)
    pade = _pade_factor(delay, order, s)
    lam = np.asarray(lam, dtype=float)[:, None]

    def chi(factor):
        outer, inner = (1.0, factor) if modal.delay_on == 'relative' else (factor, 1.0)
        return (modal.tau * s ** 3 + s * s
                + outer * (modal.b * s + inner * (lam * (1.0 + modal.beta * s) + modal.c * s)))

    numerator = 1.0 + modal.tau * s
    with np.errstate(divide='ignore', invalid='ignore'):
        exact = numerator / chi(exact_factor)
        difference = np.abs(exact - numerator / chi(pade))
    difference = np.where(np.isnan(difference), np.inf, difference)
    return difference.max(axis=1), np.abs(exact).max(axis=1), difference.argmax(axis=1)


def _blocked(function, lam, block=4096):
    """`function` on blocks of `lam` (a grid of frequencies per mode fits in memory)."""
    parts = [function(lam[start:start + block]) for start in range(0, lam.size, block)]
    return np.concatenate(parts) if parts else np.zeros(0)


def _refine_peak(function, w, k):
    """The maximum of the scalar `function(w)` near grid point ``w[k]`` (bounded search in
    log frequency between the neighbouring grid points)."""
    from scipy.optimize import minimize_scalar
    a, b = math.log(w[max(k - 1, 0)]), math.log(w[min(k + 1, w.size - 1)])
    found = minimize_scalar(lambda x: -function(math.exp(x)), bounds=(a, b), method='bounded',
                            options={'xatol': 1e-10})
    best = -float(found.fun)
    return (best, math.exp(found.x)) if best > function(w[k]) else (function(w[k]), w[k])


def _symmetric_axes(formation):
    """Whether every axis operator of `formation` is symmetric (so is ``L_p``, and then
    ``G`` is normal: its H-infinity norm is the largest modal gain)."""
    return all(np.array_equal(op.upper, op.lower) for op in formation.axis_operators())


def _modal_pade_error(formation, modal, delay, order):
    operators = formation.axis_operators()
    low, high = _modal.spectrum_bounds(operators)
    w = _frequency_grid(delay, low, high)
    # Enumerate small spectra; sample and refine the interior maxima of larger ones.
    limit = 4096
    error, lam = _modal.spectrum_maximum(
        operators, lambda x: _blocked(lambda b: _modal_errors(modal, delay, order, b, w)[0], x),
        enumerate_max=limit)
    peak, _ = _modal.spectrum_maximum(
        operators, lambda x: _blocked(lambda b: _modal_errors(modal, delay, order, b, w)[1], x),
        enumerate_max=limit)
    k = int(_modal_errors(modal, delay, order, np.array([lam]), w)[2][0])
    if not math.isfinite(error):
        return (math.inf, math.inf, w[k], 'modes')
    error, frequency = _refine_peak(
        lambda x: float(_modal_errors(modal, delay, order, np.array([lam]),
                                      np.array([x]))[0][0]), w, k)
    return (error, error / peak if peak > 0 else math.inf, frequency, 'modes')


def _dense_pade_error(formation, delay, order):
    N = formation.N
    laplacian = formation.laplacian.toarray()
    relative_v = (formation.velocity_laplacian.toarray()
                  if formation.velocity_laplacian is not None else np.zeros((N, N)))
    damping = np.diag(formation.damping)
    tau = formation.lag_times
    tau = np.zeros(N) if tau is None else tau
    eig = np.linalg.eigvals(laplacian).real
    w = _frequency_grid(delay, max(float(eig.min()), 0.0), float(eig.max()), 40)

    def gains(x):
        """``(||G - G_pade||_2, ||G||_2)`` at the frequencies `x` (batched solves)."""
        s = 1j * np.atleast_1d(np.asarray(x, dtype=float))[:, None, None]
        eye = np.eye(N)
        numerator = eye * (1.0 + tau * s)
        inertia = eye * (s * s * (1.0 + tau * s))
        values = []
        for factor in (np.exp(-s * delay), _pade_factor(delay, order, s)):
            if formation.delay_on == 'relative':
                M = inertia + s * damping + factor * (laplacian + s * relative_v)
            else:
                M = inertia + factor * (s * damping + laplacian + s * relative_v)
            values.append(np.linalg.solve(M, numerator))
        return (np.linalg.norm(values[0] - values[1], 2, axis=(1, 2)),
                np.linalg.norm(values[0], 2, axis=(1, 2)))

    # Blocks of frequencies: a few (block, N, N) complex arrays at a time.
    pieces = [gains(w[start:start + 64]) for start in range(0, w.size, 64)]
    difference = np.concatenate([piece[0] for piece in pieces])
    exact = np.concatenate([piece[1] for piece in pieces])
    k = int(np.argmax(difference))
    error, frequency = _refine_peak(lambda x: float(gains(x)[0][0]), w, k)
    peak = float(exact.max())
    return (error, error / peak if peak > 0 else math.inf, frequency, 'dense')
