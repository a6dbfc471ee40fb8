"""H-infinity and H2 norms of ``G_we`` for the follow-up models (:mod:`lattice_control._dynamics`).

Every model is ``M(s) P = n(s) W``: ``G_we(s) = C_o M(s)^{-1} n(s) B_d`` (times ``[I; s I]``
with velocity outputs).  :func:`lattice_control.hinfnorm` and :func:`lattice_control.h2norm`
branch here for every formation that is not the paper's model; nothing here assumes
``A = [[0, I], [-L, -diag(b)]]``.

Structured (``modal_model`` is not None, every axis symmetric: ``L_p`` symmetric and
``L_v = beta L_p + c I``, uniform ``b`` and ``tau``, every vehicle disturbed and observed).
``G_we = Q diag(n / chi(., lambda_i)) Q^T`` is normal, so
``||G_we||_inf = max_lambda sup_w |n(j w) / chi(j w, lambda)|`` (times ``sqrt(1 + w^2)``) and
``||G_we||_2^2 = sum_lambda ||n / chi(., lambda)||_2^2`` (plus the velocity part).

* Delay-free per-mode peak: with ``x = w^2`` and ``a = b + c + beta lambda``,
  ``|chi(j w)|^2 = q(x) = (lambda - x)^2 + x (a - tau x)^2`` and ``|n|^2 (1 + x)^v = p(x) =
  (1 + tau^2 x)(1 + x)^v``, so the peak of ``p / q`` over ``x >= 0`` is at ``x = 0`` or at a
  real root of the polynomial ``p' q - p q'`` (degree at most 4): all of them are evaluated
  (batched companion eigenvalues, then three Newton steps on ``d log(p/q) / dx`` and the
  ratio itself in the factored form above: near a sharp resonance both squares of ``q`` are
  small and its expanded coefficients cancel), which certifies the per-mode peak.
* Delayed per-mode peak: ``|n / chi|`` on a uniform grid of ``[0, w_hi(lambda)]``
  (:func:`lattice_control._peaksearch.model_frequency_bound`: above it the gain is below
  ``1 / lambda``, its value at ``w = 0``), at least :data:`DELAY_POINTS_PER_PERIOD` points per
  period ``2 pi / h`` of the delay factor and :data:`DELAY_MIN_POINTS` in all, its best local
  maxima refined by golden-section search (:data:`DELAY_SAMPLES` points of the spectrum's
  interval beyond ``_limits.DELAY_ENUMERATE_MAX`` eigenvalues).  Not certified: a resonance narrower than the
  grid step between two grid points can be missed.
* The maximum over the spectrum is :func:`lattice_control._modal.spectrum_maximum` (all
  eigenvalues up to ``2e6``, else the sampled interior maxima and their nearest Kronecker
  sums; for delays it samples above ``_limits.DELAY_ENUMERATE_MAX`` eigenvalues).
* H2 of a delay-free mode (Astrom's table, checked against Lyapunov equations in the tests):
  ``1 / (2 a lambda)`` (quadratic) and ``(1 + tau^2 lambda) / (2 lambda (a - tau lambda))``
  (cubic) for positions, ``1 / (2 a)`` and ``(1 + tau a) / (2 (a - tau lambda))`` for
  velocities; summed over the whole Kronecker spectrum, blocked (no N-sized array).  With a
  delay: :func:`delayed_h2_squared`, adaptive quadrature of the exact per-mode response.

Stability.  A structured delay-free mode is stable iff (Routh-Hurwitz) ``lambda > 0`` and
``a > 0`` (quadratic), and also ``a > tau lambda`` (cubic): linear in ``lambda``, so the two
ends of the spectrum decide.  A delayed mode is stable iff the winding number of
``chi(j w) / ((tau j w + 1)(j w + 1)^2)`` about 0 over ``w >= 0`` is zero (argument principle;
the ratio tends to 1 in the closed right half-plane), tracked on the same grid (refined until
no step turns the phase by more than ``pi / 2``).  General models: the dense eigenvalues of
the state matrix (delay-free), or the same winding test on ``det M(j w)`` (delays, dense, up
to ``_limits.DELAY_STABILITY_VEHICLES`` vehicles: the phase of the determinant winds with every
mode, so its grid grows with ``N``).  Beyond, up to ``_limits.DELAY_SPARSE_STABILITY_VEHICLES``
vehicles, the sparse delay margin decides (:func:`sparse_delay_stability`): a refined root of
``M(s)`` right of the axis proves instability (inf, with a warning); a stable rightmost root
whose argument-principle count fails gives the norm with a warning that stability is not
certified; refused beyond.

General (any model, moderate ``N``): the frequency-peak search of
:func:`lattice_control._peaksearch.maximize` on
:class:`lattice_control._peaksearch.ModelResponse` (a sparse LU of ``M(j w)`` per frequency),
with the poles of the state matrix (of its order-4 Pade approximation for a delay) as
candidate frequencies and, for a delay, a linear grid of spacing ``pi / (8 h)``; delay-free
results of at most ``NORM_CERTIFY_MAX_STATES`` states are certified by the Hamiltonian level
set of the state-space model (:class:`lattice_control._peaksearch.StateLevelSet`).  Beyond
``_limits.DELAY_STABILITY_VEHICLES`` vehicles a delay's candidates are the rightmost roots of
the sparse delay margin instead of the Pade poles, and ``M(j w)`` keeps the exact ``e^{-j w h}``
(a sparse LU per frequency beyond ``_limits.NORM_DENSE_VEHICLES``).  No delayed result is
certified: no level-set test exists for ``e^{-j w h}``.

=====================  ======================================  ===========  =================
model                  stability                               H-infinity   certified
=====================  ======================================  ===========  =================
structured             Routh-Hurwitz / per-mode winding        per mode     delay-free, enumerated
general, no delay      dense eig of A                          sparse       up to 400 states
general, N <= 64       winding of dense ``det M(j w)``         sparse       no (delay)
general, N <= 1024     sparse delay margin                     sparse       no (delay)
general, N > 1024      refused                                 refused
=====================  ======================================  ===========  =================
"""

