"""Stability margins of formations at any scale (the paper's Definition 1).

The *stability margin* of a formation is ``S = -Re(s_1)``, where ``s_1`` is the least stable
(rightmost) eigenvalue of the closed-loop matrix ``A = [[0, I], [-L, -diag(b)]]``
(Definition 1 says ``|Re(s_1)|``; the two agree for every stable system, and here an
unstable one gets a negative margin).  It is the decay rate of the slowest mode.

.. note::
   This is **not** :func:`control.stability_margins`, which returns the gain and phase
   margins of a loop transfer function (how much gain or phase a feedback loop tolerates
   before it goes unstable).  The formation is already closed-loop; its stability margin is
   a property of the eigenvalues of ``A`` alone, independent of inputs and outputs.

Functions
---------
:func:`stability_margin`
    The margin, the least stable eigenvalue, the method used and optionally the mode shape,
    as a :class:`StabilityMargin`.
:func:`least_stable_eigenvalues`
    The ``k`` rightmost closed-loop eigenvalues.

Both accept a :class:`~lattice_control.Formation`, a ``StateSpace`` built by
lattice_control (the formation behind it is used: ``A`` of such a system is ``spatial_dim``
copies of the formation's ``A``, whatever inputs and outputs were chosen, so the margin and
the eigenvalues are those of one copy), or any other continuous-time python-control
``StateSpace`` (dense ``eig`` of ``sys.A``).

Methods
-------
``"structured"`` (alias ``"exact"``, its former name)
    For separable formations (:attr:`Formation.is_separable`) with uniform damping ``b0``:
    ``L`` is a Kronecker sum of 1-D tridiagonal operators, its eigenvalues are the sums
    ``lambda = mu_1 + ... + mu_D`` of 1-D eigenvalues, and each closed-loop pair solves
    ``s^2 + b0 s + lambda = 0`` (eq. s-quad).  ``Re s+`` decreases with ``lambda`` (the proof
    of Theorem 1), so the least stable eigenvalue comes from
    ``lambda_min = sum_d mu_min(L_d)``; each ``mu_min`` is computed to a few ulps relative
    (:mod:`lattice_control._spectral`) and the root without cancellation, giving
    machine-precision margins for any ``N`` (``10^9`` in milliseconds).  The ``k`` rightmost
    eigenvalues come from the ``k`` smallest sums of the 1-D spectra.
``"sparse"``
    Shift-invert Arnoldi/Lanczos (ARPACK) on sparse matrices, for any formation with up to
    about ``10^6`` vehicles.  With uniform damping and gains that a diagonal similarity
    makes symmetric (every gain pattern whose ratios ``k_ij / k_ji`` multiply to 1 around
    each cycle: symmetric, mistuned, Dirichlet-mistuned and all separable gains, on any
    reference set), the smallest eigenvalues of the symmetrised ``L`` are found by
    shift-invert Lanczos and mapped through the quadratic; an inertia count (Sylvester's law
    on an ``L D L^T`` factorisation) certifies that no eigenvalue was missed when ``k > 1``.
    With uniform damping and any other gains (drawn per directed edge, say) the margin
    comes from the Perron root ``lambda_1`` of ``L`` (one sparse LU of ``L``, shift-invert
    Arnoldi for its right and left vectors) and is certified by the field of values of a
    diagonal similarity of ``L``: a few half planes, each bounded by one sparse product,
    keep every other eigenvalue of ``L`` right of the parabola whose eigenvalues ``s`` have
    ``Re s = -(1 - 1e-10) S`` (:mod:`lattice_control._eigensearch` has the derivation).
    Otherwise (non-uniform damping, or that certificate failing) the quadratic
    eigenvalue problem is solved through ``A`` by shift-invert Arnoldi, each shift costing
    one sparse LU of the N x N ``sigma^2 I + sigma B + L``.  For the margin of a
    symmetrisable formation whose rightmost eigenvalue is real and right of ``-b_min/2``
    (the overdamped, large-N regime), one shift suffices (a Collatz-Wielandt bound right of
    that eigenvalue, or the origin): its eigenvector's
    one sign (Perron-Frobenius for the Z-matrix ``s^2 I + s B + T``, which grows with
    ``s``) certifies that no real eigenvalue lies further right, and the enclosure below
    rules out non-real ones.  Otherwise shifts follow along the strip of the enclosure that
    could still hold an eigenvalue right of the ones found, until the discs in which each
    shift's eigenvalues are complete cover it.  This finds the rightmost eigenvalues also
    when they are not the ones nearest the origin (lightly damped oscillatory modes).  If
    the strip cannot be covered within the shift budget (likely for large, lightly damped
    formations with non-uniform damping, whose modes fill the strip), or ARPACK does not
    converge after retries, :class:`MarginNoConvergence` is raised with the eigenvalues
    found so far; unconverged values are never returned.  Below 1000 states a failed search
    falls back to dense ``eig`` of ``A``, refined as follows.

    The values returned by the quadratic path are then made exact and complete.  Each
    leading one is refined by two-sided Rayleigh quotient iteration on
    ``(s^2 I + s B + T) u = 0``, which takes the root of the scalar quadratic
    ``w^H (s^2 I + s B + T) u = 0`` without cancellation, so that a huge damping or a tiny
    eigenvalue of ``L`` costs no relative accuracy (dense ``eig`` of ``A`` is only accurate
    to ``eps ||A||``).  Numerically equal values are one eigenvalue unless their eigenvectors
    are independent.  Finally the eigenvalues right of a cut ``Re s = c`` just left of the
    ``k``-th are counted: by Sylvester's inertia of ``c^2 I + c B + T`` where only real
    eigenvalues can lie there (symmetrisable gains, ``c > -b_min/2``), else by the argument
    principle, the winding of ``det(s^2 I + s B + L)`` (from sparse LU factors) around a
    rectangle that holds the enclosure's part right of ``c``, divided by the eigenvalues
    known (found ones, and below 1000 states all of dense ``eig``: they only flatten the
    argument).  A count that shows more eigenvalues than were found raises
    :class:`MarginNoConvergence`; a count that cannot be completed within its budget of
    factorisations, or within 20 times the time of the first Arnoldi run, leaves the
    result with ``certified=False`` and a ``UserWarning`` that states the lower bound on
    the margin that was proved.
``"dense"``
    ``numpy.linalg.eig`` of ``A``: any ``StateSpace``, or a formation with
    ``2 N <= DENSE_MAX_STATES``.  Its error is about ``eps ||A||`` times each eigenvalue's
    condition number; where that is more than ``1e-6`` of ``|Re s|`` (a tiny margin next to
    a large damping or gain, or an ill-conditioned mistuned mode) a ``UserWarning`` says the
    margin has lost its relative accuracy.
``"auto"`` (default)
    ``"structured"`` where it applies, else ``"dense"`` for ``2 N <= 400`` when dense ``eig`` is
    estimated accurate to ``1e-10`` of ``|Re s|``, else ``"sparse"``; always ``"dense"`` for
    a foreign ``StateSpace``.  The sparse methods, too, warn where their first-order error
    estimate is more than ``1e-8`` of ``|Re s|``.

Directed formations (zero edge gains: predecessor following, ``eps = k0``) are typically not
diagonalizable: a predecessor-following axis is one Jordan block, whose eigenvalue dense
``eig`` scatters by about ``eps^(1/n)``.  The structured method splits each axis at its
one-directional edges (the spectrum of a triangular block is its diagonal: exact); the sparse
and dense methods split ``A`` by the strongly connected components of the graph of positive
gains (:mod:`lattice_control._directed`) and solve each block by the closed-form roots (one
vehicle), dense ``eig`` where its estimated error is below ``tol`` (``1e-6`` for
``method='dense'``, which refuses above it) or the sparse search.  ``mode_shape=True``
refuses them.

The follow-up models
--------------------
Relative or mixed velocity feedback, actuator lag and delays (:mod:`lattice_control._dynamics`;
:attr:`Formation.is_classic` False) have the characteristic equation ``det M(s) = 0``, and the
margin is ``-Re`` of its rightmost root (:mod:`lattice_control._modelroots`):

* ``"structured"``, where the modes decouple (:func:`lattice_control._dynamics.modal_model`:
  a separable lattice, uniform damping and lag, ``L_v = beta L_p + c I``; directed axes too):
  the rightmost root of ``chi(s, lambda)`` maximised over the Kronecker spectrum
  (:func:`lattice_control._modal.spectrum_maximum`), each root Newton-polished on ``chi``
  (relatively accurate, checked against mpmath).  ``k > 1`` rightmost roots come from every
  mode up to ``ENUMERATE_MAX`` modes (2e6), beyond from the contour described next for the
  delays (which applies without delay too).  With a delay
  the roots of each mode are the eigenvalues of a Chebyshev collocation of its delay
  equation, refined by Newton; they are certified over **every** mode of the spectrum (the
  sampled ones and all others) by one argument-principle contour: ``chi`` is affine in
  ``lambda``, so the number of roots of mode ``lambda`` right of a cut is the winding number
  of one curve about the point ``lambda`` (:func:`lattice_control._modelroots.spectrum_delay_roots`),
  which gives the intervals of ``lambda`` with a root right of the cut; the eigenvalues in
  them are enumerated and their roots counted.  The ``k`` rightmost roots over all modes
  come from the same intervals (``certified=False`` and a warning, and ``k`` at most the
  rightmost mode's cluster, where the contour fails).  ``mode_shape`` is exact (and given)
  only without delay where the rightmost mode is that of ``lambda_min``.
* ``"dense"``: ``eig`` of the state matrix (``[p; v]`` or ``[p; v; a]``) with the error
  estimate of the dense method above, up to ``DENSE_MAX_STATES``; with a delay, the same three
  steps on the N-vehicle delay equation and ``det M(s)``, up to ``DELAY_DENSE_MAX_VEHICLES``
  vehicles (``k`` at most the rightmost cluster, no ``mode_shape``).
* ``"sparse"`` (no delay, any size a sparse LU of ``P(s)`` allows): shift-invert Arnoldi on
  the matrix polynomial ``P(s) = s^3 T + s^2 I + s D + K`` (``K = L_p``, ``D = L_v +
  diag(b)``, ``T = diag(tau)``) through sparse LUs of ``P(sigma)``, each value polished by
  the Rayleigh quotient of ``P``, and certified by the numerical range
  (:class:`lattice_control._eigensearch._PencilSolver`): for a unit null vector ``x`` of
  ``P(s)``, ``x^* P(s) x`` is a real quadratic or cubic in ``s - c`` whose coefficients are
  the quadratic forms of ``P(c)``, ``P'(c)``, ...; when these matrices pass the Hurwitz
  conditions (each a positive definiteness proved by an ``L D L^T`` inertia), every
  eigenvalue has ``Re s < c``.  Symmetric (or simultaneously symmetrisable) gains: a cut just
  right of a real rightmost eigenvalue passes, so overdamped formations (the large-N regime
  with absolute damping) are certified, and ``k > 1`` by an inertia count; a non-real
  rightmost eigenvalue is certified only to the bound ``lambda_min(D) / 2``, which is then
  reported with ``certified=False`` and a warning; gains without a symmetrising similarity
  (velocity gains mistuned unlike the position gains) get the value with ``certified=False``
  and a warning.  Directed lattices are refused.  With a delay (only when asked for:
  ``"auto"`` stops at the dense size): candidates from the delay equation projected on
  eigenvectors of ``L_p`` at both ends of its spectrum, collocated densely, each refined on
  the full ``M(s)`` by the two-sided Rayleigh functional (sparse LU), and the argument
  principle on ``det M(s)`` (sparse LU factors) around the rectangle that holds every root
  right of the cut; where the count fails (its sampling budget grows with the roots near
  the contour), ``certified=False`` and a warning.  Tried up to about 100 vehicles (minutes
  there); ``k`` at most the rightmost cluster.
* ``"auto"`` picks ``"structured"``, else ``"dense"`` within its sizes, else ``"sparse"``
  without delay, else refuses with what to use.

The delay margin (the largest delay that keeps the formation stable) is
:func:`lattice_control.delay_margin`.

The spectral enclosure used by the sparse method: an eigenvalue ``s`` with position vector
``x`` (``x^* x = 1``) satisfies ``s^2 + beta s + ell = 0`` with ``beta = x^* B x`` in
``[b_min, b_max]`` and ``ell = x^* T x``.  For symmetric ``T`` every non-real ``s`` has
``Re s = -beta / 2 in [-b_max/2, -b_min/2]`` and ``|s|^2 = ell <= ||T||_inf``, and every real
``s`` is negative; for a non-symmetric ``L``, ``Re s <= -b_min/2 + kappa / (2 |Im s|)`` with
``kappa`` a bound on the skew-symmetric part, and ``|s|`` is bounded through ``||L||``.

Orderings and conventions
-------------------------
Eigenvalues are listed rightmost first: by real part, descending; real parts equal to within
``1e-12`` of the moduli of neighbouring eigenvalues count as ties (the rule of
:mod:`lattice_control._separable`; with uniform damping every underdamped mode has
``Re s = -b0/2`` exactly) and are ordered by ``|Im s|`` ascending, then the member with
``Im s > 0`` first.  Eigenvalues are counted with multiplicity as eigenvalues of ``A``, and
**both members of a complex-conjugate pair are included** (upper one first), in every
method, so that ``least_stable_eigenvalues(sys, 2 * N)`` is the whole spectrum of ``A`` in
that order; a ``k`` that falls between the two members of a pair returns only the upper one.

Mode shapes
-----------
``mode_shape`` is the position part ``x`` of the least stable eigenvector of ``A``
(``A [x; s x] = s [x; s x]``), over the vehicles, placed into an array shaped like the
lattice (``lattice.shape``; for an :class:`~lattice_control.InformationGraph`, one entry per
node) with **0 at the reference nodes** (their position error is zero by definition: the
Dirichlet condition).  It is complex, normalised to unit 2-norm over the vehicles, with its
largest entry real and positive (so it is real up to rounding when the eigenvector is real,
as it is for every uniform-damping formation).  For a foreign ``StateSpace`` it is the whole
eigenvector of ``sys.A``, normalised the same way.

Examples
--------
The margin of the paper's Example (symmetric gains, Assumption 2), against dense ``eig``:

>>> import numpy as np
>>> import lattice_control as lc
>>> f = lc.lattice_formation((6, 5), k0=0.01, b0=0.5)
>>> result = lc.stability_margin(f)
>>> result.method
'structured'
>>> dense = np.linalg.eigvals(f.state_matrix().toarray())
>>> bool(np.isclose(result.margin, -dense.real.max(), rtol=1e-12))
True

Relative velocity feedback with an actuator lag, structured against dense ``eig`` of the
``[p; v; a]`` state matrix:

>>> g = lc.lattice_formation((6, 5), k0=1.0, b0=0.5, velocity='relative', lag=0.1)
>>> structured = lc.stability_margin(g)
>>> structured.method
'structured'
>>> dense = np.linalg.eigvals(g.state_matrix().toarray())
>>> bool(np.isclose(structured.margin, -dense.real.max(), rtol=1e-10))
True
"""

