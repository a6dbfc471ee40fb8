"""Rightmost characteristic roots of the follow-up models (relative velocity, lag, delay).

Every model of :mod:`lattice_control._dynamics` has the characteristic equation
``det M(s) = 0``; a structured one factors into the scalar ``chi(s, lambda)`` of each
eigenvalue ``lambda`` of ``L_p`` (:class:`~lattice_control._dynamics.ModalModel`).

Without delay ``chi`` is a quadratic or a cubic: its roots come from the stable quadratic
formula or the companion matrix, then two Newton steps on ``chi`` itself, whose evaluation
error scales with the size of its terms, so that a root of ``1e-9`` beside O(1) coefficients
is found to a few ulps relative (the companion matrix alone gives ``eps max|coefficient|``
absolutely).

With a delay ``h`` the mode is the retarded quasi-polynomial
``chi(s) = tau s^3 + s^2 + E_f (b s + E_r (lambda (1 + beta s) + c s))``, with infinitely
many roots, finitely many right of any vertical line.  Its rightmost ones are found in three
steps (Breda, Maset and Vermiglio, *SIAM J. Sci. Comput.* 27, 2005):

1. candidates: the eigenvalues of a Chebyshev collocation, on ``M + 1`` points of
   ``[-h, 0]``, of the infinitesimal generator of the delay equation
   ``x' = A_0 x + A_1 x(t - h)`` of the mode (states ``[p, v]`` or ``[p, v, a]``);
2. each candidate refined by Newton's method on ``chi``;
3. a count: on a root with ``Re s >= x_0``, ``|e^{-s h}| <= E = max(1, e^{-x_0 h})`` and
   ``|tau s + 1| >= m = 1 + tau min(x_0, 0)``, so
   ``m |s|^2 <= P |s| + Q`` with ``P = b + E |beta lambda + c|`` and ``Q = E lambda`` for
   the relative delay (``P = E (b + |beta lambda + c|)``, ``Q = E lambda`` for the feedback
   delay): every such root has
   ``|s| <= R = (P + sqrt(P^2 + 4 m Q)) / (2 m)``.  The winding number of ``chi`` around
   the rectangle ``[x_0, R + 1] x [-R - 1, R + 1]``, sampled until no step of its argument
   exceeds ``pi / 8``, counts the roots right of ``x_0``, a line halfway between the
   rightmost candidate and the next; it must equal the candidates found there.

A formation whose modes do not decouple uses the same three steps with the N-vehicle delay
equation and ``det M(s)`` (dense, a few vehicles): ``x^* M(s) x = 0`` for a unit null
vector ``x`` gives the same bound with ``tau_max``, ``b_max``, ``||L_p||_2`` and
``||L_v||_2``.  Beyond the dense size (:func:`sparse_delay_roots`) the collocated equation is
the one projected on eigenvectors of ``L_p`` at both ends of its spectrum, each candidate is
refined on the full sparse ``M(s)`` and the count uses sparse LU factors of ``M(s)``.

Over a structured spectrum the rightmost roots of every mode are certified at once by one
contour (:func:`spectrum_delay_roots`, the comment above it): ``chi`` is affine in ``lambda``.
"""

import math

import numpy as np

from . import _dynamics, _modal, _separable
from ._eigensearch import _parity
from ._threads import small_dense_loop

__all__ = []

#: Chebyshev collocation points of the delay interval (first try; doubled on failure).
COLLOCATION_POINTS = 20
#: Largest number of collocation points tried.
COLLOCATION_MAX = 80
#: Newton steps on chi.
NEWTON_STEPS = 6


# -- without delay --------------------------------------------------------------------------
@small_dense_loop
def polynomial_roots(model, lam):
    """All roots of ``chi(., lam)``, shape ``lam.shape + (degree,)``, polished by Newton."""
    lam = np.asarray(lam, dtype=float)
    if model.tau == 0:
        B = model.b + model.c + model.beta * lam
        disc = np.sqrt((B * B - 4 * lam).astype(complex))
        # The root of larger modulus without cancellation, the other from the product lam.
        sign = np.where(B >= 0, 1.0, -1.0)
        big = -(B + sign * disc) / 2
        with np.errstate(divide='ignore', invalid='ignore'):
            small = np.where(big != 0, lam / big, 0.0)
        roots = np.stack([big, small], axis=-1)
        # Complex pairs: -B/2 +- i sqrt(4 lam - B^2)/2 exactly (the division rounds).
        complex_pair = (B * B - 4 * lam) < 0
        half = np.sqrt(np.maximum(4 * lam - B * B, 0.0)) / 2
        pair = np.stack([-B / 2 + 1j * half, -B / 2 - 1j * half], axis=-1)
        return np.where(complex_pair[..., None], pair, roots)
    roots = model.roots(lam)
    return newton(model, roots, lam[..., None])


