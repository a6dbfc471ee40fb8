"""Gradients of the stability margin and of the H-infinity norm with respect to every gain.

:func:`gain_sensitivity` returns a :class:`GainSensitivity`: lattice-shaped arrays of the
derivative of the margin (the paper's Definition 1) or of ``||G_we||_inf`` with respect to
each vehicle's forward and backward gain along each axis and its damping.  The derivations
and the solvers are those of :mod:`lattice_control._sensitivity`; :func:`design_gains`
optimizes with the same gradients.
"""

import dataclasses

import numpy as np

from . import _sensitivity
from ._dynamics import model_text
from ._threads import small_dense_loop
from ._validation import check_choice, check_keywords, check_method, check_tol, pop_alias
from .exceptions import MethodNotApplicableError
from .formation import Formation
from .sysnorm import hinfnorm

__all__ = ['GainSensitivity', 'gain_sensitivity']

_QUANTITIES = ('margin', 'hinf')


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class GainSensitivity:
    """Result of :func:`gain_sensitivity`: derivatives of a quantity w.r.t. every gain.

    Frozen, like every result of the package; ``float(sens)`` is the quantity itself.

    Attributes
    ----------
    quantity : str
        ``'margin'`` or ``'hinf'``.
    value : float
        The quantity itself.
    forward, backward : tuple of ndarray
        Lattice-shaped: entry ``i`` of ``forward[d]`` is ``d value / d k_(i, i^{d+})``, of
        ``backward[d]`` is ``d value / d k_(i, i^{d-})``; 0 where there is no such edge and at
        reference vehicles (whose gains play no role).
    damping : ndarray
        Lattice-shaped ``d value / d b_i`` (0 at reference vehicles).
    eigenvalue : complex or None
        The least stable eigenvalue (margin).
    frequency : float or None
        The peak frequency (hinf).
    method : str
        The method that computed the derivatives: ``'structured'``, ``'dense'`` or
        ``'sparse'`` (the H-infinity norm always uses the dense scan: ``'dense'``).
    """

    quantity: str
    value: float
    forward: tuple
    backward: tuple
    damping: np.ndarray
    eigenvalue: complex = None
    frequency: float = None
    method: str = None

    def __float__(self):
        return float(self.value)

    def profile(self, axis):
        """``(d value / d k_d^f[i_d], d value / d k_d^b[i_d])`` for gains that depend on ``x_d``.

        The derivatives w.r.t. a profile value shared by all nodes with the same ``i_d``:
        sums of ``forward[axis]`` and ``backward[axis]`` over the other axes (1-D arrays).
        """
        other = tuple(e for e in range(self.forward[0].ndim) if e != axis)
        return self.forward[axis].sum(axis=other), self.backward[axis].sum(axis=other)

    def __repr__(self):
        where = (f"eigenvalue={self.eigenvalue:.6g}" if self.frequency is None
                 else f"frequency={self.frequency:.6g}")
        shape = ' x '.join(map(str, self.damping.shape))
        return (f"<GainSensitivity of the {self.quantity}: value={self.value:.6g}, {where}, "
                f"{shape} arrays>")