import math
import numbers
import warnings

import numpy as np
import scipy.linalg as la
import scipy.sparse.linalg as spla  # noqa: F401 (the sparse path's ARPACK, by this name)
from scipy.sparse.csgraph import connected_components

from . import _directed, _dynamics, _limits, _modelroots, _separable, _spectral
from ._resolve import resolve
from ._eigensearch import _PencilSolver, _SparseSolver, _distinct, _format_complex, _from_log  # noqa: F401
from ._results import ScalarResult
from ._validation import check_keywords, check_method, check_tol
from .exceptions import MarginNoConvergence, MethodNotApplicableError

__all__ = ['StabilityMargin', 'stability_margin',
           'least_stable_eigenvalues', 'MODE_SHAPE_MAX_NODES']

# MODE_SHAPE_MAX_NODES, the largest lattice (nodes) for which mode_shape=True builds the
# lattice-shaped array with the structured method, and the dense cut-offs are read from
# _limits (the one place of every size limit).
__getattr__ = _limits.forward(__name__, {'MODE_SHAPE_MAX_NODES': 'MODE_SHAPE_MAX_NODES'})

_METHODS = ('auto', 'structured', 'sparse', 'dense')
# Estimated relative error of dense eig above which "auto" uses the sparse method, and
# above which method='dense' warns (the first-order estimate is an upper bound, often 10x
# above the error); the sparse methods warn above _SPARSE_WARN_RTOL.
_AUTO_DENSE_RTOL = 1e-10
_DENSE_WARN_RTOL = 1e-6
# Shift budget of the sparse quadratic path (passed to the eigen-search).
_MAX_SHIFTS = 128