def newton(model, s, lam, steps=2):
    """`steps` Newton steps on ``chi(., lam)`` from `s` (elementwise), keeping a step only
    where it lowers ``|chi|``."""
    s = np.array(s, dtype=complex)
    lam = np.broadcast_to(lam, s.shape)
    value = model.value(s, lam)
    for _ in range(steps):
        derivative = model.derivative(s, lam)
        with np.errstate(divide='ignore', invalid='ignore'):
            trial = s - value / derivative
        trial_value = model.value(trial, lam)
        better = np.isfinite(trial) & (np.abs(trial_value) < np.abs(value))
        s = np.where(better, trial, s)
        value = np.where(better, trial_value, value)
    return s


def rightmost_real(model, lam):
    """``max Re s`` over the roots of each mode ``lam`` (no delay), vectorized."""
    return polynomial_roots(model, lam).real.max(axis=-1)


# -- with delay: collocation ----------------------------------------------------------------
def chebyshev(M):
    """``(t, D)``: the ``M + 1`` Chebyshev points ``cos(j pi / M)`` and their differentiation
    matrix (Trefethen, *Spectral Methods in MATLAB*, cheb.m)."""
    t = np.cos(np.pi * np.arange(M + 1) / M)
    c = np.ones(M + 1)
    c[0] = c[-1] = 2.0
    c = c * (-1.0) ** np.arange(M + 1)
    X = t[:, None] - t[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(M + 1))
    D -= np.diag(D.sum(axis=1))
    return t, D


def delay_blocks(model, lam):
    """``(A_0, A_1)`` of the delay equation of mode(s) `lam`, shape ``lam.shape + (n, n)``."""
    lam = np.asarray(lam, dtype=float)
    n = model.degree
    kappa = model.beta * lam + model.c
    A0 = np.zeros(lam.shape + (n, n))
    A1 = np.zeros(lam.shape + (n, n))
    A0[..., 0, 1] = 1.0
    row, scale = (2, 1.0 / model.tau) if model.tau > 0 else (1, 1.0)
    if model.tau > 0:
        A0[..., 1, 2] = 1.0
        A0[..., 2, 2] = -scale
    A1[..., row, 0] = -scale * lam
    A1[..., row, 1] = -scale * kappa
    if model.delay_on == 'relative':
        A0[..., row, 1] = -scale * model.b
    else:
        A1[..., row, 1] -= scale * model.b
    return A0, A1


def collocation_matrix(A0, A1, delay, M):
    """The ``(M + 1) n`` square collocation of ``x' = A_0 x + A_1 x(t - h)``, batched."""
    t, D = chebyshev(M)
    n = A0.shape[-1]
    batch = A0.shape[:-2]
    # theta = h (t - 1) / 2 maps t_0 = 1 to 0 and t_M = -1 to -h.
    derivative = np.kron(D * (2.0 / delay), np.eye(n))
    matrix = np.broadcast_to(derivative, batch + derivative.shape).copy()
    matrix[..., :n, :] = 0.0
    matrix[..., :n, :n] = A0
    matrix[..., :n, M * n:] = A1
    return matrix


def delay_candidates(model, lam, M=COLLOCATION_POINTS):
    """Collocation eigenvalues of mode(s) `lam`, Newton-refined on chi, shape
    ``lam.shape + ((M + 1) n,)``."""
    lam = np.asarray(lam, dtype=float)
    A0, A1 = delay_blocks(model, lam)
    values = np.linalg.eigvals(collocation_matrix(A0, A1, model.delay, M))
    return newton(model, values, lam[..., None], steps=NEWTON_STEPS)


@small_dense_loop
def delay_rightmost_real(model, lam, M=COLLOCATION_POINTS):
    """``max Re s`` of the refined candidates of each mode (the per-mode search function).

    A refined candidate that is not a root (``|chi|`` not small against its terms) is
    dropped; the final mode is certified by :func:`certified_delay_roots`.
    """
    lam = np.asarray(lam, dtype=float)
    s = delay_candidates(model, lam, M)
    ok = _is_root(model, s, lam[..., None])
    return np.where(ok, s.real, -np.inf).max(axis=-1)


def _scale(model, s, lam):
    """The size of chi's terms at `s` (the scale of its evaluation error)."""
    a = np.abs(s)
    e = np.abs(np.exp(-s * model.delay)) if model.has_delay else 1.0
    return (model.tau * a ** 3 + a * a + e * (model.b * a + e * (np.abs(lam) * (1 + abs(model.beta) * a)
                                                                 + abs(model.c) * a)) + 1e-300)


def _is_root(model, s, lam, rtol=1e-8):
    return np.isfinite(s) & (np.abs(model.value(s, lam)) <= rtol * _scale(model, s, lam))


def root_bound(x0, tau, b, kappa, lam, delay, delay_on):
    """``R``: every root with ``Re s >= x0`` has ``|s| <= R`` (module docstring), or inf."""
    E = max(1.0, math.exp(-x0 * delay))
    m = 1.0 + tau * min(x0, 0.0)
    if m <= 0:
        return math.inf
    if delay_on == 'relative':
        P, Q = b + E * kappa, E * lam
    else:
        P, Q = E * (b + kappa), E * lam
    return (P + math.sqrt(P * P + 4 * m * Q)) / (2 * m)


