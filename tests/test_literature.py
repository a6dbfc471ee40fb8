import math

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sla
import scipy.optimize as so
import scipy.special as sp

import lattice_control as lc
import lattice_control.literature as lit


def _dense_per_vehicle_variance(formation):
    """trace(C P C^T)/N with A P + P A^T + B B^T = 0, from the matrix assembled here."""
    L = formation.laplacian.toarray()
    N = L.shape[0]
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -formation.uniform_damping * np.eye(N)]])
    B = np.vstack([np.zeros((N, N)), np.eye(N)])
    P = sla.solve_continuous_lyapunov(A, -B @ B.T)
    return np.trace(P[:N, :N]) / N


@pytest.mark.parametrize('shape', [(101,), (13, 12), (7, 6, 6)])
def test_coherence_matches_a_dense_lyapunov_solution(shape):
    k0, b0 = 0.01, 0.5
    n = shape[-1] if len(shape) > 1 else shape[0] - 1
    D = len(shape)
    study = lit.coherence_study({1: [n if D == 1 else 10, 20, 30],
                                 2: [n if D == 2 else 4, 5, 6],
                                 3: [n if D == 3 else 3, 4, 5]}, k0=k0, b0=b0)
    formation = lc.lattice_formation(shape, k0=k0, b0=b0)
    assert formation.N <= 1000
    assert study.series[f'N, {D}D'][0] == formation.N
    assert study.series[f'V, {D}D'][0] == pytest.approx(_dense_per_vehicle_variance(formation),
                                                        rel=1e-10)


def test_coherence_laws():
    k0, b0 = 0.01, 0.5
    study = lit.coherence_study({1: [10, 100, 1000], 2: [100, 300, 1000], 3: [40, 80, 160]},
                                k0=k0, b0=b0)
    N1 = study.series['N, 1D']
    # trace of the grounded path's inverse: sum_i i / k0 = N (N + 1) / (2 k0).
    assert np.allclose(study.series['V, 1D'], (N1 + 1) / (4 * k0 * b0), rtol=1e-12)
    one, two, three, limit = study.laws
    # The fit of the closed form's log-log slope over the same sizes (the +1 bends it at N=10).
    assert one.fitted == pytest.approx(np.polyfit(np.log(N1), np.log(N1 + 1), 1)[0], rel=1e-9)
    assert one.predicted == 1.0
    assert two.fitted == pytest.approx(1 / (8 * math.pi * k0 * b0), rel=0.02)
    assert abs(three.fitted) < 0.03
    # The 3-D values decrease toward Watson's limit from above.
    assert np.all(np.diff(study.series['V, 3D']) < 0) and np.all(study.series['V, 3D'] >
                                                                 limit.predicted)
    assert 'fitted' in repr(one) and 'LiteratureStudy coherence' in repr(study)


def test_watson_integral_against_its_bessel_form():
    # (1/pi^3) int dx/(3 - sum cos) = int_0^inf exp(-3t) I0(t)^3 dt (Watson 1939).
    value = si.quad(lambda t: sp.i0e(t) ** 3, 0, np.inf, limit=400, epsabs=0, epsrel=1e-12)[0]
    assert lit.watson_integral() == pytest.approx(value, rel=1e-8)


def test_bounded_margin_norm_against_mpmath_and_the_rate():
    from _mpreference import Case
    k0, b0, eps = 0.01, 0.05, 0.005
    study = lit.bounded_margin_study([11, 16, 21], k0=k0, b0=b0, eps=eps, slycot_max=11)
    # The margin saturates at b0/2 (underdamped slowest modes), independent of N.
    assert np.allclose(study.series['margin 1D'], b0 / 2, rtol=1e-12)
    assert np.allclose(study.series['margin 2D'], b0 / 2, rtol=1e-12)
    n1 = 21
    formation = lc.lattice_formation(n1, k0=k0, b0=b0, eps=eps)
    gains = formation.gains
    case = Case((n1,), 'x1+', [gains.full('forward', 0)], [gains.full('backward', 0)],
                np.full((n1,), b0), label='bounded margin n1=21')
    peak = lc.hinfnorm(formation)
    # 40-digit inverse at the package's peak frequency, and lower gains beside it.
    assert study.series['hinf 1D'][-1] == pytest.approx(case.mp_gain(peak.frequency), rel=1e-10)
    for w in (0.98 * peak.frequency, 1.02 * peak.frequency):
        assert case.mp_gain(w) < study.series['hinf 1D'][-1]
    rate, _ = lc.hinf_growth_rate(k0, b0, eps)
    assert study.laws[0].fitted == pytest.approx(rate, rel=0.02)
    assert study.laws[1].fitted == pytest.approx(rate, rel=0.02)
    assert any('SLICOT' in check for check in study.checks)


