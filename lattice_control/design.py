"""Gain design beyond the asymptotic result: optimized mistuning for finite eps and H-infinity.

The paper's Theorem 2 (eq. optimal-mistuned-gains) gives the gains that maximize the
stability margin under ``|k_(i,j) - k0| <= eps`` only in the limit ``eps -> 0``,
``n_d -> infinity``.  This module optimizes the gains numerically for any ``eps``, for the
margin, for the H-infinity norm of ``G_we`` (disturbance to position error) or for a trade-off
of the two, starting from the paper's design, with analytic sensitivities and a
bound-constrained optimizer from scipy; also the position gains (and damping) of the
follow-up models with relative velocity feedback and actuator lags (``velocity=``,
``lag=``; :func:`design_gains`' notes).

Functions
---------
:func:`design_gains`
    Optimize per-edge gains (``parametrization="edge"``) or per-axis profiles
    (``"profile"``: ``forward[d]``, ``backward[d]`` functions of ``i_d`` alone, as in the
    paper's PDE), optionally the damping within bounds; returns a :class:`GainDesign`.
(:func:`lattice_control.transfer_gains` resamples a design onto another lattice.)

Eigenvalue crossings and the optimizer
--------------------------------------
The margin ``min_k (-Re s_k)`` is a max-min and is not differentiable where the least stable
mode changes.  ``method="slsqp"`` uses the epigraph form: maximize ``t`` subject to
``-Re s_k(z) >= t`` for the ``k_rightmost`` rightmost eigenvalues (order statistics, so the
extra constraints are implied by the first and only inform the linearization near a
crossing, as in Overton's treatment of spectral abscissa problems), and ``gamma_k(z) <= t``
for the H-infinity norm: the peak of :func:`lattice_control.hinfnorm` and ``sigma_max(G(j
w))`` at ``n_peaks - 1`` other frequencies (the latest peaks, then ``w = 0`` and octaves
around the peak), lower bounds of the norm that keep the linearization informed where the
peak jumps from one resonance to another.  ``method="lbfgsb"`` minimizes
the same objective with the min (max) replaced by a soft-min (soft-max) of relative
temperature ``smoothing`` (the norm alone through its logarithm, which keeps its gradient
when the norm falls by orders of magnitude); it scales to many variables, SLSQP's dense subproblem does not.
The variables are the gains scaled to the box, ``k = k0 + eps z``, ``|z| <= 1``.

Regimes and limits
------------------
Everything here is exact numerics of the state-space model; nothing is asymptotic.

*Theorem 2's design is the exact optimum of the margin for every eps* when the references are
the face ``x1+`` alone (Assumption 2) and the damping is fixed and uniform, per-edge gains
and any ``N``, ``D`` included (a Collatz-Wielandt argument, confirmed by the optimizer from
random starts): let ``phi > 0`` be the Perron vector of the mistuned 1-D operator, eigenvalue
``mu_1``; ``phi`` decreases toward the reference (row by row, ``k^f (phi_a - phi_{a+1}) =
mu phi_a + k^b (phi_{a-1} - phi_a) > 0``).  For ``x = phi(i_1)``, constant along the other
axes, and *any* gains in the box, ``(L x)_i / x_i = (k_(i,i^{1+}) (phi_a - phi_{a+1}) +
k_(i,i^{1-}) (phi_a - phi_{a-1})) / phi_a <= mu_1``, so ``lambda_min(L) <= max_i (L x)_i / x_i
<= mu_1`` (``L`` is an M-matrix), and ``b/2 - sqrt(b^2/4 - lambda)`` is non-decreasing.  The
gains along ``x2..xD`` do not matter at the optimum (``x`` stays an eigenvector for all of
them), so the optimizer leaves them where they start.  Finite-``eps`` gains beyond the
paper come from other reference sets (e.g. ``references="all"``), from the damping
(``damping_bounds``) and from the H-infinity objective: when ``eps > b0 sqrt(k0) / 2`` the
paper's design has a resonant peak that grows exponentially with ``n1`` (arXiv 1409.4605;
:func:`lattice_control.formulas.hinf_growth_rate`), and the H-infinity design lowers it at little or no cost in
margin.

The H-infinity objective is :func:`lattice_control.hinfnorm`'s norm (structured where it
applies, sparse otherwise), with its gradient from the singular vectors at the peak
(:mod:`lattice_control._sensitivity`).  With Assumption 2's references the axes other than
x1 are ungrounded, the norm's gradient along them vanishes and a profile design keeps them
symmetric: every evaluation is then ``hinfnorm``'s structured case, with Kronecker
singular vectors and no N-sized problem (``N = 10^4`` designs in minutes); per-edge designs
evaluate the sparse search, one sparse LU per frequency.  Formations of up to 200 vehicles
are scanned at 48 frequencies (on top of their modes) at the first evaluation; the later
ones start from the previous design's peak and are certified by ``hinfnorm``'s Hamiltonian
level-set test (:func:`lattice_control._sensitivity.warm_peak`), and the final design is
checked with ``hinfnorm``'s default search, which reports a missed peak.

Examples
--------
Theorem 2's design is recovered from symmetric gains on a 1-D platoon:

>>> import numpy as np
>>> import lattice_control as lc
>>> import lattice_control.design as lcd
>>> design = lcd.design_gains(lc.Lattice(12), k0=0.01, b0=0.5, eps=0.002, start='symmetric')
>>> forward, backward = design.gains.axis_profile(0)
>>> bool(np.allclose(forward[:-1] - backward[:-1], 0.004, atol=1e-9))
True
>>> bool(np.isclose(design.margin, design.paper_margin, rtol=1e-9))
True
"""