class StabilityMargin(ScalarResult):
    """Result of :func:`stability_margin`: the margin as a ``float``, with how it was found.

    A frozen ``float`` subclass, so ``margin > 0``, ``2 * margin``, ``f"{margin:.3g}"`` and
    ``np.log(margin)`` work on the number while the attributes stay on the result.

    Attributes
    ----------
    margin : float
        ``-Re`` of the least stable closed-loop eigenvalue (the paper's Definition 1; 0 for an
        ungrounded formation, negative for an unstable system).  Also ``value`` and
        ``float(result)``.
    eigenvalue : complex
        The least stable eigenvalue (the first of :func:`least_stable_eigenvalues`).
    method : str
        ``'structured'``, ``'sparse'`` or ``'dense'``.
    mode_shape : ndarray of complex or None
        The eigenvector's position part on the lattice (see the module docstring), when
        asked for.
    certified : bool
        False when the sparse method could not prove that no eigenvalue lies further right
        (a ``UserWarning`` then gives the lower bound on the margin that was proved); the
        exact and dense methods compute every eigenvalue and are always certified.

    Examples
    --------
    >>> import numpy as np, lattice_control as lc
    >>> m = lc.stability_margin(lc.lattice_formation(10, k0=0.01, b0=0.5))
    >>> dense = -np.linalg.eigvals(lc.formation_ss(10, k0=0.01, b0=0.5).A).real.max()
    >>> bool(m > 0), bool(np.isclose(2 * m, 2 * dense, rtol=1e-10)), f"{m:.3g}" == f"{dense:.3g}"
    (True, True, True)
    """

    __slots__ = _fields = ('eigenvalue', 'method', 'mode_shape', 'certified')

    def __new__(cls, margin, eigenvalue, method, mode_shape=None, certified=True):
        return super().__new__(cls, margin, eigenvalue=complex(eigenvalue), method=method,
                               mode_shape=mode_shape, certified=bool(certified))

    @property
    def margin(self):
        """The margin as a plain ``float``."""
        return float(self)

    def __reduce__(self):
        return (type(self), (float(self), self.eigenvalue, self.method, self.mode_shape,
                             self.certified))

    def __repr__(self):
        shape = '' if self.mode_shape is None else \
            f", mode_shape=<{' x '.join(map(str, self.mode_shape.shape))} array>"
        certified = '' if self.certified else ', certified=False'
        return (f"StabilityMargin(margin={self.margin:.6g}, eigenvalue="
                f"{_format_complex(self.eigenvalue)}, method={self.method!r}{shape}"
                f"{certified})")


