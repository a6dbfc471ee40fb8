"""H-infinity and H2 norms of the disturbance-to-error transfer ``G_we``.

With a disturbance ``w_i`` on each vehicle's acceleration and the position errors ``e = p~``
as outputs (the paper's eq. (error)), the transfer function of a formation is

    G_we(s) = C_o (s^2 I + s diag(b) + L)^{-1} B_d,

``B_d`` and ``C_o`` selecting the disturbed and the observed vehicles (all of them by
default).  With velocity outputs ``[e; edot]`` it is ``[I; s I]`` times that, so on the
imaginary axis ``sigma_max = sqrt(1 + w^2) sigma_max(C_o M(w)^{-1} B_d)`` with
``M(w) = L - w^2 I + j w diag(b)``.  ``D_s > 1`` spatial coordinates (Remark 1) are
independent copies: they leave the H-infinity norm unchanged and multiply the squared H2
norm by ``D_s``.

H-infinity norm (:func:`hinfnorm`)
----------------------------------
``"slycot"``
    python-control's ``linfnorm`` (SLICOT AB13DD, a level-set method) on the dense
    ``StateSpace``: the reference, for any stable system, ``O(n^3)`` per iteration.
``"structured"``, case (a): symmetric ``L`` and uniform damping ``b``
    ``G_we(j w) = Q diag(1 / (lambda_i - w^2 + j w b)) Q^T`` is normal, so its singular
    values are ``1 / |lambda_i - w^2 + j w b|``.  For one eigenvalue ``lambda``,
    ``|lambda - x + j sqrt(x) b|^2 = (lambda - x)^2 + b^2 x`` (``x = w^2``) is least at
    ``x = lambda - b^2/2`` when that is positive, which gives two regimes:

    * ``lambda <= b^2/2`` (overdamped enough): the peak is at ``w = 0``, gain ``1/lambda``;
    * ``lambda > b^2/2``: a resonance at ``w^2 = lambda - b^2/2``, gain
      ``1 / (b sqrt(lambda - b^2/4))``.

    Both branches decrease in ``lambda`` and meet at ``lambda = b^2/2`` (gain ``2/b^2``),
    so the peak over all eigenvalues is attained by ``lambda_min``.  With velocity outputs
    the gain squared is ``(1 + x) / ((lambda - x)^2 + b^2 x)``, largest at
    ``x = sqrt((1 + lambda)^2 - b^2) - 1`` (or 0 when that is negative); its maximiser
    satisfies ``x < lambda``, so by the envelope theorem the peak again decreases in
    ``lambda`` and ``lambda_min`` attains it.  ``lambda_min`` of a separable formation is
    the sum of the 1-D least eigenvalues, each to high relative accuracy
    (:mod:`lattice_control._spectral`), so no N-sized array is built (N up to 10^9);
    otherwise sparse ``eigsh`` in shift-invert mode.
``"structured"``, case (b): separable gains, exactly one non-symmetric axis ``a``
    (Theorem 2 mistuning, or any 1-D lattice), uniform damping.  The eigenvectors of the
    symmetric axes give an orthogonal change of variables that splits
    ``M(w)`` into the 1-D blocks ``L_a + (mu_j - w^2) I + j w b I`` over the eigenvalues
    ``mu_j`` of the symmetric part (a Kronecker sum), so
    ``||G_we||_inf = max_j ||(s^2 + b s + mu_j + L_a)^{-1}||_inf``.  Only ``mu_min``
    matters: the block's gain at ``j w`` is the resolvent norm ``||(L_a - z)^{-1}||`` at
    ``z = w^2 - mu - j w b``, a subharmonic function of ``z`` vanishing at infinity and
    analytic outside the parabola ``P_mu = {|Im z| < b sqrt(Re z + mu)}`` (the spectrum of
    ``L_a`` is real and nonnegative, inside ``P_mu``).  For ``mu' > mu`` the curve of the
    ``mu'`` block lies outside ``P_mu``, so by the maximum principle its gain never exceeds
    the supremum over the boundary of ``P_mu``, the ``mu`` block's H-infinity norm: the norm
    decreases in ``mu``.  The remaining 1-D problem (order ``n_a``) is maximised over ``w``
    as in the sparse method, with tridiagonal LAPACK solves.  Velocity outputs are not
    covered by this argument and go to ``"sparse"``.
``"sparse"``: any formation, any subsets
    ``sigma_max(G_we(j w))`` from one sparse LU of ``M(w)`` per frequency
    (``scipy.sparse.linalg.splu``, minimum degree on ``M + M^T``) and Lanczos on ``G^H G``
    applied through the LU (ARPACK for the refinement, 8 fully reorthogonalised steps for
    scan points); systems of up to 200 vehicles use a dense inverse and SVD.  The peak is
    searched over

    * ``w = 0``;
    * the modes: all of them for up to 200 vehicles, else the 6 eigenvalues of ``L``
      nearest 0 (shift-invert) and, at every scan point ``w_s``, the poles nearest
      ``j w_s`` (16 shift-invert Arnoldi steps on the state matrix, reusing the LU of
      ``M(w_s)``; converged Ritz values only), of which the 12 least damped by the
      normal-mode peak height ``1/(2 |Re s| |s|)`` are added;
    * a log-spaced scan from below the lowest mode to ``w_hi = sqrt(2 G)`` (``G`` the
      Gershgorin bound of ``L``; ``sqrt(2 G + G^2)`` with velocity outputs), above which
      ``sigma_min(M) >= w^2 - ||L||`` puts the gain below its value at ``w = 0``; on a
      one-directional block (structured case (b)) a point is skipped where
      ``sqrt(||K^-1||_1 ||K^-1||_inf)`` (``K`` the comparison matrix of ``M`` over the point's
      bracket) proves the gain there below the best sample.

    The best local maxima of the samples (up to 3, within a factor 4 of the best) are
    refined by a root search (Brent) on the analytic derivative
    ``d sigma/d w = -Re(q^H M'(w) p)`` (``p = M^{-1} B v``, ``q = M^{-H} C^T u`` from the
    singular triple), falling back to bounded Brent on the gain.  A local maximum of the
    samples at ``w = 0`` is decided without a root search (the derivative vanishes there
    and is rounding noise near it): ``F`` is even, and the curvature of ``F^2`` at 0, from
    second-order perturbation of the top singular value of the real ``G(0)``
    (:meth:`lattice_control._peaksearch.Response.dc_curvature`, a few solves with the
    factors at 0), says whether ``F`` can rise by more than ``tol`` (or than the rounding
    of the curvature's terms) before the first scan point; if not the peak is ``F(0)``,
    else the root search runs.  Every bracketed peak is
    found to rounding; what the search can miss is a narrow peak between scan points that
    is neither at a mode it found nor near one of the 12 least damped: possible for large,
    strongly non-normal, lightly and non-uniformly damped formations.  ``scan_points``
    makes the scan denser.  The search itself lives in :mod:`lattice_control._peaksearch`
    and runs with one BLAS thread (each frequency is a small problem).

Certificate (``"sparse"`` and ``"structured"`` case (b), up to ``NORM_CERTIFY_MAX_STATES``
states).  After the scan, the Hamiltonian level-set test of Boyd, Balakrishnan and Kabamba
(1989) and Bruinsma and Steinbuch (1990) checks the peak ``gamma`` found: with ``D = 0``,
some singular value of ``G(j w)`` equals ``gamma'`` exactly where ``j w`` is an eigenvalue of
``H(gamma') = [[A, B B^T / gamma'], [-C^T C / gamma', -A^T]]``.  At ``gamma' = gamma (1 + 10
tol)`` (``A`` scaled to O(1) by the time unit ``1/sqrt(||L||_inf)``), its eigenvalues within
``_peaksearch.CROSSING_RTOL ||H||`` of the imaginary axis and the midpoints between them
are evaluated; a midpoint above ``gamma'`` is refined as above and the test repeats, until
it finds no frequency above the level (at most ``_peaksearch.CERTIFY_ITERATIONS`` times).
The result's ``certified`` says whether it passed.  Built from the assembled ``L``, the test
resolves the gain to about ``eps kappa`` (see Accuracy below); above ``eps kappa =
_peaksearch.CERTIFY_ACCURACY`` (``kappa > 4.5e9``: exponentially ill-conditioned mistuned
platoons) it still runs but does not certify.  Copies (``D_s``) do not change the norm, so
the test runs on one; structured case (b) tests its 1-D block of order ``2 n_a``.

Accuracy.  LU with pivoting is backward stable, so ``"sparse"`` and ``"slycot"`` (which
also start from the assembled ``L``, whose row sums carry rounding errors ``~ eps k0``)
lose about ``eps * kappa`` relative accuracy, ``kappa = gain * ||L||``; mistuned platoons
whose gains point away from the reference reach ``kappa ~ 1e13`` at 20 vehicles.
``"slycot"`` (AB13DD) also decides by eigenvalues of a Hamiltonian matrix whether a level
is crossed, which in stiff formations (damping far above the margin) costs about
``eps ||A|| / margin`` relative: 2e-9 against 40-digit mpmath on a 5 x 2 lattice with
``k0 = 1``, ``b0 = 3980``, above the 1e-10 it is asked for.  The
1-D blocks of ``"structured"`` are factored without pivoting in the row-sum
parametrisation of :func:`lattice_control._spectral.ldl_factor` (all terms positive at
``w = 0``), which keeps full relative accuracy there: checked against exact rational
arithmetic at gains up to 1e17.

Stability first.  Every norm, by every method, first establishes that the system is
asymptotically stable; otherwise it is infinite, reported as ``inf`` with a warning and peak
frequency 0, as MATLAB's ``hinfnorm`` does.  An ungrounded formation (some vehicles see no
reference) has a pole at ``s = 0``.  A grounded formation whose ``L`` is diagonally similar
to a symmetric matrix (symmetric gains, and every separable formation: the structured
cases) is stable by structure: with ``S L S^{-1} = T`` symmetric positive definite and
``S`` commuting with ``diag(b)``, the energy ``x^T T x + v^T v`` decays.  Direction-dependent
gains can destabilise a formation; for those with uniform damping and at most
``NORM_DENSE_STABILITY_VEHICLES`` vehicles the dense eigenvalues of ``L`` certify stability
when they lie, with their error bounds, inside the parabola ``Im^2 < b^2 Re`` (see
:func:`lattice_control._verdicts.dense_stability_certificate`); otherwise the margin of
:func:`lattice_control.stability_margin` decides, and a margin within ``1e-10 (||L||_inf +
max b)`` of 0 (the accuracy of the eigenvalues) is reported as marginal (``inf``, with a
warning).  Foreign (not lattice_control-built) systems are checked the same way
(continuous time: the margin of ``A``; discrete time, ``dt > 0``: the spectral radius of
``A`` against 1, and python-control's discrete-time norms).  The L-infinity norm of an
unstable system (the peak of ``|G(j w)|``) is python-control's ``ct.linfnorm``.

Extreme gains.  Dividing every ``k`` by ``c`` and every ``b`` by ``sqrt(c)`` gives
``G_we(s) = G_1(s / sqrt(c)) / c`` (substitute ``s = sqrt(c) sigma``), so the H-infinity norm
scales by ``1/c`` at ``sqrt(c)`` times the frequency and the H2 norm by ``c^(-3/4)``.  Gains
beyond ``1e-100 .. 1e100`` (where products such as ``sqrt(k_ij k_ji)`` would under- or
overflow) are rescaled by a power of 16, exactly, before any method runs (position outputs;
velocity outputs do not scale like positions).

Directed formations.  With zero edge gains (predecessor following, ``eps = k0``) ``L`` is not
diagonalizable, but its spectrum stays real and nonnegative on separable lattices (block
triangular axes with symmetrizable blocks), so structured case (b) holds for a one-directional
axis unchanged (its candidate modes come from the exact split spectrum), and stability is
structural.  The norm grows geometrically along such an axis
(:func:`lattice_control.predecessor_hinf_growth_rate`); once it exceeds about ``1e154`` (its
square overflows) every method raises :class:`MethodNotApplicableError` instead of returning
``inf``.  Relative errors against mpmath (power iteration on ``G G^H`` with bidiagonal
substitutions at 40 digits, at the exact peak frequency ``w = sqrt(k0 - b0^2/2)``; below the
threshold against the closed form :func:`lattice_control.predecessor_hinfnorm`), for platoons
of ``n`` vehicles, measured:

===========================  ========  ========  ========  ========  ========  ========
``k0, b0``; ``n``             40        80        160       1280      10^4      10^6
===========================  ========  ========  ========  ========  ========  ========
1, 1 (rho 1.155): structured  1.8e-16   5.3e-16   7.9e-16   9.7e-15   refused   refused
1, 1: sparse                  2.0e-15   1.3e-15   8.7e-15   1.1e-13   refused   refused
1, 1: slycot                  1.8e-15   1.3e-13   4.6e-11   not run
1, 1.3 (rho 1.012): struct.   1.7e-15   3.7e-15   7.1e-15   9.2e-14   7.9e-13
1, 1.3: sparse                1.3e-15   1.1e-15   2.7e-15   6.9e-14   8.2e-13
0.5, 1 (linear): structured                                 1.0e-15   4.3e-15   4.4e-14
0.5, 1: sparse                                              8.0e-16   2.3e-13   (1e5: 6.5e-15)
===========================  ========  ========  ========  ========  ========  ========

Structured and sparse stay accurate (errors growing like ``n eps``) up to the overflow
(``n = 2466`` at ``rho = 1.155``); AB13DD (``'slycot'``) loses accuracy as the transient
growth builds up (``eps ||A|| ||G||`` of its Hamiltonian test) and costs ``O(n^3)``: 4.6e-11 at
``n = 160`` after 270 s, above the 1e-10 asked beyond that.  The certificate (level sets)
fails beyond ``n = 80`` at ``rho = 1.155`` (``certified=False``) though the values stay exact.

Follow-up models (relative velocity feedback, actuator lag, delays)
-------------------------------------------------------------------
Every formation that is not the paper's model (:attr:`Formation.is_classic` False) branches,
before anything above that assumes ``A = [[0, I], [-L, -diag(b)]]``, into
:mod:`lattice_control._modelnorms`, where ``G_we(s) = C_o M(s)^{-1} n(s) B_d`` with the
``M(s)`` and ``n(s) = tau s + 1`` of :mod:`lattice_control._dynamics`:

* ``'structured'`` (modes decouple, ``L_p`` symmetric, every vehicle disturbed and
  observed): ``max_lambda sup_w |n / chi(j w, lambda)|`` over the Kronecker spectrum
  (:func:`lattice_control._modal.spectrum_maximum`).  Without delay each per-mode peak is
  at ``w = 0`` or a real root of ``d|chi|^2/dw``-type polynomial of degree at most 4 (all
  evaluated, so certified when the spectrum is enumerated, up to 2e6 eigenvalues); 10^6
  vehicles in seconds, 10^9 by the sampled spectrum.  With a delay ``e^{-jwh}`` is exact,
  on a grid of at least 64 points per period ``2 pi / h`` up to a proven bound, refined by
  golden-section search (not certified).  Stability: Routh-Hurwitz at the spectrum's ends
  (delay-free; the Hurwitz quantities are linear in ``lambda``) or the argument principle
  per mode (delays).
* ``'sparse'`` (any model, moderate ``N``): the frequency search of this module's sparse
  method on ``M(j w)`` (:class:`lattice_control._peaksearch.ModelResponse`; dense LU up to
  200 vehicles), the state matrix's poles (its order-4 Pade approximation's with a delay)
  as candidates, a linear grid of spacing ``pi / (8 h)`` with a delay; delay-free results
  of up to ``NORM_CERTIFY_MAX_STATES`` states certified by the Hamiltonian level set of the
  state-space model.  Stability: dense eigenvalues of the state matrix, or the argument
  principle on the dense ``det M(j w)`` with a delay (up to 64 vehicles); beyond, up to
  ``DELAY_SPARSE_STABILITY_VEHICLES`` (1024) vehicles, the sparse delay margin
  (:func:`lattice_control.stability_margin` with ``method='sparse'``: unstable gives inf
  with a warning, a count that fails gives the norm with a warning), with its rightmost
  roots as candidate frequencies.  A delayed result is never certified
  (``certified=False``): a resonance between the scan points can be missed.
* ``'slycot'``: AB13DD on the ``StateSpace`` of :func:`lattice_control.formation_to_ss`;
  refused for a delay (the exact methods above apply; a ``StateSpace`` built with
  ``pade_order`` is analysed as the finite system it is).

H2: ``'structured'`` sums the per-mode ``||n / chi||_2^2`` in closed form (``1/(2 a lambda)``,
``(1 + tau^2 lambda) / (2 lambda (a - tau lambda))``, ``a = b + c + beta lambda``; velocity
parts ``1/(2 a)``, ``(1 + tau a)/(2 (a - tau lambda))``) over the whole Kronecker spectrum;
``'lyapunov'`` / ``'slycot'`` take the dense state-space model.  With a delay the exact
``sum_lambda (1/pi) int_0^inf |n / chi(j w, lambda)|^2 dw`` of a structured formation is
integrated by adaptive quadrature (``scipy.integrate.quad_vec``, vectorised over the modes,
up to 4096 of them; a warning when its error bound exceeds ``tol``); other delayed
formations are refused (the Pade ``StateSpace`` gives an approximation).

H2 norm (:func:`h2norm`)
------------------------
For symmetric ``L`` and uniform ``b`` each mode ``q_i`` of ``L`` is the scalar system
``1/(s^2 + b s + lambda_i)``, whose steady-state variance under unit white noise is
``1/(2 b lambda_i)`` (and ``1/(2 b)`` for its velocity), so

    ||G_we||_2^2 = D_s sum_i 1/(2 b lambda_i)  (+ D_s N / (2 b) with velocity outputs).

``||G_we||_2^2 / N`` is the per-vehicle steady-state variance of the position error under
unit white disturbances: the H2 ("coherence") measure of Bamieh, Jovanovic, Mitra and
Patterson (the paper's ref. bamjovmitCDC08), here for the grounded formation's absolute
errors.  ``sum_i 1/lambda_i = trace(L^{-1})``; for a separable ``L`` it is the sum of
``1 / (lambda_1 + ... + lambda_D)`` over the Kronecker spectrum, evaluated exactly in one of
two ways, whichever is estimated cheaper (and refused up front, with the estimate, above
``_h2.H2_MAX_SECONDS``):

* all 1-D spectra (closed forms for axes with uniform symmetric gains, else LAPACK's
  ``O(n^2)`` eigenvalues) and a blocked numpy sum of the ``N`` terms (about 4 ns each: a
  10^9-vehicle square lattice in seconds);
* for a long axis ``r`` without closed form, ``sum_mu trace((mu I + L_r)^{-1})`` over the
  Kronecker spectrum ``mu`` of the other axes, each trace from a subtraction-free
  recurrence of Gaussian elimination (``d/dx log det``, relatively accurate however small
  ``lambda_min``): ``O(N)`` with no spectrum of ``L_r``, and ``O(n)`` for a 1-D formation.

A symmetric ``L`` that is not separable (gains drawn per undirected edge, references at
arbitrary nodes, information graphs) takes ``trace(L^{-1})``, or with a disturbance or an
output subset the chosen entries of ``diag(L^{-1})`` (the identity and its limits are
derived in :func:`lattice_control._h2.structured_h2_squared`), by selected inversion
(:mod:`lattice_control._selinv`: nested dissection on the lattice coordinates, a
multifrontal Cholesky factorisation with dense fronts, then the Takahashi recurrences for
the inverse on the factor's pattern; ``O(N^{3/2})`` flops on a 2-D lattice, 10^6
vehicles in about 15 s of one core).  It is exact and backward stable (relative errors
about ``eps cond(L)``), where ``N`` sparse solves would cost ``O(N nnz(R))``.

With one non-symmetric axis the sum runs over the 1-D blocks of case (b), each a small
Lyapunov equation; otherwise the dense controllability Gramian ``A P + P A^T + B B^T = 0``
gives ``trace(C P C^T)`` (``O(N^3)``: ``'auto'`` refuses it when it is estimated above
``_LYAPUNOV_AUTO_SECONDS``, naming ``method='lyapunov'``, which warns instead).  Beyond
the dense size (``DENSE_MAX_STATES``) with neither structure (non-uniform damping, or a
non-symmetric ``L`` that is not separable with one non-symmetric axis: a diagonal
similarity does not preserve the H2 norm) every method refuses before any computation,
naming what applies.
"""

