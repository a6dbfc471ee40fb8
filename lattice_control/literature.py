"""Scaling laws of the literature that followed the paper, recomputed by lattice_control.

One function per study; each returns a :class:`LiteratureStudy`: the series, the law fitted
to the exact values, the law as its source states it, and the independent checks that were
run, all plain data.  :mod:`lattice_control.paper` lists these studies beside the paper's
own, so that ``lattice-control reproduce`` draws and reports them; nothing here plots.

================================ ==============================================================
:func:`bounded_margin_study`     fixed asymmetry: bounded margin, ``log ||G_we||_inf``
                                 linear in the length (Hao and Barooah; Herman et al.)
:func:`coherence_study`          per-vehicle variance ``||G_we||_2^2 / N`` against D
                                 (Bamieh, Jovanovic, Mitra and Patterson)
:func:`coherence_relative_study` the same with relative velocity feedback only
:func:`higher_order_study`       critical size of lagged vehicles (Tegling, Bamieh, Sandberg)
:func:`delay_margin_study`       the delay margin against N, D = 1, 2, 3
:func:`predecessor_study`        first-to-last ``||G||_inf``: geometric in N under predecessor
                                 following, bounded or polynomial bidirectional (Seiler et al.)
================================ ==============================================================
"""

import dataclasses
import math

import numpy as np

from . import _limits
from ._study import Comparison, Study
from .delays import (critical_size, delay_margin, delay_margin_limit, lag_stability_threshold,
                     mode_delay_margin)
from .exceptions import MethodNotApplicableError
from .fitting import fitted_slope
from .formation import Formation, lattice_formation
from .formulas import asymmetric_margin_limit, hinf_growth_rate, predecessor_hinf_growth_rate
from .gains import predecessor_gains
from .lattice import Lattice
from .stability import stability_margin
from .statesp import formation_ss, formation_to_ss
from .sysnorm import h2norm, hinfnorm, subset_hinfnorm

__all__ = ['Law', 'LiteratureStudy', 'bounded_margin_study', 'coherence_relative_study',
           'coherence_study',
           'higher_order_study', 'delay_margin_study',
           'watson_integral', 'DEFAULT', 'FULL', 'TINY']


@dataclasses.dataclass
class Law:
    """A scaling law: as its source states it, and as fitted to the exact values.

    Attributes
    ----------
    name : str
    published : str
        The law in the source's words (and the source).
    quantity : str
        What is fitted (``'slope of log V against log N'``, ...).
    predicted, fitted : float
        The law's value of that quantity, and the fit's.
    sizes : list of int
        The sizes the fit used.
    """

    name: str
    published: str
    quantity: str
    predicted: float
    fitted: float
    sizes: list

    @property
    def relative_difference(self):
        """``(predicted - fitted) / |fitted|`` (the sign convention of the report)."""
        return (self.predicted - self.fitted) / abs(self.fitted) if self.fitted else math.inf

    def __repr__(self):
        return (f"<Law {self.name}: fitted {self.fitted:.6g}, predicted {self.predicted:.6g} "
                f"({self.quantity}, N = {self.sizes[0]}..{self.sizes[-1]})>")


@dataclasses.dataclass
class LiteratureStudy(Study):
    """The recomputed data of one follow-up study: a :class:`lattice_control.paper.Study`
    with the source, laws and checks.

    Attributes
    ----------
    key, title : str
    parameters, series : dict
    comparisons, slopes, notes
        As in :class:`lattice_control.paper.Study` (the report's tables).
    source : str
        Where the law is published (keyword-only).
    laws : list of Law
    checks : list of str
        Each independent check that was run, with its numbers.
    """

    source: str = dataclasses.field(kw_only=True)
    laws: list = dataclasses.field(default_factory=list)
    checks: list = dataclasses.field(default_factory=list)

    def __repr__(self):
        laws = ', '.join(f"{law.name} {law.fitted:.4g} vs {law.predicted:.4g}"
                         for law in self.laws)
        return f"<LiteratureStudy {self.key}: {len(self.series)} series; laws {laws or 'none'}>"


#: Sizes of the default ``reproduce`` run (seconds).
DEFAULT = {'bounded_lengths': [11, 21, 31, 41], 'bounded_slycot_max': 31,
           'coherence_sides': {1: [10, 100, 1000, 10 ** 4, 10 ** 5, 10 ** 6],
                               2: [30, 100, 300, 1000, 3000, 10 ** 4],
                               3: [10, 20, 40, 80, 160, 320]},
           'higher_order_sides': {1: [2, 4, 6, 8, 12, 16], 2: [2, 3, 4, 6], 3: [2, 3, 4]},
           'delay_sides': {1: [10, 30, 100, 300, 1000], 2: [10, 30, 100, 300, 1000],
                           3: [10, 30, 100, 300, 1000]}}
#: Larger sizes (``--full``): the norm as long as it stays accurate (certified), the
#: variance up to ``N = 10^9`` in 2-D and 3-D (``10^7`` in 1-D, whose exact value is also
#: the closed form ``(N + 1)/(4 k0 b0)``).
FULL = {'bounded_lengths': [21, 41, 61, 71, 81, 91, 101, 121],
        'bounded_slycot_max': 61,
        'coherence_sides': {1: [10, 100, 1000, 10 ** 4, 10 ** 5, 10 ** 6, 10 ** 7],
                            2: [30, 100, 300, 1000, 3000, 10 ** 4, 31623],
                            3: [10, 20, 40, 80, 160, 320, 464, 1000]},
        'higher_order_sides': {1: [2, 4, 6, 8, 12, 16, 32, 64], 2: [2, 3, 4, 6, 8, 16],
                               3: [2, 3, 4, 6, 8]},
        'delay_sides': {1: [10, 30, 100, 300, 1000, 10 ** 4], 2: [10, 30, 100, 300, 1000, 31623],
                        3: [10, 30, 100, 300, 1000]}}
#: Test sizes.
TINY = {'bounded_lengths': [11, 16, 21], 'bounded_slycot_max': 11,
        'coherence_sides': {1: [10, 30, 100], 2: [6, 12, 24], 3: [4, 6, 8]},
        'higher_order_sides': {1: [4, 8], 2: [2, 3], 3: [2, 3]},
        'delay_sides': {1: [10, 30, 100], 2: [10, 30, 100], 3: [10, 30, 100]}}


def _fit_linear(x, y, tail=3):
    """Slope of ``y`` against ``x`` by least squares over the last `tail` points (``V`` against
    ``log N``: :func:`lattice_control.fitting.fitted_slope` fits ``log y`` only)."""
    x, y = np.asarray(x, dtype=float)[-tail:], np.asarray(y, dtype=float)[-tail:]
    if x.size < 2:
        return math.nan     # no trend from fewer than two accurate values
    return float(np.polyfit(x, y, 1)[0])