import math
import numbers
import warnings

import numpy as np
from scipy.optimize import minimize

from . import _dynamics, _gain_arrays, _limits, _sensitivity
from ._formation import velocity_gain
from ._gaindesign import _OBJECTIVES, GainDesign
from ._threads import small_dense_loop
from ._validation import check_choice, check_eps, check_keywords, check_positive_scalar
from .exceptions import MethodNotApplicableError
from .formation import Formation
from .gains import Gains, mistuned_gains, symmetric_gains
from .lattice import Lattice
from .stability import stability_margin
from .sysnorm import hinfnorm

# Documented, imported and pickled from this public module (defined in its core).
GainDesign.__module__ = __name__

__all__ = ['GainDesign', 'design_gains']

_PARAMETRIZATIONS = ('edge', 'profile')
_METHODS = ('auto', 'slsqp', 'lbfgsb')
_STARTS = ('paper', 'symmetric', 'random')


# -- validation ------------------------------------------------------------------------------
def _as_lattice(lattice):
    if isinstance(lattice, Lattice):
        result = lattice
    elif isinstance(lattice, (numbers.Integral, tuple, list)) and not isinstance(lattice, bool):
        result = Lattice(lattice)
    else:
        raise TypeError(f"lattice must be a lattice_control.Lattice or a shape, got "
                        f"{type(lattice).__name__}")
    if result.N == result.num_nodes:
        raise ValueError(f"the lattice {result!r} has no reference vehicles: no gains make it "
                         "asymptotically stable, there is nothing to design")
    return result


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {name}={value!r}")
    return int(value)


def _check_damping_bounds(bounds, b0):
    if bounds is None:
        return None
    try:
        low, high = (float(v) for v in bounds)
    except (TypeError, ValueError):
        raise TypeError(f"damping_bounds must be a pair (low, high) of numbers, got "
                        f"{bounds!r}") from None
    if not (np.isfinite(low) and np.isfinite(high) and 0 < low < high):
        raise ValueError(f"damping_bounds must satisfy 0 < low < high, got {bounds!r}")
    if not low <= b0 <= high:
        raise ValueError(f"damping_bounds={bounds!r} must contain b0={b0!r}, where the "
                         "paper's design (and the optimization) starts")
    return low, high


def _model_options(lattice, b0, velocity, bv0, lag, delay, damping_bounds):
    """The :class:`Formation` keywords of the model whose position gains are designed."""
    velocity = check_choice('velocity', velocity, _dynamics.VELOCITY_KINDS)
    if delay is not None and delay != 0:
        raise MethodNotApplicableError(
            f"design_gains does not design delayed formations (delay={delay!r}): their "
            "margin is the rightmost root of quasi-polynomials, with no smooth eigenvector "
            "sensitivity here; design without the delay, then check the design with "
            "lc.stability_margin and lc.delay_margin of the delayed Formation")
    bv = velocity_gain(velocity, b0, bv0)
    if velocity == 'relative' and damping_bounds is not None:
        raise ValueError("damping_bounds bounds the absolute damping b_i, and "
                         "velocity='relative' has none (b0 is the relative velocity gain); "
                         "use velocity='mixed' to design a damping beside relative feedback")
    velocity_gains = None if velocity == 'absolute' else symmetric_gains(lattice, bv, bv)
    return {'velocity': velocity, 'velocity_gains': velocity_gains, 'lag': lag}