def winding_number(fun, x0, radius, start=512, max_points=2 ** 20):
    """Zeros of the analytic `fun` in the rectangle ``[x0, radius] x [-radius, radius]``, by
    the argument principle, or None when the argument cannot be resolved (a zero on the
    contour, or more than `max_points` samples per edge).

    `fun` maps a complex array to ``(phase, ok)``: unit complex numbers ``f / |f|`` and where
    ``f`` is finite and nonzero.
    """
    corners = [complex(x0, -radius), complex(radius, -radius), complex(radius, radius),
               complex(x0, radius), complex(x0, -radius)]
    total = 0.0
    for a, b in zip(corners[:-1], corners[1:]):
        t = np.linspace(0.0, 1.0, start + 1)
        while True:
            z = a + (b - a) * t
            phase, ok = fun(z)
            if not np.all(ok):
                return None
            steps = np.angle(phase[1:] / phase[:-1])
            coarse = np.abs(steps) > np.pi / 8
            if not coarse.any():
                break
            if t.size > max_points:
                return None
            mid = (t[:-1][coarse] + t[1:][coarse]) / 2
            t = np.sort(np.concatenate([t, mid]))
        total += steps.sum()
    return int(round(total / (2 * np.pi)))


def _cut(values):
    """``x0``: halfway between the rightmost real part of `values` (with its ties) and the
    next one, or half a scale left of it when there is no next one."""
    re = np.sort(values.real)[::-1]
    first = re[0]
    scale = max(abs(first), 1e-3 * float(np.max(np.abs(values))), 1e-12)
    rest = re[re < first - 1e-9 * scale]
    if rest.size:
        return float((first + rest[0]) / 2)
    return float(first - 0.5 * scale - 1e-3)


def distinct_roots(values, rtol=1e-7):
    """`values` without the repeats that several candidates converge to."""
    kept = []
    for v in values[np.argsort(-values.real)]:
        if all(abs(v - w) > rtol * max(abs(v), 1e-12) for w in kept):
            kept.append(v)
    return np.array(kept, dtype=complex)


@small_dense_loop
def certified_delay_roots(model, lam):
    """``(roots, certified)``: the rightmost roots of one delayed mode (the conjugate pair or
    real root with the largest real part, ties included), and whether the count proved that
    no root lies further right."""
    lam = float(lam)
    M = COLLOCATION_POINTS
    while True:
        s = delay_candidates(model, np.array(lam), M)
        s = distinct_roots(s[_is_root(model, s, lam)])
        if s.size:
            x0 = _cut(s)
            known = int(np.sum(s.real > x0))
            R = root_bound(x0, model.tau, model.b, abs(model.beta * lam + model.c), lam,
                           model.delay, model.delay_on)
            if np.isfinite(R):
                def phase(z):
                    v = model.value(z, lam)
                    a = np.abs(v)
                    ok = np.isfinite(v) & (a > 1e-14 * _scale(model, z, lam))
                    return np.where(ok, v / np.where(a > 0, a, 1.0), 1.0), ok
                count = winding_number(phase, x0, max(R, abs(x0)) + 1.0)
                if count == known:
                    return s[s.real > x0], True
        if 2 * M > COLLOCATION_MAX:
            return (s[s.real > _cut(s)] if s.size else s), False
        M *= 2


# -- the N-vehicle delay equation (dense) ---------------------------------------------------
def matrix_delay_blocks(Lp, Lv, B, inverse_lag, delay_on):
    """``(A_0, A_1)`` of ``x' = A_0 x + A_1 x(t - h)`` from the ``m x m`` blocks of
    ``M(s)``: states ``[p; v]``, or ``[p; v; a]`` when `inverse_lag` (``T^{-1}``) is given."""
    m = Lp.shape[0]
    n = 3 if inverse_lag is not None else 2
    A0 = np.zeros((n * m, n * m))
    A1 = np.zeros((n * m, n * m))
    I = np.eye(m)
    A0[:m, m:2 * m] = I
    if inverse_lag is not None:
        A0[m:2 * m, 2 * m:] = I
        A0[2 * m:, 2 * m:] = -inverse_lag
        scale, row = inverse_lag, slice(2 * m, 3 * m)
    else:
        scale, row = I, slice(m, 2 * m)
    A1[row, :m] = -scale @ Lp
    if delay_on == 'relative':
        A0[row, m:2 * m] = -scale @ B
        A1[row, m:2 * m] = -scale @ Lv
    else:
        A1[row, m:2 * m] = -scale @ (Lv + B)
    return A0, A1


def dense_delay_blocks(formation):
    """``(A_0, A_1)`` of the N-vehicle delay equation, states ``[p; v]`` or ``[p; v; a]``."""
    N = formation.N
    Lp = formation.laplacian.toarray()
    Lv = (formation.velocity_laplacian.toarray() if formation.velocity_laplacian is not None
          else np.zeros((N, N)))
    B = np.diag(formation.damping)
    tau = formation.lag_times
    return matrix_delay_blocks(Lp, Lv, B, None if tau is None else np.diag(1 / tau),
                               formation.delay_on)