def bounded_margin_study(lengths=None, *, k0=0.01, b0=0.05, eps=0.005, eps_below=0.002,
                         slycot_max=None):
    """Fixed asymmetry: the margin stays bounded, ``log ||G_we||_inf`` grows linearly.

    Theorem 2's gains ``k0 +- eps`` at a fixed ``eps``, on 1-D platoons of ``n1`` nodes and
    on square 2-D lattices ``n1 x (n1 - 1)`` (Assumption 2), for ``n1`` in `lengths`.  Hao
    and Barooah (arXiv 1108.1844) show that the margin of such asymmetric control is bounded
    away from zero uniformly in N (:func:`lattice_control.asymmetric_margin_limit` gives the
    limit); Herman, Martinec, Hurak and Sebek (arXiv 1409.4605) show that the H-infinity norm
    of asymmetric bidirectional platoons grows exponentially in N.  The rate per node along
    ``x1`` is :func:`lattice_control.hinf_growth_rate` (nonzero iff
    ``eps > b0 sqrt(k0)/2``); `eps_below` is a value under that threshold, for contrast.

    The norm is kept only where it is computed accurately: where ``hinfnorm`` certifies its
    peak (a Hamiltonian level-set test that needs ``u * gain * ||L|| <= 1e-6``); beyond, the
    series holds NaN.  The 1-D norms up to ``n1 = slycot_max`` are checked against SLICOT
    (``control.linfnorm`` of the dense model).

    Parameters
    ----------
    lengths : list of int, optional
        Values of ``n1`` (default :data:`DEFAULT`).
    k0, b0, eps, eps_below : float
    slycot_max : int, optional
        Largest ``n1`` checked against SLICOT (skipped where slycot is not installed).

    Returns
    -------
    LiteratureStudy
        Series ``'n1'``, ``'N (1D)'``, ``'N (2D)'``, ``'margin 1D'``, ``'margin 2D'``,
        ``'margin limit'``, ``'hinf 1D'``, ``'hinf 2D'``, ``'hinf 1D, eps below'`` (NaN
        where not certified).

    Examples
    --------
    >>> import lattice_control.literature as lit
    >>> study = lit.bounded_margin_study([11, 16, 21], slycot_max=0)
    >>> law = study.laws[0]
    >>> bool(abs(law.fitted / law.predicted - 1) < 0.05)
    True
    """
    lengths = list(DEFAULT['bounded_lengths'] if lengths is None else lengths)
    slycot_max = DEFAULT['bounded_slycot_max'] if slycot_max is None else slycot_max
    rate, frequency = hinf_growth_rate(k0, b0, eps)
    limit = float(asymmetric_margin_limit(k0, b0, eps))
    names = ['margin 1D', 'margin 2D', 'hinf 1D', 'hinf 2D', 'hinf 1D, eps below']
    series = {name: [] for name in names}
    certified = {name: [] for name in names if name.startswith('hinf')}
    for n1 in lengths:
        cases = {'1D': lattice_formation(n1, k0=k0, b0=b0, eps=eps),
                 '2D': lattice_formation((n1, n1 - 1), k0=k0, b0=b0, eps=eps)}
        for D, formation in cases.items():
            series[f'margin {D}'].append(float(stability_margin(formation).margin))
            norm = hinfnorm(formation)
            certified[f'hinf {D}'].append(bool(norm.certified))
            series[f'hinf {D}'].append(float(norm.gain) if norm.certified else math.nan)
        below = hinfnorm(lattice_formation(n1, k0=k0, b0=b0, eps=eps_below))
        certified['hinf 1D, eps below'].append(bool(below.certified))
        series['hinf 1D, eps below'].append(float(below.gain) if below.certified else math.nan)
    n1 = np.array(lengths, dtype=float)
    series = {name: np.array(values) for name, values in series.items()}
    study = LiteratureStudy(
        'bounded_margin', 'Bounded margin, exploding ||G_we||_inf (fixed asymmetry)',
        source='Hao and Barooah, arXiv 1108.1844; Herman, Martinec, Hurak and Sebek, '
               'arXiv 1409.4605',
        parameters={'k0': k0, 'b0': b0, 'eps': eps, 'eps below': eps_below,
                    'threshold b0 sqrt(k0)/2': float(f"{b0 * math.sqrt(k0) / 2:.12g}"),
                    'n1': lengths},
        series={'n1': n1, 'N (1D)': n1 - 1, 'N (2D)': (n1 - 1) ** 2,
                'margin limit': np.full(n1.size, limit), **series})
    for D in ('1D', '2D'):
        good = np.isfinite(series[f'hinf {D}'])
        x, y = n1[good], series[f'hinf {D}'][good]
        # The rate r of ||G_we||_inf ~ C exp(r n1); no trend from fewer than two values.
        fitted = fitted_slope(x, y, tail=3, scale='semilog') if x.size >= 2 else math.nan
        study.laws.append(Law(
            f"log ||G_we||_inf, {D}",
            'exponential growth in N for asymmetric bidirectional control (Herman et al.); '
            'rate per node: hinf_growth_rate (pseudospectra of the Toeplitz operator)',
            'slope of log ||G_we||_inf against n1', rate, fitted,
            [int(n - 1) ** (1 if D == '1D' else 2) for n in x[-3:]]))
    study.laws.append(Law(
        'margin, 1D', 'bounded away from zero uniformly in N (Hao and Barooah): the limit '
        'asymmetric_margin_limit', 'margin at the largest n1', limit,
        float(series['margin 1D'][-1]), [int(lengths[-1]) - 1]))
    study.comparisons = [
        _row(law) for law in study.laws]
    good = np.isfinite(series['hinf 1D, eps below'])
    below_slope = fitted_slope(n1[good] - 1, series['hinf 1D, eps below'][good], tail=3)
    # Checks that do not use the package's norm.
    try:
        import control as ct
        worst, largest = 0.0, None
        for value, length in zip(series['hinf 1D'], lengths):
            if length > slycot_max or not np.isfinite(value):
                continue
            gpeak = float(ct.linfnorm(formation_ss(length, k0=k0, b0=b0, eps=eps))[0])
            worst, largest = max(worst, abs(value / gpeak - 1)), length
        if largest is not None:
            study.checks.append(
                f"1-D norms against SLICOT (control.linfnorm of the dense model) up to n1 = "
                f"{largest}: largest relative difference {worst:.2e}")
    except ImportError:
        study.checks.append('SLICOT check skipped: slycot is not installed')
    cut = [length for length, ok in zip(lengths, certified['hinf 1D']) if not ok]
    study.checks.append(
        "norms kept where hinfnorm certifies the peak (Hamiltonian level-set test, "
        "u gain ||L|| <= 1e-6); "
        + (f"not certified from n1 = {cut[0]} on (gain {_gain_at(lengths, cut[0], k0, b0, eps):.3g}):"
           " left out" if cut else "every size certified"))
    study.notes.append(
        f"With eps = {eps:g} above the threshold b0 sqrt(k0)/2 = {b0 * math.sqrt(k0) / 2:g} the "
        f"norm grows like exp(rate n1), rate = {rate:.5f} per node along x1 at w = "
        f"{frequency:.4f} rad/s: fitted {study.laws[0].fitted:.5f} (1-D) and "
        f"{study.laws[1].fitted:.5f} (2-D), relative differences "
        f"{study.laws[0].relative_difference:+.2e} and {study.laws[1].relative_difference:+.2e}."
        " In 1-D n1 - 1 = N, so log ||G_we||_inf is linear in N; on the square 2-D lattice it is"
        " linear in n1 - 1 = sqrt(N) (the worst block is the x1 platoon).")
    study.notes.append(
        f"The margin is bounded: it reaches {series['margin 1D'][-1]:.4g} (1-D) and "
        f"{series['margin 2D'][-1]:.4g} (2-D) against the limit {limit:.4g}. Above the "
        "threshold the limit is the saturated b0/2: lambda_inf = 2 k0 - 2 sqrt(k0^2 - eps^2) "
        ">= eps^2/k0 > b0^2/4 exactly when eps > b0 sqrt(k0)/2, so the slowest modes are "
        "underdamped whenever the norm explodes.")
    study.notes.append(
        f"Below the threshold (eps = {eps_below:g}) the peak stays at DC and the norm grows "
        f"polynomially: fitted log-log slope {below_slope:.3f} in N.")
    return study