class _Objective:
    """The objective ``Phi(margin, hinf)`` to minimize, with its normalization."""

    def __init__(self, spec):
        self.spec = spec
        self.weights = None
        self.function = None
        if isinstance(spec, str):
            self.kind = check_choice('objective', spec, _OBJECTIVES)
            self.uses = {spec}
        elif isinstance(spec, dict):
            unknown = set(spec) - set(_OBJECTIVES)
            if unknown:
                raise ValueError(f"objective weights must be keyed by 'margin' and/or 'hinf', "
                                 f"got unknown key(s) {sorted(map(str, unknown))}")
            weights = {}
            for key, value in spec.items():
                if isinstance(value, bool) or not isinstance(value, numbers.Real) \
                        or not np.isfinite(value) or value < 0:
                    raise ValueError(f"objective weight {key!r} must be a finite number >= 0, "
                                     f"got {value!r}")
                weights[key] = float(value)
            if not any(weights.values()):
                raise ValueError(f"objective weights must include a positive one, got {spec!r}")
            self.kind = 'weighted'
            self.weights = {key: weights.get(key, 0.0) for key in _OBJECTIVES}
            self.uses = {key for key, value in self.weights.items() if value > 0}
        elif callable(spec):
            self.kind = 'callable'
            self.function = spec
            self.uses = set(_OBJECTIVES)
        else:
            raise TypeError("objective must be 'margin', 'hinf', a dict of weights "
                            "{'margin': w1, 'hinf': w2} or a callable f(margin, hinf), got "
                            f"{type(spec).__name__}")

    def describe(self):
        if self.kind == 'weighted':
            return ' + '.join(f"{w:g}*{'-log S' if k == 'margin' else 'log hinf'}"
                              for k, w in self.weights.items() if w > 0)
        if self.kind == 'callable':
            return getattr(self.function, '__name__', 'callable')
        return self.kind

    def value(self, margin, hinf, reference):
        """The objective in its own units (margin, norm, or the combination)."""
        if self.kind == 'margin':
            return margin
        if self.kind == 'hinf':
            return hinf
        if self.kind == 'weighted':
            total = 0.0
            if self.weights['margin'] > 0:
                total -= self.weights['margin'] * math.log(margin / reference[0])
            if self.weights['hinf'] > 0:
                total += self.weights['hinf'] * math.log(hinf / reference[1])
            return total
        return float(self.function(margin, hinf))

    def normalized(self, t_margin, t_hinf, reference, scale):
        """``(value, d/dt_margin, d/dt_hinf)`` of the scaled objective to minimize.

        ``t_margin = margin / margin_ref`` and ``t_hinf = hinf / hinf_ref``.
        """
        if self.kind == 'margin':
            return -t_margin, -1.0, 0.0
        if self.kind == 'hinf':
            return t_hinf, 0.0, 1.0
        if self.kind == 'weighted':
            wm, wh = self.weights['margin'], self.weights['hinf']
            value = 0.0
            if wm > 0:
                value -= wm * math.log(t_margin)
            if wh > 0:
                value += wh * math.log(t_hinf)
            return value, (-wm / t_margin if wm > 0 else 0.0), (wh / t_hinf if wh > 0 else 0.0)
        f = self.function

        def g(tm, th):
            return float(f(tm * reference[0], th * reference[1])) / scale

        # The user's combination is cheap and scalar: central differences in its two
        # arguments; the expensive parts (the sensitivities of margin and norm) are analytic.
        hm, hh = 1e-6 * max(abs(t_margin), 1e-3), 1e-6 * max(abs(t_hinf), 1e-3)
        return (g(t_margin, t_hinf),
                (g(t_margin + hm, t_hinf) - g(t_margin - hm, t_hinf)) / (2 * hm),
                (g(t_margin, t_hinf + hh) - g(t_margin, t_hinf - hh)) / (2 * hh))

    def improvement(self, value, paper):
        if self.kind == 'margin':
            return value / paper - 1.0
        if self.kind == 'hinf':
            return 1.0 - value / paper
        return paper - value