@small_dense_loop   # dense eigen/SVD scans of at most a few hundred vehicles
def gain_sensitivity(formation, quantity='margin', *, method='auto', tol=1e-10, **kwargs):
    """Gradient of the stability margin or the H-infinity norm w.r.t. every gain.

    Parameters
    ----------
    formation : Formation
        A formation on a :class:`~lattice_control.Lattice`.
    quantity : {'margin', 'hinf'}, optional
        The stability margin ``-Re s_1`` (the paper's Definition 1) or
        ``||G_we||_inf`` (every vehicle disturbed, position errors out).
    method (or solver) : {'auto', 'structured', 'dense', 'sparse'}, optional
        For the margin (see the module docstring); ``'auto'`` takes ``'structured'`` for
        separable formations with uniform damping (``'exact'``, ``'modal'`` and
        ``'closed_form'`` are aliases of ``'structured'``).  The norm's peak is
        :func:`~lattice_control.hinfnorm`'s, its gradient comes from the singular vectors
        at the peak frequency (Kronecker products of 1-D ones where ``hinfnorm`` is
        structured).  ``solver`` is the former name of this keyword.
    tol : float, optional
        Relative accuracy requested, in ``(0, 1)`` (default ``1e-10``).  The structured and
        dense derivatives are direct (to rounding), the sparse ones come from ARPACK run to
        ``1e-13`` and the norm's peak frequency is located to ``1e-10`` relative, so `tol`
        changes no value: it is validated as the relative error the caller accepts.

    Returns
    -------
    GainSensitivity

    Raises
    ------
    TypeError
        For a `formation` that is not a Formation on a Lattice, or unknown keywords
        (python-control's ``unrecognized keyword(s)``).
    ValueError
        For an unknown `quantity` or `method`, a `tol` outside ``(0, 1)``, or an ungrounded
        formation.

    Notes
    -----
    Valid where the least stable eigenvalue (the peak's largest singular value) is simple;
    at a crossing the quantity has only one-sided derivatives, and this returns those of the
    first mode (peak) found.  The margin of a uniformly damped formation in the underdamped
    regime (``lambda_min > b^2/4``) is ``b/2`` whatever the gains: its gain sensitivities
    are then 0.

    Examples
    --------
    Theorem 2's first-order claim: at symmetric gains, shifting the x1 gains by ``+-eps``
    changes the margin by ``sum(dS/dk^f) - sum(dS/dk^b)`` times ``eps``, compared here with
    an exact finite difference:

    >>> import numpy as np
    >>> import lattice_control as lc
        >>> lat = lc.Lattice((9, 4))
    >>> sens = lc.gain_sensitivity(lc.Formation(lat, lc.symmetric_gains(lat, 0.01, 0.5)))
    >>> predicted = sens.forward[0].sum() - sens.backward[0].sum()
    >>> h = 1e-9
    >>> up = lc.stability_margin(lc.lattice_formation((9, 4), k0=0.01, b0=0.5, eps=h)).margin
    >>> bool(np.isclose((up - sens.value) / h, predicted, rtol=1e-5))
    True
    >>> bool(np.allclose(sens.forward[1], 0, atol=1e-15))   # x2 gains: no first-order effect
    True
    """
    if not isinstance(formation, Formation) or not formation.is_lattice:
        raise TypeError(f"formation must be a lattice_control.Formation on a Lattice, got "
                        f"{type(formation).__name__}")
    method = pop_alias(kwargs, 'method', 'solver', method, 'auto')
    check_keywords(kwargs)
    quantity = check_choice('quantity', quantity, _QUANTITIES)
    solver = check_method(method, _sensitivity.SOLVERS)
    check_tol(tol)
    if not formation.is_classic:
        raise MethodNotApplicableError(
            "gain_sensitivity differentiates the paper's model (absolute damping, no lag, no "
            f"delay); this formation has{model_text(formation)[1:]}: use finite differences "
            "of lattice_control.stability_margin or lattice_control.hinfnorm over its gains")
    if not formation.is_grounded:
        raise ValueError("the formation is not grounded: its margin is 0 and its norm "
                         "infinite whatever the gains; there is no sensitivity")
    if formation.is_directed:
        # A one-directional axis makes lambda_min a multiple, defective eigenvalue: a gain
        # perturbation h moves it by O(h^(1/n)), so no derivative exists to report.
        raise MethodNotApplicableError(
            "gain_sensitivity needs simple eigenvalues and singular vectors, but this "
            "formation has a zero gain in one direction of some edge (a one-directional "
            "formation: its least eigenvalue is typically defective and the margin not "
            "differentiable in the gains); use finite differences of "
            "lattice_control.stability_margin or lattice_control.hinfnorm, which stay exact")
    if quantity == 'margin':
        solver = _sensitivity.margin_solver(formation, solver, False, True)
        if solver == 'structured':
            piece = _sensitivity.structured_margin_piece(formation, full=True)
        else:
            pieces = (_sensitivity.dense_margin_pieces if solver == 'dense'
                      else _sensitivity.sparse_margin_pieces)(
                formation, 1, True)
            piece = pieces[0]
    else:
        piece = _sensitivity.hinf_pieces(formation, hinfnorm(formation, tol=1e-12), 1, True)[0]
        solver = piece.method
    gradient = piece.gradient
    damping = gradient.damping
    return GainSensitivity(quantity, piece.value, tuple(gradient.forward),
                           tuple(gradient.backward), np.asarray(damping),
                           piece.eigenvalue, piece.frequency, solver)