import contextlib
import math
import numbers
import warnings

import control as ct
import numpy as np

from . import _dynamics, _h2, _hinf, _limits, _modelnorms, _verdicts
from ._resolve import Model, resolve
from ._results import PeakResult, ScalarResult
from ._validation import check_keywords, check_method, check_tol, vehicle_subset
from .formation import Formation
from .stability import stability_margin
from .exceptions import FormationTooLargeError, MethodNotApplicableError

__all__ = ['HinfNorm', 'H2Norm', 'hinfnorm', 'h2norm']

_HINF_METHODS = ('auto', 'structured', 'sparse', 'slycot')
_H2_METHODS = ('auto', 'structured', 'lyapunov', 'slycot')

#: Largest number of dense 2n_a x 2n_a Lyapunov flops the structured H2 path accepts.
_H2_BLOCK_FLOPS = 2e11

#: ``method='auto'`` refuses a dense Lyapunov solve estimated above this many seconds
#: (:func:`lattice_control._h2.lyapunov_seconds`); ``method='lyapunov'`` warns instead.
_LYAPUNOV_AUTO_SECONDS = 30.0



class HinfNorm(PeakResult):
    """The peak gain of ``G_we`` and the frequency (rad/s) where it occurs.

    A 2-tuple, so ``gpeak, fpeak = lc.hinfnorm(sys)`` reads like ``ct.linfnorm``, that acts
    as its gain in arithmetic, comparisons and conversions (``float(result)``,
    ``result > 100``, ``20 * np.log10(result)``, ``f"{result:.4g}"``); the method that
    produced it is kept in :attr:`method`.

    Attributes
    ----------
    gain : float
        ``sup_w sigma_max(G_we(j w))`` (``inf`` for an ungrounded formation).  Also
        ``value`` and ``float(result)``.
    frequency : float
        A frequency where the supremum is attained (0 when it is at DC or infinite).
    method : str
        ``'structured'``, ``'sparse'`` or ``'slycot'``.
    certified : bool or None
        True when the gain is known to be the global peak (to the tolerance): a closed
        form (structured case (a)), SLICOT's level-set method (``'slycot'``), or a
        frequency scan whose result passed the Hamiltonian level-set test (no frequency
        where the gain exceeds it by more than the tolerance; see :func:`hinfnorm`).
        False when the scan and local refinement alone decided (systems above
        ``NORM_CERTIFY_MAX_STATES`` states, conditions ``gain ||L||_inf`` beyond the test's
        resolution, or a level-set search that did not settle).
        None where no peak was searched (``inf`` for an ungrounded or unstable system,
        0 without disturbances or outputs) or not given.

    Examples
    --------
    >>> import lattice_control as lc
    >>> result = lc.HinfNorm(2.5, 0.1, method='sparse')
    >>> gain, frequency = result
    >>> result
    HinfNorm(gain=2.5, frequency=0.1, method='sparse')
    >>> float(result), 2 * result, bool(result > 2), f"{result:.2f}"
    (2.5, 5.0, True, '2.50')
    >>> lc.HinfNorm(2.5, 0.1, method='sparse', certified=True).certified
    True
    """

    def __new__(cls, gain, frequency, method=None, certified=None):
        self = super().__new__(cls, (float(gain), float(frequency)))
        object.__setattr__(self, 'method', method)
        object.__setattr__(self, 'certified', None if certified is None else bool(certified))
        return self

    @property
    def gain(self):
        """The peak gain as a plain ``float``."""
        return self[0]

    @property
    def frequency(self):
        """A frequency (rad/s) where the peak is attained."""
        return self[1]

    def __reduce__(self):
        return (type(self), (self.gain, self.frequency, self.method, self.certified))

    def __repr__(self):
        # certified is shown only when known, so results built without it read as before.
        extra = '' if self.certified is None else f", certified={self.certified!r}"
        return (f"HinfNorm(gain={self.gain!r}, frequency={self.frequency!r}, "
                f"method={self.method!r}{extra})")


