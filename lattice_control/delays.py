"""Delay margins of formations, and closed forms of the follow-up models' modes.

The *delay margin* of a formation is the largest ``h`` such that the formation with a
uniform delay ``h'`` (on the relative measurements or on the whole feedback, see
:class:`~lattice_control.Formation`) is stable for every ``0 <= h' < h``.

Per mode
--------
A structured mode (:class:`~lattice_control._dynamics.ModalModel`) with delay is
``chi(s) = P(s) + Q(s) e^{-s h}`` with, for ``delay_on='relative'``,
``P = tau s^3 + s^2 + b s`` and ``Q = lambda + kappa s`` (``kappa = beta lambda + c``), and for
``delay_on='feedback'`` ``P = tau s^3 + s^2``, ``Q = lambda + (b + kappa) s``.  It is a
retarded equation, so its roots move continuously with ``h`` from those at ``h = 0``; a root
crosses the imaginary axis at ``s = i omega`` exactly when ``|P(i omega)| = |Q(i omega)|``,

    F(z) = tau^2 z^3 + (1 - 2 b_P tau) z^2 + (b_P^2 - kappa_Q^2) z - lambda^2 = 0,
    z = omega^2,

(``b_P = b`` and ``kappa_Q = kappa`` for the relative delay, ``b_P = 0`` and ``kappa_Q = b +
kappa`` for the feedback delay), and then ``e^{-i omega h} = -P(i omega) / Q(i omega)``, so
the first crossing delay at ``omega`` is ``h = ((-theta) mod 2 pi) / omega`` with ``theta =
arg(-P(i omega)/Q(i omega))``.  The root crosses to the right where ``F'(z) > 0`` (Cooke and
van den Driessche): a mode stable at ``h = 0`` loses stability at the smallest crossing delay
over the positive roots of ``F`` (``F(0) = -lambda^2 < 0``, so there is one for every
``lambda > 0``; a mode with ``lambda = 0`` is stable for no ``h`` and is not counted), and a
mode unstable at ``h = 0`` has delay margin 0.

Without lag (``tau = 0``), ``z = (kappa_Q^2 - b_P^2 + sqrt((b_P^2 - kappa_Q^2)^2 + 4
lambda^2)) / 2``: one crossing, always to the right.  For the paper's damping with the delay
on the relative measurements (``kappa = 0``) this is :func:`mode_delay_margin`'s closed form
``h(lambda) = arctan(b / omega) / omega``, ``omega^2 = (sqrt(b^4 + 4 lambda^2) - b^2) / 2``,
decreasing in ``lambda``: the formation's delay margin is that of ``lambda_max(L_p)``, which
on a lattice grows to ``4 k0 D`` (symmetric gains), so the delay margin *decreases* to the
positive limit ``h(4 k0 D)`` as ``N`` grows, at the rate ``O(1/n^2)`` of
``lambda_max(L_p)``'s approach (:func:`delay_margin_limit`).

Closed forms of the models without delay
----------------------------------------
:func:`rprv_roots`
    RPRV (relative position and relative velocity, Hao and Barooah, arXiv:1108.1844): the
    per-mode roots ``s = (-(beta lambda + b) +- sqrt((beta lambda + b)^2 - 4 lambda)) / 2``.
:func:`rprv_margin`
    Its margin at ``lambda_min``: with ``b = 0`` and ``beta lambda_min < 2 / sqrt(lambda_min)``
    (underdamped), ``S = beta lambda_min / 2``: ``O(1/n^2)`` for symmetric gains
    (``lambda_min ~ pi^2 k0 / (4 n^2)``, so ``S ~ beta pi^2 k0 / (8 n^2)`` along the axis of
    the references).  With the mistuning of Theorem 2 applied alike to both gain sets
    (``b_(i,j) = beta k_(i,j)``) the chain's symmetrization is Toeplitz with diagonal ``2 k0``
    and off-diagonal ``-sqrt(k0^2 - eps^2)``: ``lambda_min -> 2 (k0 - sqrt(k0^2 - eps^2))``
    and the margin stays bounded away from 0, ``S -> beta (k0 - sqrt(k0^2 - eps^2))``
    (``~ beta eps^2 / (2 k0)``), approached at ``O(1/n^2)``.
:func:`lag_stability_threshold`, :func:`critical_size`
    The mode ``tau s^3 + s^2 + (b + c + beta lambda) s + lambda`` is stable (Routh-Hurwitz)
    iff ``lambda > 0``, ``b + c + beta lambda > 0`` and ``b + c + beta lambda > tau
    lambda``; with ``tau > beta`` the last is ``lambda < (b + c) / (tau - beta)``.  On a
    lattice ``lambda_max`` grows with the size, so absolute damping with a lag longer than
    the relative velocity gain ratio ``beta`` destabilizes every formation beyond a critical
    size (the finite-size instability of higher-order vehicles, Tegling, Bamieh and Sandberg,
    arXiv:1907.02465); with relative-only feedback (``b = c = 0``) the condition is
    ``beta > tau`` for every size.

These closed forms live here rather than in :mod:`lattice_control.formulas` (the paper's
closed forms).

Examples
--------
The delay margin of a chain with the paper's damping is that of its largest mode, and the
formation with a delay just below it is stable, just above unstable:

>>> import numpy as np, lattice_control as lc
>>> f = lc.lattice_formation(8, k0=1.0, b0=0.5)
>>> hm = lc.delay_margin(f)
>>> lam_max = np.linalg.eigvalsh(f.laplacian.toarray()).max()
>>> bool(np.isclose(hm, lc.mode_delay_margin(lam_max, b=0.5), rtol=1e-10))
True
>>> below = lc.lattice_formation(8, k0=1.0, b0=0.5, delay=0.99 * hm)
>>> above = lc.lattice_formation(8, k0=1.0, b0=0.5, delay=1.01 * hm)
>>> bool(lc.stability_margin(below) > 0), bool(lc.stability_margin(above) < 0)
(True, True)
"""