import math
import warnings

import numpy as np
import scipy.linalg as la

from . import _limits, _modal, _modelroots, _peaksearch, _separable
from ._h2 import uniform_axis_spectrum
from ._dynamics import modal_model, state_kinds as _state_kinds
from ._threads import single_threaded_blas
from .exceptions import FormationTooLargeError, MethodNotApplicableError

__all__ = []

#: Grid points per period ``2 pi / h`` of the delay factor in the delayed per-mode search.
DELAY_POINTS_PER_PERIOD = 64
#: Least number of grid points of the delayed per-mode search.
DELAY_MIN_POINTS = 1024
#: Most grid points per mode (the per-mode search refuses beyond).
DELAY_MAX_POINTS = 1 << 17
#: Delayed structured formations with more than ``_limits.DELAY_ENUMERATE_MAX`` eigenvalues
#: are sampled (see the module docstring) at this many points of the spectrum's interval.
DELAY_SAMPLES = 1025
#: Golden-section steps refining a delayed per-mode peak (bracket shrinks by 0.618 each).
GOLDEN_STEPS = 64
#: A Hurwitz quantity (or a pole's real part) within this fraction of the scale is zero.
MARGINAL_RTOL = 1e-10


# -- which path -----------------------------------------------------------------------------
def structured_model(m):
    """The :class:`lattice_control._dynamics.ModalModel` when the structured method applies
    to the resolved model `m`, else a reason string."""
    f = m.formation
    model = modal_model(f)
    if model is None:
        return ("the modes do not decouple (L_v is not beta L_p + c I on a separable lattice, "
                "or the damping or the lag is not uniform)")
    if not all(_separable.is_symmetric_axis(op) for op in f.axis_operators()):
        return "L_p is not symmetric (its modal transfer is not normal)"
    if not (m.full_inputs and m.full_outputs):
        return "disturbance or output subsets break the modal structure"
    return model


# -- per-mode peaks -------------------------------------------------------------------------
def _poly_mul(a, b):
    """Product of coefficient arrays (lowest first, batched on the leading axes)."""
    out = np.zeros(a.shape[:-1] + (a.shape[-1] + b.shape[-1] - 1,))
    for i in range(a.shape[-1]):
        out[..., i:i + b.shape[-1]] += a[..., i:i + 1] * b
    return out


def _poly_der(a):
    return a[..., 1:] * np.arange(1, a.shape[-1])


def _poly_val(a, x):
    result = np.zeros(np.broadcast_shapes(a.shape[:-1], np.shape(x)))
    for k in range(a.shape[-1] - 1, -1, -1):
        result = result * x + a[..., k]
    return result


def _mode_polys(model, lam, velocity):
    """``(p, q)`` of the module docstring, coefficients lowest first, shape ``lam.shape + (.,)``."""
    lam = np.asarray(lam, dtype=float)
    a = model.b + model.c + model.beta * lam
    tau = model.tau
    one = np.ones_like(lam)
    q = np.stack([lam * lam, a * a - 2.0 * lam, one - 2.0 * a * tau, tau * tau * one], axis=-1)
    p = np.stack([one, tau * tau * one], axis=-1)
    if velocity:
        p = _poly_mul(p, np.stack([one, one], axis=-1))
    # Drop the zero top coefficients of the lag-free case (tau = 0).
    if tau == 0:
        q = q[..., :3]
        p = p[..., :p.shape[-1] - 1]
    return p, q