class H2Norm(ScalarResult):
    """Result of :func:`h2norm`: ``||G_we||_2`` as a ``float``, with the method used.

    A frozen ``float`` subclass (``h2 ** 2 / N`` is the per-vehicle steady-state variance).

    Attributes
    ----------
    value : float
        ``||G_we||_2`` (``inf`` for an ungrounded or unstable formation).
    method : str
        The method that computed it.

    Examples
    --------
    >>> import lattice_control as lc
    >>> h2 = lc.H2Norm(3.0, method='structured')
    >>> h2 ** 2, h2
    (9.0, H2Norm(3.0, method='structured'))
    """

    __slots__ = _fields = ('method',)

    def __repr__(self):
        return f"H2Norm({float(self)!r}, method={self.method!r})"


# -- models --------------------------------------------------------------------------------
def _model(sys):
    """The resolved model of `sys` (:mod:`lattice_control._resolve`), or a foreign system."""
    # Every vehicle/controller model is handled: the paper's by the code below, the others
    # by lattice_control._modelnorms (branched into before any classic assumption).
    return resolve(sys, systems=(ct.LTI,),
                   expected="a lattice_control.Formation or a python-control "
                            "StateSpace/TransferFunction",
                   models=lambda formation: True, analysis='the system norms')


def _rescale(m):
    """Replace the formation of `m` by its O(1) rescaling; return ``c``.

    See :func:`lattice_control._hinf.gain_scale`.

    Velocity outputs do not scale like positions, so they keep the gains as they are.
    """
    c = _hinf.gain_scale(m.formation)
    if c != 1.0 and m.velocity:
        warnings.warn("velocity outputs with gains or dampings beyond 1e-100 .. 1e100 "
                      "are computed without rescaling and may have lost accuracy; the "
                      "position outputs alone are rescaled exactly", UserWarning,
                      stacklevel=3)
        return 1.0
    if c != 1.0:
        m.formation = _hinf.scaled_formation(m.formation, c)
    return c