# -- parametrizations ------------------------------------------------------------------------
class _Parametrization:
    """Map between the scaled variables ``z`` in ``[-1, 1]^n`` and :class:`Gains`.

    ``k = k0 + eps z`` for every used gain; ``b = centre + half_width z`` for the damping when
    it is optimized.  Unused entries (no edge, or a reference vehicle's own gains) are filled
    with the nearest used value, so that the arrays are samples of smooth profiles and
    interpolate cleanly (:func:`~lattice_control.transfer_gains`).
    """

    def __init__(self, lattice, kind, k0, b0, eps, damping_bounds, axis):
        self.lattice, self.kind = lattice, kind
        self.k0, self.b0, self.eps = k0, b0, eps
        self.damping_bounds, self.axis = damping_bounds, axis
        D = lattice.ndim
        forward, backward, vehicle = _gain_arrays.edge_masks(lattice)
        if kind == 'profile':
            def reduce(mask, d):
                other = tuple(e for e in range(D) if e != d)
                return mask.any(axis=other) if other else mask
            self.gain_masks = [reduce(m, d) for d, m in enumerate(forward)] + \
                [reduce(m, d) for d, m in enumerate(backward)]
            self.gain_shapes = [tuple(n if e == d else 1 for e in range(D))
                                for d, n in enumerate(lattice.shape)] * 2
            self.damping_mask = reduce(vehicle, axis) if damping_bounds else None
            self.damping_shape = tuple(n if e == axis else 1
                                       for e, n in enumerate(lattice.shape))
        else:
            self.gain_masks = forward + backward
            self.gain_shapes = [lattice.shape] * (2 * D)
            self.damping_mask = vehicle if damping_bounds else None
            self.damping_shape = lattice.shape
        self.fill = [_gain_arrays.nearest_fill_index(m) for m in self.gain_masks]
        self.sizes = [int(m.sum()) for m in self.gain_masks]
        if self.damping_mask is not None:
            self.damping_fill = _gain_arrays.nearest_fill_index(self.damping_mask)
            self.sizes.append(int(self.damping_mask.sum()))
        self.n = int(sum(self.sizes))
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)]).astype(int)

    @property
    def optimizes_damping(self):
        return self.damping_mask is not None

    def _blocks(self, z):
        return [z[self.offsets[i]:self.offsets[i + 1]] for i in range(len(self.sizes))]

    def _expand(self, values, mask, fill, shape, default):
        if not mask.any():      # no such edge from any vehicle: the value is never used
            return np.full(shape, default)
        full = np.zeros(mask.size)
        full[np.flatnonzero(mask.ravel())] = values
        return full[fill].reshape(shape)

    def to_gains(self, z, description='designed'):
        z = np.clip(np.asarray(z, dtype=float), -1.0, 1.0)
        blocks = self._blocks(z)
        D = self.lattice.ndim
        arrays = [self._expand(self.k0 + self.eps * blocks[i], self.gain_masks[i],
                               self.fill[i], self.gain_shapes[i], self.k0)
                  for i in range(2 * D)]
        if self.optimizes_damping:
            low, high = self.damping_bounds
            centre, half = (low + high) / 2, (high - low) / 2
            damping = self._expand(centre + half * blocks[-1], self.damping_mask,
                                   self.damping_fill, self.damping_shape, self.b0)
        else:
            damping = self.b0
        return Gains(self.lattice, arrays[:D], arrays[D:], damping, description=description,
                     parameters={'kind': 'designed', 'k0': self.k0, 'b0': self.b0,
                                 'eps': self.eps, 'parametrization': self.kind})

    def from_gains(self, gains):
        """The variables of `gains` (its used entries), checked against the box."""
        D = self.lattice.ndim
        sources = list(gains.forward) + list(gains.backward)
        parts = []
        for i in range(2 * D):
            values = self._sample(sources[i], i % D, self.gain_masks[i])
            parts.append((values - self.k0) / self.eps)
        if self.optimizes_damping:
            low, high = self.damping_bounds
            values = self._sample(gains.damping, self.axis, self.damping_mask)
            parts.append((values - (low + high) / 2) / ((high - low) / 2))
        z = np.concatenate(parts) if parts else np.zeros(0)
        if z.size and np.max(np.abs(z)) > 1 + 1e-9:
            raise ValueError(
                "start gains lie outside the box |k - k0| <= eps (or the damping bounds); "
                f"largest |k - k0| / eps = {np.max(np.abs(z)):.6g}")
        return np.clip(z, -1.0, 1.0)

    def _sample(self, array, axis, mask):
        if self.kind == 'profile':
            D = self.lattice.ndim
            other = tuple(e for e in range(D) if e != axis)
            full = np.broadcast_to(array, self.lattice.shape)
            if other:
                low = full.min(axis=other)
                high = full.max(axis=other)
                if not np.allclose(low, high, rtol=0, atol=1e-12 * self.k0):
                    raise ValueError("start gains must depend on x_d alone along each axis d "
                                     "for parametrization='profile'")
                line = low
            else:
                line = full
            return line[mask]
        return np.broadcast_to(array, self.lattice.shape)[mask]

    def reduce(self, gradient):
        """d/dz of a quantity from its :class:`_Gradient`."""
        D = self.lattice.ndim
        arrays = list(gradient.forward) + list(gradient.backward)
        parts = []
        for i in range(2 * D):
            values = arrays[i]
            if self.kind == 'profile' and not gradient.profile:
                # A profile value is shared by every node with that i_d: sum over the rest.
                other = tuple(e for e in range(D) if e != i % D)
                values = values.sum(axis=other) if other else values
            parts.append(self.eps * values[self.gain_masks[i]])
        if self.optimizes_damping:
            low, high = self.damping_bounds
            damping = gradient.damping
            if damping is None:
                raise ValueError("this solver gives no damping sensitivities")
            if self.kind == 'profile':
                other = tuple(e for e in range(D) if e != self.axis)
                damping = damping.sum(axis=other) if other else damping
            parts.append((high - low) / 2 * damping[self.damping_mask])
        return np.concatenate(parts) if parts else np.zeros(0)


# -- the evaluator ---------------------------------------------------------------------------
class _Evaluator:
    """Pieces of the margin and of the H-infinity norm at ``z``, cached."""

    def __init__(self, param, uses, k_rightmost, n_peaks, solver, model=None):
        self.param, self.uses = param, uses
        self.model = model or {}
        self.k_rightmost, self.n_peaks = k_rightmost, n_peaks
        self.previous = []     # the latest peak frequencies, most recent first
        self.scan_points = None
        self.cache = {}
        self.solver = solver
        formation = Formation(param.lattice, param.to_gains(np.zeros(param.n)), **self.model)
        self.margin_solver = _sensitivity.margin_solver(formation, solver, param.optimizes_damping,
                                            param.kind == 'profile')
        if self.margin_solver == 'structured':
            self.k_rightmost = 1   # the Perron mode alone: exact and smooth
        if formation.N <= _limits.DESIGN_SCAN_VEHICLES:
            # hinfnorm scans small systems at 400 frequencies; an optimizer evaluating
            # hundreds of designs takes a coarser scan (plus the modes and the previous
            # peaks), and the final design is checked at hinfnorm's default.
            self.scan_points = _sensitivity.SCAN_POINTS
        self.count = 0

    def __call__(self, z):
        key = np.asarray(z, dtype=float).tobytes()
        if key not in self.cache:
            if len(self.cache) > 64:
                self.cache.clear()
            self.cache[key] = self._evaluate(np.asarray(z, dtype=float))
        return self.cache[key]

    def _evaluate(self, z):
        self.count += 1
        param = self.param
        formation = Formation(param.lattice, param.to_gains(z), **self.model)
        out = {}
        damping = param.optimizes_damping
        if 'margin' in self.uses:
            if self.margin_solver == 'structured':
                pieces = [_sensitivity.structured_margin_piece(formation)]
            elif self.margin_solver == 'dense':
                pieces = _sensitivity.dense_margin_pieces(formation, self.k_rightmost, damping)
            else:
                pieces = _sensitivity.sparse_margin_pieces(formation, self.k_rightmost, damping)
            out['margin'] = ([p.value for p in pieces],
                             [param.reduce(p.gradient) for p in pieces])
        if 'hinf' in self.uses:
            def norm():
                return hinfnorm(formation, tol=1e-12, scan_points=self.scan_points)
            pieces = _sensitivity.hinf_pieces(formation, norm, self.n_peaks, damping,
                                              profile=param.kind == 'profile',
                                              previous=self.previous)
            peak = pieces[0].frequency
            self.previous = [peak] + [w for w in self.previous if not math.isclose(
                w, peak, rel_tol=1e-8)][:self.n_peaks]
            out['hinf'] = ([p.value for p in pieces],
                           [param.reduce(p.gradient) for p in pieces])
        return out