def _mode_ratio(model, lam, x, velocity):
    """``p(x) / q(x)`` with ``q`` as a sum of squares: near a sharp resonance both squares
    are small and the expanded polynomial would cancel."""
    a = model.b + model.c + model.beta * lam
    tau = model.tau
    with np.errstate(divide='ignore', invalid='ignore'):
        q = (lam - x) ** 2 + x * (a - tau * x) ** 2
        p = (1.0 + tau * tau * x) * ((1.0 + x) if velocity else 1.0)
        g = p / q
    return np.where(np.isfinite(g), g, np.inf)


def _newton_step(model, lam, x, velocity):
    """One Newton step on ``d log(p/q) / dx`` in the factored (cancellation-free) form."""
    a = model.b + model.c + model.beta * lam
    tau = model.tau
    r, t = lam - x, a - tau * x
    q = r * r + x * t * t
    dq = -2.0 * r + t * t - 2.0 * tau * x * t
    d2q = 2.0 - 6.0 * tau * t + 2.0 * tau * tau * x
    lagged = tau * tau / (1.0 + tau * tau * x)
    with np.errstate(divide='ignore', invalid='ignore'):
        dh = lagged - dq / q
        d2h = -lagged ** 2 - d2q / q + (dq / q) ** 2
        if velocity:
            dh = dh + 1.0 / (1.0 + x)
            d2h = d2h - 1.0 / (1.0 + x) ** 2
        step = dh / d2h
    ok = np.isfinite(step) & (d2h < 0)
    return np.clip(np.where(ok, x - step, x), 0.0, None)


def mode_peaks(model, lam, velocity):
    """``(gain, frequency)`` arrays: the delay-free per-mode peak for each ``lambda``."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    p, q = _mode_polys(model, lam, velocity)
    r = _poly_mul(_poly_der(p), q) - _poly_mul(p, _poly_der(q))
    # Leading coefficient (deg p - deg q) p_top q_top != 0: the polynomial has full degree.
    while r.shape[-1] > 1 and np.all(r[..., -1] == 0):
        r = r[..., :-1]
    x = [np.zeros_like(lam)]
    degree = r.shape[-1] - 1
    if degree >= 1:
        monic = r[..., :-1] / r[..., -1:]
        companion = np.zeros(lam.shape + (degree, degree))
        companion[..., 0, :] = -monic[..., ::-1]
        if degree > 1:
            index = np.arange(degree - 1)
            companion[..., index + 1, index] = 1.0
        roots = np.linalg.eigvals(companion)
        for k in range(degree):
            # Every real x >= 0 gives a lower bound, so the real parts of all roots are
            # tried (a real critical point can come out of the companion matrix as a
            # slightly complex pair) and polished by Newton on the accurate ratio.
            z = np.clip(roots[..., k].real, 0.0, None)
            x.append(z)
            for _ in range(3):
                z = _newton_step(model, lam, z, velocity)
                x.append(z)
    x = np.stack(x, axis=-1)
    g = _mode_ratio(model, lam[..., None], x, velocity)
    best = np.argmax(g, axis=-1)
    take = np.take_along_axis
    gain = np.sqrt(take(g, best[..., None], axis=-1)[..., 0])
    frequency = np.sqrt(take(x, best[..., None], axis=-1)[..., 0])
    return gain, frequency


def _delay_grid(model, lam, velocity):
    """Per-mode frequency grids ``(w, w_hi)`` (shape ``lam.shape + (K,)``) of a delayed mode."""
    kv = np.abs(model.b) + np.abs(model.c) + np.abs(model.beta) * lam
    w_hi = _peaksearch.model_frequency_bound(lam, kv, 1.0 / lam, velocity)
    periods = float(np.max(w_hi)) * model.delay / (2 * np.pi)
    K = int(max(DELAY_MIN_POINTS, math.ceil(periods * DELAY_POINTS_PER_PERIOD)))
    if K > DELAY_MAX_POINTS:
        raise MethodNotApplicableError(
            f"the delayed per-mode peak search would need {K} frequencies per mode (delay "
            f"h={model.delay:g} against the modes' bandwidth {float(np.max(w_hi)):.3g} rad/s), "
            f"more than DELAY_MAX_POINTS={DELAY_MAX_POINTS}; use method='sparse'")
    return np.linspace(0.0, 1.0, K)[None, :] * w_hi[:, None], w_hi


def _mode_gain(model, lam, w, velocity):
    s = 1j * w
    value = np.abs(model.transfer(s, lam[:, None] if np.ndim(w) > 1 else lam))
    return value * np.sqrt(1.0 + w * w) if velocity else value


def delayed_mode_peaks(model, lam, velocity):
    """``(gain, frequency)`` arrays of delayed modes: grid, then golden-section refinement."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    w, _ = _delay_grid(model, lam, velocity)
    values = _mode_gain(model, lam, w, velocity)
    padded = np.pad(values, ((0, 0), (1, 1)), constant_values=-np.inf)
    local = (padded[:, 1:-1] >= padded[:, :-2]) & (padded[:, 1:-1] >= padded[:, 2:])
    ranked = np.argsort(np.where(local, values, -np.inf), axis=1)[:, ::-1][:, :3]
    best_gain = values[:, 0].copy()
    best_w = np.zeros(lam.size)
    rows = np.arange(lam.size)
    K = w.shape[1]
    golden = (math.sqrt(5) - 1) / 2
    for j in range(ranked.shape[1]):
        k = ranked[:, j]
        low = w[rows, np.maximum(k - 1, 0)]
        high = w[rows, np.minimum(k + 1, K - 1)]
        x1 = high - golden * (high - low)
        x2 = low + golden * (high - low)
        f1 = _mode_gain(model, lam, x1, velocity)
        f2 = _mode_gain(model, lam, x2, velocity)
        for _ in range(GOLDEN_STEPS):
            left = f1 > f2      # the maximum lies in [low, x2]
            high = np.where(left, x2, high)
            low = np.where(left, low, x1)
            new = np.where(left, high - golden * (high - low), low + golden * (high - low))
            f_new = _mode_gain(model, lam, new, velocity)
            x1, f1, x2, f2 = (np.where(left, new, x2), np.where(left, f_new, f2),
                              np.where(left, x1, new), np.where(left, f1, f_new))
        for x, fx in ((x1, f1), (x2, f2), (w[rows, k], values[rows, k])):
            better = fx > best_gain
            best_gain = np.where(better, fx, best_gain)
            best_w = np.where(better, x, best_w)
    return best_gain, best_w