# -- argument handling -----------------------------------------------------------------------
def _check_k(k):
    if isinstance(k, (bool, np.bool_)) or not isinstance(k, numbers.Integral):
        raise TypeError(f"k must be a positive integer, got {k!r}")
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be a positive integer, got k={k}")
    return k


def _handled(formation):
    """Every model: the new ones are computed by _model_compute or refused there."""
    return True


def _target(sys):
    """The resolved model of `sys` (a formation, or the dense A of a foreign StateSpace)."""
    model = resolve(sys, models=_handled, analysis='stability_margin')
    if not model.continuous:
        raise ValueError(f"the stability margin (Definition 1) is defined for "
                         f"continuous-time systems; got a discrete-time system "
                         f"with dt={model.dt!r}")
    if model.foreign:
        model.states = model.sys.A.shape[0]
    else:
        model.states = (2 if model.formation.lag is None else 3) * model.N
    return model


def _is_new_model(target):
    return target.formation is not None and not target.formation.is_classic


def _choose_model(target, method, requested):
    """The method for a formation of the follow-up models (see :func:`_model_compute`)."""
    f = target.formation
    modal = _dynamics.modal_model(f)
    delay = f.delay is not None
    small_delay = f.N <= _limits.DELAY_DENSE_MAX_VEHICLES
    if method == 'auto':
        if modal is not None:
            return 'structured'
        if delay and small_delay:
            return 'dense'
        if not delay and target.states <= _limits.DENSE_MAX_STATES:
            return 'dense'
        if not delay and not f.is_directed:
            return 'sparse'
    elif method == 'structured':
        if modal is not None:
            return method
        raise MethodNotApplicableError(
            f"method={requested!r} needs modes that decouple (a separable lattice, uniform "
            "damping and lag, velocity gains proportional to the position gains); got "
            f"{f!r}; use method='dense'")
    elif method == 'sparse':
        if f.is_directed:
            raise MethodNotApplicableError(
                "method='sparse' of the follow-up models needs positive gains on every "
                "edge (a one-directional lattice is not diagonalizable); got "
                f"{f!r}; use method='structured' (separable lattices) or 'dense'")
        return method
    elif method == 'dense':
        if delay and small_delay:
            return method
        if not delay and target.states <= _limits.DENSE_MAX_STATES:
            return method
    if delay:
        raise MethodNotApplicableError(
            f"the margin of a delay formation whose modes do not decouple is computed densely "
            f"up to DELAY_DENSE_MAX_VEHICLES={_limits.DELAY_DENSE_MAX_VEHICLES} vehicles; got "
            f"N={f.N} ({f!r}); use a separable lattice with uniform gains, method='sparse' "
            "(a projected collocation refined on M(s), slow and often uncertified), or "
            "formation_to_ss(formation, pade_order=...) for a Pade approximation")
    raise MethodNotApplicableError(
        f"method={requested!r}: the margin of this model needs dense eig of its "
        f"{target.states} x {target.states} A, more than DENSE_MAX_STATES="
        f"{_limits.DENSE_MAX_STATES} states, or modes that decouple; got {f!r}")


