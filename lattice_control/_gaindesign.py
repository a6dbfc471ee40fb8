"""The result of a gain design (:class:`GainDesign`), below gains and design.

:func:`lattice_control.design_gains` returns it and :func:`lattice_control.transfer_gains`
takes one, so it sits below both (design builds on gains).
"""

import dataclasses

import numpy as np

from ._formation import Formation
from ._gains import Gains

__all__ = []

#: The objectives with a name (the others are weighted combinations or callables).
_OBJECTIVES = ('margin', 'hinf')


@dataclasses.dataclass(eq=False, repr=False)
class GainDesign:
    """Result of :func:`design_gains`.

    Attributes
    ----------
    gains : Gains
        The optimized gains (unused entries carry the nearest used value).
    objective : str
        ``'margin'``, ``'hinf'``, the weighted combination (e.g.
        ``'1*-log S + 0.5*log hinf'``) or the callable's name.
    value, paper_value : float
        The objective for the optimized and for the paper's design (Theorem 2's
        :func:`~lattice_control.mistuned_gains` with the same ``k0, b0, eps``): the margin,
        the H-infinity norm, ``-w_m log(S / S_paper) + w_h log(gamma / gamma_paper)`` (0 for
        the paper's design) or the callable's value.
    improvement : float
        Relative margin gain ``value / paper_value - 1`` (margin), relative norm reduction
        ``1 - value / paper_value`` (hinf), or ``paper_value - value`` (combinations):
        positive means better than the paper's design.
    margin, paper_margin : float
        Stability margins from :func:`lattice_control.stability_margin`.
    hinf, paper_hinf : float or None
        H-infinity norms of ``G_we`` from :func:`lattice_control.hinfnorm` when the objective
        involves the norm, else None.
    history : ndarray
        The objective (in its own units, as `value`) at the start and after every iteration.
    parametrization, method, solver : str
        The parametrization, the optimizer, and the margin's solver (or, for the
        H-infinity objective alone, the method of :func:`~lattice_control.hinfnorm` on the
        final design).
    nit, nfev : int
        Iterations and objective evaluations.
    success : bool
    message : str
        The optimizer's message.
    paper_gains : Gains
    model : dict
        The :class:`~lattice_control.Formation` keywords of the model (``velocity``,
        ``velocity_gains``, ``lag``) the gains were designed for.
    """

    gains: Gains
    objective: str
    value: float
    paper_value: float
    improvement: float
    margin: float
    paper_margin: float
    hinf: float
    paper_hinf: float
    history: np.ndarray
    parametrization: str
    method: str
    solver: str
    nit: int
    nfev: int
    success: bool
    message: str
    paper_gains: Gains
    model: dict = None

    @property
    def formation(self):
        """The optimized design as a :class:`~lattice_control.Formation` (in its model)."""
        return Formation(self.gains.lattice, self.gains, **(self.model or {}))

    def __repr__(self):
        change = f"{100 * self.improvement:+.3g}%" if self.objective in _OBJECTIVES \
            else f"{self.improvement:+.4g}"
        return (f"<GainDesign {self.objective} ({self.parametrization}): {self.value:.6g} vs "
                f"paper {self.paper_value:.6g} ({change}), {self.nit} iterations, on "
                f"{self.gains.lattice!r}>")