def test_bounded_margin_keeps_only_certified_norms():
    study = lit.bounded_margin_study([41, 111], slycot_max=0)
    assert np.isfinite(study.series['hinf 1D'][0]) and np.isnan(study.series['hinf 1D'][1])
    assert any('not certified from n1 = 111' in check for check in study.checks)


def test_higher_order_critical_sides_against_assembled_eig():
    study = lit.TINY['higher_order_sides']
    study = lit.higher_order_study(study)
    k0, b0, bv0, tau = 1.0, 0.7, 0.1, 0.3
    for D, n in study.parameters['critical n'].items():
        def rightmost(m):
            f = lc.lattice_formation((m,) * D, k0=k0, b0=b0, velocity='mixed', bv0=bv0,
                                     lag=tau)
            N = f.N
            I, Z = np.eye(N), np.zeros((N, N))
            K = f.velocity_laplacian.toarray() + b0 * I
            A = np.block([[Z, I, Z], [Z, Z, I],
                          [-f.laplacian.toarray() / tau, -K / tau, -I / tau]])
            return np.linalg.eigvals(A).real.max()
        assert rightmost(n) > -1e-12
        if n > 2:
            assert rightmost(n - 1) < 0


def test_delay_margin_study_limits():
    study = lit.delay_margin_study(lit.TINY['delay_sides'])
    # Absolute damping, D = 1: the limit is the mode margin at lambda = 4 k0,
    # h = arctan(b0 / omega) / omega with omega^2 = (sqrt(b0^4 + 4 lambda^2) - b0^2) / 2.
    omega = np.sqrt((np.sqrt(0.5 ** 4 + 4 * 16) - 0.25) / 2)
    assert study.series['h absolute limit, 1D'][0] == pytest.approx(
        np.arctan(0.5 / omega) / omega, rel=1e-9)
    for D in (1, 2, 3):
        for kind in ('absolute', 'relative'):
            h = study.series[f'h {kind}, {D}D']
            assert np.all(np.diff(h) < 0) and np.all(h > study.series[f'h {kind} limit, {D}D'])


# -- predecessor following against bidirectional control -----------------------------------
def _corner_gain_dense(L, b, w, first, last):
    """|e_last^T (L - w^2 I + j w b I)^{-1} e_first| from the matrix assembled in the test."""
    N = L.shape[0]
    M = L - w * w * np.eye(N) + 1j * w * b * np.eye(N)
    rhs = np.zeros(N, dtype=complex)
    rhs[first] = 1.0
    return abs(np.linalg.solve(M, rhs)[last])


def _platoon_laplacians(shape, k0):
    """Predecessor-following and symmetric L of a lattice led from x1+, from the definitions
    (vehicle i applies k0 toward i^{1+} only, or both ways; x2 symmetric both ways)."""
    from _mpdirected import laplacian
    mask = np.zeros(shape, dtype=bool)
    mask[-1] = True                                     # the reference face x1+
    ones = [np.full(shape, k0) for _ in shape]
    predecessor_backward = [np.zeros(shape)] + [np.full(shape, k0) for _ in shape[1:]]
    return (laplacian(shape, mask, ones, predecessor_backward),
            laplacian(shape, mask, ones, ones))