def _model_compute(target, method, k, want_vector, tol, rng=None):
    """``(values, vector, method, certified)`` for the follow-up models (module docstring)."""
    f = target.formation
    if method == 'structured':
        model = _dynamics.modal_model(f)
        values, lam, certified = _modelroots.structured_rightmost(f, model, k)
        vector = None
        if want_vector:
            operators = f.axis_operators()
            if model.has_delay or lam != _separable.least_eigenvalue(operators):
                raise ValueError(
                    "mode_shape=True: the least stable mode of this model is not that of "
                    "lambda_min(L_p) (or has a delay), whose shape is not computed exactly "
                    "here; use method='dense' on a small formation without delay")
            vector = _exact_mode(f, operators)
    elif f.delay is not None:
        if want_vector:
            raise ValueError("mode_shape=True is not available for a delay formation")
        if method == 'sparse':
            values, certified = _modelroots.sparse_delay_roots(f)
        else:
            values, certified = _modelroots.dense_delay_roots(f)
        values = _separable.sort_rightmost(values)
        if k > values.size:
            raise ValueError(
                f"k={k}: with a delay the rightmost roots are computed for the rightmost "
                f"cluster only, {values.size} here; ask for k <= {values.size}")
        values, vector = values[:k], None
    elif method == 'sparse':
        solver = _PencilSolver(f, rng, tol=tol)
        values, vector = solver.solve(k, want_vector)
        if vector is not None:
            vector = _on_lattice(f, vector)
        for message in (solver.uncertified, solver.inaccurate):
            if message is not None:
                warnings.warn(message, UserWarning, stacklevel=3)
        return values, vector, method, solver.uncertified is None
    else:
        values, vector = _dense(target, k, want_vector)
        error = _dense_relative_error(target, values)
        if error > min(tol, _DENSE_WARN_RTOL):
            warnings.warn(
                f"dense eig of A is accurate to about eps ||A|| times the eigenvalue's "
                f"condition number; here that is {error:.2g} of |Re s| for the rightmost "
                "eigenvalues, so the margin has lost its relative accuracy",
                UserWarning, stacklevel=3)
        certified = True
    if not certified:
        warnings.warn(
            "the argument-principle count could not confirm that no characteristic root of "
            "the delay equation lies right of the one found (over every mode of the "
            f"spectrum, collocation with up to {_modelroots.COLLOCATION_MAX} points); the "
            "margin is an upper bound", UserWarning, stacklevel=3)
    return values, vector, method, certified


def _structured_applies(model):
    f = model.formation
    return f is not None and f.is_separable and f.uniform_damping is not None


def _choose(model, method, requested):
    """The method that runs: `method` (canonical) checked against `model`, or auto's pick."""
    if method == 'auto':
        if model.foreign:
            return 'dense'
        if _structured_applies(model):
            return 'structured'
        return 'dense' if model.states <= _limits.MARGIN_AUTO_DENSE_STATES else 'sparse'
    if model.foreign and method != 'dense':
        raise ValueError(f"method={requested!r} needs a Formation or a StateSpace built by "
                         "lattice_control (its structure is unknown for other systems); "
                         "use method='dense' or 'auto'")
    if method == 'structured' and not _structured_applies(model):
        raise ValueError(
            f"method={requested!r} needs a separable formation (reference faces, and gains "
            "along each axis that depend only on that axis' coordinate) with uniform "
            f"damping; got {model.formation!r} (is_separable="
            f"{model.formation.is_separable}, uniform_damping="
            f"{model.formation.uniform_damping}); use method='sparse' or 'dense'")
    if method == 'dense' and not model.foreign \
            and model.states > _limits.DENSE_MAX_STATES:
        raise ValueError(
            f"method='dense' would build a dense {model.states} x {model.states} A "
            f"(N={model.formation.N} vehicles), more than DENSE_MAX_STATES="
            f"{_limits.DENSE_MAX_STATES} states; use method='sparse' (or 'structured' for "
            "separable formations with uniform damping)")
    return method


def _warn_ungrounded(stacklevel=3):
    warnings.warn(
        "the formation is not grounded (some vehicles are connected to no reference "
        "vehicle): L has a zero eigenvalue, the closed loop is not asymptotically stable, "
        "and its stability margin is 0", UserWarning, stacklevel=stacklevel)