# -- stability ------------------------------------------------------------------------------
def _hurwitz_quantities(model):
    """The Routh-Hurwitz quantities of a delay-free mode as ``(q0, q1)``: ``q0 + q1 lambda``
    (all positive iff the mode is stable)."""
    a = (model.b + model.c, model.beta)
    quantities = [(0.0, 1.0), a]
    if model.tau > 0:
        quantities.append((a[0], a[1] - model.tau))
    return quantities


def structured_stability(model, operators):
    """None when every mode is stable, else ``(kind, message)`` (kind 'unstable'/'marginal').

    A Hurwitz quantity ``q0 + q1 lambda`` counts as zero (marginal) when it is within
    ``MARGINAL_RTOL`` of its terms' size ``|q0| + |q1| lambda``: ``lambda_min`` itself is
    relatively accurate, so a tiny but positive ``lambda`` is no cancellation.
    """
    low, high = _modal.spectrum_bounds(operators)
    if not model.has_delay:
        worst, where = np.inf, None
        for q0, q1 in _hurwitz_quantities(model):
            for lam in (low, high):
                size = abs(q0) + abs(q1) * lam
                value = (q0 + q1 * lam) / size if size > 0 else 0.0
                if value < worst:
                    worst, where = value, (q0 + q1 * lam, lam)
        if worst > MARGINAL_RTOL:
            return None
        kind = 'unstable' if worst < -MARGINAL_RTOL else 'marginal'
        return kind, (f"the formation is {'unstable' if kind == 'unstable' else 'marginally stable'}"
                      f" (a Routh-Hurwitz quantity of its mode lambda={where[1]:.6g} is "
                      f"{where[0]:.3g}; the spectrum of L_p is [{low:.6g}, {high:.6g}])")
    count, lam = _modal.spectrum_maximum(
        operators, lambda x: delayed_unstable_roots(model, x).astype(float),
        enumerate_max=_limits.DELAY_ENUMERATE_MAX, samples=DELAY_SAMPLES)
    if count > 0:
        return 'unstable', (f"the formation is unstable: the mode lambda={lam:.6g} of L_p has "
                            f"{int(count)} roots in the right half-plane (argument principle "
                            f"on chi(jw, lambda), delay h={model.delay:g})")
    return None


def _winding(values):
    """Total phase change along the rows of `values` and the largest single step."""
    phase = np.angle(values)
    steps = np.diff(phase, axis=-1)
    steps = (steps + np.pi) % (2 * np.pi) - np.pi
    return steps.sum(axis=-1), np.max(np.abs(steps), axis=-1)