import math

import numpy as np

from . import _delaymargin, _dynamics, _limits, _modal, _modelroots
from ._resolve import resolve
from ._results import ScalarResult
from ._validation import check_choice, check_keywords, check_method
from .exceptions import MethodNotApplicableError
from .formation import lattice_formation

__all__ = ['DelayMargin', 'delay_margin', 'mode_delay_margin', 'delay_margin_limit',
           'rprv_roots', 'rprv_margin', 'lag_stability_threshold', 'critical_size']

_METHODS = ('auto', 'structured', 'dense')


class DelayMargin(ScalarResult):
    """Result of :func:`delay_margin`: the delay margin as a ``float``, with where it is
    attained.

    Attributes
    ----------
    delay_margin : float
        The largest ``h`` with the formation stable for every smaller delay (``inf``: for
        every delay; 0: unstable without delay).  Also ``value`` and ``float(result)``.
    frequency : float
        ``omega`` of the root that crosses the imaginary axis at ``s = i omega`` (nan when
        none crosses).
    eigenvalue : float
        The eigenvalue ``lambda`` of ``L_p`` of the mode that crosses first.
    method : str
        ``'structured'`` or ``'dense'``.

    Examples
    --------
    The chain of 3 vehicles: lambda_max = 4 sin^2(5 pi / 14), omega^2 = (sqrt(b^4 + 4 lambda^2)
    - b^2) / 2, h = arctan(b / omega) / omega:

    >>> import lattice_control as lc
    >>> lc.delay_margin(lc.lattice_formation(4, k0=1.0, b0=0.5))
    DelayMargin(delay_margin=0.155957, frequency=1.76759, eigenvalue=3.24698, method='structured')
    """

    __slots__ = _fields = ('frequency', 'eigenvalue', 'method')

    def __new__(cls, value, frequency, eigenvalue, method):
        return super().__new__(cls, value, frequency=float(frequency),
                               eigenvalue=float(eigenvalue), method=method)

    @property
    def delay_margin(self):
        """The delay margin as a plain ``float``."""
        return float(self)

    def __repr__(self):
        return (f"DelayMargin(delay_margin={float(self):.6g}, frequency={self.frequency:.6g}, "
                f"eigenvalue={self.eigenvalue:.6g}, method={self.method!r})")