# -- public results --------------------------------------------------------------------------
# -- public functions ------------------------------------------------------------------------
# Every step solves dense eigen/SVD problems of at most a few hundred vehicles (or sparse
# ones): many small LAPACK calls, which extra BLAS threads only slow down.
@small_dense_loop
def design_gains(lattice, k0, b0, eps, objective='margin', *, parametrization='edge',
                 damping_bounds=None, axis=0, start='paper', k_rightmost=4, n_peaks=3,
                 method='auto', solver='auto', maxiter=200, tol=1e-9, smoothing=1e-3,
                 rng=None, velocity='absolute', bv0=None, lag=None, delay=None, **kwargs):
    """Optimize the gains of a lattice formation within ``|k_(i,j) - k0| <= eps``.

    Starting from the paper's design (Theorem 2, :func:`~lattice_control.mistuned_gains`),
    maximize the stability margin, minimize the H-infinity norm of ``G_we``, or optimize a
    trade-off, with analytic sensitivities (module docstring) and scipy's SLSQP or L-BFGS-B.

    Parameters
    ----------
    lattice : Lattice or shape
        The information graph; a shape gets the paper's Assumption 2 references (``"x1+"``).
    k0, b0 : float
        Nominal proportional and damping gains.
    eps : float
        Half-width of the box: every used gain satisfies ``|k - k0| <= eps``, ``0 < eps < k0``.
    objective : str, dict or callable, optional
        ``'margin'`` (maximize the stability margin ``S``), ``'hinf'`` (minimize
        ``gamma = ||G_we||_inf``, every vehicle disturbed, position errors out), a dict of
        nonnegative weights ``{'margin': w_m, 'hinf': w_h}`` to minimize the scale-free
        ``-w_m log(S / S_paper) + w_h log(gamma / gamma_paper)`` (relative changes trade
        against each other; the H-infinity norm of asymmetric platoons varies over orders of
        magnitude), or a callable ``f(margin, hinf) -> float`` to minimize, which must be
        non-increasing in the margin and non-decreasing in the norm (then the epigraph
        reformulation is exact); its two partial derivatives are taken by central
        differences, the rest is analytic.
    parametrization : {'edge', 'profile'}, optional
        ``'edge'``: one variable per directed edge from a vehicle.  ``'profile'``:
        ``forward[d]``, ``backward[d]`` depend on ``i_d`` alone (the paper's PDE profiles
        ``k_d^f(x_d)``, ``k_d^b(x_d)``), a design that transfers across sizes
        (:func:`~lattice_control.transfer_gains`).
    damping_bounds : (float, float), optional
        Also optimize the damping ``b_i`` within ``[low, high]`` (which must contain ``b0``):
        per vehicle for ``'edge'``, as a profile along `axis` for ``'profile'``.  Default:
        ``b_i = b0`` fixed.
    axis : int, optional
        The mistuned axis of the paper's design (0 is the paper's ``x1``).
    start : {'paper', 'symmetric', 'random'} or Gains, optional
        The initial point: the paper's design (default), symmetric gains ``k0``, uniformly
        random gains in the box (drawn with `rng`), or given gains (inside the box).
    k_rightmost : int, optional
        Number of rightmost eigenvalues kept in the margin's epigraph (or soft-min); the
        structured solver uses the (simple, isolated) Perron mode alone.
    n_peaks : int, optional
        Number of frequencies at which ``sigma_max(G(j w))`` is kept for the H-infinity
        norm: its peak and ``n_peaks - 1`` others (module docstring).
    method : {'auto', 'slsqp', 'lbfgsb'}, optional
        ``'auto'``: SLSQP up to 1200 variables, else L-BFGS-B with the soft-min/max.
    solver : {'auto', 'structured', 'dense', 'sparse'}, optional
        How the eigenvalues are computed (module docstring).
    maxiter : int, optional
        Iteration limit of the optimizer.
    tol : float, optional
        Convergence tolerance on the scaled objective (SLSQP's ``ftol``, L-BFGS-B's
        ``ftol`` and ``gtol``).
    smoothing : float, optional
        Relative temperature of the soft-min/max used by L-BFGS-B (the soft-max of the
        norm smooths its logarithm: relative to the norm itself).
    rng : None, int or numpy.random.Generator, optional
        For ``start='random'``.
    velocity : {'absolute', 'relative', 'mixed'}, optional
        The velocity feedback of the model, as in
        :func:`~lattice_control.lattice_formation`: the paper's absolute damping (default),
        relative velocity feedback with gains ``b_(i,j) = b0`` on every edge (``b0`` is then
        the relative gain, and there is no absolute damping to bound), or both, with
        relative gains ``bv0``.  The velocity gains stay symmetric; the position gains
        (and with `damping_bounds` the absolute damping) are designed.
    bv0 : float, optional
        The relative velocity gain of ``velocity='mixed'`` (required there).
    lag : float or array_like, optional
        Actuator time constants ``tau`` (:class:`~lattice_control.Formation`), fixed.
    delay : None, optional
        Refused: a delayed margin is the rightmost root of quasi-polynomials (design
        without the delay, then check with :func:`~lattice_control.delay_margin`).

    Returns
    -------
    GainDesign
        The best design evaluated (never worse than the start), with the objective, the
        paper's value, the improvement and the history.

    Raises
    ------
    ValueError
        For values outside their ranges, unknown options, a start outside the box,
        ``solver='dense'`` beyond its limit, or ``solver='structured'`` for a model other
        than the paper's.
    lattice_control.MethodNotApplicableError
        For a `delay` (a ``ValueError``).
    TypeError
        For arguments of the wrong type and unknown keywords.

    Notes
    -----
    The margin of a uniformly damped formation cannot exceed ``b0 / 2`` (the two roots of
    each pair sum to ``-b0``); designs that reach the underdamped regime all tie there.

    For the follow-up models (`velocity`, `lag`) the margin's gradient comes from the left
    and right eigenvectors of the rightmost eigenvalues of the state matrix ``A`` of
    :mod:`lattice_control._dynamics` (dense ``eig`` up to 300 vehicles, shift-invert at 0
    beyond: the slow modes), ``ds = y^H dA x / y^H x``; the H-infinity norm is
    :func:`~lattice_control.hinfnorm`'s for that model, its gradient ``-gamma^2 Re(v^H
    N^{-1} dM u)`` from the peak's singular vectors of ``G = M(j w)^{-1} N``, ``N =
    diag(tau j w + 1)``.  The structured solver is the paper's model's only.

    Examples
    --------
    Per-edge design at ``eps = 0.5 k0`` on a 5 x 4 lattice; the result is checked with the
    dense eigenvalues of ``A``:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> import lattice_control.design as lcd
    >>> design = lcd.design_gains((6, 4), k0=0.01, b0=0.5, eps=0.005)
    >>> bool(design.margin >= design.paper_margin)
    True
    >>> A = design.formation.state_matrix().toarray()
    >>> bool(np.isclose(design.margin, -np.linalg.eigvals(A).real.max(), rtol=1e-9))
    True

    A profile design never needs an N-sized eigenproblem and transfers to larger lattices;
    with Assumption 2 it reproduces Theorem 2's design for any eps:

    >>> small = lcd.design_gains((6, 4), 0.01, 0.5, 0.005, parametrization='profile',
    ...                          start='symmetric')
    >>> bool(abs(small.improvement) < 1e-9)
    True
    >>> big = lc.transfer_gains(small.gains, lc.Lattice((101, 100)))
    >>> big.axis_profile(0)[0][:3].round(6).tolist()
    [0.015, 0.015, 0.015]

    Relative and absolute velocity feedback with an actuator lag, from symmetric gains,
    checked with the dense eigenvalues of its ``A`` (states ``[p; v; a]``):

    >>> lagged = lcd.design_gains((6, 4), 0.01, 0.5, 0.005, start='symmetric',
    ...                           velocity='mixed', bv0=0.3, lag=0.5)
    >>> A = lagged.formation.state_matrix().toarray()
    >>> A.shape
    (60, 60)
    >>> bool(np.isclose(lagged.margin, -np.linalg.eigvals(A).real.max(), rtol=1e-9))
    True
    """
    check_keywords(kwargs)
    lattice = _as_lattice(lattice)
    k0 = check_positive_scalar('k0', k0)
    b0 = check_positive_scalar('b0', b0)
    eps = check_eps(k0, eps, positive=True)
    goal = _Objective(objective)
    parametrization = check_choice('parametrization', parametrization, _PARAMETRIZATIONS)
    method = check_choice('method', method, _METHODS)
    solver = check_choice('solver', solver, _sensitivity.SOLVERS)
    bounds = _check_damping_bounds(damping_bounds, b0)
    model = _model_options(lattice, b0, velocity, bv0, lag, delay, bounds)
    if isinstance(axis, bool) or not isinstance(axis, numbers.Integral) \
            or not 0 <= axis < lattice.ndim:
        raise ValueError(f"axis must be an integer in 0..{lattice.ndim - 1}, got "
                         f"axis={axis!r}")
    k_rightmost = _check_int('k_rightmost', k_rightmost, 1)
    n_peaks = _check_int('n_peaks', n_peaks, 1)
    maxiter = _check_int('maxiter', maxiter, 0)
    tol = check_positive_scalar('tol', tol)
    smoothing = check_positive_scalar('smoothing', smoothing)

    paper = mistuned_gains(lattice, k0, b0, eps, axis=axis)
    param = _Parametrization(lattice, parametrization, k0, b0, eps, bounds, int(axis))
    if param.n == 0:
        raise ValueError(f"the lattice {lattice!r} has no edge from a vehicle: there are no "
                         "gains to design")
    z_paper = param.from_gains(paper)
    if isinstance(start, Gains):
        if start.lattice != lattice:
            raise ValueError(f"start gains were made for {start.lattice!r}, not {lattice!r}")
        z0 = param.from_gains(start)
    else:
        start = check_choice('start', start, _STARTS)
        if start == 'paper':
            z0 = z_paper.copy()
        elif start == 'symmetric':
            z0 = param.from_gains(Gains(lattice, k0, k0, b0))
        else:
            z0 = np.random.default_rng(rng).uniform(-1.0, 1.0, param.n)
    evaluate = _Evaluator(param, goal.uses, k_rightmost, n_peaks, solver, model)

    # References (the paper's design) normalize the objective to O(1).
    ref = evaluate(z_paper)
    reference = (min(ref['margin'][0]) if 'margin' in ref else 1.0,
                 max(ref['hinf'][0]) if 'hinf' in ref else 1.0)
    if reference[0] <= 0 or not math.isfinite(reference[1]):
        raise ValueError("the paper's design is not asymptotically stable here"
                         + _dynamics.model_text(Formation(lattice, paper, **model)))
    scale = 1.0
    if goal.kind == 'callable':
        scale = max(abs(goal.value(*reference, reference)), 1e-300)

    def true_value(z):
        out = evaluate(z)
        margin = min(out['margin'][0]) if 'margin' in out else reference[0]
        hinf = max(out['hinf'][0]) if 'hinf' in out else reference[1]
        return goal.value(margin, hinf, reference)

    sign = -1.0 if goal.kind == 'margin' else 1.0   # compare objectives as "smaller is better"
    best = {'z': z0.copy(), 'value': true_value(z0)}

    def remember(z):
        value = true_value(z)
        if sign * value < sign * best['value']:
            best['z'], best['value'] = np.array(z, dtype=float), value
        return value

    history = [best['value']]
    n = param.n
    use_m, use_h = 'margin' in goal.uses, 'hinf' in goal.uses
    if method == 'auto':
        method = 'slsqp' if n <= _limits.SLSQP_MAX_VARIABLES else 'lbfgsb'

    with warnings.catch_warnings():
        warnings.filterwarnings('ignore', message='Values in x were outside bounds',
                                category=RuntimeWarning)
        if method == 'slsqp':
            result = _run_slsqp(evaluate, goal, z0, n, use_m, use_h, reference, scale,
                                maxiter, tol, remember, history)
            remember(np.clip(result.x[:n], -1, 1))
            nit, message = int(result.nit), f"SLSQP: {result.message}"
            # SLSQP's subproblem fails where the linearization breaks down (a margin at
            # critical damping has an infinite slope); go on smoothed from the best point.
            if result.status not in (0, 9) and nit < maxiter:
                method = 'slsqp+lbfgsb'
                result = _run_lbfgsb(evaluate, goal, best['z'], n, use_m, use_h, reference,
                                     scale, maxiter - nit, tol, smoothing, remember, history)
                nit += int(result.nit)
                message += f"; then L-BFGS-B: {result.message}"
        else:
            result = _run_lbfgsb(evaluate, goal, z0, n, use_m, use_h, reference, scale,
                                 maxiter, tol, smoothing, remember, history)
            nit, message = int(result.nit), f"L-BFGS-B: {result.message}"
    remember(np.clip(result.x[:n], -1, 1))
    # The optimizers leave rounding-level offsets (1e-14) on variables that sit at a bound or
    # were never moved; snapping them keeps exact structure (symmetric axes, separability)
    # for the structured analyses, and is kept only if it costs nothing.
    snapped = best['z'].copy()
    snapped[np.abs(snapped) < 1e-8] = 0.0
    edge = np.abs(snapped) > 1 - 1e-8
    snapped[edge] = np.sign(snapped[edge])
    if not np.array_equal(snapped, best['z']):
        value = true_value(snapped)
        if sign * value <= sign * best['value'] + 1e-12 * abs(best['value']):
            best['z'], best['value'] = snapped, value
    gains = param.to_gains(best['z'], description=f"designed({goal.describe()}, "
                                                  f"{parametrization}, eps={eps:g})")
    formation = Formation(lattice, gains, **model)
    paper_formation = Formation(lattice, paper, **model)
    margin = stability_margin(formation).margin
    paper_margin = stability_margin(paper_formation).margin
    internal = min(evaluate(best['z'])['margin'][0]) if use_m else None
    if internal is not None and not np.isclose(internal, margin, rtol=1e-6, atol=0):
        warnings.warn(
            f"the {evaluate.margin_solver} solver's margin {internal:.10g} differs from "
            f"stability_margin's {margin:.10g}: a mode it did not track is the least stable; "
            "rerun with solver='dense'", UserWarning, stacklevel=2)
    hinf = paper_hinf = None
    solver = evaluate.margin_solver
    if use_h:
        final = hinfnorm(formation)
        hinf = final.gain
        if not use_m:
            solver = final.method
        paper_hinf = hinfnorm(paper_formation).gain
        internal = max(evaluate(best['z'])['hinf'][0])
        if hinf > internal * (1 + 1e-6):
            warnings.warn(
                f"the optimization's H-infinity search found {internal:.10g} but hinfnorm "
                f"finds {hinf:.10g}: the optimization missed a peak", UserWarning,
                stacklevel=2)
    value = goal.value(margin if use_m else reference[0], hinf if use_h else reference[1],
                       (paper_margin, paper_hinf))
    paper_value = goal.value(paper_margin, paper_hinf, (paper_margin, paper_hinf))
    return GainDesign(
        gains=gains, objective=goal.describe(), value=float(value),
        paper_value=float(paper_value), improvement=float(goal.improvement(value, paper_value)),
        margin=float(margin), paper_margin=float(paper_margin),
        hinf=None if hinf is None else float(hinf),
        paper_hinf=None if paper_hinf is None else float(paper_hinf),
        history=np.array(history), parametrization=parametrization, method=method,
        solver=solver, nit=nit,
        nfev=int(evaluate.count), success=bool(result.success), message=message,
        paper_gains=paper, model=model)


