"""Delay margins of the follow-up models (the numerics of :mod:`lattice_control.delays`, which
documents the formulas and their regimes).

Per mode, the crossing frequencies of ``chi(i omega, lambda) = 0`` from the polynomial in
``z = omega^2`` and the first delay at each; for formations whose modes do not decouple, a
scan of the pencil ``P0(i omega) x = -z P1(i omega) x`` for eigenvalues ``|z| = 1``.
"""

import math
import warnings

import numpy as np
import scipy.linalg as la

from . import _limits, _modelnorms
from ._formation import Formation
from .exceptions import MethodNotApplicableError

__all__ = []


# -- per mode --------------------------------------------------------------------------------
def delay_split(b, kappa, delay_on):
    """``(b_P, kappa_Q)``: the damping in ``P`` and the velocity gain in ``Q``."""
    return (b, kappa) if delay_on == 'relative' else (0.0, b + kappa)


def crossing_squares(lam, tau, b_P, kappa_Q):
    """Positive roots ``z`` of ``F``, shape ``lam.shape + (3,)`` (nan where none)."""
    lam = np.asarray(lam, dtype=float)
    kappa_Q = np.broadcast_to(kappa_Q, lam.shape)
    if tau == 0:
        d = b_P * b_P - kappa_Q * kappa_Q
        root = np.sqrt(d * d + 4 * lam * lam)
        # Without cancellation: z = 2 lam^2 / (root + d) where d > 0.
        with np.errstate(divide='ignore', invalid='ignore'):
            z = np.where(d > 0, 2 * lam * lam / (root + d), (root - d) / 2)
        z = np.where(z > 0, z, np.nan)
        return np.stack([z, np.full_like(z, np.nan), np.full_like(z, np.nan)], axis=-1)
    coefficients = np.stack([np.full(lam.shape, tau * tau), np.full(lam.shape, 1 - 2 * b_P * tau),
                             b_P * b_P - kappa_Q * kappa_Q, -lam * lam], axis=-1)
    monic = coefficients[..., 1:] / coefficients[..., :1]
    companion = np.zeros(lam.shape + (3, 3))
    companion[..., 0, :] = -monic
    companion[..., 1, 0] = companion[..., 2, 1] = 1.0
    z = np.linalg.eigvals(companion)
    real = np.abs(z.imag) <= 1e-9 * np.maximum(np.abs(z), 1e-300)
    z = np.where(real & (z.real > 0), z.real, np.nan)
    # Newton on F for relative accuracy of small roots (F's terms scale with lam^2).
    for _ in range(3):
        value = ((coefficients[..., :1] * z + coefficients[..., 1:2]) * z
                 + coefficients[..., 2:3]) * z + coefficients[..., 3:]
        slope = (3 * coefficients[..., :1] * z + 2 * coefficients[..., 1:2]) * z \
            + coefficients[..., 2:3]
        with np.errstate(divide='ignore', invalid='ignore'):
            step = np.where(slope != 0, value / slope, 0.0)
        z = np.where(np.isfinite(z - step) & (z - step > 0), z - step, z)
    return z


def stable_without_delay(lam, tau, b, kappa):
    damping = b + kappa
    stable = (lam > 0) & (damping > 0)
    if tau > 0:
        stable &= damping > tau * lam
    return stable


def mode_margins(lam, b=0.0, beta=0.0, c=0.0, tau=0.0, delay_on='relative'):
    """``(h, omega)`` per mode (arrays shaped like `lam`)."""
    lam = np.asarray(lam, dtype=float)
    kappa = beta * lam + c
    b_P, kappa_Q = delay_split(b, kappa, delay_on)
    z = crossing_squares(lam, tau, b_P, kappa_Q)
    omega = np.sqrt(z)
    s = 1j * omega
    P = tau * s ** 3 + s * s + b_P * s
    Q = lam[..., None] + np.asarray(kappa_Q)[..., None] * s if np.ndim(kappa_Q) else \
        lam[..., None] + kappa_Q * s
    with np.errstate(divide='ignore', invalid='ignore'):
        theta = np.angle(-P / Q)
        h = np.mod(-theta, 2 * np.pi) / omega
    h = np.where(np.isfinite(h), h, np.inf)
    best = np.argmin(h, axis=-1)
    h_min = np.take_along_axis(h, best[..., None], axis=-1)[..., 0]
    w_min = np.take_along_axis(omega, best[..., None], axis=-1)[..., 0]
    stable = stable_without_delay(lam, tau, b, kappa)
    return np.where(stable, h_min, 0.0), np.where(stable, w_min, np.nan)