def _gain_at(lengths, length, k0, b0, eps):
    return float(hinfnorm(lattice_formation(length, k0=k0, b0=b0, eps=eps)).gain)


def _row(law):
    return Comparison(f"{law.name} (N = {law.sizes[0]}..{law.sizes[-1]})", law.published,
                      law.predicted, law.fitted, note=law.quantity)


def watson_integral():
    """Watson's simple-cubic integral ``(1/pi^3) int_[0,pi]^3 dx / (3 - cos x1 - cos x2 - cos x3)``.

    The closed form ``sqrt(6)/(96 pi^3) Gamma(1/24) Gamma(5/24) Gamma(7/24) Gamma(11/24)``
    (Watson 1939; Glasser and Zucker 1977; three times it is the lattice Green's function
    ``1.516386...`` of the simple cubic lattice).

    Examples
    --------
    >>> import numpy as np
    >>> from lattice_control.literature import watson_integral
    >>> x = (np.arange(200) + 0.5) * np.pi / 200        # midpoint rule, singular corner
    >>> crude = np.mean(1 / (3 - np.cos(x)[:, None, None] - np.cos(x)[None, :, None]
    ...                      - np.cos(x)[None, None, :]))
    >>> print(f"{watson_integral():.6f} {crude:.2f}")
    0.505462 0.50
    """
    g = math.gamma
    return math.sqrt(6) / (96 * math.pi ** 3) * g(1 / 24) * g(5 / 24) * g(7 / 24) * g(11 / 24)


def _variance_series(study, sides, **model):
    """Series ``'N, {D}D'`` and ``'V, {D}D'``: the exact ``||G_we||_2^2 / N`` of the
    ``(n + 1) x n x ... x n`` lattices of `sides` (the structured H2 sum)."""
    for D in (1, 2, 3):
        sizes, values = [], []
        for n in sides[D]:
            formation = lattice_formation((n + 1,) + (n,) * (D - 1), **model)
            sizes.append(formation.N)
            values.append(float(h2norm(formation, method='structured')) ** 2 / formation.N)
        study.series[f'N, {D}D'] = np.array(sizes, dtype=float)
        study.series[f'V, {D}D'] = np.array(values)


def coherence_study(sides=None, *, k0=0.01, b0=0.5):
    """Per-vehicle variance ``||G_we||_2^2 / N`` for D = 1, 2, 3, absolute velocity damping.

    Bamieh, Jovanovic, Mitra and Patterson (IEEE TAC 2012, arXiv 1112.4011): with local
    feedback and absolute velocity damping the steady-state variance per vehicle under unit
    white disturbances grows like ``N`` in 1-D, like ``log N`` in 2-D and stays bounded in
    3-D (their tori; here the grounded lattices ``(n + 1) x n x ... x n`` of Assumption 2,
    symmetric gains).  The values are exact: ``h2norm``'s modal sum over the Kronecker
    spectrum.

    The constants follow from the modal sum ``V = (1/N) sum_k 1/(2 b0 lambda_k)``:
    ``V = (N + 1)/(4 k0 b0)`` exactly in 1-D (``trace L^{-1} = N (N + 1)/(2 k0)``);
    ``dV/d log N -> 1/(8 pi k0 b0)`` in 2-D; ``V -> W/(4 k0 b0)`` in 3-D with Watson's
    integral ``W`` (:func:`watson_integral`).

    Parameters
    ----------
    sides : dict, optional
        D -> list of ``n`` (default :data:`DEFAULT`).
    k0, b0 : float

    Returns
    -------
    LiteratureStudy
        Series ``'N, {D}D'`` and ``'V, {D}D'`` for D = 1, 2, 3.

    Examples
    --------
    >>> import lattice_control.literature as lit
    >>> study = lit.coherence_study({1: [10, 30, 100], 2: [6, 12, 24], 3: [4, 6, 8]})
    >>> print(f"{study.series['V, 1D'][-1]:.6f} {101 / (4 * 0.01 * 0.5):.6f}")
    5050.000000 5050.000000
    """
    sides = DEFAULT['coherence_sides'] if sides is None else sides
    study = LiteratureStudy(
        'coherence', 'Coherence: per-vehicle variance against dimension',
        source='Bamieh, Jovanovic, Mitra and Patterson, IEEE TAC 2012, arXiv 1112.4011',
        parameters={'k0': k0, 'b0': b0, 'lattices': '(n + 1) x n x ... x n, Assumption 2',
                    'n': {D: list(values) for D, values in sides.items()}})
    _variance_series(study, sides, k0=k0, b0=b0)
    N1, V1 = study.series['N, 1D'], study.series['V, 1D']
    N2, V2 = study.series['N, 2D'], study.series['V, 2D']
    N3, V3 = study.series['N, 3D'], study.series['V, 3D']
    limit3 = watson_integral() / (4 * k0 * b0)
    study.series['V, 3D limit'] = np.full(N3.size, limit3)
    study.laws += [
        Law('1D', 'V ~ N (Bamieh et al.)', 'slope of log V against log N', 1.0,
            fitted_slope(N1, V1, tail=3), N1[-3:].astype(int).tolist()),
        Law('2D', 'V ~ log N (Bamieh et al.); constant 1/(8 pi k0 b0) from the modal sum',
            'slope of V against log N', 1 / (8 * math.pi * k0 * b0),
            _fit_linear(np.log(N2), V2), N2[-3:].astype(int).tolist()),
        Law('3D', 'V bounded (Bamieh et al.)', 'slope of log V against log N', 0.0,
            fitted_slope(N3, V3, tail=3), N3[-3:].astype(int).tolist()),
        Law('3D limit', 'V -> W/(4 k0 b0), W Watson\'s integral (from the modal sum)',
            'V at the largest N', limit3, float(V3[-1]), [int(N3[-1])]),
    ]
    study.comparisons = [_row(law) for law in study.laws]
    study.checks.append(
        f"1-D against the closed form (N + 1)/(4 k0 b0): largest relative difference "
        f"{np.max(np.abs(V1 / ((N1 + 1) / (4 * k0 * b0)) - 1)):.2e}")
    slope3 = study.laws[2].fitted
    study.notes.append(
        f"Fitted 1-D exponent {study.laws[0].fitted:.6f} (law 1) over N = "
        f"{study.laws[0].sizes[0]}..{int(N1[-1])}; the exact V = (N+1)/(4 k0 b0) departs from a pure "
        "power by the +1 only.")
    study.notes.append(
        f"2-D: V grows like log N with fitted slope {study.laws[1].fitted:.5g} against "
        f"1/(8 pi k0 b0) = {study.laws[1].predicted:.5g} (relative difference "
        f"{study.laws[1].relative_difference:+.2%}) over N = {study.laws[1].sizes[0]}.."
        f"{int(N2[-1])}.")
    study.notes.append(
        f"3-D: the log-log slope falls to {slope3:.4f} (law 0: bounded; an exponent is not "
        "a relative quantity there) and V approaches Watson's W/(4 k0 b0) = "
        f"{limit3:.5g} from above, {study.laws[3].relative_difference:+.2%} off at N = "
        f"{int(N3[-1])}: the finite-size excess decays like N^(-1/3).")
    return study