def mode_delay_margin(lam, b=0.0, *, beta=0.0, c=0.0, tau=0.0, delay_on='relative'):
    """The delay margin of one mode ``lambda`` (module docstring), elementwise.

    Parameters
    ----------
    lam : float or array_like
        Eigenvalue(s) of ``L_p`` (``> 0``).
    b : float, optional
        Absolute damping.
    beta, c : float, optional
        ``L_v = beta L_p + c I``.
    tau : float, optional
        Actuator lag.
    delay_on : {'relative', 'feedback'}, optional

    Returns
    -------
    float or ndarray
        0 where the mode is unstable without delay.

    Examples
    --------
    The paper's damping, ``h = arctan(b / omega) / omega``:

    >>> import numpy as np, lattice_control as lc
    >>> b, lam = 0.5, 2.0
    >>> omega = np.sqrt((np.sqrt(b**4 + 4 * lam**2) - b**2) / 2)
    >>> bool(np.isclose(lc.mode_delay_margin(lam, b), np.arctan(b / omega) / omega))
    True
    """
    delay_on = check_choice('delay_on', delay_on, _dynamics.DELAY_TARGETS)
    h, _ = _delaymargin.mode_margins(np.asarray(lam, dtype=float), float(b), float(beta),
                                     float(c), float(tau), delay_on)
    return float(h) if np.ndim(h) == 0 else h


def delay_margin_limit(b, lam_max, *, beta=0.0, c=0.0, tau=0.0, delay_on='relative',
                       samples=20001):
    """The delay margin of a formation whose spectrum fills ``(0, lam_max]``: the infimum of
    :func:`mode_delay_margin` over it (the ``N -> infinity`` limit on a lattice, with
    ``lam_max = 4 k0 D`` for symmetric gains).

    Examples
    --------
    The paper's damping: the mode margin decreases in ``lambda``, the limit is its value at
    ``lam_max``:

    >>> import lattice_control as lc
    >>> lc.delay_margin_limit(0.5, 4.0) == lc.mode_delay_margin(4.0, 0.5)
    True
    """
    grid = _modal.sample_points(lam_max * 1e-9, lam_max, samples)
    values = mode_delay_margin(grid, b, beta=beta, c=c, tau=tau, delay_on=delay_on)
    return float(np.min(values))


# -- formations ------------------------------------------------------------------------------
def _handled(formation):
    return True