# -- public functions -----------------------------------------------------------------------
def stability_margin(sys, method='auto', *, tol=1e-10, rng=None, mode_shape=False,
                     **kwargs):
    """Stability margin of a formation: ``-Re`` of its least stable closed-loop eigenvalue.

    The paper's Definition 1 (``S = |Re s_1|``, the decay rate of the slowest mode).  Not to
    be confused with :func:`control.stability_margins`, which gives gain and phase margins
    of a loop transfer function; this margin depends on the closed-loop ``A`` only.

    Parameters
    ----------
    sys : Formation or control.StateSpace
        A formation; a ``StateSpace`` built by lattice_control (its formation is analysed,
        whatever its inputs, outputs and ``spatial_dim``); or any continuous-time
        ``StateSpace`` (dense method).
    method : {'auto', 'structured', 'sparse', 'dense'}, optional
        See the module docstring.  ``'auto'`` picks ``'structured'`` where it applies
        (separable gains, uniform damping), else ``'dense'`` for small formations where
        dense ``eig`` is relatively accurate, and ``'sparse'`` otherwise; ``result.method``
        says which.  ``'exact'`` (the former name) is an alias of ``'structured'``.
        Positional for compatibility; keyword use is preferred.
    tol : float, optional
        Relative accuracy requested of the margin, in ``(0, 1)`` (default ``1e-10``).
        ``'auto'`` replaces a dense result whose estimated relative error exceeds `tol` by
        the sparse one; the sparse method certifies its result to `tol`.  The structured
        method is accurate to a few ulps whatever `tol`.
    rng : None, int or numpy.random.Generator, optional
        Start vectors of the sparse method's Krylov runs (``np.random.default_rng(rng)``);
        None is a fixed seed, so that repeated calls run the same search.
    mode_shape : bool, optional
        Also return the least stable mode's position part on the lattice (see the module
        docstring).  With the structured method the lattice must have at most
        :data:`MODE_SHAPE_MAX_NODES` nodes.

    Returns
    -------
    StabilityMargin
        ``margin``, ``eigenvalue``, ``method`` and ``mode_shape`` (None unless asked for).

    Raises
    ------
    ValueError
        For an unknown `method`, one that does not apply to `sys`, or a `tol` outside
        ``(0, 1)``.
    TypeError
        For a `sys` that is neither a Formation nor a StateSpace, or unknown keywords
        (python-control's ``unrecognized keyword(s)``).
    MarginNoConvergence
        When the sparse method cannot certify its result (see the module docstring).

    Warns
    -----
    UserWarning
        For an ungrounded formation (no reference vehicle reaches some vehicles): its
        margin is 0 and its least stable eigenvalue 0.  When the margin's estimated
        relative error is large (it may then have the wrong sign), and when the sparse
        method could not certify by a count that no eigenvalue was missed.

    Notes
    -----
    With symmetric gains and Assumption 2 the exact value is
    ``S = b0/2 - sqrt(b0^2/4 - lambda_min)`` with ``lambda_min = 4 k0 sin^2(pi / (2 (2 n1 -
    1)))`` (the Lemma, eq. least_eigenvalue_discrete1 at ``eps = 0``), while Theorem 1's
    ``pi^2 k0 / (4 b0 (n1 - 1)^2)`` is its ``n1 -> infinity`` asymptote.

    Examples
    --------
    The structured method against the Lemma's closed form and dense ``eig`` for a 6 x 5
    lattice:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> k0, b0, n1 = 0.01, 0.5, 6
    >>> f = lc.lattice_formation((n1, 5), k0=k0, b0=b0)
    >>> result = lc.stability_margin(f)
    >>> lam = 4 * k0 * np.sin(np.pi / (2 * (2 * n1 - 1)))**2
    >>> bool(np.isclose(result.margin, b0 / 2 - np.sqrt(b0**2 / 4 - lam), rtol=1e-12))
    True
    >>> dense = lc.stability_margin(f, method='dense')
    >>> bool(np.isclose(result.margin, dense.margin, rtol=1e-10))
    True

    A billion vehicles take milliseconds; the margin is Theorem 1's to within ``1/(n1-1)``:

    >>> big = lc.lattice_formation((31624, 31623), k0=k0, b0=b0)
    >>> big.N
    1000014129
    >>> S = lc.stability_margin(big).margin
    >>> theorem1 = np.pi**2 * k0 / (4 * b0 * 31623**2)
    >>> bool(abs(S / theorem1 - 1) < 1 / 31623)
    True

    A StateSpace built by the package is analysed through its formation:

    >>> sys = lc.formation_ss((6, 5), k0=k0, b0=b0, spatial_dim=2)
    >>> bool(lc.stability_margin(sys).margin == result.margin)
    True
    """
    check_keywords(kwargs)
    requested = method
    method = check_method(method, _METHODS)
    tol = check_tol(tol)
    target = _target(sys)
    new_model = _is_new_model(target)
    method = (_choose_model if new_model else _choose)(target, method, requested)
    if target.formation is not None and not target.formation.is_grounded:
        _warn_ungrounded()
        shape = _null_mode(target.formation) if mode_shape else None
        return StabilityMargin(0.0, 0j, method, shape)
    if new_model:
        values, vector, method, certified = _model_compute(target, method, 1,
                                                           bool(mode_shape), tol, rng)
    else:
        values, vector, method, certified = _compute(target, method, 1, bool(mode_shape),
                                                     auto=requested == 'auto', rng=rng,
                                                     tol=tol)
    s = complex(values[0])
    return StabilityMargin(float(-s.real), s, method, vector, certified)