def higher_order_study(sides=None, *, k0=1.0, b0=0.7, bv0=0.1, lag=0.3):
    """Higher-order vehicles: the critical size beyond which a lagged formation is unstable.

    Vehicles with an actuator lag ``tau`` (third-order modes ``tau s^3 + s^2 + (b0 + beta
    lambda) s + lambda``, ``beta = bv0 / k0``) are stable exactly while ``lambda_max(L_p) <
    b0 / (tau - beta)`` (Routh-Hurwitz, :func:`lattice_control.lag_stability_threshold`).
    ``lambda_max`` grows with the lattice toward ``4 k0 D``, so with ``tau > beta`` every
    large enough formation is unstable: the finite-size instability of higher-order
    consensus (Tegling, Bamieh and Sandberg, arXiv 1907.02465), here through ``lambda_max``.
    With relative velocity feedback alone (``b0 = 0``) the condition is ``beta > tau``, the
    same for every size.  Lattices ``(n,) * D``, references ``'x1+'``, symmetric gains.

    Parameters
    ----------
    sides : dict, optional
        D -> list of ``n`` for the margin series (default :data:`DEFAULT`).
    k0, b0, bv0, lag : float

    Returns
    -------
    LiteratureStudy
        Series ``'n, {D}D'`` and ``'margin, {D}D'`` (exact, structured), and in the
        parameters the critical side of each D.

    Examples
    --------
    The threshold is ``0.7 / (0.3 - 0.1) = 3.5``; a chain of ``n`` nodes (``m = n - 1``
    vehicles) has ``lambda_max = 4 k0 sin^2((2 m - 1) pi / (2 (2 m + 1)))``: 3.247 at ``n = 4``,
    3.532 at ``n = 5``:

    >>> import lattice_control.literature as lit
    >>> study = lit.higher_order_study({1: [4, 8], 2: [2, 3], 3: [2, 3]})
    >>> study.parameters['critical n']
    {1: 5, 2: 3, 3: 2}
    """
    sides = DEFAULT['higher_order_sides'] if sides is None else sides
    beta = bv0 / k0
    threshold = lag_stability_threshold(lag, b=b0, beta=beta)
    critical = {D: critical_size(k0, b0, lag, beta=beta, dim=D, velocity='mixed')
                for D in (1, 2, 3)}
    study = LiteratureStudy(
        'higher_order', 'Higher-order vehicles: critical size with actuator lag',
        source='Tegling, Bamieh and Sandberg, arXiv 1907.02465 (Routh-Hurwitz per mode)',
        parameters={'k0': k0, 'b0': b0, 'bv0': bv0, 'lag': lag,
                    'threshold b0/(tau - beta)': float(f"{threshold:.12g}"),
                    'critical n': critical,
                    'n': {D: list(values) for D, values in sides.items()}})

    def formation(n, D):
        return lattice_formation((n,) * D, k0=k0, b0=b0, velocity='mixed', bv0=bv0, lag=lag)
    for D in (1, 2, 3):
        values = [float(stability_margin(formation(n, D)).margin) for n in sides[D]]
        study.series[f'n, {D}D'] = np.array(sides[D], dtype=float)
        study.series[f'margin, {D}D'] = np.array(values)
    worst = []
    for D, n in critical.items():
        if n is None:
            continue
        # Dense eig on both sides of the critical side (a check that bypasses the modes).
        above = -float(stability_margin(formation(n, D), method='dense').margin)
        below = -float(stability_margin(formation(n - 1, D), method='dense').margin) \
            if n > 2 else -math.inf
        worst.append((D, n, below, above))
        if not (below < 0 <= above + 1e-12):
            raise AssertionError(f"critical size {n} in {D}-D not confirmed by dense eig")
    study.checks.append(
        "dense eig of A on both sides of each critical side: "
        + "; ".join(f"{D}-D n = {n}: max Re s = {below:.3g} at n - 1, {above:.3g} at n"
                    for D, n, below, above in worst))
    study.notes.append(
        f"With tau = {lag:g} > beta = {beta:g} the modes are stable exactly for lambda < "
        f"b0/(tau - beta) = {threshold:.4g}; lambda_max of (n,)*D grows to 4 k0 D = "
        f"{4 * k0:g} D, so the critical sides are {critical}.")
    return study