def delayed_unstable_roots(model, lam):
    """Roots of ``chi(., lambda)`` in the open right half-plane, per ``lambda`` (argument
    principle, see the module docstring); ``inf`` where a root is on the imaginary axis."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    kv = np.abs(model.b) + np.abs(model.c) + np.abs(model.beta) * lam
    # |chi - (tau s + 1)(s + 1)^2| <= 2 tau w^2 + (tau + 2 + kv) w + 1 + lam, against
    # |(tau s + 1)(s + 1)^2| >= max(1, tau w)(1 + w^2): the ratio is within 1/2 of 1 beyond
    # w_end, where the phase can no longer wind.
    w_end = np.full(lam.size, 1.0)
    for _ in range(200):
        bound = (2 * model.tau * w_end ** 2 + (model.tau + 2 + kv) * w_end + 1 + lam) / (
            np.maximum(1.0, model.tau * w_end) * (1 + w_end ** 2))
        if np.all(bound <= 0.5):
            break
        w_end = np.where(bound > 0.5, 2 * w_end, w_end)
    K = int(max(DELAY_MIN_POINTS, math.ceil(float(np.max(w_end)) * model.delay
                                            / (2 * np.pi) * DELAY_POINTS_PER_PERIOD)))
    while True:
        w = np.linspace(0.0, 1.0, K)[None, :] * w_end[:, None]
        s = 1j * w
        ratio = model.value(s, lam[:, None]) / ((model.tau * s + 1) * (s + 1) ** 2)
        total, largest = _winding(ratio)
        if np.all(largest < np.pi / 2) or K >= DELAY_MAX_POINTS:
            break
        K *= 4
    total -= np.angle(ratio[:, -1])     # from w_end to infinity the phase returns to 0
    count = np.rint(-total / np.pi)
    on_axis = np.min(np.abs(ratio), axis=1) == 0
    return np.where(on_axis | (largest >= np.pi / 2), np.inf, np.maximum(count, 0))


def state_poles(f, pade_order=None):
    """The eigenvalues of the dense state matrix (one BLAS thread: small dense problems are
    slower multithreaded on a shared machine), and its row-sum norm."""
    A = f.state_matrix(pade_order=pade_order).toarray()
    with single_threaded_blas():
        poles = la.eigvals(A, overwrite_a=False, check_finite=False)
    return poles, float(np.abs(A).sum(axis=1).max())


def general_stability(f, poles=None):
    """None when the general model `f` is stable, else ``(kind, message)``; `poles` are
    :func:`state_poles` when already computed."""
    N = f.N
    if f.delay is None:
        states = len(_state_kinds(f)) * N
        if states > _limits.DENSE_MAX_STATES:
            raise MethodNotApplicableError(
                f"the stability of a formation that does not decouple is established by the "
                f"dense eigenvalues of its state matrix, up to DENSE_MAX_STATES="
                f"{_limits.DENSE_MAX_STATES} states; this one has {states}")
        poles, scale = state_poles(f) if poles is None else poles
        scale = max(scale, 1e-300)
        worst = poles[np.argmax(poles.real)]
        if worst.real < -MARGINAL_RTOL * scale:
            return None
        kind = 'unstable' if worst.real > MARGINAL_RTOL * scale else 'marginal'
        return kind, (f"the formation is {'unstable' if kind == 'unstable' else 'marginally stable'}"
                      f" (pole {worst.real:.6g}{worst.imag:+.6g}j of its state matrix)")
    # det M(j w) / prod_i (tau_i j w + 1)(j w + 1)^2: the argument principle, dense.
    tau = np.zeros(N) if f.lag_times is None else np.asarray(f.lag_times, dtype=float)
    Lp = f.laplacian
    kp = float(np.abs(Lp).sum(axis=1).max())
    Lv = f.velocity_laplacian
    kv = float(np.max(f.damping)) + (0.0 if Lv is None else float(np.abs(Lv).sum(axis=1).max()))
    # Per vehicle, |M_ii - d_i| <= 2 tau_i w^2 + (tau_i + 2) w + 1 and the off-diagonal
    # Gershgorin radius k_p + w k_v: past w_end every Gershgorin disc of the scaled M stays
    # within 1/2 of 1, so det does not wind.
    w_end = 1.0
    for _ in range(200):
        bound = (2 * tau * w_end ** 2 + (tau + 2 + 2 * kv) * w_end + 1 + 2 * kp) / (
            np.maximum(1.0, tau * w_end) * (1 + w_end ** 2))
        if np.all(bound <= 0.5):
            break
        w_end *= 2
    if N > _limits.DELAY_STABILITY_VEHICLES:
        return sparse_delay_stability(f)[0]
    K = int(max(DELAY_MIN_POINTS, math.ceil(w_end * f.delay / (2 * np.pi)
                                            * DELAY_POINTS_PER_PERIOD)))
    while True:
        w = np.linspace(0.0, w_end, K)
        phases = _det_phases(f, w, tau)
        if phases is None:
            return 'marginal', "det M(jw) vanishes on the imaginary axis: a pole on the axis"
        steps = (np.diff(phases) + np.pi) % (2 * np.pi) - np.pi
        if np.max(np.abs(steps)) < np.pi / 2:
            break
        if K >= DELAY_MAX_POINTS:
            return 'unknown', ("its stability could not be established (the phase of "
                               "det M(jw) turns too fast for the frequency grid)")
        K *= 4
    total = steps.sum() - phases[-1]
    count = int(round(-total / np.pi))
    if count > 0:
        return 'unstable', (f"the formation is unstable ({count} roots of det M(s) in the "
                            f"right half-plane, argument principle, delay h={f.delay:g})")
    return None


def sparse_delay_stability(f):
    """``(verdict, roots)``: :func:`general_stability` of a delay formation beyond the dense
    size, and the rightmost characteristic roots found.  The verdict comes from the rightmost
    roots of :func:`lattice_control._modelroots.sparse_delay_roots` (projected collocation,
    Rayleigh refinement on the sparse ``M(s)``, argument principle on ``det M(s)`` from sparse
    LU factors).  A root right of the axis is a refined root of ``M(s)`` and proves
    instability; a stable verdict without the argument-principle count is 'unknown'."""
    N = f.N
    if N > _limits.DELAY_SPARSE_STABILITY_VEHICLES:
        raise MethodNotApplicableError(
            f"the stability of a delay formation whose modes do not decouple is established "
            f"by the argument principle on det M(jw) (dense up to DELAY_STABILITY_VEHICLES="
            f"{_limits.DELAY_STABILITY_VEHICLES} vehicles, from sparse LU factors up to "
            f"DELAY_SPARSE_STABILITY_VEHICLES={_limits.DELAY_SPARSE_STABILITY_VEHICLES}); "
            f"this one has N={N}. ct.linfnorm(lc.formation_to_ss(f, pade_order=...)) after "
            "checking its poles gives the norm of a Pade approximation")
    roots, certified = _modelroots.sparse_delay_roots(f)
    if not roots.size:
        return ('unknown', "its stability could not be established (the sparse delay margin "
                "found no characteristic root of M(s))"), roots
    worst = roots[np.argmax(roots.real)]
    scale = max(abs(worst), 1e-300)
    if worst.real > MARGINAL_RTOL * scale:
        return ('unstable', f"the formation is unstable (characteristic root "
                            f"{worst.real:.6g}{worst.imag:+.6g}j of M(s), refined on the sparse "
                            f"delay equation, delay h={f.delay:g})"), roots
    if worst.real >= -MARGINAL_RTOL * scale:
        return ('marginal', f"the formation is marginally stable (characteristic root "
                f"{worst.real:.6g}{worst.imag:+.6g}j of M(s))"), roots
    if not certified:
        return ('unknown', f"its stability is not certified: the rightmost characteristic root "
                           f"found, {worst.real:.6g}{worst.imag:+.6g}j, is stable, but the "
                           "argument-principle count on det M(s) could not confirm that none "
                           "lies further right"), roots
    return None, roots


def _det_phases(f, w, tau, block_bytes=1 << 26):
    """The phase of ``det M(j w) / prod_i (tau_i j w + 1)(j w + 1)^2`` at each `w` (dense,
    batched), or None where it vanishes."""
    N = f.N
    Lp = f.laplacian.toarray()
    Lv = np.zeros((N, N)) if f.velocity_laplacian is None else f.velocity_laplacian.toarray()
    b = np.asarray(f.damping, dtype=float)
    rows = max(1, block_bytes // (16 * N * N))
    phases = np.empty(w.size)
    index = np.arange(N)
    for start in range(0, w.size, rows):
        s = 1j * w[start:start + rows, None, None]
        e = np.exp(-s * f.delay)
        relative = Lp + s * Lv
        if f.delay_on == 'relative':
            M = e * relative
            M[:, index, index] += s[:, :, 0] * b
        else:
            M = e * relative
            M[:, index, index] += (e * s)[:, :, 0] * b
        M[:, index, index] += (s * s)[:, :, 0] * (1.0 + tau * s[:, :, 0])
        M /= ((tau * s[:, :, 0] + 1) * (s[:, :, 0] + 1) ** 2)[:, :, None]
        sign, _ = np.linalg.slogdet(M)
        if np.any(sign == 0):
            return None
        phases[start:start + rows] = np.angle(sign)
    return phases


# -- H-infinity -----------------------------------------------------------------------------
def structured_hinf(f, model, velocity):
    """``(gain, frequency, certified)`` of a structured formation (see the module docstring)."""
    operators = f.axis_operators()
    if model.has_delay:
        peak = lambda lam: delayed_mode_peaks(model, lam, velocity)
        gain, lam = _modal.spectrum_maximum(operators, lambda x: peak(x)[0],
                                            enumerate_max=_limits.DELAY_ENUMERATE_MAX,
                                            samples=DELAY_SAMPLES)
        frequency = float(peak(np.array([lam]))[1][0])
        return float(gain), frequency, False
    peak = lambda lam: mode_peaks(model, lam, velocity)
    gain, lam = _modal.spectrum_maximum(operators, lambda x: peak(x)[0])
    frequency = float(peak(np.array([lam]))[1][0])
    # Certified when every eigenvalue was enumerated (each per-mode peak is certified by
    # the roots of its derivative); a sampled spectrum is exact only where the sampling
    # resolves the per-mode peak as a function of lambda.
    enumerated = math.prod(op.size for op in operators) <= _limits.MODAL_ENUMERATE_MAX
    return float(gain), frequency, enumerated


def _norm2_bound(matrix):
    """``sqrt(||X||_1 ||X||_inf) >= ||X||_2``."""
    if matrix is None:
        return 0.0
    absolute = abs(matrix)
    return float(np.sqrt(absolute.sum(axis=0).max() * absolute.sum(axis=1).max()))


def general_hinf(m, tol, scan_points, poles=None):
    """``(gain, frequency, certified)`` by the frequency search on ``M(j w)``; `poles` as
    :func:`general_stability`."""
    f = m.formation
    N = f.N
    dense = N <= _limits.NORM_DENSE_VEHICLES
    # A dense system forms its restricted transfer explicitly (SVD), as DenseResponse does.
    response = _peaksearch.ModelResponse(
        f, m.inputs, m.outputs, m.velocity, rng=m.rng,
        explicit_max=N if dense else _limits.NORM_EXPLICIT_MAX_SIGNALS, dense=dense)
    g0 = response(0.0, accurate=False, derivative=False)[0]
    kp = _norm2_bound(f.laplacian)
    kv = float(np.max(np.abs(f.damping))) + _norm2_bound(f.velocity_laplacian)
    w_high = float(_peaksearch.model_frequency_bound(kp, kv, g0, m.velocity)) if g0 > 0 \
        else 1.0
    candidates = []
    if poles is None and N <= 4 * _limits.NORM_DENSE_VEHICLES and not (
            f.delay is not None and N > _limits.DELAY_STABILITY_VEHICLES):
        poles = state_poles(f, 4 if f.delay is not None else None)
    if poles is not None:
        candidates.append(np.abs(poles[0].imag))
    if f.delay is not None:
        step = np.pi / (8 * f.delay)
        count = int(min(w_high / step, 4000))
        candidates.append(np.linspace(0.0, w_high, count + 1)[1:])
    candidates = np.concatenate(candidates) if candidates else np.array([])
    positive = candidates[candidates > 0]
    w_low = min(float(positive.min()) / 10, w_high * 1e-4) if positive.size else w_high * 1e-5
    if scan_points is None:
        scan_points = _peaksearch.default_scan(N, dense)
    level_set = None
    if f.delay is None and 3 * N <= _limits.NORM_CERTIFY_MAX_STATES:
        A = f.state_matrix().toarray()
        n_states = A.shape[0]
        inputs, outputs = m.vehicles()
        B = np.zeros((n_states, inputs.size))
        B[N + inputs, np.arange(inputs.size)] = 1.0
        rows = outputs.size * (2 if m.velocity else 1)
        C = np.zeros((rows, n_states))
        C[np.arange(outputs.size), outputs] = 1.0
        if m.velocity:
            C[outputs.size + np.arange(outputs.size), N + outputs] = 1.0
        w0 = math.sqrt(max(kp, 1e-300))
        level_set = _peaksearch.StateLevelSet(A, B, C, w0, kp)
    gain, frequency, certified = _peaksearch.maximize(response, candidates, w_low, w_high,
                                                      scan_points, tol, level_set)
    # No level-set test exists for e^{-jwh}: a resonance between scan points can be missed.
    return gain, frequency, bool(certified) and f.delay is None


# -- H2 -------------------------------------------------------------------------------------
def mode_h2_squared(model, lam, velocity):
    """``(position, velocity)`` per-mode H2^2 arrays of a delay-free structured mode."""
    lam = np.asarray(lam, dtype=float)
    a = model.b + model.c + model.beta * lam
    tau = model.tau
    if tau == 0:
        position = 1.0 / (2.0 * a * lam)
        speed = 1.0 / (2.0 * a) if velocity else np.zeros_like(lam)
    else:
        gap = a - tau * lam
        position = (1.0 + tau * tau * lam) / (2.0 * lam * gap)
        speed = (1.0 + tau * a) / (2.0 * gap) if velocity else np.zeros_like(lam)
    return position, speed


def structured_h2_squared(f, model, velocity, chunk=1 << 22):
    """``(position, velocity)`` parts of ``||G_we||_2^2`` (one coordinate): the exact sum over
    the Kronecker spectrum, blocked over the last two axes."""
    operators = f.axis_operators()
    N = math.prod(int(op.size) for op in operators)
    if N > _limits.H2_MAX_TERMS:
        raise FormationTooLargeError(
            f"the exact structured H2 sum has N = {N} terms, more than H2_MAX_TERMS="
            f"{_limits.H2_MAX_TERMS}; h2norm(f)**2 / N, the per-vehicle variance, can be "
            "computed on "
            "a smaller formation")
    too_long = [int(op.size) for op in operators
                if op.size > _limits.H2_SPECTRUM_MAX_LENGTH and uniform_axis_spectrum(op) is None]
    if too_long:
        raise FormationTooLargeError(
            f"an axis of {too_long[0]} vehicles without uniform gains would need its full "
            f"O(n^2) spectrum, more than H2_SPECTRUM_MAX_LENGTH={_limits.H2_SPECTRUM_MAX_LENGTH}")
    spectra = []
    for op in operators:
        closed = uniform_axis_spectrum(op) if op.size > 8 else None
        spectra.append(np.sort(closed) if closed is not None else _modal.axis_spectrum(op))
    if len(spectra) == 1:
        position, speed = mode_h2_squared(model, spectra[0], velocity)
        return math.fsum(position.tolist()), math.fsum(np.atleast_1d(speed).tolist())
    *head, second, last = spectra
    rows = max(chunk // last.size, 1)
    total_p = total_v = 0.0
    for index in np.ndindex(*[len(v) for v in head]):
        shift = sum(float(v[i]) for v, i in zip(head, index))
        for start in range(0, second.size, rows):
            block = (second[start:start + rows] + shift)[:, None] + last[None, :]
            position, speed = mode_h2_squared(model, block, velocity)
            total_p += float(np.sum(position))
            total_v += float(np.sum(speed))
    return total_p, total_v


def delayed_h2_squared(f, model, tol):
    """``(||G_we||_2^2, error bound)`` of a structured delayed formation (one coordinate):
    ``sum_lambda (1 / pi) int_0^inf |n(j w) / chi(j w, lambda)|^2 dw`` by adaptive quadrature
    (:func:`scipy.integrate.quad_vec`, vectorised over the modes, split at the bound of
    :func:`lattice_control._peaksearch.model_frequency_bound` with the per-mode peak
    frequencies as break points).  Every eigenvalue is enumerated, so at most
    ``_limits.DELAY_ENUMERATE_MAX`` of them."""
    from scipy.integrate import quad_vec
    operators = f.axis_operators()
    count = math.prod(int(op.size) for op in operators)
    if count > _limits.DELAY_ENUMERATE_MAX:
        raise MethodNotApplicableError(
            f"h2norm of a delayed formation integrates every mode's |G(jw)|^2, up to "
            f"DELAY_ENUMERATE_MAX={_limits.DELAY_ENUMERATE_MAX} modes; this one has N={count}. "
            "ct.norm(lc.formation_to_ss(f, pade_order=...), 2) gives the H2 norm of a Pade "
            "approximation")
    lam = _modal.all_sums([_modal.axis_spectrum(op) for op in operators])
    _, peaks = delayed_mode_peaks(model, lam, False)
    kv = np.abs(model.b) + np.abs(model.c) + np.abs(model.beta) * lam
    w_end = float(np.max(_peaksearch.model_frequency_bound(lam, kv, 1.0 / lam, False)))
    integrand = lambda w: np.abs(model.transfer(1j * w, lam)) ** 2 / np.pi
    breaks = np.unique(peaks[(peaks > 0) & (peaks < w_end)])
    if breaks.size > 200:
        breaks = breaks[np.linspace(0, breaks.size - 1, 200).astype(int)]
    rtol = max(tol, 1e-13)
    body, body_error = quad_vec(integrand, 0.0, w_end, epsrel=rtol, norm='max',
                                points=breaks.tolist() or None, limit=20000)
    tail, tail_error = quad_vec(integrand, w_end, np.inf, epsrel=rtol, norm='max',
                                limit=20000)
    # quad_vec bounds the largest error of a mode ('max'): N times it bounds the sum's.
    return (math.fsum(body.tolist()) + math.fsum(tail.tolist()),
            lam.size * (body_error + tail_error))


def lyapunov_h2_squared(m):
    """``(position, velocity)`` parts of ``||G_we||_2^2`` (one coordinate), dense Gramian."""
    f = m.formation
    N = f.N
    A = f.state_matrix().toarray()
    n_states = A.shape[0]
    if n_states > _limits.DENSE_MAX_STATES:
        raise FormationTooLargeError(
            f"method='lyapunov' needs a dense {n_states} x {n_states} state matrix, more than "
            f"DENSE_MAX_STATES={_limits.DENSE_MAX_STATES}")
    inputs, outputs = m.vehicles()
    B = np.zeros((n_states, inputs.size))
    B[N + inputs, np.arange(inputs.size)] = 1.0
    P = la.solve_continuous_lyapunov(A, -B @ B.T)
    diagonal = np.diag(P)
    position = float(np.sum(diagonal[outputs]))
    velocity = float(np.sum(diagonal[N + outputs])) if m.velocity else 0.0
    return position, velocity


def warn_unstable(verdict, norm):
    kind, message = verdict
    if kind == 'unknown':
        warnings.warn(f"{message}; the value returned is the peak of the gain over the "
                      f"frequency axis, the {norm} norm only if the system is stable",
                      UserWarning, stacklevel=4)
        return False
    warnings.warn(f"{message}: its {norm} norm is reported as inf", UserWarning, stacklevel=4)
    return True
