"""Scaling laws of the literature that followed the paper, recomputed by lattice_control.

One function per study; each returns a :class:`LiteratureStudy`: the series, the law fitted
to the exact values, the law as its source states it, and the independent checks that were
run, all plain data.  :mod:`lattice_control.paper` lists these studies beside the paper's
own, so that ``lattice-control reproduce`` draws and reports them; nothing here plots.

========================== ========================================================
:func:`bounded_margin_study` fixed asymmetry: bounded margin, ``log ||G_we||_inf``
                             linear in the length (Hao and Barooah; Herman et al.)
:func:`coherence_study`      per-vehicle variance ``||G_we||_2^2 / N`` against D
                             (Bamieh, Jovanovic, Mitra and Patterson)
========================== ========================================================
"""

import dataclasses
import math

import numpy as np

from .fitting import fitted_slope
from .formation import lattice_formation
from .formulas import asymmetric_margin_limit, hinf_growth_rate
from .stability import stability_margin
from .sysnorm import h2norm, hinfnorm

__all__ = ['Law', 'LiteratureStudy', 'bounded_margin_study', 'coherence_relative_study',
           'coherence_study',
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
class LiteratureStudy:
    """The recomputed data of one follow-up study (the fields of
    :class:`lattice_control.paper.Study`, plus the source, laws and checks).

    Attributes
    ----------
    key, title, source : str
    parameters, series : dict
    laws : list of Law
    checks : list of str
        Each independent check that was run, with its numbers.
    comparisons, slopes, notes
        As in :class:`lattice_control.paper.Study` (the report's tables).
    """

    key: str
    title: str
    source: str
    parameters: dict
    series: dict = dataclasses.field(default_factory=dict)
    laws: list = dataclasses.field(default_factory=list)
    checks: list = dataclasses.field(default_factory=list)
    comparisons: list = dataclasses.field(default_factory=list)
    slopes: dict = dataclasses.field(default_factory=dict)
    notes: list = dataclasses.field(default_factory=list)

    def __repr__(self):
        laws = ', '.join(f"{law.name} {law.fitted:.4g} vs {law.predicted:.4g}"
                         for law in self.laws)
        return f"<LiteratureStudy {self.key}: {len(self.series)} series; laws {laws or 'none'}>"


#: Sizes of the default ``reproduce`` run (seconds).
DEFAULT = {'bounded_lengths': [11, 21, 31, 41], 'bounded_slycot_max': 31,
           'coherence_sides': {1: [10, 100, 1000, 10 ** 4, 10 ** 5, 10 ** 6],
                               2: [30, 100, 300, 1000, 3000, 10 ** 4],
                               3: [10, 20, 40, 80, 160, 320]},
           'coherence_relative_sides': {1: [10, 100, 1000, 10 ** 4, 10 ** 5],
                                        2: [30, 100, 300, 1000],
                                        3: [10, 20, 40, 80, 100]}}
#: Larger sizes (``--full``): the norm as long as it stays accurate (certified), the
#: variance up to ``N = 10^9`` in 2-D and 3-D (``10^7`` in 1-D, whose exact value is also
#: the closed form ``(N + 1)/(4 k0 b0)``).
FULL = {'bounded_lengths': [21, 41, 61, 71, 81, 91, 101, 121],
        'bounded_slycot_max': 61,
        'coherence_sides': {1: [10, 100, 1000, 10 ** 4, 10 ** 5, 10 ** 6, 10 ** 7],
                            2: [30, 100, 300, 1000, 3000, 10 ** 4, 31623],
                            3: [10, 20, 40, 80, 160, 320, 464, 1000]},
        'coherence_relative_sides': {1: [10, 100, 1000, 10 ** 4, 10 ** 5, 10 ** 6],
                                     2: [30, 100, 300, 1000, 3000],
                                     3: [10, 20, 40, 80, 160, 320]}}
#: Test sizes.
TINY = {'bounded_lengths': [11, 16, 21], 'bounded_slycot_max': 11,
        'coherence_sides': {1: [10, 30, 100], 2: [6, 12, 24], 3: [4, 6, 8]},
        'coherence_relative_sides': {1: [10, 30, 100], 2: [6, 12, 24], 3: [4, 6, 8]}}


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
        'Hao and Barooah, arXiv 1108.1844; Herman, Martinec, Hurak and Sebek, arXiv 1409.4605',
        {'k0': k0, 'b0': b0, 'eps': eps, 'eps below': eps_below,
         'threshold b0 sqrt(k0)/2': float(f"{b0 * math.sqrt(k0) / 2:.12g}"), 'n1': lengths},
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
        from .statesp import formation_ss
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
    from .paper import Comparison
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
        'Bamieh, Jovanovic, Mitra and Patterson, IEEE TAC 2012, arXiv 1112.4011',
        {'k0': k0, 'b0': b0, 'lattices': '(n + 1) x n x ... x n, Assumption 2',
         'n': {D: list(values) for D, values in sides.items()}})
    for D in (1, 2, 3):
        sizes, values = [], []
        for n in sides[D]:
            formation = lattice_formation((n + 1,) + (n,) * (D - 1), k0=k0, b0=b0)
            sizes.append(formation.N)
            values.append(float(h2norm(formation, method='structured')) ** 2 / formation.N)
        study.series[f'N, {D}D'] = np.array(sizes, dtype=float)
        study.series[f'V, {D}D'] = np.array(values)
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
        'Bamieh, Jovanovic, Mitra and Patterson, IEEE TAC 2012, arXiv 1112.4011',
        {'k0': k0, 'bv': bv, 'velocity': 'relative',
         'lattices': '(n + 1) x n x ... x n, Assumption 2',
         'n': {D: list(values) for D, values in sides.items()}})
    for D in (1, 2, 3):
        sizes, values = [], []
        for n in sides[D]:
            formation = lattice_formation((n + 1,) + (n,) * (D - 1), k0=k0, b0=bv,
                                          velocity='relative')
            sizes.append(formation.N)
            values.append(float(h2norm(formation, method='structured')) ** 2 / formation.N)
        study.series[f'N, {D}D'] = np.array(sizes, dtype=float)
        study.series[f'V, {D}D'] = np.array(values)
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