def _warn_ungrounded():
    warnings.warn("the formation is not grounded (some vehicles see no reference vehicle): "
                  "G_we has a pole at s = 0 and its norm is infinite", UserWarning,
                  stacklevel=3)


# -- stability ---------------------------------------------------------------------------
def _warn_unstable(verdict, norm, stacklevel=3):
    """Warn for `verdict` (a :class:`lattice_control._verdicts.Unstable`); True when the
    norm is to be reported as inf."""
    if verdict.kind == 'unknown':
        warnings.warn(f"{verdict.message}; the value returned is the peak of the gain over "
                      f"the frequency axis, the {norm} norm only if the system is stable",
                      UserWarning, stacklevel=stacklevel)
        return False
    extra = (": its H-infinity norm is infinite (ct.linfnorm gives the L-infinity norm, the "
             "peak of |G(jw)|)" if norm == 'H-infinity' else ": its H2 norm is infinite")
    if verdict.kind == 'marginal':
        extra = "; its " + norm + " norm is reported as inf"
    warnings.warn(verdict.message + extra, UserWarning, stacklevel=stacklevel)
    return True


def _check_foreign_method(method):
    """Only slycot (python-control) applies to a system lattice_control did not build."""
    if method not in ('auto', 'slycot'):
        raise ValueError(
            f"method={method!r} needs a Formation or a StateSpace built by lattice_control "
            "(formation_model(sys) is None for this system); use method='slycot'")


