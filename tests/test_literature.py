import math

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sla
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