def delay_margin_study(sides=None, *, k0=1.0, b0=0.5):
    """The delay margin against N, D = 1, 2, 3, absolute and relative velocity feedback.

    A uniform delay on the relative measurements: each mode's delay margin is the closed form
    of :func:`lattice_control.mode_delay_margin` (the crossing frequency of ``s^2 + b s +
    (lambda + kappa s) e^{-s h}``), the formation's the minimum over the spectrum.  As the
    lattice ``(n + 1, n, ..., n)`` grows its spectrum fills ``(0, 4 k0 D)``: the delay margin
    decreases to :func:`lattice_control.delay_margin_limit` (positive: large formations keep
    a delay margin, unlike their stability margin), at the rate ``O(1/n^2)`` at which
    ``lambda_max`` approaches ``4 k0 D``.

    Returns
    -------
    LiteratureStudy
        Series ``'N, {D}D'``, ``'h {kind}, {D}D'`` and ``'h {kind} limit, {D}D'`` for
        ``kind`` in ``'absolute'``, ``'relative'``.

    Examples
    --------
    >>> import lattice_control.literature as lit
    >>> study = lit.delay_margin_study({1: [10, 30, 100], 2: [10, 30, 100], 3: [10, 30, 100]})
    >>> bool(all(abs(law.fitted + 2) < 0.1 for law in study.laws))
    True
    """
    sides = DEFAULT['delay_sides'] if sides is None else sides
    study = LiteratureStudy(
        'delay_margin', 'Delay margin against N (delay on the relative measurements)',
        source='crossing-frequency closed form per mode (this package); Hao and Barooah, arXiv '
               '1108.1844 (RPRV)',
        parameters={'k0': k0, 'b0': b0, 'lattices': '(n + 1) x n x ... x n, Assumption 2',
                    'n': {D: list(values) for D, values in sides.items()}})
    kinds = {'absolute': ({}, dict(b=b0)),
             'relative': ({'velocity': 'relative'}, dict(b=0.0, beta=b0 / k0))}
    checks = []
    for D in (1, 2, 3):
        for kind, (options, mode) in kinds.items():
            sizes, values = [], []
            for n in sides[D]:
                f = lattice_formation((n + 1,) + (n,) * (D - 1), k0=k0, b0=b0, **options)
                sizes.append(f.N)
                values.append(float(delay_margin(f)))
            limit = delay_margin_limit(lam_max=4 * k0 * D, **mode)
            study.series[f'N, {D}D'] = np.array(sizes, dtype=float)
            study.series[f'h {kind}, {D}D'] = np.array(values)
            study.series[f'h {kind} limit, {D}D'] = np.full(len(sizes), limit)
            gaps = np.array(values) - limit
            n = np.array(sides[D], dtype=float)
            study.laws.append(Law(
                f"h - h_inf, {kind}, {D}D", 'O(1/n^2): lambda_max(L_p) -> 4 k0 D at that rate',
                'slope of log(h - h_inf) against log n', -2.0,
                fitted_slope(n, gaps, tail=3), [int(x) for x in sizes[-3:]]))
        # The smallest lattice against dense eigenvalues of L_p and the per-mode form.
        f = lattice_formation((sides[D][0] + 1,) + (sides[D][0],) * (D - 1), k0=k0, b0=b0)
        if f.N <= _limits.STUDY_DENSE_CHECK_VEHICLES:
            lam = np.linalg.eigvalsh(f.laplacian.toarray())
            dense = float(np.min(mode_delay_margin(lam, b0)))
            checks.append(f"{D}-D N = {f.N}: relative difference "
                          f"{abs(study.series[f'h absolute, {D}D'][0] / dense - 1):.1e}")
    study.comparisons = [_row(law) for law in study.laws]
    study.checks.append("absolute damping, the smallest lattice against the per-mode closed "
                        "form over dense eigvalsh(L_p): " + "; ".join(checks))
    study.notes.append(
        "The delay margin decreases with N to a positive limit (the modes near lambda_max "
        "are the first to cross), approached like 1/n^2; relative velocity feedback keeps a "
        "larger delay margin (its small modes tolerate delays up to beta).")
    return study


# -- predecessor following against bidirectional control (Seiler, Pant and Hedrick) --------
#: Vehicles ``n`` along the predecessor axis x1, the width of the 2-D lattices, and the
#: largest 1-D ``n`` checked against SLICOT, per preset.  The full norm of predecessor
#: following passes 1e154 (where its square overflows and ``hinfnorm`` refuses) near
#: ``n = 2460`` at the default gains, the single-input single-output one 1.8e308 near 4930.
DEFAULT.update({'predecessor_lengths': [25, 100, 400, 800, 1600], 'predecessor_width': 4,
                'predecessor_slycot_max': 25})
FULL.update({'predecessor_lengths': [25, 50, 100, 200, 400, 800, 1600, 2400, 3200, 4800],
             'predecessor_width': 4, 'predecessor_slycot_max': 100})
TINY.update({'predecessor_lengths': [10, 20, 40], 'predecessor_width': 3,
             'predecessor_slycot_max': 20})


def _predecessor_formations(n, width, k0, b0):
    """Predecessor-following and symmetric formations of ``n`` vehicles along x1 (leader
    face ``x1+``), 1-D and ``(n + 1) x width``."""
    out = {}
    for D, shape in (('1D', (n + 1,)), ('2D', (n + 1, width))):
        lattice = Lattice(shape)
        out['predecessor', D] = Formation(lattice, predecessor_gains(lattice, k0, b0))
        out['bidirectional', D] = lattice_formation(shape, k0=k0, b0=b0)
    return out


def _first_and_last(n, width, D):
    """C-order numbers of the vehicle next to the leader and of the last one, on line 0."""
    if D == '1D':
        return n - 1, 0
    return (n - 1) * width, 0


def _norm_or_nan(function, *args):
    """The gain, or NaN where the norm leaves the floating-point range (refused)."""
    try:
        return float(function(*args).gain)
    except MethodNotApplicableError:
        return math.nan