def hinfnorm(sys, method='auto', tol=1e-10, *, rng=None, scan_points=None, **kwargs):
    """H-infinity norm of ``G_we`` (disturbance to position error) and its peak frequency.

    Parameters
    ----------
    sys : Formation or control.StateSpace or control.TransferFunction
        A formation (all vehicles disturbed and observed), a ``StateSpace`` built by
        lattice_control (its disturbance/output subsets, velocity outputs and ``D_s`` are
        honoured) or any python-control system (``method='slycot'`` only).
    method : {'auto', 'structured', 'sparse', 'slycot'}, optional
        See the module docstring.  ``'auto'`` takes ``'structured'`` when it applies
        (uniform damping, all vehicles disturbed and observed, and ``L`` symmetric or
        separable with one non-symmetric axis), else ``'sparse'``; foreign systems use
        ``'slycot'``.  ``'exact'``, ``'modal'`` and ``'closed_form'`` (the names of the
        other analyses' structured methods) are aliases of ``'structured'``.  `method` and
        `tol` may be given by position, as in python-control's ``linfnorm(sys, tol)``.
    tol : float, optional
        Relative accuracy of the peak gain (default ``1e-10``, as ``ct.linfnorm``): the
        Lanczos tolerance and the stopping test of the frequency search, and AB13DD's
        tolerance for ``'slycot'``.  The closed form of the symmetric case does not use it.
        The frequency is found as a root of the analytic derivative and is typically good to
        ``1e-8`` relative where the peak is sharp.
    scan_points : int, optional
        Number of log-spaced scan frequencies for the ``'sparse'`` search and the 1-D
        search of structured case (b), on top of ``w = 0`` and the modal candidates.
        Default: 400 for systems of up to 200 vehicles, 64 for 1-D blocks of up to 400
        vehicles (all their modes are candidates too), ``4e5 / n_a`` (48 to 400) for longer
        blocks and ``4e4 / N`` (12 to 200) for larger sparse systems.
    rng : None, int or numpy.random.Generator, optional
        Start vectors of the Lanczos and Arnoldi runs of the ``'sparse'`` search
        (``np.random.default_rng(rng)``); None is a fixed seed, so that repeated calls run
        the same search.

    Returns
    -------
    HinfNorm
        ``(gain, frequency)``, unpacking like ``ct.linfnorm``'s ``(gpeak, fpeak)``, with
        the frequency in rad/s, the method used in ``.method`` and ``.certified``: True when
        the gain is the global peak (a closed form, ``'slycot'``'s level-set method, or a
        scan whose peak passed the Hamiltonian level-set test of the module docstring: no
        frequency has a gain above it by more than ``10 tol``, to the accuracy of the
        Hamiltonian's eigenvalues); False when the peak was found by the frequency scan and
        local refinement alone (systems above ``NORM_CERTIFY_MAX_STATES = 400`` states, 1-D
        blocks above 200 vehicles in structured case (b), or a condition ``kappa = gain
        ||L||_inf`` beyond what the test resolves, ``eps kappa > 1e-6``); then it is the
        largest of the local maxima at ``w = 0``, the modal and pole candidates and the scan
        points: a narrow peak elsewhere can be missed (a larger ``scan_points`` searches
        more densely).  Always False with a delay (``e^{-j w h}`` has no level-set test),
        beyond 64 vehicles of a general delay formation too, whose stability comes from the
        sparse delay margin (a warning says when its count failed).  None for the ``inf``
        of an ungrounded or unstable system and the 0 of an empty subset.

    Raises
    ------
    ValueError
        For an unknown `method`, a `tol` outside (0, 1), ``'structured'`` where it does not
        apply (the message says why) or ``'structured'``/``'sparse'`` on a foreign system.
    TypeError
        When `sys` is neither a Formation nor a python-control system, or for unknown
        keywords (python-control's ``unrecognized keyword(s)``).
    ArithmeticError
        When SLICOT fails with ``method='slycot'`` (lightly damped formations, ``b0 <=
        1e-6``); the message names the package's methods, which apply.
    lattice_control.MethodNotApplicableError
        For ``method='slycot'`` on a formation with a delay (no finite state space; the
        message names the exact methods and the Pade ``StateSpace``).

    Warns
    -----
    UserWarning
        For an ungrounded, unstable or marginally stable system (norm ``inf``; see the
        module docstring), and when stability could not be established (the sparse
        eigenvalue search did not converge: the value is the peak gain over the frequency
        axis).

    Notes
    -----
    The paper's Fig. H-infinity (computed with MATLAB) uses ``k0 = 0.01``, ``b0 = 0.05``:
    there ``lambda_min < b0^2/2`` for all but tiny formations, so the symmetric peak is at
    DC with gain ``1/lambda_min``, and the norm inherits the stability margin's scaling.

    Its mistuned curve lies below the symmetric one only for small enough ``eps``.  The
    mistuned axis operator behaves like a non-normal Toeplitz operator whose symbol traces
    the ellipse ``2 k0 (1 - cos t) - 2 j eps sin t``; the curve ``z = w^2 - j w b0`` of the
    resolvent argument (``mu_min -> 0``) enters that ellipse if and only if
    ``eps > b0 sqrt(k0) / 2``.  Below this threshold the peak stays at DC and the mistuned
    norm grows only like ``N_a / eps`` (``N_a`` vehicles along the mistuned axis), so
    mistuning helps at every size; above it a resonance (at 0.05 to 0.09 rad/s for the
    gains below) grows exponentially in ``N_a``, as for the asymmetric platoons of arXiv
    1409.4605, and overtakes the symmetric ``~ 4 N_a^2 / (pi^2 k0)``: with ``k0 = 0.01``,
    ``b0 = 0.05`` (threshold ``0.25 k0``) at ``eps = 0.3 k0`` between 200 and 400 vehicles
    on a platoon, and at ``eps = 0.5 k0`` between ``N = 400`` and ``900`` on a square
    lattice (whose norm equals that of its ``n``-vehicle x1 platoon).

    Examples
    --------
    A symmetric 2-D formation at the paper's gains peaks at DC with ``1/lambda_min``:

    >>> import numpy as np
    >>> import control as ct
    >>> import lattice_control as lc
    >>> sys = lc.formation_ss((6, 5), k0=0.01, b0=0.05)
    >>> gain, frequency = lc.hinfnorm(sys)
    >>> lam = np.linalg.eigvalsh(lc.formation_model(sys).formation.laplacian.toarray())[0]
    >>> bool(np.isclose(gain, 1 / lam, rtol=1e-12)), frequency
    (True, 0.0)

    An underdamped one (``k0 = 1``) resonates at ``w^2 = lambda_min - b^2/2``; slycot agrees:

    >>> sys = lc.formation_ss((6, 5), k0=1.0, b0=0.05)
    >>> result = lc.hinfnorm(sys)
    >>> gpeak, fpeak = ct.linfnorm(sys)
    >>> bool(np.isclose(result.gain, gpeak, rtol=1e-8))
    True
    >>> bool(np.isclose(result.frequency, fpeak, rtol=1e-6)), result.frequency > 0
    (True, True)

    Direction-dependent gains on a 4 x 3 lattice (sparse method, 12 vehicles): even a
    10-point scan returns the peak, certified by the level-set test:

    >>> lat = lc.Lattice((4, 3), references='x1-')
    >>> rng = np.random.default_rng(1234)
    >>> k = [rng.uniform(0.5, 1.5, lat.shape) for _ in range(4)]
    >>> sys = lc.Formation(lat, lc.Gains(lat, k[:2], k[2:], 0.1)).to_ss(velocity_outputs=True)
    >>> result = lc.hinfnorm(sys, scan_points=10)
    >>> result.method, result.certified
    ('sparse', True)
    >>> bool(np.isclose(result.gain, ct.linfnorm(sys, 1e-12)[0], rtol=1e-9))
    True

    Relative velocity feedback with actuator lag (structured per-mode peaks) against
    AB13DD on the state space, and an exact delay against a fine Pade approximation:

    >>> f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, lag=0.2)
    >>> result = lc.hinfnorm(f)
    >>> result.method, result.certified
    ('structured', True)
    >>> bool(np.isclose(result.gain, ct.linfnorm(lc.formation_to_ss(f), 1e-12)[0], rtol=1e-9))
    True
    >>> f = lc.lattice_formation((4, 3), k0=1.0, b0=0.8, velocity='relative', delay=0.1)
    >>> pade = lc.formation_to_ss(f, pade_order=8)
    >>> bool(np.isclose(lc.hinfnorm(f).gain, ct.linfnorm(pade, 1e-12)[0], rtol=1e-6))
    True

    Theorem 2 mistuning on a million vehicles (structured case (b), no N-sized arrays):

    >>> f = lc.lattice_formation((1001, 1000), k0=0.01, b0=0.05, eps=0.001)
    >>> lc.hinfnorm(f).method
    'structured'
    """
    check_keywords(kwargs)
    method = check_method(method, _HINF_METHODS)
    tol = check_tol(tol)
    if scan_points is not None and (isinstance(scan_points, bool) or not isinstance(
            scan_points, numbers.Integral) or scan_points < 0):
        raise ValueError(f"scan_points must be a nonnegative integer, got {scan_points!r}")
    m = _model(sys)
    m.rng = rng
    if m.foreign:
        _check_foreign_method(method)
        verdict = _verdicts.foreign_stability(sys, stability_margin)
        if verdict is not None and _warn_unstable(verdict, 'H-infinity'):
            return HinfNorm(np.inf, 0.0, 'slycot')
        gpeak, fpeak = ct.linfnorm(sys, tol)
        return HinfNorm(gpeak, fpeak, 'slycot', certified=bool(np.isfinite(gpeak)))
    if not m.formation.is_grounded:
        _warn_ungrounded()
        return HinfNorm(np.inf, 0.0, method if method != 'auto' else 'structured')
    if m.empty:
        return HinfNorm(0.0, 0.0, method if method != 'auto' else 'sparse')
    if not m.formation.is_classic:
        return _model_hinf(m, method, tol, scan_points)
    case = _hinf.structured_case(m)
    if method == 'structured' and isinstance(case, str):
        raise ValueError(f"method='structured' does not apply: {case}; use method='sparse'")
    if method == 'auto':
        method = 'sparse' if isinstance(case, str) else 'structured'
    c = _rescale(m)
    verdict = _verdicts.formation_stability(m.formation, stability_margin)
    if verdict is not None and _warn_unstable(verdict, 'H-infinity'):
        return HinfNorm(np.inf, 0.0, method)
    if method == 'slycot':
        gpeak, fpeak = _slycot_hinf(m, case, tol, verdict)
        if np.isfinite(gpeak):
            _compare_with_package(gpeak, _package_hinf(m, case, tol, scan_points, c), case)
        # AB13DD is a level-set method; an infinite answer for a stable formation is not.
        return HinfNorm(gpeak, fpeak, 'slycot', certified=bool(np.isfinite(gpeak)))
    gain, frequency, certified = _package_hinf(m, case, tol, scan_points, c, method)
    return HinfNorm(gain, frequency, method, certified=certified)