def _det_phase(formation):
    def phase(z):
        out = np.empty(z.shape, dtype=complex)
        ok = np.empty(z.shape, dtype=bool)
        for i, s in enumerate(z):
            sign, logabs = np.linalg.slogdet(_dynamics.stiffness(formation, s).toarray())
            out[i], ok[i] = sign, np.isfinite(logabs) and sign != 0
        return out, ok
    return phase


def _det_newton(formation, s, steps=NEWTON_STEPS):
    """Newton on ``det M(s)``: ``s <- s - 1 / tr(M(s)^{-1} M'(s))`` (central difference
    ``M'``), keeping a step that lowers the smallest singular value of ``M``."""
    def sigma(z):
        return np.linalg.svd(_dynamics.stiffness(formation, z).toarray(), compute_uv=False)[-1]
    current = sigma(s)
    for _ in range(steps):
        h = 1e-6 * max(abs(s), 1e-3)
        M = _dynamics.stiffness(formation, s).toarray()
        dM = (_dynamics.stiffness(formation, s + h).toarray()
              - _dynamics.stiffness(formation, s - h).toarray()) / (2 * h)
        try:
            trace = np.trace(np.linalg.solve(M, dM))
        except np.linalg.LinAlgError:
            break
        if trace == 0 or not np.isfinite(trace):
            break
        trial = s - 1.0 / trace
        value = sigma(trial)
        if not value < current:
            break
        s, current = trial, value
    return s, current


@small_dense_loop
def dense_delay_roots(formation):
    """``(roots, certified)`` of a small delay formation: its rightmost characteristic roots
    (collocation of the N-vehicle equation, Newton on ``det M``, and the count)."""
    A0, A1 = dense_delay_blocks(formation)
    N = formation.N
    Lp_norm = np.linalg.norm(formation.laplacian.toarray(), 2)
    Lv_norm = (np.linalg.norm(formation.velocity_laplacian.toarray(), 2)
               if formation.velocity_laplacian is not None else 0.0)
    b_max = float(np.max(formation.damping)) if N else 0.0
    tau_max = float(np.max(formation.lag_times)) if formation.lag_times is not None else 0.0
    M = COLLOCATION_POINTS
    while True:
        values = np.linalg.eigvals(collocation_matrix(A0, A1, formation.delay, M))
        values = values[np.argsort(-values.real)][:max(4, 2 * N)]
        refined = []
        for v in values:
            s, small = _det_newton(formation, complex(v))
            M_norm = np.linalg.norm(_dynamics.stiffness(formation, s).toarray(), 2)
            if small <= 1e-8 * max(M_norm, 1e-300):
                refined.append(s)
        s = distinct_roots(np.array(refined, dtype=complex))
        if s.size:
            x0 = _cut(s)
            known = int(np.sum(s.real > x0))
            R = root_bound(x0, tau_max, b_max, Lv_norm, Lp_norm, formation.delay,
                           formation.delay_on)
            if np.isfinite(R):
                count = winding_number(_det_phase(formation), x0, max(R, abs(x0)) + 1.0,
                                       start=128, max_points=2 ** 14)
                if count == known:
                    return s[s.real > x0], True
        if 2 * M > COLLOCATION_MAX:
            return (s[s.real > _cut(s)] if s.size else s), False
        M *= 2


# -- structured formations: over the spectrum ------------------------------------------------
#: Modes sampled (and the most enumerated) by the delayed-mode search over a spectrum: one
#: batched collocation eigenproblem per mode.
DELAY_SAMPLES = 1025


