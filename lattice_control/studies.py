"""Scaling studies of gain designs: margin and H-infinity norm across lattice sizes.

:func:`scaling_study` evaluates several designs (gain factories, or designs resampled with
:func:`~lattice_control.transfer_gains`) on a sequence of lattices, with the package's
analyses, and fits their growth laws (:mod:`lattice_control.fitting`).
"""

import dataclasses

import numpy as np

from ._progress import check_progress, progress_bar
from ._validation import check_choice
from .design import GainDesign
from .fitting import fitted_slope
from .formation import Formation
from .gains import Gains, transfer_gains
from .lattice import Lattice
from .stability import stability_margin
from .sysnorm import hinfnorm

__all__ = ['ScalingStudy', 'scaling_study']

_QUANTITIES = ('margin', 'hinf')


@dataclasses.dataclass(eq=False, repr=False)
class ScalingStudy:
    """Result of :func:`scaling_study`.

    Attributes
    ----------
    shapes : list of tuple
    N : ndarray of int
        Vehicles per shape.
    n1 : ndarray of int
        Nodes along ``x1`` per shape.
    margin, hinf : dict of str to ndarray
        Per design, the stability margin and ``||G_we||_inf`` per shape (NaN when not asked
        for).
    """

    shapes: list
    N: np.ndarray
    n1: np.ndarray
    margin: dict
    hinf: dict

    def slope(self, design, quantity='margin', *, scale='loglog', tail=3):
        """Fitted growth of a quantity over the last `tail` sizes.

        ``scale='loglog'``: the exponent ``p`` of ``q ~ N^p``; ``'semilog'``: the rate ``r``
        of ``q ~ exp(r n1)`` (exponential growth along ``x1``).
        """
        values = getattr(self, check_choice('quantity', quantity, _QUANTITIES))[design]
        x = self.N if scale == 'loglog' else self.n1
        return fitted_slope(x, values, tail, scale=scale)

    def to_pandas(self):
        """The study as a ``pandas.DataFrame`` (one row per shape)."""
        try:
            import pandas as pd
        except ImportError as exc:   # pragma: no cover - pandas is a dev dependency
            raise ImportError("ScalingStudy.to_pandas needs pandas: pip install pandas") \
                from exc
        columns = {'N': self.N, 'n1': self.n1}
        for name, values in self.margin.items():
            columns[f"margin {name}"] = values
        for name, values in self.hinf.items():
            columns[f"hinf {name}"] = values
        return pd.DataFrame(columns)

    def __repr__(self):
        return (f"<ScalingStudy of {len(self.margin)} designs over N={self.N.tolist()}>")


def scaling_study(shapes, designs, *, references='x1+', hinf=True, progress=None):
    """Stability margin and ``||G_we||_inf`` of several designs across lattice sizes.

    Parameters
    ----------
    shapes : sequence of shapes
        The lattice sizes, in increasing order.
    designs : dict
        Name to design: a callable ``f(lattice) -> Gains`` (e.g. ``lambda lat:
        lc.mistuned_gains(lat, k0, b0, eps)``), or a :class:`~lattice_control.Gains` /
        :class:`GainDesign`, resampled to each shape with :func:`transfer_gains`.
    references : see :class:`~lattice_control.Lattice`, optional
    hinf : bool, optional
        Also compute the H-infinity norms (:func:`lattice_control.hinfnorm`; the costly part
        for non-separable designs on large lattices).
    progress : None, bool or callable, optional
        A tqdm bar over the (shape, design) pairs: None (default) shows it in interactive
        sessions, True always, False never; a callable is called as ``progress(done, total)``
        instead.

    Returns
    -------
    ScalingStudy

    Examples
    --------
    Lightly damped platoons (the paper's ``b0 = 0.05``): Theorem 2's design at
    ``eps = 0.5 k0`` keeps the largest possible margin ``b0 / 2`` while its resonant H-infinity
    peak grows exponentially with ``n1`` (arXiv 1409.4605); symmetric gains give a DC peak
    ``1 / lambda_min ~ n1^2``:

    >>> import numpy as np
    >>> import lattice_control as lc
        >>> k0, b0, eps = 0.01, 0.05, 0.005
    >>> study = lc.scaling_study([11, 21, 31, 41], {
    ...     'paper': lambda lat: lc.mistuned_gains(lat, k0, b0, eps),
    ...     'symmetric': lambda lat: lc.symmetric_gains(lat, k0, b0)})
    >>> study.margin['paper'].round(6).tolist()
    [0.025, 0.025, 0.025, 0.025]
    >>> print(f"{study.slope('paper', 'hinf', scale='semilog'):.3f}")
    0.213
    >>> print(f"{study.slope('symmetric', 'hinf'):.2f}")
    1.96
    """
    check_progress(progress)
    if not isinstance(designs, dict) or not designs:
        raise TypeError(f"designs must be a non-empty dict of name -> design, got "
                        f"{type(designs).__name__}")
    lattices = [Lattice(shape, references=references) for shape in shapes]
    if not lattices:
        raise ValueError("shapes must name at least one lattice shape, got an empty sequence")
    margins = {name: np.full(len(lattices), np.nan) for name in designs}
    norms = {name: np.full(len(lattices), np.nan) for name in designs}
    with progress_bar(len(lattices) * len(designs), 'scaling study', progress,
                      unit='design') as bar:
        for k, lattice in enumerate(lattices):
            for name, design in designs.items():
                if isinstance(design, (Gains, GainDesign)):
                    gains = transfer_gains(design, lattice)
                elif callable(design):
                    gains = design(lattice)
                else:
                    raise TypeError(f"design {name!r} must be a callable, Gains or GainDesign, "
                                    f"got {type(design).__name__}")
                formation = Formation(lattice, gains)
                margins[name][k] = stability_margin(formation).margin
                if hinf:
                    norms[name][k] = hinfnorm(formation).gain
                bar.update()
    return ScalingStudy(shapes=[lat.shape for lat in lattices],
                        N=np.array([lat.N for lat in lattices]),
                        n1=np.array([lat.shape[0] for lat in lattices]),
                        margin=margins, hinf=norms)