def subset_hinfnorm(formation, disturbance_vehicles, output_vehicles, tol=1e-10, *,
                    scan_points=None, rng=None):
    """H-infinity norm from some vehicles' disturbances to some vehicles' errors, sparse.

    What ``hinfnorm(formation_to_ss(formation, disturbance_vehicles=...,
    output_vehicles=...))`` returns, without the dense ``StateSpace`` (whose ``A`` alone is
    ``32 N^2`` bytes): the ``"sparse"`` method of :func:`hinfnorm` on the formation's sparse
    ``L``, one sparse LU of ``M(w)`` per frequency and, for at most
    ``NORM_EXPLICIT_MAX_SIGNALS`` inputs or outputs, the restricted transfer formed
    explicitly (for one input and one output a scalar: one solve per frequency).

    Parameters
    ----------
    formation : Formation
    disturbance_vehicles, output_vehicles : int or sequence of int
        Vehicle numbers (C order over the lattice shape, references excluded).
    tol, scan_points, rng
        As in :func:`hinfnorm`.

    Returns
    -------
    HinfNorm

    Examples
    --------
    The corner entry of a predecessor-following platoon, ``k0^(n-1) / z^n``
    (``z = k0 - w^2 + j w b0``), peaks where ``|z|`` is least: ``rho^n / k0`` with
    ``rho = k0 / (b0 sqrt(k0 - b0^2/4))`` (:func:`lattice_control.predecessor_hinf_growth_rate`):

    >>> import math
    >>> import lattice_control as lc
    >>> from lattice_control.sysnorm import subset_hinfnorm
    >>> lat = lc.Lattice(3001)
    >>> f = lc.Formation(lat, lc.predecessor_gains(lat, k0=1.0, b0=1.0))
    >>> result = subset_hinfnorm(f, 2999, 0)
    >>> rate, w = lc.predecessor_hinf_growth_rate(1.0, 1.0)
    >>> bool(math.isclose(result.gain, math.exp(3000 * rate), rel_tol=1e-11))
    True
    """
    if not isinstance(formation, Formation):
        raise TypeError(f"formation must be a lattice_control.Formation, got "
                        f"{type(formation).__name__}")
    if not formation.is_classic:
        raise MethodNotApplicableError(
            "subset_hinfnorm handles the paper's model (absolute damping, no lag, no delay); "
            "use hinfnorm(formation_to_ss(formation, disturbance_vehicles=..., "
            "output_vehicles=...)) for the other models")
    tol = check_tol(tol)
    N = formation.N
    m = Model(formation, formation, vehicle_subset('disturbance_vehicles',
                                                   disturbance_vehicles, N),
              vehicle_subset('output_vehicles', output_vehicles, N), False, 1, 'formation')
    m.rng = rng
    if not formation.is_grounded:
        _warn_ungrounded()
        return HinfNorm(np.inf, 0.0, 'sparse')
    if m.empty:
        return HinfNorm(0.0, 0.0, 'sparse')
    c = _rescale(m)
    verdict = _verdicts.formation_stability(m.formation, stability_margin)
    if verdict is not None and _warn_unstable(verdict, 'H-infinity'):
        return HinfNorm(np.inf, 0.0, 'sparse')
    gain, frequency, certified = _package_hinf(m, 'subsets', tol, scan_points, c, 'sparse')
    return HinfNorm(gain, frequency, 'sparse', certified=certified)


def _model_hinf(m, method, tol, scan_points):
    """:func:`hinfnorm` of a formation that is not the paper's model (see
    :mod:`lattice_control._modelnorms`)."""
    f = m.formation
    model = _modelnorms.structured_model(m)
    if method == 'structured' and isinstance(model, str):
        raise ValueError(f"method='structured' does not apply: {model}; use method='sparse'")
    if method == 'slycot' and f.delay is not None:
        raise MethodNotApplicableError(
            f"method='slycot' needs a finite state space, and a delay (h={f.delay:g}) has "
            "none: the exact norm is method='sparse' (or 'structured' where it applies), "
            "which evaluates e^{-jwh} exactly; ct.linfnorm(lc.formation_to_ss(f, "
            "pade_order=...)) gives the norm of a Pade approximation")
    if method == 'auto':
        method = 'sparse' if isinstance(model, str) else 'structured'
    poles = None
    if method == 'structured':
        verdict = _modelnorms.structured_stability(model, f.axis_operators())
    else:
        if f.delay is None and len(_dynamics.state_kinds(f)) * f.N <= _limits.DENSE_MAX_STATES:
            poles = _modelnorms.state_poles(f)
        if f.delay is not None and f.N > _limits.DELAY_STABILITY_VEHICLES:
            # The rightmost roots of the sparse delay margin are the search's candidates.
            verdict, roots = _modelnorms.sparse_delay_stability(f)
            poles = (roots, None)
        else:
            verdict = _modelnorms.general_stability(f, poles)
    if verdict is not None and _modelnorms.warn_unstable(verdict, 'H-infinity'):
        return HinfNorm(np.inf, 0.0, method)
    if method == 'slycot':
        from slycot.exceptions import SlycotArithmeticError
        try:
            gpeak, fpeak = ct.linfnorm(m.state_space(), tol)
        except SlycotArithmeticError as exc:
            raise ArithmeticError(
                f"method='slycot': SLICOT AB13DD failed on this formation "
                f"({' '.join(str(exc).split())}); use method='sparse'") from exc
        return HinfNorm(gpeak, fpeak, 'slycot', certified=bool(np.isfinite(gpeak)))
    if method == 'structured':
        gain, frequency, certified = _modelnorms.structured_hinf(f, model, m.velocity)
    else:
        gain, frequency, certified = _modelnorms.general_hinf(m, tol, scan_points, poles)
    return HinfNorm(gain, frequency, method, certified=certified)


def _package_hinf(m, case, tol, scan_points, c, method=None):
    """The structured or sparse ``(gain, frequency, certified)``, mapped back from the
    rescaling ``c``."""
    if method is None:
        method = 'sparse' if isinstance(case, str) else 'structured'
    directed = m.formation.is_directed
    try:
        # The norm of a one-directional formation grows geometrically with its length; past
        # about 1e154 the squared singular values overflow: refuse rather than print inf.
        with np.errstate(over='raise', invalid='raise') if directed \
                else contextlib.nullcontext():
            if method == 'structured':
                gain, frequency, certified = _hinf.structured_hinf(m, case, tol, scan_points)
            else:
                gain, frequency, certified = _hinf.sparse_hinf(m, tol, scan_points)
    except (FloatingPointError, OverflowError) as exc:
        if not directed:
            raise
        gain, cause = math.inf, exc
    else:
        cause = None
    if directed and not math.isfinite(gain):
        raise MethodNotApplicableError(
            f"method={method!r}: the H-infinity norm of this directed formation exceeds the "
            "floating-point range of its square (about 1e154): along a one-directional axis "
            "it grows geometrically with the length (predecessor_hinf_growth_rate gives the "
            "rate per vehicle); analyse a shorter formation, or use the growth rate") from cause
    return gain / c, frequency * math.sqrt(c), certified


def _compare_with_package(gpeak, package, case):
    """Warn when python-control's peak disagrees with the package's (checked) value.

    AB13DD's answer is backward stable, which for formations with tiny margins or stiff
    damping is far from relatively accurate (errors of 1e-6 and more were measured against
    40-digit references); the package's value is the one its tests hold to full accuracy.
    """
    gain = package[0]
    difference = abs(gpeak - gain) / gain if gain > 0 else abs(gpeak)
    if difference > _SLYCOT_AGREEMENT:
        warnings.warn(
            f"method='slycot': python-control's linfnorm gives {gpeak:.10g}, "
            f"{difference:.2g} relative from the package's value {gain:.10g} (frequency "
            f"{package[1]:.6g} rad/s); AB13DD is only backward stable here; "
            + _alternative(case) + " gives the accurate value", UserWarning, stacklevel=3)