def least_stable_eigenvalues(sys, k, method='auto', *, tol=1e-10, rng=None, **kwargs):
    """The `k` rightmost closed-loop eigenvalues, least stable first.

    Parameters
    ----------
    sys : Formation or control.StateSpace
        As for :func:`stability_margin`.
    k : int
        How many eigenvalues, ``1 <= k <= 2 N`` (the number of states).
    method : {'auto', 'structured', 'sparse', 'dense'}, optional
        As for :func:`stability_margin` (``'exact'`` is an alias of ``'structured'``).
    tol : float, optional
        As for :func:`stability_margin`: the relative accuracy requested of each value.
    rng : None, int or numpy.random.Generator, optional
        As for :func:`stability_margin`.

    Returns
    -------
    ndarray of complex, shape (k,)
        Sorted by real part descending, ties (real parts equal to ``1e-12 max|s|``) by
        ``|Im|`` ascending, upper member of a conjugate pair first.  Both members of each
        complex pair are included (a `k` that splits a pair keeps the upper one); each
        eigenvalue of ``A`` appears with its multiplicity.  For a package-built
        ``StateSpace`` with ``spatial_dim > 1`` these are the eigenvalues of one coordinate's
        copy (each is ``spatial_dim``-fold in ``sys.A``).

    Raises
    ------
    ValueError, TypeError, MarginNoConvergence
        As for :func:`stability_margin`, and for a `k` that is not an integer in
        ``1 .. 2 N``.

    Warns
    -----
    UserWarning
        For an ungrounded formation (the eigenvalue 0 is then among the rightmost), and as
        for :func:`stability_margin` when accuracy or completeness is not established.

    Examples
    --------
    Underdamped symmetric gains: every mode with ``lambda > b0^2/4`` has ``Re s = -b0/2``,
    so the ties are ordered by frequency, the conjugates next to each other:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((4, 3), k0=1.0, b0=0.05)
    >>> s = lc.least_stable_eigenvalues(f, 4)
    >>> s.real.tolist()
    [-0.025, -0.025, -0.025, -0.025]
    >>> bool(s[0].imag > 0 and s[1] == s[0].conjugate() and s[2].imag > s[0].imag)
    True

    The same four from dense ``eig`` of ``A``:

    >>> dense = lc.least_stable_eigenvalues(f, 4, method='dense')
    >>> bool(np.allclose(dense, s, rtol=1e-12, atol=1e-13))
    True
    """
    check_keywords(kwargs)
    k = _check_k(k)
    requested = method
    method = check_method(method, _METHODS)
    tol = check_tol(tol)
    target = _target(sys)
    if k > target.states:
        raise ValueError(f"k must be at most the number of states ({target.states}), "
                         f"got k={k}")
    new_model = _is_new_model(target)
    method = (_choose_model if new_model else _choose)(target, method, requested)
    if target.formation is not None and not target.formation.is_grounded:
        _warn_ungrounded()
    if new_model:
        return _model_compute(target, method, k, False, tol, rng)[0]
    values, _, _, _ = _compute(target, method, k, False, auto=requested == 'auto', rng=rng,
                               tol=tol)
    return values


def _compute(target, method, k, want_vector, auto=False, rng=None, tol=_AUTO_DENSE_RTOL):
    """``(values, vector, method, certified)``: the `k` rightmost eigenvalues by `method`.

    With `auto`, a dense result whose estimated relative error exceeds `tol` (a tiny margin
    next to ``||A||``, or an ill-conditioned eigenvalue) is replaced by the sparse one.
    """
    if method == 'structured':
        return _exact(target.formation, k, want_vector) + ('structured', True)
    if target.formation is not None and target.formation.is_directed:
        # Dense eig of the whole A scatters defective eigenvalues: solve block by block.
        if want_vector:
            _directed.refuse_mode_shape(target.formation)
        method = 'sparse' if auto else method
        values, certified = _directed.rightmost(target.formation, k, method, rng=rng, tol=tol)
        if not certified:
            warnings.warn("the sparse eigen-search could not certify that no eigenvalue of a "
                          "strongly connected group of vehicles was missed", UserWarning,
                          stacklevel=3)
        return values, None, method, certified
    if method == 'dense':
        values, vector = _dense(target, k, want_vector)
        error = _dense_relative_error(target, values)
        if error <= (tol if auto else _DENSE_WARN_RTOL):
            return values, vector, 'dense', True
        if auto and target.formation is not None:
            try:
                return _compute(target, 'sparse', k, want_vector, rng=rng, tol=tol)
            except MarginNoConvergence:
                pass
        warnings.warn(
            f"dense eig of A is accurate to about eps ||A|| times the eigenvalue's condition "
            f"number; here that is {error:.2g} of |Re s| for the rightmost eigenvalues, so "
            "the margin has lost its relative accuracy (and may have the wrong sign); use "
            "method='sparse' (a Formation) for a relatively accurate value",
            UserWarning, stacklevel=3)
        return values, vector, 'dense', True
    solver = _SparseSolver(target.formation, rng, tol=tol, max_shifts=_MAX_SHIFTS,
                           rescue_dense_states=_limits.MARGIN_RESCUE_DENSE_STATES)
    values, vector = solver.solve(k, want_vector)
    if vector is not None:
        vector = _on_lattice(target.formation, vector)
    for message in (solver.uncertified, solver.inaccurate):
        if message is not None:
            warnings.warn(message, UserWarning, stacklevel=3)
    return values, vector, 'sparse', solver.uncertified is None