def _run_slsqp(evaluate, goal, z0, n, use_m, use_h, reference, scale, maxiter, tol,
               remember, history):
    """Epigraph form: minimize Phi(t_m, t_h) s.t. m_k(z)/S_ref >= t_m, h_k(z)/g_ref <= t_h."""
    out0 = evaluate(z0)
    t0 = []
    if use_m:
        t0.append(min(out0['margin'][0]) / reference[0])
    if use_h:
        t0.append(max(out0['hinf'][0]) / reference[1])
    x0 = np.concatenate([z0, t0])
    nt = len(t0)

    def split(x):
        tm = x[n] if use_m else 1.0
        th = x[n + (1 if use_m else 0)] if use_h else 1.0
        return np.clip(x[:n], -1, 1), tm, th

    def fun(x):
        _, tm, th = split(x)
        return goal.normalized(tm, th, reference, scale)[0]

    def jac(x):
        _, tm, th = split(x)
        _, dm, dh = goal.normalized(tm, th, reference, scale)
        g = np.zeros(n + nt)
        if use_m:
            g[n] = dm
        if use_h:
            g[n + (1 if use_m else 0)] = dh
        return g

    def cons(x):
        z, tm, th = split(x)
        out = evaluate(z)
        parts = []
        if use_m:
            parts.append(np.asarray(out['margin'][0]) / reference[0] - tm)
        if use_h:
            parts.append(th - np.asarray(out['hinf'][0]) / reference[1])
        return np.concatenate(parts)

    def cons_jac(x):
        z, _, _ = split(x)
        out = evaluate(z)
        rows = []
        if use_m:
            for g in out['margin'][1]:
                row = np.zeros(n + nt)
                row[:n] = g / reference[0]
                row[n] = -1.0
                rows.append(row)
        if use_h:
            for g in out['hinf'][1]:
                row = np.zeros(n + nt)
                row[:n] = -g / reference[1]
                row[n + (1 if use_m else 0)] = 1.0
                rows.append(row)
        return np.array(rows)

    bounds = [(-1.0, 1.0)] * n + [(1e-12, None)] * nt
    return minimize(fun, x0, jac=jac, method='SLSQP', bounds=bounds,
                    constraints=[{'type': 'ineq', 'fun': cons, 'jac': cons_jac}],
                    callback=lambda x: history.append(remember(np.clip(x[:n], -1, 1))),
                    options={'maxiter': maxiter, 'ftol': tol})