def test_predecessor_study_against_dense_inverses_and_mpmath():
    import mpmath as mp
    from _mpdirected import platoon_hinf
    k0, b0, width = 1.0, 1.0, 3
    study = lit.predecessor_study([8, 12], k0=k0, b0=b0, width=width, slycot_max=12)
    n = 12
    for D, shape in (('1D', (n + 1,)), ('2D', (n + 1, width))):
        pred, sym = _platoon_laplacians(shape, k0)
        first = (n - 1) * (width if D == '2D' else 1)
        for control, L in (('predecessor', pred), ('bidirectional', sym)):
            # The peak of the dense corner entry: a grid, then bounded Brent around its best.
            grid = np.concatenate([[0.0], np.linspace(0.005, 2.5, 500)])
            values = [_corner_gain_dense(L, b0, w, first, 0) for w in grid]
            best = int(np.argmax(values))
            peak = values[best]
            if best > 0:
                result = so.minimize_scalar(
                    lambda w: -_corner_gain_dense(L, b0, w, first, 0),
                    bounds=(grid[best - 1], grid[min(best + 1, grid.size - 1)]),
                    method='bounded', options={'xatol': 1e-12})
                peak = max(peak, -result.fun)
            assert study.series[f'{control} siso {D}'][-1] == pytest.approx(peak, rel=1e-10)
    # Predecessor following in 1-D peaks where |z| is least, bidirectional control at DC.
    assert study.series['predecessor siso 1D'][-1] == pytest.approx(
        _corner_gain_dense(_platoon_laplacians((n + 1,), k0)[0], b0,
                           math.sqrt(k0 - b0 * b0 / 2), n - 1, 0), rel=1e-12)
    assert study.series['bidirectional siso 1D'][-1] == pytest.approx(1 / k0, rel=1e-13)
    # The full norm of the 8-vehicle platoon against 40-digit power iteration in mpmath.
    gain, _ = platoon_hinf(8, k0, b0)
    assert study.series['predecessor full 1D'][0] == pytest.approx(float(gain), rel=1e-9)
    # First to last: k0^(n-1) / |z|^n at the least |z| = b0 sqrt(k0 - b0^2/4), in mpmath.
    with mp.workdps(40):
        exact = mp.mpf(k0) ** (n - 1) / (b0 * mp.sqrt(k0 - mp.mpf(b0) ** 2 / 4)) ** n
    assert study.series['predecessor siso 1D'][-1] == pytest.approx(float(exact), rel=1e-13)
    assert any('SLICOT' in check for check in study.checks)


def test_predecessor_full_norm_at_length_400_against_a_dense_svd():
    # Beyond the level-set certificate (gain ~ 4e25): sigma_max of the Toeplitz matrix of
    # entries (1/z) (k0/z)^m, formed entrywise here, at the study's frequency and beside it.
    import scipy.linalg
    k0 = b0 = 1.0
    n = 400
    study = lit.predecessor_study([300, 350, 400], k0=k0, b0=b0, width=2, slycot_max=0)
    lat = lc.Lattice(n + 1)
    peak = lc.hinfnorm(lc.Formation(lat, lc.predecessor_gains(lat, k0, b0)))

    def sigma(w):
        z = k0 - w * w + 1j * w * b0
        column = np.zeros(n, dtype=complex)
        column[0] = 1 / z
        row = (1 / z) * (k0 / z) ** np.arange(n)
        return scipy.linalg.svdvals(scipy.linalg.toeplitz(column, row))[0]

    assert study.series['predecessor full 1D'][-1] == pytest.approx(sigma(peak.frequency),
                                                                    rel=1e-11)
    for w in (0.999 * peak.frequency, 1.001 * peak.frequency):
        assert sigma(w) < study.series['predecessor full 1D'][-1]
    rate, _ = lc.predecessor_hinf_growth_rate(k0, b0)
    siso, full = study.laws[0], study.laws[1]
    assert siso.predicted == rate == pytest.approx(math.log(2 / math.sqrt(3)), rel=1e-15)
    assert siso.fitted == pytest.approx(rate, rel=1e-12)
    assert full.fitted == pytest.approx(rate, rel=1e-3)