# -- mode shapes -----------------------------------------------------------------------------
def _normalize(vector):
    vector = np.asarray(vector, dtype=complex)
    largest = vector[np.argmax(np.abs(vector))]
    if largest != 0:
        vector = vector * (abs(largest) / largest)
    norm = np.linalg.norm(vector)
    return vector / norm if norm > 0 else vector


def _on_lattice(formation, vehicle_vector):
    """Place a vehicle-indexed vector into a lattice-shaped array, 0 at references."""
    graph = formation.lattice
    full = np.zeros(graph.num_nodes, dtype=complex)
    full[graph.vehicle_nodes] = _normalize(vehicle_vector)
    shape = graph.shape if formation.is_lattice else (graph.num_nodes,)
    return full.reshape(shape)


def _null_mode(formation):
    """Position part of A's null vector: constant on an ungrounded group of vehicles."""
    if formation.is_directed:
        _directed.refuse_mode_shape(formation)
    _check_mode_size(formation)
    adjacency = formation.laplacian.copy()
    adjacency.setdiag(0)
    adjacency.eliminate_zeros()
    _, labels = connected_components(adjacency, directed=False)
    grounded = np.zeros(labels.max() + 1, dtype=bool)
    grounded[labels[formation.ground_weights > 0]] = True
    group = np.flatnonzero(~grounded)[0]
    return _on_lattice(formation, (labels == group).astype(float))


def _check_mode_size(formation):
    nodes = formation.lattice.num_nodes
    if nodes > _limits.MODE_SHAPE_MAX_NODES:
        raise ValueError(
            f"mode_shape=True needs an array over all {nodes} nodes of the lattice, more than "
            f"MODE_SHAPE_MAX_NODES={_limits.MODE_SHAPE_MAX_NODES}; ask for the margin alone "
            "(mode_shape=False)")


# -- exact (Kronecker-sum) method -------------------------------------------------------------
def _exact(formation, k, want_vector):
    b = formation.uniform_damping
    operators = formation.axis_operators()
    count = min(k, formation.N)
    per_axis = [_separable.axis_smallest(op, count) for op in operators]
    lam = _separable.smallest_sums(per_axis, count)
    # Every root of the lambdas beyond the `count` smallest is preceded, in the order of
    # the module docstring, by the s+ roots of all `count` smallest (Re s+ decreases with
    # lambda; among complex roots |Im| grows with lambda): the candidates suffice.
    s_plus, s_minus = _spectral.closed_loop_roots(lam, b)
    values = _separable.sort_rightmost(np.concatenate([s_plus, s_minus]))[:k]
    vector = _exact_mode(formation, operators) if want_vector else None
    return values, vector


def _exact_mode(formation, operators):
    if formation.is_directed:
        _directed.refuse_mode_shape(formation)
    _check_mode_size(formation)
    mode = np.ones(())
    for op in operators:
        _, q, log_scale = _separable.axis_perron(op)
        with np.errstate(divide='ignore'):
            axis_vector = _from_log(-log_scale + np.log(np.abs(q)), np.sign(q))
        mode = np.multiply.outer(mode, axis_vector / np.linalg.norm(axis_vector))
    return _on_lattice(formation, mode.ravel())


# -- dense method ----------------------------------------------------------------------------
def _dense(target, k, want_vector):
    if target.formation is not None:
        A = target.formation.state_matrix().toarray()
    else:
        A = np.asarray(target.sys.A, dtype=float)
    if A.shape[0] == 0:
        raise ValueError("the system has no states: it has no eigenvalues")
    if want_vector:
        values, vectors = np.linalg.eig(A)
    else:
        values = np.linalg.eigvals(A)
    ordered = _separable.sort_rightmost(values)[:k]
    vector = None
    if want_vector:
        index = int(np.argmin(np.abs(values - ordered[0])))
        column = vectors[:, index]
        if target.formation is not None:
            vector = _on_lattice(target.formation, column[:target.formation.N])
        else:
            vector = _normalize(column)
    return ordered, vector


def _dense_relative_error(target, values):
    """Estimated relative error of the real parts of dense `values` (first-order bound).

    ``eps ||A||_F`` (the backward error of ``eig``) times each eigenvalue's condition number
    ``1 / |y^H x|`` (unit left and right eigenvectors), over ``|Re s|``.  An ungrounded
    formation (a structural zero eigenvalue) counts as accurate, and so does an exactly zero
    real part of a foreign system; one of a grounded formation is a lost value.
    """
    if target.formation is not None:
        if not target.formation.is_grounded:
            return 0.0
        A = target.formation.state_matrix().toarray()
    else:
        A = np.asarray(target.sys.A, dtype=float)
    all_values, left, right = la.eig(A, left=True, right=True)
    overlap = np.abs(np.sum(np.conj(left) * right, axis=0))
    with np.errstate(divide='ignore'):
        condition = np.where(overlap > 0, 1.0 / overlap, np.inf)
    backward = np.finfo(float).eps * float(np.linalg.norm(A))
    worst = 0.0
    for s in np.asarray(values):
        if s.real == 0 and target.formation is None:
            continue        # a foreign system's structural zero (an integrator)
        error = backward * condition[int(np.argmin(np.abs(all_values - s)))]
        worst = max(worst, error / abs(s.real) if s.real != 0 else math.inf)
    return worst