def predecessor_study(lengths=None, *, k0=1.0, b0=1.0, k0_below=0.25, width=None,
                      slycot_max=None):
    """Predecessor following against bidirectional control: geometric against polynomial.

    Seiler, Pant and Hedrick (IEEE TAC 49(10), 2004) show that under predecessor following
    the H-infinity norm from the disturbance of the first vehicle (next to the leader) to
    the error of the last one grows geometrically in the number of vehicles, and far more
    slowly under bidirectional (symmetric) control.  Here for ``n`` vehicles along the
    predecessor axis x1 (leader face ``x1+``): 1-D platoons and ``(n + 1) x width`` 2-D
    lattices (x2 Neumann-Neumann, symmetric), both controls at the same ``k0``, ``b0``
    (absolute velocity damping), with that single-input single-output norm
    (:func:`lattice_control.sysnorm.subset_hinfnorm`) and the full ``||G_we||_inf`` beside it.

    Predecessor following: the entry ``m`` places above the diagonal of
    ``G(j w) = (z I - k0 S)^{-1}``, ``z = k0 - w^2 + j w b0``, is ``(1/z) (k0/z)^m``, so the
    first-to-last transfer is ``k0^(n-1) / z^n``, whose peak is where ``|z|`` is least:

        ||G_{last, first}||_inf = rho^n / k0,   rho = k0 / (b0 sqrt(k0 - b0^2/4))

    exactly, for every ``n``, when ``k0 > b0^2/2`` (then ``rho > 1``: the rate per vehicle is
    ``log rho``, :func:`lattice_control.predecessor_hinf_growth_rate`, shared by the full
    norm); for ``k0 <= b0^2/2`` ``|z| >= k0`` and the peak is ``1/k0`` at DC, bounded (the full
    norm grows linearly, :func:`lattice_control.predecessor_hinfnorm`).  On the 2-D lattice the
    x2 modes ``mu_m`` (eigenvectors ``u_m``) give ``sum_m u_m[0]^2 k0^(n-1) / (z + mu_m)^n``:
    the ``mu_0 = 0`` term ``rho^n / (width k0)`` dominates, at the same rate.

    Bidirectional control: with ``p = s^2 + b0 s`` and ``2 cosh(theta) = 2 + p/k0`` the
    platoon's recurrence gives ``G_{last, first} = cosh(theta/2) / (k0 cosh((n + 1/2) theta))``:
    ``1/k0`` at DC for every ``n`` (a constant force on the first vehicle moves the whole
    string behind it as one), and the peak stays there (checked, not proved): exponent 0.
    The full norm is ``1/lambda_min = 1 / (4 k0 sin^2(pi / (2 (2 n + 1)))) ~ (2 n + 1)^2 /
    (pi^2 k0)`` once ``lambda_min <= b0^2/2``: exponent 2; and the last vehicle's own
    disturbance reaches its error with the DC gain ``L^{-1}_{00} = n/k0``: exponent 1 (the
    linear and quadratic scalings of Herman, Martinec, Hurak and Sebek).  Seiler et al. state
    their bidirectional growth for relative velocity feedback; with absolute damping the
    first-to-last transfer is bounded.

    Parameters
    ----------
    lengths : list of int, optional
        Values of ``n`` (default :data:`DEFAULT`).
    k0, b0 : float
        Gains of both controls; the default ``k0 = b0 = 1`` is above ``b0^2/2`` (geometric
        growth, rate ``log(2/sqrt(3))``).
    k0_below : float
        A predecessor gain at or below ``b0^2/2`` (rate 0), for contrast.
    width : int, optional
        Vehicles along x2 of the 2-D lattices (default :data:`DEFAULT`).
    slycot_max : int, optional
        Largest 1-D ``n`` whose norms are checked against SLICOT (``control.linfnorm`` of the
        dense model; skipped where slycot is not installed).

    Returns
    -------
    LiteratureStudy
        Series ``'n'``, ``'N (1D)'``, ``'N (2D)'``; ``'{control} {norm} {D}'`` for control
        ``predecessor``/``bidirectional``, norm ``siso`` (first to last) /``full``, D
        ``1D``/``2D`` (NaN where the norm leaves the floating-point range);
        ``'bidirectional last-last 1D'``; ``'predecessor siso 1D, k0 below'`` and
        ``'predecessor full 1D, k0 below'``; ``'predecessor siso closed form'``.

    Examples
    --------
    >>> import math
    >>> import lattice_control.literature as lit
    >>> study = lit.predecessor_study([10, 20], width=2, slycot_max=0)
    >>> rate = math.log(2 / math.sqrt(3))
    >>> print(f"{study.laws[0].fitted:.12f} {rate:.12f}")
    0.143841036226 0.143841036226
    >>> study.series['bidirectional siso 1D'].round(12).tolist()
    [1.0, 1.0]
    """
    lengths = list(DEFAULT['predecessor_lengths'] if lengths is None else lengths)
    width = DEFAULT['predecessor_width'] if width is None else width
    slycot_max = DEFAULT['predecessor_slycot_max'] if slycot_max is None else slycot_max
    rate, frequency = predecessor_hinf_growth_rate(k0, b0)
    rate_below, _ = predecessor_hinf_growth_rate(k0_below, b0)
    names = [f'{control} {norm} {D}' for control in ('predecessor', 'bidirectional')
             for norm in ('siso', 'full') for D in ('1D', '2D')]
    names += ['bidirectional last-last 1D', 'predecessor siso 1D, k0 below',
              'predecessor full 1D, k0 below']
    series = {name: [] for name in names}
    for n in lengths:
        formations = _predecessor_formations(n, width, k0, b0)
        for (control, D), formation in formations.items():
            first, last = _first_and_last(n, width, D)
            series[f'{control} siso {D}'].append(
                _norm_or_nan(subset_hinfnorm, formation, first, last))
            series[f'{control} full {D}'].append(_norm_or_nan(hinfnorm, formation))
        series['bidirectional last-last 1D'].append(
            _norm_or_nan(subset_hinfnorm, formations['bidirectional', '1D'], 0, 0))
        below = _predecessor_formations(n, width, k0_below, b0)['predecessor', '1D']
        series['predecessor siso 1D, k0 below'].append(
            _norm_or_nan(subset_hinfnorm, below, n - 1, 0))
        series['predecessor full 1D, k0 below'].append(_norm_or_nan(hinfnorm, below))
    n_values = np.array(lengths, dtype=float)
    series = {name: np.array(values) for name, values in series.items()}
    with np.errstate(over='ignore'):
        closed = np.exp(rate * n_values) / k0
    study = LiteratureStudy(
        'predecessor', 'Predecessor following against bidirectional control',
        source='Seiler, Pant and Hedrick, IEEE TAC 49(10), 2004; Herman, Martinec, Hurak and '
               'Sebek, IEEE TAC 60(8), 2015',
        parameters={'k0': k0, 'b0': b0, 'k0 below': k0_below, 'threshold b0^2/2': b0 * b0 / 2,
                    'n': lengths, 'lattices': f'(n + 1) and (n + 1) x {width}, leader face x1+',
                    'siso': 'disturbance of the vehicle next to the leader to the error of the '
                            'last'},
        series={'n': n_values, 'N (1D)': n_values, 'N (2D)': n_values * width, **series,
                'predecessor siso closed form': np.where(closed < np.inf, closed, np.nan)})
    for name in ('predecessor siso 1D', 'predecessor full 1D', 'predecessor siso 2D',
                 'predecessor full 2D'):
        study.laws.append(_tail_law(
            name, n_values, series[name], 'semilog', rate,
            'geometric growth in the number of vehicles under predecessor following (Seiler '
            'et al.); rate log rho (predecessor_hinf_growth_rate)',
            'slope of log ||G||_inf against n'))
    for name, exponent, published in [
            ('bidirectional full 1D', 2.0, 'polynomial (Seiler et al.); 1/lambda_min ~ '
                                           '(2n+1)^2/(pi^2 k0): quadratic (Herman et al.)'),
            ('bidirectional full 2D', 2.0, 'as 1-D: the x2 axis adds 0 to lambda_min'),
            ('bidirectional siso 1D', 0.0, 'first to last: 1/k0 at DC for every n, the peak'),
            ('bidirectional siso 2D', 0.0, 'first to last: 1/(width k0) at DC, the peak'),
            ('bidirectional last-last 1D', 1.0, 'the last vehicle to itself: n/k0 at DC '
                                                '(linear, Herman et al.)')]:
        study.laws.append(_tail_law(name, n_values, series[name], 'loglog', exponent,
                                    published, 'slope of log ||G||_inf against log n'))
    study.laws.append(_tail_law(
        'predecessor full 1D, k0 below', n_values, series['predecessor full 1D, k0 below'],
        'loglog', 1.0, 'k0 <= b0^2/2: 1/(2 k0 sin(pi/(2(2n+1)))), linear '
        '(predecessor_hinfnorm)', 'slope of log ||G||_inf against log n'))
    study.comparisons = [_row(law) for law in study.laws]
    _predecessor_checks(study, lengths, width, k0, b0, k0_below, slycot_max, closed)
    siso, full = study.laws[0], study.laws[1]
    study.notes.append(
        f"Predecessor following at k0 = {k0:g}, b0 = {b0:g} (k0 > b0^2/2 = {b0 * b0 / 2:g}): the "
        f"first-to-last norm is rho^n / k0 exactly, fitted rate {siso.fitted:.9f} against log "
        f"rho = {rate:.9f} per vehicle, peak at w = sqrt(k0 - b0^2/2) = {frequency:.6f} rad/s; "
        f"the full norm shares the rate (fitted {full.fitted:.6f}, "
        f"{full.relative_difference:+.1e}) with a prefactor "
        f"{_last_finite(series['predecessor full 1D'] / series['predecessor siso 1D']):.4g}"
        " times the corner entry. The 2-D lattice grows at the same rate per vehicle along x1 "
        f"(its first-to-last norm is 1/{width} of the platoon's: the mu_0 = 0 x2 mode).")
    bi_full, bi_siso, bi_last = study.laws[4], study.laws[6], study.laws[8]
    study.notes.append(
        f"Bidirectional control at the same gains: the full norm grows like n^2 (fitted "
        f"{bi_full.fitted:.5f}, the (2n+1)^2 bends it below 2 by about 1/(2n)), the last "
        f"vehicle's own transfer like n (fitted {bi_last.fitted:.5f}), and the first-to-last "
        f"transfer stays at 1/k0 = {1 / k0:g} (fitted exponent {bi_siso.fitted:.2e}): with "
        "absolute velocity damping the leader's neighbour cannot excite the tail more than "
        "a constant force does.")
    below = study.laws[-1]
    study.notes.append(
        f"Below the threshold (k0 = {k0_below:g} <= b0^2/2, rate {rate_below:g}) predecessor "
        "following no longer amplifies: the first-to-last norm is 1/k0 at DC for every n "
        f"(largest value {np.nanmax(series['predecessor siso 1D, k0 below']):.12g}) and the "
        f"full norm grows linearly (fitted exponent {below.fitted:.5f}).")
    return study