def delay_margin(sys, method='auto', **kwargs):
    """The delay margin of a formation: the largest uniform delay it tolerates.

    The delay acts as the formation's ``delay_on`` says (its ``delay`` itself is ignored: the
    margin is that of the same formation with every delay).

    Parameters
    ----------
    sys : Formation or control.StateSpace built by lattice_control
    method : {'auto', 'structured', 'dense'}, optional
        ``'structured'``: separable lattices whose modes decouple
        (:func:`lattice_control._dynamics.modal_model`), the per-mode closed form minimised
        over the spectrum (:func:`lattice_control._modal.spectrum_maximum`, exact up to 10^9
        vehicles).  ``'dense'``: dense eigenvalues of ``L_p`` (real) for a formation whose
        modes decouple otherwise (absolute velocity feedback, uniform damping and lag); for
        a formation whose modes do not decouple (velocity gains unlike the position gains,
        per-vehicle damping or lag, general graphs), up to ``DELAY_MARGIN_DENSE_VEHICLES``
        (64) vehicles, the crossing frequencies of the pencil ``P0(i omega) x = -z P1(i omega)
        x`` with ``|z| = 1`` (``M(s) = P0(s) + e^{-s h} P1(s)``), found on a frequency scan
        and refined by bisection (not certified: crossings closer than the scan step can be
        missed; ``eigenvalue`` is then nan).  ``'auto'`` picks ``'structured'`` where it
        applies, else ``'dense'``.

    Returns
    -------
    DelayMargin

    Raises
    ------
    MethodNotApplicableError
        For ``method='structured'`` on a formation whose modes do not decouple (velocity
        gains not proportional to the position gains, non-uniform damping or lag), for more
        than ``DELAY_MARGIN_DENSE_VEHICLES`` vehicles there, or non-real eigenvalues of
        ``L_p``.

    Examples
    --------
    A billion vehicles with relative velocity feedback, in well under a second:

    >>> import lattice_control as lc
    >>> big = lc.lattice_formation((31624, 31623), k0=1.0, b0=0.5, velocity='relative')
    >>> h = lc.delay_margin(big)
    >>> bool(abs(h - lc.delay_margin_limit(0.0, 8.0, beta=0.5)) < 1e-6)
    True
    """
    check_keywords(kwargs)
    requested = method
    method = check_method(method, _METHODS)
    f = resolve(sys, models=_handled, analysis='delay_margin').formation
    if f is None:
        raise MethodNotApplicableError(
            "delay_margin needs a Formation or a StateSpace built by lattice_control (the "
            f"delay enters its model); got {sys!r}")
    modal = _dynamics.modal_model(f)
    if modal is None and f.uniform_damping is not None and f.velocity == 'absolute' \
            and (f.lag is None or f.uniform_lag is not None):
        modal = _dynamics.ModalModel(b=float(f.uniform_damping), tau=f.uniform_lag or 0.0,
                                     delay_on=f.delay_on)
        structured = False
    else:
        structured = modal is not None
    if method == 'auto':
        method = 'structured' if structured else 'dense'
    if modal is None and method == 'dense':
        h, omega = _delaymargin.general_delay_margin(f)
        return DelayMargin(h, omega, math.nan, 'dense')
    if modal is None or (method == 'structured' and not structured):
        raise MethodNotApplicableError(
            f"method={requested!r}: the delay margin is computed per mode, which needs modes "
            "that decouple (uniform damping and lag, velocity gains proportional to the "
            f"position gains, and a separable lattice for 'structured'); got {f!r}; use "
            "stability_margin on formations with given delays instead")
    params = dict(b=modal.b, beta=modal.beta, c=modal.c, tau=modal.tau, delay_on=f.delay_on)
    if method == 'structured':
        # Sampling beats enumeration beyond a few thousand modes (no full axis spectra).
        _, lam = _modal.spectrum_maximum(
            f.axis_operators(),
            lambda x: -_delaymargin.finite_for_maximum(_delaymargin.mode_margins(x, **params)[0]),
            enumerate_max=_modal.SAMPLES)
    else:
        if f.N > _limits.DENSE_MAX_STATES // 2:
            raise MethodNotApplicableError(
                f"method='dense' needs the dense eigenvalues of the {f.N} x {f.N} L_p, more "
                f"than DENSE_MAX_STATES/2={_limits.DENSE_MAX_STATES // 2} vehicles")
        spectrum = np.linalg.eigvals(f.laplacian.toarray())
        if np.any(np.abs(spectrum.imag) > 1e-10 * np.abs(spectrum).max()):
            raise MethodNotApplicableError(
                "the delay margin's per-mode closed form needs real eigenvalues of L_p; this "
                "formation's are not real")
        spectrum = spectrum.real
        h_all = _delaymargin.mode_margins(spectrum, **params)[0]
        lam = float(spectrum[int(np.argmin(h_all))])
    h, omega = _delaymargin.mode_margins(np.array(lam), **params)
    return DelayMargin(float(h), float(omega), lam, method)


# -- closed forms of the models without delay ----------------------------------------------
def rprv_roots(lam, beta, b=0.0):
    """The two roots of the RPRV mode ``s^2 + (beta lambda + b) s + lambda``, the one with
    the larger real part first (shape ``lam.shape + (2,)``).

    Examples
    --------
    >>> import numpy as np, lattice_control as lc
    >>> s = lc.rprv_roots(0.3, 0.5)
    >>> bool(np.allclose(sorted(s, key=lambda z: z.imag), sorted(np.roots([1, 0.15, 0.3]), key=lambda z: z.imag)))
    True
    """
    lam = np.asarray(lam, dtype=float)
    model = _dynamics.ModalModel(b=float(b), beta=float(beta))
    roots = _modelroots.polynomial_roots(model, lam)
    order = np.argsort(-roots.real, axis=-1, kind='stable')
    return np.take_along_axis(roots, order, axis=-1)


