"""Fitted scaling laws: the exponent of a power law and the rate of an exponential.

Every study that states a law (``S ~ N^p``, ``||G_we||_inf ~ exp(r n1)``) fits it here, by
least squares on the logarithm of the quantity over the largest sizes, so that the report,
the design studies and the notebooks quote one fit.
"""

import numpy as np

__all__ = ['fitted_slope']

_SCALES = ('loglog', 'semilog')


def fitted_slope(x, y, tail=None, *, scale='loglog'):
    """Least-squares slope of ``log y`` against ``log x`` (or ``x``) over the last `tail` points.

    Parameters
    ----------
    x, y : array_like
        1-D, equal lengths >= 2, positive (``x`` positive for ``scale='loglog'``).
    tail : int, optional
        Fit only the last `tail` points (the asymptotic regime); all by default.
    scale : {'loglog', 'semilog'}, optional
        ``'loglog'``: the exponent ``p`` of ``y ~ x^p``; ``'semilog'``: the rate ``r`` of
        ``y ~ exp(r x)``.

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from lattice_control.fitting import fitted_slope
    >>> N = np.array([10.0, 100.0, 1000.0])
    >>> round(fitted_slope(N, 3 / N**2), 12)
    -2.0
    >>> round(fitted_slope(N, 5 * np.exp(0.02 * N), scale='semilog'), 12)
    0.02
    """
    if scale not in _SCALES:
        raise ValueError(f"Unknown value {scale!r} for scale; valid options are "
                         f"{', '.join(map(repr, _SCALES))}")
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1 or x.size < 2:
        raise ValueError(f"x and y must be 1-D of equal length >= 2, got shapes {x.shape} "
                         f"and {y.shape}")
    if tail is not None:
        x, y = x[-tail:], y[-tail:]
    abscissa = np.log(x) if scale == 'loglog' else x
    return float(np.polyfit(abscissa, np.log(y), 1)[0])