def _tail_law(name, x, y, scale, predicted, published, quantity, tail=3):
    """A :class:`Law` fitted over the last `tail` finite values (NaN from fewer than two)."""
    good = np.isfinite(y)
    x, y = x[good][-tail:], y[good][-tail:]
    fitted = fitted_slope(x, y, scale=scale) if x.size >= 2 else math.nan
    return Law(name, published, quantity, predicted, fitted, [int(v) for v in x])


def _last_finite(values):
    values = np.asarray(values)[np.isfinite(values)]
    return float(values[-1]) if values.size else math.nan


def _bidirectional_corner_dc(n, width, k0):
    """DC gain from the first vehicle of x2 line 0 to the last, symmetric ``(n + 1) x width``.

    Over the Neumann-Neumann x2 modes ``mu_m = 2 k0 (1 - cos(pi m / width))``, ``u_m[0]^2 =
    (2 - [m = 0]) cos^2(pi m / (2 width)) / width``, each platoon block contributes
    ``cosh(theta/2) / (k0 cosh((n + 1/2) theta))`` with ``cosh(theta) = 1 + mu_m / (2 k0)``,
    written with ``exp(-theta)`` so that long platoons do not overflow.
    """
    m = np.arange(width)
    mu = 2 * k0 * (1 - np.cos(np.pi * m / width))
    weight = np.where(m == 0, 1.0, 2.0) * np.cos(np.pi * m / (2 * width)) ** 2 / width
    theta = np.arccosh(1 + mu / (2 * k0))
    block = np.exp(-n * theta) * (1 + np.exp(-theta)) / (1 + np.exp(-(2 * n + 1) * theta))
    return float(np.sum(weight * block) / k0)