def rprv_margin(lam_min, beta, b=0.0):
    """``-max Re`` of :func:`rprv_roots` at ``lam_min``: the RPRV margin when it is attained
    at the smallest eigenvalue (underdamped small modes; ``beta lam_min / 2`` for ``b = 0``).

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.rprv_margin(1e-4, 0.5) == 0.5 * 1e-4 / 2
    True
    """
    return float(-np.real(rprv_roots(lam_min, beta, b)[..., 0]))


def lag_stability_threshold(tau, b=0.0, beta=0.0, c=0.0):
    """The largest stable ``lambda`` of ``tau s^3 + s^2 + (b + c + beta lambda) s + lambda``
    (Routh-Hurwitz): ``(b + c) / (tau - beta)`` for ``tau > beta``, ``inf`` for ``tau <=
    beta`` with ``b + c >= 0`` (every ``lambda > 0`` stable; ``tau = beta`` needs ``b + c >
    0``).

    Examples
    --------
    >>> import numpy as np, lattice_control as lc
    >>> lam = lc.lag_stability_threshold(0.3, b=0.5, beta=0.2)
    >>> bool(np.isclose(lam, 5.0))
    True
    >>> bool(np.roots([0.3, 1, 0.5 + 0.2 * lam, lam]).real.max() < 1e-7)
    True
    """
    tau, b, beta, c = float(tau), float(b), float(beta), float(c)
    if b + c < 0:
        raise ValueError(f"lag_stability_threshold needs b + c >= 0 (a destabilizing "
                         f"absolute damping has a lower threshold), got b + c = {b + c!r}")
    if tau > beta:
        return (b + c) / (tau - beta)
    return math.inf if (tau < beta or b + c > 0) else 0.0


def critical_size(k0, b0, tau, *, beta=0.0, dim=1, velocity='absolute', max_side=1 << 30):
    """The smallest side ``n`` of the lattice ``(n,) * dim`` (references ``'x1+'``, symmetric
    gains) whose formation with lag `tau` is unstable, or None when every size is stable.

    The mode condition is :func:`lag_stability_threshold`; ``lambda_max(L_p)`` increases with
    ``n`` (computed exactly by the axis spectra) toward ``4 k0 dim``, so the critical ``n`` is
    found by bisection, and there is none when the threshold is at least ``4 k0 dim``.

    Parameters
    ----------
    k0, b0 : float
        Position gain and absolute damping (``velocity='absolute'`` or ``'mixed'``).
    tau : float
        Actuator lag.
    beta : float, optional
        Relative velocity gain (``velocity='mixed'``: ``bv0 = beta k0``).
    dim : int, optional
    velocity : {'absolute', 'mixed'}, optional

    Examples
    --------
    >>> import numpy as np, lattice_control as lc
    >>> n = lc.critical_size(1.0, 0.5, 0.2, dim=1)
    >>> def unstable(m):
    ...     f = lc.lattice_formation(m, k0=1.0, b0=0.5, lag=0.2)
    ...     return lc.stability_margin(f, method='dense').margin < 0
    >>> n, unstable(n - 1), unstable(n)
    (3, False, True)
    """
    threshold = lag_stability_threshold(tau, b=b0, beta=beta)
    bv = None if velocity == 'absolute' else beta * k0

    def lam_max(n):
        f = lattice_formation((n,) * dim, k0=k0, b0=b0, velocity=velocity, bv0=bv)
        return _modal.spectrum_bounds(f.axis_operators())[1]

    def unstable(n):
        return lam_max(n) >= threshold
    # Gershgorin: every row of a symmetric axis operator sums to at most 4 k0, so
    # lambda_max < 4 k0 dim for every size; below that bound the side is finite.
    if threshold >= 4 * k0 * dim:
        return None
    low, high = 2, 2
    while not unstable(high):
        if high >= max_side:
            return None
        low, high = high, min(2 * high, max_side)
    if unstable(low):
        return low
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if unstable(mid) else (mid, high)
    return high