# -- formations whose modes do not decouple ---------------------------------------------------
#: Frequencies of the first scan of the general delay margin (refined at each crossing).
GENERAL_SCAN_POINTS = 4096


def delay_parts(f):
    """``(P0, P1)``: ``M(s) = P0(s) + e^{-s h} P1(s)`` (dense N x N callables of `s`)."""
    N = f.N
    Lp = f.laplacian.toarray()
    Lv = np.zeros((N, N)) if f.velocity_laplacian is None else f.velocity_laplacian.toarray()
    B = np.diag(np.asarray(f.damping, dtype=float))
    tau = np.zeros(N) if f.lag_times is None else np.asarray(f.lag_times, dtype=float)

    def P0(s):
        inertia = np.diag(s * s * (1.0 + tau * s))
        return inertia + s * B if f.delay_on == 'relative' else inertia + 0j

    def P1(s):
        return Lp + s * Lv if f.delay_on == 'relative' else Lp + s * (Lv + B)
    return P0, P1, Lp, Lv, B


def general_delay_margin(f):
    """The delay margin of a formation whose modes do not decouple (dense, small N).

    A root crosses the imaginary axis at ``s = i omega`` for the delay ``h`` exactly when
    ``z = e^{-i omega h}`` is an eigenvalue of the pencil ``P0(i omega) x = -z P1(i omega) x``
    on the unit circle.  The frequencies where some ``|z|`` crosses 1 are found on a scan of
    ``(0, omega_max]`` (beyond ``omega_max``, ``sigma_min(P0) >= omega^2 > ||P1(i omega)||``:
    no crossing) and refined by bisection on the count of ``|z| < 1``; each gives the first
    delay ``((-arg z) mod 2 pi) / omega``, and the margin is the least of them (the first
    root to reach the axis as ``h`` grows comes from the left).  Not certified: two
    crossings closer than the scan step may be missed.
    """
    if f.N > _limits.DELAY_MARGIN_DENSE_VEHICLES:
        raise MethodNotApplicableError(
            f"the delay margin of a formation whose modes do not decouple scans the dense "
            f"N x N pencil of M(i omega), up to DELAY_MARGIN_DENSE_VEHICLES="
            f"{_limits.DELAY_MARGIN_DENSE_VEHICLES} vehicles; got N={f.N}; use uniform "
            "damping and lag with velocity gains proportional to the position gains (modes "
            "that decouple), or stability_margin of the formation at given delays")
    undelayed = without_delay(f)
    verdict = _modelnorms.general_stability(undelayed)
    if verdict is not None:
        return 0.0, math.nan
    P0, P1, Lp, Lv, B = delay_parts(f)
    kp = float(np.linalg.norm(Lp, 2))
    kv = float(np.linalg.norm(Lv + (B if f.delay_on == 'feedback' else 0), 2))
    # omega^2 > kp + omega kv past the positive root: |P0 x| >= omega^2 |x| > |P1 x|.
    omega_max = 1.01 * (kv + math.sqrt(kv * kv + 4 * kp)) / 2 + 1e-12

    def inside(omega):
        z = la.eigvals(P0(1j * omega), -P1(1j * omega))
        return z, int(np.sum(np.abs(z) < 1))

    grid = np.unique(np.concatenate([
        np.geomspace(omega_max * 1e-6, omega_max, GENERAL_SCAN_POINTS // 2),
        np.linspace(0, omega_max, GENERAL_SCAN_POINTS // 2)[1:]]))
    counts = np.array([inside(w)[1] for w in grid])
    best = (math.inf, math.nan)
    for j in np.flatnonzero(np.diff(counts) != 0):
        low, high = grid[j], grid[j + 1]
        c_low = counts[j]
        for _ in range(60):
            middle = 0.5 * (low + high)
            if inside(middle)[1] == c_low:
                low = middle
            else:
                high = middle
        omega = 0.5 * (low + high)
        z, _ = inside(omega)
        z = z[np.argmin(np.abs(np.abs(z) - 1))]
        h = float(np.mod(-np.angle(z), 2 * np.pi) / omega)
        if h < best[0]:
            best = (h, omega)
    return best


def without_delay(f):
    """`f` with the same gains, velocity feedback and lag, and no delay."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return Formation(f.lattice, f.gains, velocity=f.velocity,
                         velocity_gains=f.velocity_gains, lag=f.lag)


def finite_for_maximum(values):
    # spectrum_maximum needs finite values: an infinite per-mode margin never attains it.
    return np.where(np.isfinite(values), values, np.finfo(float).max)