@small_dense_loop
def structured_rightmost(formation, model, k):
    """``(values, lam, certified)``: the `k` rightmost roots of a structured formation, the
    eigenvalue ``lam`` of ``L_p`` of the first, and whether the delayed count succeeded.

    Without delay and with at most :data:`_modal.ENUMERATE_MAX` modes every root is
    computed; beyond, and with a delay, the `k` rightmost over every mode come from the
    contour of :func:`spectrum_delay_roots` (where it fails, ``k`` is at most the rightmost
    mode's cluster, uncertified with a delay).
    """
    operators = formation.axis_operators()
    total = int(np.prod([op.size for op in operators], dtype=object))
    if not model.has_delay:
        if total <= _modal.ENUMERATE_MAX and k > 1:
            spectrum = _modal.all_sums([_modal.axis_spectrum(op) for op in operators])
            roots = polynomial_roots(model, spectrum)
            order = _separable.rightmost_order(roots.ravel())
            values = roots.ravel()[order][:k]
            lam = float(np.broadcast_to(spectrum[:, None], roots.shape).ravel()[order[0]])
            return values, lam, True
        # Sampling beats enumeration beyond a few thousand modes (no full axis spectra).
        _, lam = _modal.spectrum_maximum(operators, lambda x: rightmost_real(model, x),
                                         enumerate_max=_modal.SAMPLES)
        roots = _separable.sort_rightmost(polynomial_roots(model, np.array(lam)))
        cluster = roots[np.abs(roots.real - roots[0].real) <= 1e-12 * np.abs(roots).max()]
        found = spectrum_delay_roots(model, operators, roots, k) if k > cluster.size else None
        if found is not None:
            return found[0][:k], found[1], True
        if k > cluster.size:
            raise ValueError(
                f"k={k} rightmost roots of a structured formation with {total} modes (more "
                f"than {_modal.ENUMERATE_MAX}) are not computed exactly: the rightmost mode "
                f"gives {cluster.size}; ask for k <= {cluster.size} (or stability_margin)")
        return roots[:k], float(lam), True
    _, lam = _modal.spectrum_maximum(operators, lambda x: delay_rightmost_real(model, x),
                                     samples=DELAY_SAMPLES, enumerate_max=DELAY_SAMPLES)
    roots, certified = certified_delay_roots(model, lam)
    roots = _separable.sort_rightmost(roots)
    found = spectrum_delay_roots(model, operators, roots, k) if roots.size else None
    if found is not None:
        values, lam_first = found
        return values[:k], lam_first, True
    if k > roots.size:
        raise ValueError(
            f"k={k}: the {k} rightmost roots of this delayed formation could not be "
            f"certified over its whole spectrum; the rightmost mode gives {roots.size} (its "
            f"real root or conjugate pair); ask for k <= {roots.size} (or stability_margin)")
    return roots[:k], float(lam), False


# -- delayed modes over the whole spectrum: one contour for every lambda ----------------------
#
# A structured mode is affine in lambda: chi(s, lambda) = A(s) + lambda B(s) with
# A(s) = chi(s, 0) and B(s) = e^{-s h} (1 + beta s) (both delay targets).  On a rectangle
# Omega = [x0, R] x [-R, R] that holds every root with Re s > x0 of every mode of the spectrum
# (R = root_bound with the spectrum's largest lambda and |beta lambda + c|: the bound grows
# with both), the argument principle gives the number of roots of mode lambda in Omega as
#
#     n(lambda) = W(lambda) + Z_B,   W(lambda) = winding number of Gamma = Lambda(dOmega)
#                                                about the point lambda,
#
# with Lambda(s) = -A(s) / B(s) (chi = B (lambda - Lambda)) and Z_B the zeros of B in Omega
# (s = -1/beta when x0 < -1/beta; the pole of Lambda there cancels).  Gamma does not depend on
# lambda: one sampled contour gives n(lambda) for every real lambda at once, a step function
# that changes only where Gamma crosses the real axis.  So the modes with a root right of x0
# are the eigenvalues of L_p in the intervals where n > 0; they are enumerated (the Kronecker
# sums in each interval), each mode's roots there are computed (collocation and Newton) and
# checked against n(lambda).  This certifies the rightmost roots over every mode, the
# sampled ones and all the others, and gives the k rightmost over all modes.
#
# The contour is sampled adaptively: a step is accepted when Lambda moves by less than half
# its distance from the spectrum's interval [lo, hi] at both ends (the curve in between, held
# to that disc, cannot reach the interval: its crossings of the real axis there all lie on
# one side of every lambda of the spectrum, and only their directions count), or, when Im
# Lambda changes sign, when it is short enough to place the crossing to 1e-12 of the
# spectrum's scale.  The one assumption is that the curve does not leave that disc between
# two samples (Lambda is analytic and sampled finely against its own variation).
#: Most contour evaluations of the whole-spectrum certificate.
CONTOUR_MAX_POINTS = 400_000
#: Most modes enumerated inside the intervals where some root lies right of the cut.
CONTOUR_MAX_MODES = 4096