def test_bidirectional_first_to_last_closed_form():
    # G_{last, first}(j w) = cosh(theta/2) / (k0 cosh((n + 1/2) theta)), 2 cosh theta =
    # 2 + p/k0, p = -w^2 + j w b0: against a dense solve, and bounded by its DC value 1/k0.
    k0, b0, n = 1.0, 1.0, 30
    _, sym = _platoon_laplacians((n + 1,), k0)
    grid = np.linspace(0.0, 2.5, 251)
    p = -grid ** 2 + 1j * grid * b0
    theta = np.arccosh(1 + p / (2 * k0))
    closed = np.abs(np.cosh(theta / 2) / (k0 * np.cosh((n + 0.5) * theta)))
    dense = np.array([_corner_gain_dense(sym, b0, w, n - 1, 0) for w in grid])
    assert np.allclose(closed, dense, rtol=1e-10)
    assert closed[0] == pytest.approx(1 / k0, rel=1e-14) and closed.max() <= 1 / k0 * (1 + 1e-14)
    study = lit.predecessor_study([10, 20, 30], k0=k0, b0=b0, width=2, slycot_max=0)
    bidirectional = {law.name: law for law in study.laws}
    assert bidirectional['bidirectional siso 1D'].fitted == pytest.approx(0.0, abs=1e-12)
    assert bidirectional['bidirectional last-last 1D'].fitted == pytest.approx(1.0, rel=1e-12)
    # 1/lambda_min = 1/(4 k0 sin^2(pi/(2(2n+1)))), fitted over n = 10, 20, 30.
    exact = 1 / (4 * k0 * np.sin(np.pi / (2 * (2 * study.series['n'] + 1))) ** 2)
    assert bidirectional['bidirectional full 1D'].fitted == pytest.approx(
        np.polyfit(np.log(study.series['n']), np.log(exact), 1)[0], rel=1e-10)
    assert np.allclose(study.series['bidirectional last-last 1D'], study.series['n'] / k0,
                       rtol=1e-12)


def test_predecessor_below_threshold_is_bounded_first_to_last():
    k0, b0 = 0.25, 1.0        # k0 <= b0^2/2: |z| >= k0, the corner peaks at DC with 1/k0
    study = lit.predecessor_study([10, 20], k0_below=k0, b0=b0, width=2, slycot_max=0)
    assert np.allclose(study.series['predecessor siso 1D, k0 below'], 1 / k0, rtol=1e-13)
    n = study.series['n']
    linear = 1 / (2 * k0 * np.sin(np.pi / (2 * (2 * n + 1))))      # predecessor_hinfnorm's form
    assert np.allclose(study.series['predecessor full 1D, k0 below'], linear, rtol=1e-10)


def test_module_docstring_table_fits_its_columns():
    """The RST simple table of the module docstring: no text in a column margin (the rule
    docutils reports as a malformed table), so every study's row is one row."""
    lines = lit.__doc__.splitlines()
    borders = [i for i, line in enumerate(lines) if line.startswith('===')]
    assert len(borders) == 2
    border = lines[borders[0]]
    assert lines[borders[1]] == border
    margins = [i for i, char in enumerate(border) if char == ' ']
    rows = lines[borders[0] + 1:borders[1]]
    for row in rows:
        assert len(row) <= len(border), row
        assert all(i >= len(row) or row[i] == ' ' for i in margins), row
    names = [row.split()[0] for row in rows if not row.startswith(' ')]
    assert ':func:`coherence_relative_study`' in names and len(names) == 6


def test_literature_studies_are_the_papers_study_class():
    """One Study class: the follow-up studies extend the paper's (same Comparison rows), and
    both keep their displays."""
    import dataclasses
    import lattice_control.paper as lp
    assert issubclass(lit.LiteratureStudy, lp.Study) and lit.Comparison is lp.Comparison
    common = [field.name for field in dataclasses.fields(lp.Study)]
    assert common == ['key', 'title', 'parameters', 'series', 'comparisons', 'slopes', 'notes']
    study = lit.LiteratureStudy('k', 'a title', {'n': [1, 2]}, source='a source',
                                series={'x': np.ones(2)})
    study.laws.append(lit.Law('slope', 'V ~ N', 'slope of log V', 1.0, 0.5, [10, 20]))
    study.comparisons.append(lit._row(study.laws[0]))
    assert repr(study) == "<LiteratureStudy k: 1 series; laws slope 0.5 vs 1>"
    assert study.comparisons[0] == lp.Comparison('slope (N = 10..20)', 'V ~ N', 1.0, 0.5,
                                                 note='slope of log V')
    paper_study = lp.Study('k', 'a title', {}, series={'x': np.ones(2)}, slopes={'s': (1, 2)})
    assert repr(paper_study) == "<Study k: 1 series, 0 comparisons, slopes s>"
    with pytest.raises(TypeError, match="source"):
        lit.LiteratureStudy('k', 'a title', {})