#: Relative disagreement between python-control's H-infinity norm and the package's above
#: which method='slycot' warns (AB13DD's own tolerance is about 1e-10 relative).
_SLYCOT_AGREEMENT = 1e-8


def _alternative(case):
    return "method='sparse'" if isinstance(case, str) else "method='structured' or 'sparse'"


def _slycot_hinf(m, case, tol, verdict):
    """python-control's ``linfnorm`` on the dense model, with its failures explained."""
    from slycot.exceptions import SlycotArithmeticError
    try:
        gpeak, fpeak = ct.linfnorm(m.state_space(), tol)
    except SlycotArithmeticError as exc:
        reason = ' '.join(str(exc).split())
        raise ArithmeticError(
            f"method='slycot': SLICOT AB13DD failed on this formation ({reason}), as it does "
            "for lightly damped ones (b0 <= 1e-6); use " + _alternative(case)) from exc
    if not np.isfinite(gpeak) and verdict is None:
        warnings.warn(
            "method='slycot': python-control reports an infinite norm for a stable formation "
            f"(stability margin {stability_margin(m.sys).margin:.3g}; python-control's "
            "tests take poles with |Re s| < 1e-8 as on the imaginary axis); "
            + _alternative(case) + " gives the finite value", UserWarning, stacklevel=3)
    return gpeak, fpeak


# -- H2 ------------------------------------------------------------------------------------
def _structured_h2_reason(m):
    """Why the structured H2 method does not apply to `m`, or None.

    Symmetric ``L`` with uniform damping admits a disturbance subset or an output subset
    (not both: `_h2_identity`); the separable case with one non-symmetric axis needs every
    vehicle disturbed and observed.
    """
    f = m.formation
    if f.uniform_damping is None:
        return "method='structured' for h2norm needs uniform damping; use method='lyapunov'"
    case = _hinf.symmetric_structure(f)
    if case == 'symmetric':
        if not (m.full_inputs or m.full_outputs):
            return ("method='structured' for h2norm needs every vehicle disturbed or every "
                    "vehicle observed (with both subsets the modes couple through "
                    "Q^T B_d B_d^T Q); use method='lyapunov'")
        return None
    if not (m.full_inputs and m.full_outputs):
        return ("method='structured' for h2norm needs every vehicle disturbed and "
                "observed (subsets break the modal sum); use method='lyapunov'")
    if case is None:
        return ("method='structured' for h2norm needs L symmetric or separable with "
                "one non-symmetric axis; use method='lyapunov'")
    sizes = [len(op.diagonal) for op in f.axis_operators()]
    n = sizes.pop(case[1])
    blocks = math.prod(sizes)
    if blocks * (2 * n) ** 3 * 10 > _H2_BLOCK_FLOPS:
        return (f"method='structured' for h2norm would solve {blocks} Lyapunov "
                f"equations of order {2 * n}; too large; use method='lyapunov'")
    return None


def _h2_applies(N):
    """What computes an H2 norm, for a refusal message (`N` vehicles here)."""
    dense = (f"the dense Lyapunov method (method='lyapunov', O(N^3), up to "
             f"{_limits.DENSE_MAX_STATES // 2} vehicles: DENSE_MAX_STATES={_limits.DENSE_MAX_STATES} "
             f"states; this formation has N={N})")
    return ("what applies: " + dense + ", and at any size the structured method "
            "(method='structured'): symmetric L (symmetric gains on every edge) with uniform "
            "damping, by ||G_we||_2^2 = trace(L^-1) / (2 b), or a separable formation with at "
            "most one direction-dependent axis and uniform damping")


def _check_lyapunov_size(N, reason):
    if 2 * N > _limits.DENSE_MAX_STATES:
        extra = ("" if reason is None else
                 f"; the structured method does not apply either ({reason.split(';')[0]})")
        raise FormationTooLargeError(
            f"method='lyapunov' needs a dense {2 * N} x {2 * N} state matrix, more than "
            f"DENSE_MAX_STATES={_limits.DENSE_MAX_STATES}" + extra + "; " + _h2_applies(N))


def h2norm(sys, method='auto', *, tol=1e-10, **kwargs):
    """H2 norm of ``G_we``: the root of the summed steady-state error variances.

    Parameters
    ----------
    sys : Formation or control.StateSpace or control.TransferFunction
        As for :func:`hinfnorm`.
    method : {'auto', 'structured', 'lyapunov', 'slycot'}, optional
        ``'structured'``: the modal sum of the module docstring (uniform damping and
        either a symmetric ``L``, with at most one of the disturbance and output sets a
        subset: ``trace(L^{-1}) / (2 b)`` by the Kronecker spectrum, 10^9 separable
        vehicles in seconds, or by selected inversion, 10^6 in seconds; or one
        non-symmetric axis with every vehicle disturbed and observed);
        ``'lyapunov'``: the controllability Gramian of the dense model
        (``scipy.linalg.solve_continuous_lyapunov``, ``O(N^3)``); ``'slycot'``:
        ``ct.norm(sys, 2)`` on the dense model.  For the follow-up models (relative
        velocity feedback, lag) ``'structured'`` is the per-mode closed form summed over the
        spectrum (module docstring), and with a delay the quadrature of the exact
        frequency response (structured formations only).  ``'auto'`` takes the first that applies;
        foreign systems use ``'slycot'``.  ``'exact'``, ``'modal'`` and ``'closed_form'``
        are aliases of ``'structured'``.
    tol : float, optional
        Relative accuracy requested, in ``(0, 1)`` (default ``1e-10``, as
        :func:`hinfnorm`).  Every H2 method here is direct (a modal sum, a sparse
        factorisation, a Lyapunov solve), accurate to rounding, so `tol` does not change
        the value: it is the relative error the caller accepts, validated like
        :func:`hinfnorm`'s.

    Returns
    -------
    H2Norm
        ``||G_we||_2`` as a ``float`` (``inf`` for an ungrounded or unstable formation), with
        the method that computed it.  ``h2norm(sys)**2 / N`` is the per-vehicle error
        variance under unit white disturbances, the coherence measure of Bamieh et al. (see
        the module docstring).

    Raises
    ------
    TypeError
        For unknown keywords (python-control's ``unrecognized keyword(s)``).
    ValueError
        For an unknown `method` or a method that does not apply (the message says why),
        a `tol` outside ``(0, 1)``;
        :class:`lattice_control.MethodNotApplicableError` when none applies (beyond
        ``DENSE_MAX_STATES`` without the structure), before any computation;
        for ``'structured'`` on a formation whose exact sum is estimated above
        ``_h2.H2_MAX_SECONDS``; for ``'auto'`` when only a dense Lyapunov solve applies and it
        is estimated above ``_LYAPUNOV_AUTO_SECONDS`` (``method='lyapunov'`` runs it).

    Warns
    -----
    UserWarning
        For an ungrounded, unstable or marginally stable system (norm ``inf``), for a long
        ``method='lyapunov'`` solve (with its estimate), and for ``method='slycot'`` where
        python-control reports ``inf`` for a stable formation.

    Examples
    --------
    ``sum_i 1/(2 b lambda_i)`` against python-control's Gramian-based norm:

    >>> import numpy as np
    >>> import control as ct
    >>> import lattice_control as lc
    >>> sys = lc.formation_ss((5, 4), k0=0.01, b0=0.05)
    >>> lam = np.linalg.eigvalsh(lc.formation_model(sys).formation.laplacian.toarray())
    >>> h2 = lc.h2norm(sys)
    >>> bool(np.isclose(h2, np.sqrt(np.sum(1 / (2 * 0.05 * lam))), rtol=1e-12))
    True
    >>> bool(np.isclose(h2, ct.norm(sys, 2), rtol=1e-9))
    True
    >>> h2.method
    'structured'

    Relative velocity feedback with lag: the per-mode closed form against python-control:

    >>> f = lc.lattice_formation((5, 4), k0=1.0, b0=0.4, velocity='relative', lag=0.1)
    >>> bool(np.isclose(lc.h2norm(f), ct.norm(lc.formation_to_ss(f), 2), rtol=1e-9))
    True
    """
    check_keywords(kwargs)
    method = check_method(method, _H2_METHODS)
    check_tol(tol)
    value, used = _h2norm(sys, method, tol)
    return H2Norm(value, method=used)