def _contour_crossings(model, x0, radius, lo, hi):
    """``[(x, direction)]``: where ``Lambda(dOmega)`` crosses the real axis, or None."""
    h = model.delay

    def Lam(z):
        with np.errstate(all='ignore'):
            value = -model.value(z, 0.0) / (np.exp(-z * h) * (1.0 + model.beta * z))
        # Lambda is real on the real axis exactly (sampled imaginary parts would be noise).
        return np.where(z.imag == 0, value.real + 0j, value)

    def distance(z):
        return np.hypot(np.maximum(np.maximum(lo - z.real, z.real - hi), 0.0), z.imag)

    # The real points of the contour are corners, so that they are sampled exactly.
    corners = [complex(x0, -radius), complex(radius, -radius), complex(radius, 0.0),
               complex(radius, radius), complex(x0, radius), complex(x0, 0.0)]
    scale = max(abs(hi), abs(lo), 1e-300)
    crossings = []
    evaluations = 0
    for a, b in zip(corners, corners[1:] + corners[:1]):
        t = np.linspace(0.0, 1.0, 513)
        f = Lam(a + (b - a) * t)
        evaluations += t.size
        ta, tb, fa, fb = t[:-1], t[1:], f[:-1], f[1:]
        while ta.size:
            if not (np.all(np.isfinite(fa)) and np.all(np.isfinite(fb))):
                return None
            step = np.abs(fb - fa)
            far = step <= 0.5 * np.minimum(distance(fa), distance(fb))
            fine = step <= 1e-12 * scale
            sign_change = (fa.imag > 0) != (fb.imag > 0)
            done = far | fine
            cross = done & sign_change
            if cross.any():
                ia, ib = fa.imag[cross], fb.imag[cross]
                ra, rb = fa.real[cross], fb.real[cross]
                with np.errstate(all='ignore'):
                    placed = np.where(far[cross], ra, ra - ia * (rb - ra) / (ib - ia))
                crossings.extend(zip(placed.tolist(), np.where(ib > ia, 1, -1).tolist()))
            keep = ~done
            ta, tb, fa, fb = ta[keep], tb[keep], fa[keep], fb[keep]
            if not ta.size:
                break
            if np.any(tb - ta < 1e-15) or evaluations + ta.size > CONTOUR_MAX_POINTS:
                return None
            tm = 0.5 * (ta + tb)
            fm = Lam(a + (b - a) * tm)
            evaluations += tm.size
            ta, tb = np.concatenate([ta, tm]), np.concatenate([tm, tb])
            fa, fb = np.concatenate([fa, fm]), np.concatenate([fm, fb])
    return crossings


def _count_function(crossings, zeros_b):
    """``n(lambda)`` from the crossings (vectorized over `lambda`)."""
    xs = np.array([x for x, _ in crossings], dtype=float)
    ds = np.array([d for _, d in crossings], dtype=float)
    order = np.argsort(xs)
    xs, ds = xs[order], ds[order]
    # W(lambda) = the directions of the crossings right of lambda (counterclockwise: +1
    # where Gamma crosses upward).
    suffix = np.concatenate([np.cumsum(ds[::-1])[::-1], [0.0]])

    def count(lam):
        index = np.searchsorted(xs, np.asarray(lam, dtype=float), side='right')
        return np.rint(suffix[index]).astype(int) + zeros_b
    return count, xs


def sums_between(per_axis, low, high, limit):
    """The Kronecker sums of the ascending arrays `per_axis` in ``[low, high]``, sorted, or
    None when there are more than `limit`."""
    per_axis = [np.asarray(v, dtype=float) for v in per_axis]
    D = len(per_axis)
    rest_min = np.concatenate([np.cumsum([v[0] for v in per_axis][::-1])[::-1], [0.0]])
    rest_max = np.concatenate([np.cumsum([v[-1] for v in per_axis][::-1])[::-1], [0.0]])
    found = []

    def walk(d, partial):
        values = per_axis[d]
        a = np.searchsorted(values, low - partial - rest_max[d + 1], side='left')
        b = np.searchsorted(values, high - partial - rest_min[d + 1], side='right')
        if d == D - 1:
            found.extend((partial + values[a:b]).tolist())
            return len(found) <= limit
        for x in values[a:b]:
            if not walk(d + 1, partial + x):
                return False
        return True
    if not walk(0, 0.0):
        return None
    return np.sort(np.array(found))


def spectrum_delay_roots(model, operators, first, k):
    """``(values, lam)``: the `k` rightmost roots over every mode of a structured delayed
    formation (at least the first cluster), certified by the contour above, and the
    eigenvalue of the first; None when the certificate fails.  `first` are the certified
    rightmost roots of the sampled search's mode."""
    low, high = _modal.spectrum_bounds(operators)
    kappa = max(abs(model.beta * low + model.c), abs(model.beta * high + model.c))
    spectra = None
    rightmost = float(first[0].real)
    spread = max(abs(rightmost), 1e-3 * float(np.max(np.abs(first))), 1e-9)
    width = 1e-3 * spread
    for _ in range(12):
        x0 = rightmost - width
        R = root_bound(x0, model.tau, model.b, kappa, high, model.delay, model.delay_on)
        if not np.isfinite(R):
            return None
        radius = max(R, abs(x0)) + 1.0
        zeros_b = int(model.beta > 0 and x0 < -1.0 / model.beta < radius)
        if zeros_b and abs(x0 + 1.0 / model.beta) < 1e-9 * radius:
            x0 -= 1e-6 * radius
        crossings = _contour_crossings(model, x0, radius, low, high)
        if crossings is None:
            width *= 1.7        # another cut (the curve may touch the axis at this one)
            continue
        count, xs = _count_function(crossings, zeros_b)
        # The intervals of lambda in [low, high] where n(lambda) > 0.
        edges = np.unique(np.concatenate([[low], xs[(xs > low) & (xs < high)], [high]]))
        if edges.size == 1:
            edges = np.array([low, high])     # one mode
        middles = 0.5 * (edges[:-1] + edges[1:])
        positive = count(middles) > 0
        if spectra is None:
            spectra = [_modal.axis_spectrum(op) for op in operators]
        modes = []
        # Padded: a Kronecker sum may round to just outside [low, high] or a crossing.
        pad = 1e-12 * max(abs(high), 1e-300)
        for j in np.flatnonzero(positive):
            inside = sums_between(spectra, edges[j] - pad, edges[j + 1] + pad,
                                  CONTOUR_MAX_MODES)
            if inside is None:
                return None
            modes.append(inside)
        lam = np.unique(np.concatenate(modes)) if modes else np.empty(0)
        if lam.size > CONTOUR_MAX_MODES:
            return None
        values, owners = [], []
        for x in lam:
            for M in (COLLOCATION_POINTS, 2 * COLLOCATION_POINTS, COLLOCATION_MAX):
                if model.has_delay:
                    s = delay_candidates(model, np.array(x), M)
                    s = distinct_roots(s[_is_root(model, s, x)])
                else:
                    s = polynomial_roots(model, np.array(x))
                s = s[s.real > x0]
                if s.size == int(count(x)):
                    break
            else:
                # The collocation misses a root that the contour counts, or the mode sits
                # on a crossing (its count is ambiguous): another cut.
                values = None
                break
            values.append(s)
            owners.append(np.full(s.size, x))
        if values is None:
            width *= 1.7
            continue
        if values and sum(v.size for v in values) >= k:
            values, owners = np.concatenate(values), np.concatenate(owners)
            order = _separable.rightmost_order(values)
            return values[order], float(owners[order[0]])
        width *= 4
    return None