def _soft(values, gradients, temperature, sign, relative=False):
    """Soft-min (sign=-1) or soft-max (+1) of `values` and its gradient.

    ``relative=True`` (positive values) smooths ``log(values)``, so that the temperature is
    relative to the values themselves: a norm that falls by orders of magnitude below its
    reference keeps a soft-max that follows it (an absolute temperature would flatten it).
    """
    values = np.asarray(values, dtype=float)
    smoothed = np.log(values) if relative else values
    extreme = smoothed.max() if sign > 0 else smoothed.min()
    weights = np.exp(sign * (smoothed - extreme) / temperature)
    total = weights.sum()
    value = extreme + sign * temperature * math.log(total)
    weights /= total
    if relative:
        value = math.exp(value)
        return value, value * sum(w * g / v for w, g, v in zip(weights, gradients, values))
    return value, sum(w * g for w, g in zip(weights, gradients))


def _run_lbfgsb(evaluate, goal, z0, n, use_m, use_h, reference, scale, maxiter, tol,
                smoothing, remember, history):
    def fun(z):
        out = evaluate(z)
        tm, th = 1.0, 1.0
        gm = gh = np.zeros(n)
        if use_m:
            tm, gm = _soft(np.asarray(out['margin'][0]) / reference[0],
                           [g / reference[0] for g in out['margin'][1]], smoothing, -1)
        if use_h:
            th, gh = _soft(np.asarray(out['hinf'][0]) / reference[1],
                           [g / reference[1] for g in out['hinf'][1]], smoothing, +1,
                           relative=True)
        if goal.kind == 'hinf':
            # The norm can fall by tens of orders of magnitude below the paper's (large
            # lattices): its logarithm has the same minimizer and a gradient that does not
            # vanish with the norm (L-BFGS-B's gtol is absolute).
            return math.log(th), gh / th
        value, dm, dh = goal.normalized(max(tm, 1e-12), max(th, 1e-12), reference, scale)
        return value, dm * gm + dh * gh

    return minimize(fun, z0, jac=True, method='L-BFGS-B', bounds=[(-1.0, 1.0)] * n,
                    callback=lambda z: history.append(remember(z)),
                    options={'maxiter': maxiter, 'ftol': tol, 'gtol': tol})


