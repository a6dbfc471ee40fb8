"""Stability verdicts before a norm: is the system asymptotically stable, and how sure?

Every norm of :mod:`lattice_control.sysnorm` first establishes stability (an unstable or
marginal system has an infinite norm).  A verdict is None (stable) or an `Unstable` saying
why not.  The order of the checks, cheapest first:

* structure (`symmetrisable`): a grounded formation whose ``L`` is diagonally similar to a
  symmetric matrix is stable (the energy argument of `formation_stability`);
* the dense eigenvalues of ``L`` with error bounds, for uniform damping and at most
  ``NORM_DENSE_STABILITY_VEHICLES`` vehicles (`dense_stability_certificate`), through the
  same parabola test as the sparse field-of-values certificate
  (:func:`lattice_control._eigensearch.parabola_gap`);
* the stability margin, computed by the caller's `margin` function (the public
  :func:`lattice_control.stability_margin`, passed in: this core imports no public module).
"""

from collections import namedtuple

import control as ct
import numpy as np
import scipy.linalg as la

from . import _limits, _peaksearch
from ._eigensearch import parabola_gap
from ._threads import single_threaded_blas
from .exceptions import MarginNoConvergence

__all__ = []

#: A stability margin within this fraction of ``||L||_inf + max b`` (the scale of ``A``) is
#: zero to the accuracy of the eigenvalue computation (backward stable eigenvalue solvers
#: are accurate to ``eps ||A||`` times the condition of the eigenvalue).
MARGIN_RTOL = 1e-10


class Unstable(namedtuple('Unstable', ['kind', 'message'])):
    """Why a norm is not finite (or not certified): ``kind`` is 'unstable', 'marginal' or
    'unknown' (stability could not be established)."""


def symmetrisable(formation):
    """True when ``L`` is diagonally similar to a symmetric matrix, without assembling it.

    Separable formations are (each axis operator is, through ``S = exp(log_scale)`` of
    :func:`lattice_control._spectral.symmetrize`), and so is a symmetric ``L``.
    """
    if formation.is_separable:
        return True
    L = formation.laplacian
    return (L != L.T).nnz == 0


def formation_stability(formation, margin):
    """None when the grounded formation is asymptotically stable, else an `Unstable`.

    Structure first: if ``S L S^{-1} = T`` is symmetric for a diagonal ``S`` (which commutes
    with ``diag(b)``), ``A`` is similar to ``[[0, I], [-T, -diag(b)]]`` with ``T`` positive
    definite (grounded) and ``b > 0``, which is stable (``V = x^T T x + v^T v`` decreases
    along trajectories, strictly by LaSalle).  Otherwise `margin` (a function of the
    formation returning a :class:`lattice_control.StabilityMargin`) decides; one within
    `MARGIN_RTOL` of the scale ``||L||_inf + max b`` of ``A`` is zero to the accuracy of the
    eigenvalues.
    """
    if symmetrisable(formation):
        return None
    scale = _peaksearch.gershgorin(formation.laplacian) + float(np.max(formation.damping))
    if dense_stability_certificate(formation, scale * MARGIN_RTOL):
        return None
    try:
        result = margin(formation)
    except MarginNoConvergence as exc:
        return Unstable('unknown', f"its stability could not be established (the sparse "
                                   f"eigenvalue search did not converge: {exc})")
    return margin_verdict(result.margin, result.eigenvalue, scale * MARGIN_RTOL,
                          'the formation')


def dense_stability_certificate(formation, accuracy):
    """True when the dense eigenvalues of ``L`` prove every pole left of ``-accuracy``.

    With uniform damping ``b``, ``det(s^2 I + b s I + L) = prod_i (s^2 + b s + lambda_i)``
    (Schur form of ``L``), and both roots of ``s^2 + b s + lambda`` lie left of ``-sigma``
    exactly when ``lambda`` lies inside the parabola ``P(sigma)`` of
    :func:`lattice_control._eigensearch.parabola_gap` (``Im^2 < b^2 Re`` at ``sigma = 0``).
    LAPACK's eigenvalues are within about ``delta_i = eps ||L||_F kappa_i`` of the exact ones
    (``kappa_i = 1 / |y_i^H x_i|``, unit left and right eigenvectors; a factor ``10 N`` on
    top): the certificate holds when the corner ``(Re - delta_i, |Im| + delta_i)`` of the box
    around each disk lies inside ``P(accuracy)`` (``P`` is convex and widens to the right, so
    then the whole disk does).  Otherwise (non-uniform damping, more than
    ``NORM_DENSE_STABILITY_VEHICLES`` vehicles, ill-conditioned or nearly unstable modes)
    the caller asks the stability margin.  ``O(N^3)``: 0.26 s of one core at ``N = 625``,
    where the sparse margin's certified search needs minutes.
    """
    b = formation.uniform_damping
    N = formation.N
    if b is None or N > _limits.NORM_DENSE_STABILITY_VEHICLES or not 0 <= accuracy < b / 2:
        return False
    L = formation.laplacian.toarray()
    with single_threaded_blas():
        lam, left, right = la.eig(L, left=True, right=True)
    overlap = np.abs(np.sum(np.conj(left) * right, axis=0))
    if not np.all(overlap > 0):
        return False
    delta = 10.0 * N * np.finfo(float).eps * float(np.linalg.norm(L)) / overlap
    gap = parabola_gap(lam.real - delta, np.abs(lam.imag) + delta, b, accuracy)
    return bool(np.all(gap > 0))


def margin_verdict(margin, eigenvalue, accuracy, what):
    """None for a margin above `accuracy`, else the `Unstable` of `what` (a noun phrase)."""
    if margin > accuracy:
        return None
    s = f"{eigenvalue.real:.6g}{eigenvalue.imag:+.6g}j"
    if margin < -accuracy:
        return Unstable('unstable', f"{what} is unstable (stability margin {margin:.6g} < 0, "
                                    f"least stable eigenvalue {s})")
    return Unstable('marginal', f"the stability margin of {what}, {margin:.3g}, is zero to "
                                f"within its accuracy ({accuracy:.1g}; least stable "
                                f"eigenvalue {s}): its stability cannot be established")


def foreign_stability(sys, margin):
    """None for a stable python-control system, else an `Unstable`.

    Continuous time: `margin` of the system (dense eigenvalues of ``A``, by
    :func:`lattice_control.stability_margin`).  Discrete time: the spectral radius of ``A``
    against 1.
    """
    ss = sys if isinstance(sys, ct.StateSpace) else ct.ss(sys)
    if ss.nstates == 0:
        return None
    scale = max(float(np.max(np.abs(ss.A).sum(axis=1))), np.finfo(float).tiny)
    if not sys.isctime():
        poles = np.asarray(ss.poles())
        pole = poles[np.argmax(np.abs(poles))]
        radius = float(abs(pole))
        accuracy = MARGIN_RTOL * max(scale, 1.0)
        if radius < 1 - accuracy:
            return None
        p = f"{pole.real:.6g}{pole.imag:+.6g}j"
        if radius > 1 + accuracy:
            return Unstable('unstable', f"the discrete-time system (dt={sys.dt!r}) is unstable "
                                        f"(pole {p} outside the unit circle, |z| = {radius:.6g})")
        return Unstable('marginal', f"the discrete-time system (dt={sys.dt!r}) has a pole {p} "
                                    f"on the unit circle to within {accuracy:.1g}: its "
                                    "stability cannot be established")
    result = margin(ss)
    return margin_verdict(result.margin, result.eigenvalue, scale * MARGIN_RTOL,
                          'the system')