# -- the N-vehicle delay equation beyond the dense size (sparse) --------------------------------
#: Eigenvectors of L_p at each end of its spectrum that span the projection space.
PROJECTION_VECTORS = 6


class _Stiffness:
    """``M(s)`` of one formation on a fixed CSC pattern: the data of each term is stored
    once, and ``M(s)`` costs one linear combination (``_dynamics.stiffness`` assembles)."""

    def __init__(self, formation):
        import scipy.sparse as sp
        f = formation
        N = f.N
        eye = sp.identity(N, format='csc')
        tau = f.lag_times
        terms = [f.laplacian, f.velocity_laplacian, sp.diags_array(np.asarray(f.damping)),
                 eye, sp.diags_array(tau) if tau is not None else None]
        terms = [sp.csc_array(t) if t is not None else sp.csc_array((N, N)) for t in terms]
        pattern = sp.csc_array(sum(abs(t) for t in terms) + eye)
        pattern.sort_indices()
        self.indices, self.indptr, self.shape = pattern.indices, pattern.indptr, pattern.shape
        self.data = []
        for t in terms:
            aligned = sp.csc_array(t + 0 * pattern)
            aligned.sort_indices()
            full = sp.csc_array((np.zeros(pattern.nnz), pattern.indices, pattern.indptr),
                                shape=pattern.shape)
            full = sp.csc_array(full + aligned)
            full.sort_indices()
            if not (np.array_equal(full.indices, pattern.indices)
                    and np.array_equal(full.indptr, pattern.indptr)):
                full = sp.csc_array((np.asarray(full[pattern.nonzero()]).ravel(),
                                     pattern.indices, pattern.indptr), shape=pattern.shape)
            self.data.append(full.data.astype(float))
        self.delay, self.delay_on = f.delay or 0.0, f.delay_on

    def __call__(self, s):
        import scipy.sparse as sp
        Lp, Lv, B, I, T = self.data
        e = np.exp(-s * self.delay)
        relative = Lp + s * Lv
        if self.delay_on == 'relative':
            data = s * s * I + s ** 3 * T + s * B + e * relative
        else:
            data = s * s * I + s ** 3 * T + e * (s * B + relative)
        return sp.csc_array((data, self.indices, self.indptr), shape=self.shape)


def _sparse_logdet_phase(formation):
    """``phase(z)`` of :func:`winding_number` for ``det M(z)`` from sparse LU factors."""
    import scipy.sparse.linalg as spla

    stiffness = _Stiffness(formation)

    def phase(z):
        out = np.empty(z.shape, dtype=complex)
        ok = np.ones(z.shape, dtype=bool)
        for i, s in enumerate(z):
            try:
                lu = spla.splu(stiffness(s), permc_spec='COLAMD')
            except RuntimeError:
                ok[i] = False
                out[i] = 1.0
                continue
            pivots = lu.U.diagonal()
            if np.any(pivots == 0):
                ok[i] = False
                out[i] = 1.0
                continue
            angle = float(np.sum(np.angle(pivots)))
            angle += math.pi * (_parity(lu.perm_r) + _parity(lu.perm_c))
            out[i] = np.exp(1j * angle)
        return out, ok
    return phase