def _h2norm(sys, method, tol=1e-10):
    """``(value, method used)`` of :func:`h2norm`."""
    m = _model(sys)
    if m.foreign:
        _check_foreign_method(method)
        verdict = _verdicts.foreign_stability(sys, stability_margin)
        if verdict is not None and _warn_unstable(verdict, 'H2'):
            return float('inf'), 'slycot'
        return float(ct.norm(sys, 2)), 'slycot'
    if not m.formation.is_grounded:
        _warn_ungrounded()
        return float('inf'), method if method != 'auto' else 'structured'
    if m.empty:
        return 0.0, method if method != 'auto' else 'structured'
    if not m.formation.is_classic:
        return _model_h2(m, method, tol)
    reason = _structured_h2_reason(m)
    N = m.formation.N
    if method == 'auto' and reason is not None and 2 * N > _limits.DENSE_MAX_STATES:
        # Refused before any computation (the stability check included).
        raise MethodNotApplicableError(
            f"h2norm: no method applies to this formation: the structured method does not "
            f"({reason.split(';')[0]}) and the dense Lyapunov solve would need "
            f"{2 * N} states; " + _h2_applies(N))
    if method == 'auto':
        method = 'structured' if reason is None else 'lyapunov'
        if method == 'lyapunov' and 2 * m.formation.N <= _limits.DENSE_MAX_STATES \
                and _h2.lyapunov_seconds(m.formation.N) > _LYAPUNOV_AUTO_SECONDS:
            raise ValueError(
                f"h2norm: the structured method does not apply ({reason.split(';')[0]}) and "
                f"the dense Lyapunov solve of order {2 * m.formation.N} would take about "
                f"{_h2.lyapunov_seconds(m.formation.N):.3g} s; pass method='lyapunov' to run it "
                "anyway")
    elif method == 'lyapunov' and 2 * m.formation.N <= _limits.DENSE_MAX_STATES \
            and _h2.lyapunov_seconds(m.formation.N) > _LYAPUNOV_AUTO_SECONDS:
        warnings.warn(f"h2norm: the dense Lyapunov solve of order {2 * m.formation.N} will "
                      f"take about {_h2.lyapunov_seconds(m.formation.N):.3g} s", UserWarning,
                      stacklevel=2)
    if method == 'structured' and reason is not None:
        if 2 * N > _limits.DENSE_MAX_STATES:
            raise MethodNotApplicableError(reason.split(';')[0] + '; ' + _h2_applies(N))
        raise ValueError(reason)
    if method == 'lyapunov':
        _check_lyapunov_size(N, reason)
    c = _rescale(m)
    # The structured cases (symmetric or separable L) are stable by structure.
    verdict = None if method == 'structured' else _verdicts.formation_stability(
        m.formation, stability_margin)
    if verdict is not None and _warn_unstable(verdict, 'H2'):
        return float('inf'), method
    if method == 'slycot':
        return _slycot_h2(m, reason, verdict), method
    if method == 'lyapunov':
        position, velocity = _h2.lyapunov_h2_squared(m)
    else:
        position, velocity = _h2.structured_h2_squared(m, c)
    if c != 1.0:
        # Only positions are rescaled (`_rescale`): ||G||_2 = c^(-3/4) ||G_1||_2, with
        # c = 16^k = 2^(4k) exactly, applied after the root (||G||_2^2 may not fit).
        return math.ldexp(math.sqrt(position), -3 * (math.frexp(c)[1] - 1) // 4), method
    return float(np.sqrt(position + velocity)), method


def _model_h2(m, method, tol):
    """``(value, method)`` of :func:`h2norm` for a formation that is not the paper's model."""
    f = m.formation
    model = _modelnorms.structured_model(m)
    if f.delay is not None:
        if isinstance(model, str) or method not in ('auto', 'structured'):
            reason = model if isinstance(model, str) else f"method={method!r} needs a state space"
            raise MethodNotApplicableError(
                f"h2norm: a delay (h={f.delay:g}) has no finite state space, and the exact H2 "
                "norm, the integral of ||G_we(jw)||_F^2 dw / (2 pi), is computed only for "
                f"structured formations (method='structured'), which this is not ({reason}); "
                "ct.norm(lc.formation_to_ss(f, pade_order=...), 2) gives the H2 norm of a "
                "Pade approximation (converging as pade_order grows)")
        verdict = _modelnorms.structured_stability(model, f.axis_operators())
        if verdict is not None and _modelnorms.warn_unstable(verdict, 'H2'):
            return float('inf'), 'structured'
        value, error = _modelnorms.delayed_h2_squared(f, model, tol)
        if error > tol * value:
            warnings.warn(f"h2norm: the quadrature's error bound {error:.2g} exceeds tol={tol:g} "
                          f"relative to ||G_we||_2^2 = {value:.6g}", UserWarning, stacklevel=4)
        return float(np.sqrt(value * m.spatial_dim)), 'structured'
    if method == 'structured' and isinstance(model, str):
        raise ValueError(f"method='structured' for h2norm does not apply: {model}; use "
                         "method='lyapunov'")
    if method == 'auto':
        method = 'lyapunov' if isinstance(model, str) else 'structured'
    if method == 'structured':
        verdict = _modelnorms.structured_stability(model, f.axis_operators())
    else:
        states = len(_dynamics.state_kinds(f)) * f.N
        if states > _limits.DENSE_MAX_STATES:
            raise MethodNotApplicableError(
                f"h2norm: method={method!r} needs a dense {states} x {states} state matrix, "
                f"more than DENSE_MAX_STATES={_limits.DENSE_MAX_STATES}; the structured "
                f"method does not apply ({model if isinstance(model, str) else 'not asked'})")
        verdict = _modelnorms.general_stability(f)
    if verdict is not None and _modelnorms.warn_unstable(verdict, 'H2'):
        return float('inf'), method
    if method == 'slycot':
        # Stability is established above; python-control's own test only adds warnings.
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            return float(ct.norm(m.state_space(), 2)), method
    if method == 'structured':
        position, velocity = _modelnorms.structured_h2_squared(f, model, m.velocity)
    else:
        position, velocity = _modelnorms.lyapunov_h2_squared(m)
    return float(np.sqrt((position + velocity) * m.spatial_dim)), method


def _slycot_h2(m, reason, verdict):
    """``ct.norm(sys, 2)`` on the dense model, with its infinite answers explained."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        value = float(ct.norm(m.state_space(), 2))
    if not np.isfinite(value) and verdict is None:
        alternative = "method='structured'" if reason is None else "method='lyapunov'"
        warnings.warn(
            "method='slycot': python-control reports an infinite H2 norm for a stable "
            f"formation (stability margin {stability_margin(m.sys).margin:.3g}; its test "
            "ct.norm takes poles with |Re s| < 1e-8 as on the imaginary axis); "
            f"{alternative} gives the finite value", UserWarning, stacklevel=3)
        return value
    for warning in caught:
        warnings.warn_explicit(warning.message, warning.category, warning.filename,
                               warning.lineno)
    return value