def _predecessor_checks(study, lengths, width, k0, b0, k0_below, slycot_max, closed):
    """Closed forms and SLICOT, appended to ``study.checks``."""
    series, n = study.series, study.series['n']
    good = np.isfinite(series['predecessor siso 1D']) & np.isfinite(closed)
    study.checks.append(
        "1-D first-to-last norm of predecessor following against the closed form rho^n / k0, "
        f"n = {int(n[good][0])}..{int(n[good][-1])} (up to "
        f"{series['predecessor siso 1D'][good][-1]:.3g}): largest relative difference "
        f"{np.max(np.abs(series['predecessor siso 1D'][good] / closed[good] - 1)):.2e}")
    lam = 4 * k0 * np.sin(np.pi / (2 * (2 * n + 1))) ** 2
    study.checks.append(
        "bidirectional full norm against 1/lambda_min = 1/(4 k0 sin^2(pi/(2(2n+1)))), 1-D and "
        "2-D: largest relative difference "
        f"{np.max(np.abs(np.concatenate([series['bidirectional full 1D'], series['bidirectional full 2D']]) * np.tile(lam, 2) - 1)):.2e}")
    dc2 = np.array([_bidirectional_corner_dc(int(m), width, k0) for m in n])
    study.checks.append(
        "bidirectional first-to-last (1/k0, 1-D; the x2 mode sum of cosh(theta/2) / (k0 "
        "cosh((n + 1/2) theta)), 2-D) and last-to-last (n/k0) against their DC values: "
        "largest relative differences "
        f"{np.max(np.abs(series['bidirectional siso 1D'] * k0 - 1)):.1e}, "
        f"{np.max(np.abs(series['bidirectional siso 2D'] / dc2 - 1)):.1e}, "
        f"{np.max(np.abs(series['bidirectional last-last 1D'] * k0 / n - 1)):.1e} "
        "(LU of L at DC: about eps cond(L) ~ eps n^2)")
    try:
        import control as ct
    except ImportError:     # pragma: no cover - control is a dependency
        return
    try:
        import slycot  # noqa: F401
    except ImportError:
        study.checks.append('SLICOT check skipped: slycot is not installed')
        return
    worst, largest, where = 0.0, None, None
    for index, length in enumerate(lengths):
        if length > slycot_max:
            continue
        lattice = Lattice(length + 1)
        cases = {'predecessor': Formation(lattice, predecessor_gains(lattice, k0, b0)),
                 'bidirectional': lattice_formation(length + 1, k0=k0, b0=b0)}
        for control, formation in cases.items():
            for norm, subsets in (('siso', {'disturbance_vehicles': [length - 1],
                                            'output_vehicles': [0]}), ('full', {})):
                value = series[f'{control} {norm} 1D'][index]
                gpeak = float(ct.linfnorm(formation_to_ss(formation, **subsets), 1e-12)[0])
                if abs(value / gpeak - 1) >= worst:
                    worst, where = abs(value / gpeak - 1), f"{control} {norm}, n = {length}"
        largest = length
    if largest is not None:
        study.checks.append(
            f"1-D norms (both controls, first-to-last and full) against SLICOT "
            f"(control.linfnorm of the dense model) up to n = {largest}: largest relative "
            f"difference {worst:.2e} ({where}; AB13DD is backward stable only, and the "
            "first-to-last value matches rho^n / k0 to rounding)")


# -- coherence with relative velocity feedback (Bamieh et al.) ---------------------------

DEFAULT['coherence_relative_sides'] = {1: [10, 100, 1000, 10 ** 4, 10 ** 5],
                                       2: [30, 100, 300, 1000], 3: [10, 20, 40, 80, 100]}
FULL['coherence_relative_sides'] = {1: [10, 100, 1000, 10 ** 4, 10 ** 5, 10 ** 6],
                                    2: [30, 100, 300, 1000, 3000],
                                    3: [10, 20, 40, 80, 160, 320]}
TINY['coherence_relative_sides'] = {1: [10, 30, 100], 2: [6, 12, 24], 3: [4, 6, 8]}


def coherence_relative_study(sides=None, *, k0=0.01, bv=0.5):
    """Per-vehicle variance ``||G_we||_2^2 / N`` for D = 1, 2, 3 with relative velocity
    feedback only (``velocity='relative'``, no absolute damping).

    Bamieh, Jovanovic, Mitra and Patterson (IEEE TAC 2012, arXiv 1112.4011) show that with
    relative velocity feedback the coherence is worse: the variance per vehicle grows like
    ``N^3`` in 1-D, ``N`` in 2-D and ``N^(1/3)`` in 3-D (bounded only from D = 5 on).  Here
    the velocity gains equal ``bv / k0`` times the position gains, so every mode
    ``1 / (s^2 + (bv / k0) lambda s + lambda)`` has ``H2^2 = k0 / (2 bv lambda^2)`` and

        V = (1/N) sum_k k0 / (2 bv lambda_k^2) = k0 trace(L^{-2}) / (2 bv N).

    Exponents: the modes of a side-``n`` lattice are ``lambda ~ k0 pi^2 |m|^2 / n^2`` over
    wavenumbers ``m`` in ``{1..n}^D``, so ``sum 1/lambda^2 ~ n^4 sum_m |m|^(-4) / k0^2``,
    where ``sum |m|^(-4)`` over ``|m| <= n`` converges for ``D < 4``: ``V ~ n^(4 - D) =
    N^((4 - D) / D)``, exponents 3, 1 and 1/3.  In 1-D exactly (grounded platoon,
    ``(L^{-1})_ij = min(i, j) / k0``): ``V = (n + 1)(n^2 + n + 1) / (12 k0 bv)``.  The values
    are exact: ``h2norm``'s per-mode sum over the Kronecker spectrum.

    Parameters
    ----------
    sides : dict, optional
        D -> list of ``n`` (default :data:`DEFAULT`'s ``'coherence_relative_sides'``).
    k0, bv : float

    Returns
    -------
    LiteratureStudy
        Series ``'N, {D}D'`` and ``'V, {D}D'`` for D = 1, 2, 3.

    Examples
    --------
    >>> import lattice_control.literature as lit
    >>> study = lit.coherence_relative_study({1: [10, 30, 100], 2: [6, 12, 24], 3: [4, 6, 8]})
    >>> n = 100
    >>> closed = (n + 1) * (n * n + n + 1) / (12 * 0.01 * 0.5)
    >>> bool(abs(study.series['V, 1D'][-1] / closed - 1) < 1e-12)
    True
    """
    sides = DEFAULT['coherence_relative_sides'] if sides is None else sides
    study = LiteratureStudy(
        'coherence_relative',
        'Coherence with relative velocity feedback: per-vehicle variance against dimension',
        source='Bamieh, Jovanovic, Mitra and Patterson, IEEE TAC 2012, arXiv 1112.4011',
        parameters={'k0': k0, 'bv': bv, 'velocity': 'relative',
                    'lattices': '(n + 1) x n x ... x n, Assumption 2',
                    'n': {D: list(values) for D, values in sides.items()}})
    _variance_series(study, sides, k0=k0, b0=bv, velocity='relative')
    for D, exponent in ((1, 3.0), (2, 1.0), (3, 1.0 / 3.0)):
        N, V = study.series[f'N, {D}D'], study.series[f'V, {D}D']
        study.laws.append(Law(f'{D}D', f'V ~ N^{exponent:.3g} (Bamieh et al., relative '
                                       'velocity feedback)',
                              'slope of log V against log N', exponent,
                              fitted_slope(N, V, tail=3), N[-3:].astype(int).tolist()))
    study.comparisons = [_row(law) for law in study.laws]
    n1 = study.series['N, 1D']
    closed = (n1 + 1) * (n1 * n1 + n1 + 1) / (12 * k0 * bv)
    study.checks.append(
        f"1-D against the closed form (n + 1)(n^2 + n + 1)/(12 k0 bv): largest relative "
        f"difference {np.max(np.abs(study.series['V, 1D'] / closed - 1)):.2e}")
    study.notes.append(
        "Relative velocity feedback raises every exponent against absolute damping (1, log, "
        "bounded): the low modes are damped only in proportion to lambda, so each carries "
        "1/lambda^2 instead of 1/lambda.  The fitted 3-D slope approaches 1/3 as the "
        "finite-size terms decay.")
    return study