def _rayleigh_newton(formation, s, x, steps=NEWTON_STEPS):
    """Two-sided Rayleigh-functional iteration on ``M(s) x = 0`` (sparse LU per step):
    ``x <- M(s)^-1 M'(s) x``, ``y <- M(s)^-H M'(s)^H y``, ``s <- s - y^H M x / y^H M' x``.
    Returns ``(s, relative residual)``."""
    import scipy.sparse.linalg as spla
    y = x.copy()
    stiffness = _Stiffness(formation)

    def derivative(z):
        d = 1e-7 * max(abs(z), 1e-3)
        return (stiffness(z + d) - stiffness(z - d)) / (2 * d)
    for _ in range(steps):
        M = stiffness(s)
        try:
            lu = spla.splu(M, permc_spec='COLAMD')
        except RuntimeError:
            break           # singular to working precision: s is a root
        dM = derivative(s)
        x_new = lu.solve(dM @ x)
        y_new = lu.solve(np.ascontiguousarray(dM.conj().T @ y), trans='H')
        if not (np.all(np.isfinite(x_new)) and np.all(np.isfinite(y_new))):
            break
        x, y = x_new / np.linalg.norm(x_new), y_new / np.linalg.norm(y_new)
        denominator = np.vdot(y, dM @ x)
        if denominator == 0:
            break
        step = np.vdot(y, M @ x) / denominator
        s = s - step
        if abs(step) <= 1e-15 * abs(s):
            break
    M = stiffness(s)
    scale = float(abs(M).sum(axis=1).max()) + 1e-300
    residual = float(np.linalg.norm(M @ x) / scale)
    return complex(s), residual


def _projection_basis(formation, count):
    """Orthonormal eigenvectors of ``L_p`` (or of ``L_p + L_v``) at both ends of its spectrum."""
    import scipy.sparse.linalg as spla
    L = formation.laplacian
    if formation.velocity_laplacian is not None:
        L = L + formation.velocity_laplacian
    N = formation.N
    count = min(count, (N - 2) // 2)
    vectors = []
    for which in ('SM', 'LM'):
        try:
            if which == 'SM':
                _, v = spla.eigs(sp_csc(L), k=count, sigma=0.0, which='LM')
            else:
                _, v = spla.eigs(sp_csc(L), k=count, which='LM')
        except Exception:       # ARPACK: no convergence, or too small
            continue
        vectors.append(v)
    V = np.hstack(vectors + [np.ones((N, 1))])
    q, r = np.linalg.qr(np.hstack([V.real, V.imag]))
    diagonal = np.abs(np.diag(r))
    return q[:, diagonal > 1e-10 * diagonal.max()]


def sp_csc(matrix):
    import scipy.sparse as sp
    return sp.csc_array(matrix)


def sparse_delay_roots(formation):
    """``(roots, certified)`` of a delay formation beyond the dense size: candidates from the
    delay equation projected on eigenvectors of ``L_p`` (both ends of its spectrum),
    collocated densely; each refined on the full ``M(s)`` by the two-sided Rayleigh
    functional (sparse LU); certified by the argument principle on ``det M(s)`` (sparse LU
    factors) around the rectangle of :func:`root_bound`."""
    f = formation
    V = _projection_basis(f, PROJECTION_VECTORS)
    m = V.shape[1]
    Lp = V.T @ (f.laplacian @ V)
    Lv = V.T @ (f.velocity_laplacian @ V) if f.velocity_laplacian is not None \
        else np.zeros((m, m))
    B = V.T @ (np.asarray(f.damping)[:, None] * V)
    tau = f.lag_times
    inverse_lag = None if tau is None else np.linalg.inv(V.T @ (np.asarray(tau)[:, None] * V))
    A0, A1 = matrix_delay_blocks(Lp, Lv, B, inverse_lag, f.delay_on)
    values, vectors = np.linalg.eig(collocation_matrix(A0, A1, f.delay, COLLOCATION_POINTS))
    order = np.argsort(-values.real)[:max(8, m)]
    refined = []
    for j in order:
        if values[j].imag < -1e-12 * abs(values[j]):
            continue
        x = V @ vectors[:m, j]
        if not np.linalg.norm(x) > 0:
            continue
        s, residual = _rayleigh_newton(f, complex(values[j]), x / np.linalg.norm(x))
        if residual <= 1e-9:
            refined.append(s)
            if abs(s.imag) > 1e-12 * abs(s):
                refined.append(np.conj(s))
    s = distinct_roots(np.array(refined, dtype=complex))
    if not s.size:
        return s, False
    x0 = _cut(s)
    known = int(np.sum(s.real > x0))

    def norm2(matrix):
        if matrix is None:
            return 0.0
        a = abs(matrix)
        return float(np.sqrt(a.sum(axis=0).max() * a.sum(axis=1).max()))
    tau_max = float(np.max(tau)) if tau is not None else 0.0
    R = root_bound(x0, tau_max, float(np.max(f.damping)), norm2(f.velocity_laplacian),
                   norm2(f.laplacian), f.delay, f.delay_on)
    certified = False
    if np.isfinite(R):
        count = winding_number(_sparse_logdet_phase(f), x0, max(R, abs(x0)) + 1.0,
                               start=256, max_points=2 ** 13)
        certified = count == known
    return s[s.real > x0], certified
