"""Tests of the paper's closed forms (lattice_control.formulas) against exact numerics.

The exact margins here are computed independently of lattice_control's solvers: the axis
operators of separable formations are symmetrized by hand and handed to LAPACK's symmetric
tridiagonal eigensolver (absolute error ~1e-16 ||L||, i.e. relative 1e-10 on the smallest
eigenvalues used below), or dense numpy eig is used on small formations.
"""

import warnings

import numpy as np
import pytest
import scipy.linalg as la
from hypothesis import assume, given, strategies as st

import lattice_control as lc

K0, B0 = 0.01, 0.5          # the gains of Figs. Eig-trend-early and mistuned-lseig-compare


# -- independent exact references ----------------------------------------------------------
def least_axis_eigenvalue(op):
    """Least eigenvalue of a tridiagonal axis operator, via its symmetrization."""
    off = -np.sqrt(np.asarray(op.upper) * np.asarray(op.lower))
    if len(op.diagonal) == 1:
        return float(op.diagonal[0])
    return la.eigh_tridiagonal(np.asarray(op.diagonal), off, eigvals_only=True, select='i',
                               select_range=(0, 0))[0]


def exact_least_eigenvalue(formation):
    """Least eigenvalue of a separable formation's L: the sum of the axes' least ones."""
    return sum(least_axis_eigenvalue(op) for op in formation.axis_operators())


def margin(lam, b0):
    """-Re s+ of s^2 + b0 s + lam = 0, formed without cancellation."""
    if b0 * b0 < 4 * lam:
        return b0 / 2
    return 2 * lam / (b0 + np.sqrt(b0 * b0 - 4 * lam))


def exact_margin(formation, b0):
    return margin(exact_least_eigenvalue(formation), b0)


def mistuned_formation(shape, eps, k0=K0, b0=B0):
    """Theorem 2's gains k0 +- eps along x1, allowing eps < 0 (for central differences)."""
    lat = lc.Lattice(shape)
    D = lat.ndim
    return lc.Formation(lat, lc.Gains(lat, [k0 + eps] + [k0] * (D - 1),
                                      [k0 - eps] + [k0] * (D - 1), b0))


def dirichlet_formation(n, eps, k0=K0, b0=B0):
    """The all-Dirichlet (n + 2) x (n + 2) design k0 +- 2 eps (H(x_d - 1/2) - 1/2), any sign."""
    lat = lc.Lattice((n + 2, n + 2), references='all')
    shift = [2 * eps * (np.heaviside(x - 0.5, 0.5) - 0.5) for x in lat.grid()]
    return lc.Formation(lat, lc.Gains(lat, [k0 + s for s in shift], [k0 - s for s in shift],
                                      b0))


def margin_derivative(make, eps=1e-6 * K0):
    """dS/d eps at 0 by central differences at +-eps (error O(eps^2), not O(eps))."""
    return (exact_margin(make(eps), B0) - exact_margin(make(-eps), B0)) / (2 * eps)


def slope(x, y):
    """Least-squares slope of log|y| against log x."""
    return np.polyfit(np.log(x), np.log(np.abs(y)), 1)[0]


# -- Theorem 1 and Corollary 1 ---------------------------------------------------------------
def test_theorem1_error_against_discrete_model_is_third_order():
    # Issue 3: the error is O(1/n1^3) (relative about -1/(n1 - 1)), not the printed O(1/n1^4).
    m = np.array([25, 50, 100, 200, 400, 800])            # m = n1 - 1
    exact = np.array([exact_margin(lc.lattice_formation((n + 1, 3), k0=K0, b0=B0), B0)
                      for n in m])
    paper = lc.theorem1_margin(m + 1, K0, B0)
    error = exact - paper
    assert slope(m, error) == pytest.approx(-3, abs=0.05)
    relative = error / paper * m
    assert relative[-1] == pytest.approx(-1, abs=0.01)
    assert np.all(np.diff(relative) < 0)                   # monotone approach to -1
    # n1 - 1/2 for n1 - 1: the remaining error is O(1/n1^4) (relative O(1/n1^2)).
    half = exact - lc.theorem1_margin(m + 1, K0, B0, variant='half')
    assert slope(m, half) == pytest.approx(-4, abs=0.05)
    assert np.all(np.abs(half) < 0.2 / m * np.abs(error))       # measured: 0.1/m


def test_corollary1_is_theorem1_on_square_lattices_and_errs_like_it():
    for D in (1, 2, 3):
        for n in (4, 9, 30):
            N = n ** D
            assert lc.corollary1_margin(N, D, K0, B0) == pytest.approx(
                lc.theorem1_margin(n + 1, K0, B0), rel=1e-13)
            assert lc.corollary1_margin(N, D, K0, B0, variant='half') == pytest.approx(
                lc.theorem1_margin(n + 1, K0, B0, variant='half'), rel=1e-13)
    # 3-D square lattice (n + 1) x n x n: relative error about -1/N^(1/3).
    n = 60
    f = lc.lattice_formation((n + 1, n, n), k0=K0, b0=B0)
    exact = exact_margin(f, B0)
    assert (exact - lc.corollary1_margin(f.N, 3, K0, B0)) / lc.corollary1_margin(
        f.N, 3, K0, B0) * n == pytest.approx(-1, abs=0.03)


def test_formulas_broadcast_over_arrays_and_return_floats():
    n1 = np.array([10, 20, 40])
    out = lc.theorem1_margin(n1, K0, np.array([[0.5], [1.0]]))
    assert out.shape == (2, 3)
    assert isinstance(lc.theorem1_margin(10, K0, B0), float)
    assert np.allclose(lc.theorem2_margin(n1, K0, B0, 0.001), 2 * 0.001 / (B0 * (n1 - 1)))
    assert lc.lemma_margin(n1, K0, B0, 0.001).shape == (3,)


# -- the Lemma -------------------------------------------------------------------------------
@pytest.mark.parametrize('n1', [2, 3, 5, 17, 64])
def test_lemma_discrete_formula_is_exact_for_symmetric_gains(n1):
    L = lc.lattice_formation(n1, k0=K0, b0=B0).laplacian.toarray()
    assert lc.lemma_least_eigenvalue(n1, K0) == pytest.approx(np.linalg.eigvalsh(L)[0],
                                                              rel=1e-12)
    # Under Assumption 2 the other axes add nothing: same value for a 2-D lattice.
    f = lc.lattice_formation((n1, 4), k0=K0, b0=B0)
    assert lc.lemma_margin(n1, K0, B0) == pytest.approx(
        -np.linalg.eigvals(f.state_matrix().toarray()).real.max(), rel=1e-9)


def test_lemma_discrete_formula_is_exact_to_first_order_in_eps():
    # eq. least_eigenvalue_discrete1 drops O(eps^2): the error must scale as eps^2.
    n1 = 21
    eps = K0 * np.array([1e-3, 2e-3, 4e-3, 8e-3, 1.6e-2])
    exact = np.array([exact_least_eigenvalue(lc.lattice_formation(n1, k0=K0, b0=B0, eps=e))
                      for e in eps])
    error = exact - lc.lemma_least_eigenvalue(n1, K0, eps)
    assert slope(eps, error) == pytest.approx(2, abs=0.05)
    # The eps^2 coefficient measured here is about 0.6/k0 (not tiny, not huge).
    assert 0.4 / K0 < error[0] / eps[0] ** 2 < 0.8 / K0


def test_lemma_pde_error_rates_symmetric_third_order_mistuned_second_order():
    # The Lemma: PDE (eq. least_eigenvalue_continuous) vs discrete differ by O(1/n1^3) at
    # eps = 0 and by eps * O(1/n1^2) + O(eps^2) with mistuning; eq.
    # least_eigenvalue_discrete gives the leading coefficients -pi^2 k0/4 and -1.
    m = np.array([20, 40, 80, 160, 320, 640])
    lam0 = np.array([exact_least_eigenvalue(lc.lattice_formation(n + 1, k0=K0, b0=B0))
                     for n in m])
    error0 = lam0 - lc.lemma_least_eigenvalue(m + 1, K0, model='pde')
    assert slope(m, error0) == pytest.approx(-3, abs=0.05)
    assert error0[-1] * m[-1] ** 3 == pytest.approx(-np.pi ** 2 * K0 / 4, rel=0.01)
    # The eps coefficient, as a central difference at eps = +-1e-6 k0 (a one-sided one
    # carries an O(eps) error of 0.6 eps/k0, a quarter of this 1/n1^2 error at n1 = 641).
    eps = 1e-6 * K0
    derivative = np.array([
        (exact_least_eigenvalue(mistuned_formation(n + 1, eps))
         - exact_least_eigenvalue(mistuned_formation(n + 1, -eps))) / (2 * eps) for n in m])
    derivative_error = derivative - 2 / m
    assert slope(m, derivative_error) == pytest.approx(-2, abs=0.05)
    assert derivative_error[-1] * m[-1] ** 2 == pytest.approx(-1, abs=0.02)
    # The O(eps^2) part at a fixed size.
    n1 = 41
    epsilons = K0 * np.array([2e-3, 4e-3, 8e-3, 1.6e-2])
    lam = np.array([exact_least_eigenvalue(lc.lattice_formation(n1, k0=K0, b0=B0, eps=e))
                    for e in epsilons])
    first_order = lam0[1] + epsilons * derivative[1]
    assert slope(epsilons, lam - first_order) == pytest.approx(2, abs=0.05)


# -- Theorem 2, Corollary 2 and the fixed-eps level-off ---------------------------------------
def test_theorem2_is_the_derivative_in_eps_with_relative_error_order_1_over_n1():
    m = np.array([20, 40, 80, 160, 320, 640])
    eps = 1e-6 * K0
    # Issue 3's one-sided (S(eps) - S(0))/eps at eps = 1e-6 k0 ...
    forward = np.array([
        (exact_margin(lc.lattice_formation((n + 1, 3), k0=K0, b0=B0, eps=eps), B0)
         - exact_margin(lc.lattice_formation((n + 1, 3), k0=K0, b0=B0), B0)) / eps
        for n in m])
    # ... and the central difference, free of its O(eps) error (3e-7 n1 relative: a quarter
    # of the O(1/n1) error being measured at n1 = 641).
    derivative = np.array([margin_derivative(lambda e: mistuned_formation((n + 1, 3), e))
                           for n in m])
    formula = lc.theorem2_margin(m + 1, K0, B0, eps) / eps     # 2/(b0 (n1 - 1))
    assert np.allclose(forward, derivative, rtol=4e-7 * m, atol=0)
    relative = derivative / formula - 1
    assert slope(m, relative) == pytest.approx(-1, abs=0.02)
    # The Lemma: d lambda/d eps = 4/(2 n1 - 1) = 2/(n1 - 1/2), i.e. relative -1/(2 (n1-1)).
    assert relative[-1] * m[-1] == pytest.approx(-0.5, abs=0.01)
    assert slope(m[:4], forward[:4] / formula[:4] - 1) == pytest.approx(-1, abs=0.03)


@pytest.mark.parametrize('D', [2, 3])
def test_corollary2_is_the_derivative_on_square_lattices(D):
    eps = 1e-6 * K0
    for n in (12, 24):
        shape = (n + 1,) + (n,) * (D - 1)
        derivative = margin_derivative(lambda e: mistuned_formation(shape, e), eps)
        formula = lc.corollary2_margin(n ** D, D, K0, B0, eps) / eps
        assert derivative / formula - 1 == pytest.approx(-1 / (2 * n), abs=0.3 / n)


def test_fixed_eps_margin_levels_off_at_eps_squared_over_k0_b0():
    # Issue 3: 1-D, k0 = 0.01, b0 = 0.5, eps = 0.1 k0.  From n1 - 1 = 200 on the exact margin
    # stays near eps^2/(k0 b0) = 2.0e-4 while Theorem 2 predicts 2e-5 and falling.
    eps = 0.1 * K0
    m = np.array([200, 400, 800, 1600, 3200])
    S = np.array([exact_margin(lc.lattice_formation(n + 1, k0=K0, b0=B0, eps=eps), B0)
                  for n in m])
    theorem2 = lc.theorem2_margin(m + 1, K0, B0, eps)
    assert theorem2[0] == pytest.approx(2e-5, rel=1e-12)
    assert np.all((S > 2.0e-4) & (S < 2.06e-4))            # 2.050e-4 at 200 ... 2.006e-4
    assert np.all(S / theorem2 > 10)
    assert np.all(np.diff(S) < 0)
    # The limit: L -> 2 k0 - 2 sqrt(k0^2 - eps^2) = eps^2/k0 + O(eps^4) (the symmetrized
    # operator's shift), approached like a Dirichlet-Dirichlet mode, k' pi^2/(b0 n^2).
    limit = margin(2 * eps ** 2 / (K0 + np.sqrt(K0 ** 2 - eps ** 2)), B0)
    assert limit == pytest.approx(eps ** 2 / (K0 * B0), rel=0.01)
    approach = (S - limit) * m ** 2 / (np.pi ** 2 * np.sqrt(K0 ** 2 - eps ** 2) / B0)
    assert 0.98 < approach[-1] < 1.0
    assert np.all(np.diff(approach) > 0)


# -- the all-Dirichlet corollaries -----------------------------------------------------------
def test_all_dirichlet_factor_over_assumption2_tends_to_8():
    m = np.array([10, 20, 40, 80, 160, 320])               # N = m^2 vehicles in both
    dirichlet = np.array([lc.symmetric_margin_exact(lc.Lattice((n + 2, n + 2),
                                                               references='all'), K0, B0)
                          for n in m])
    assumption2 = np.array([lc.symmetric_margin_exact((n + 1, n), K0, B0) for n in m])
    ratio = dirichlet / assumption2
    assert np.all(np.diff(np.abs(ratio - 8)) < 0)
    # 2 (2m + 1)^2/(m + 1)^2 from the closed forms: 8 (1 - 1/m) to first order.
    assert slope(m, ratio - 8) == pytest.approx(-1, abs=0.05)
    assert (8 - ratio[-1]) * m[-1] == pytest.approx(8, rel=0.01)
    assert lc.dirichlet_symmetric_margin(100, K0, B0) / lc.corollary1_margin(
        100, 2, K0, B0) == pytest.approx(8, rel=1e-14)
    # The corollary itself errs by about -2/sqrt(N) relative (length unit sqrt(N) + 1).
    relative = (dirichlet - lc.dirichlet_symmetric_margin(m ** 2, K0, B0)) \
        / lc.dirichlet_symmetric_margin(m ** 2, K0, B0)
    assert relative[-1] * m[-1] == pytest.approx(-2, abs=0.02)
    assert slope(m, relative) == pytest.approx(-1, abs=0.05)


def test_dirichlet_mistuned_derivative_and_factor_4():
    m = np.array([20, 40, 80, 160, 320])
    derivative = np.array([margin_derivative(lambda e: dirichlet_formation(n, e)) for n in m])
    eps = 1e-6 * K0
    formula = lc.dirichlet_mistuned_margin(m ** 2, K0, B0, eps) / eps   # 8/(b0 sqrt(N))
    relative = derivative / formula - 1
    assert slope(m, relative) == pytest.approx(-1, abs=0.05)
    assert relative[-1] * m[-1] == pytest.approx(-1, abs=0.03)      # 8/(b0 (sqrt(N)+1))
    # The factory's gains give the same derivative (one-sided, as for the margin).
    lat = lc.Lattice((m[0] + 2, m[0] + 2), references='all')
    one_sided = (exact_margin(lc.Formation(lat, lc.dirichlet_mistuned_gains(lat, K0, B0, eps)),
                              B0) - exact_margin(dirichlet_formation(m[0], 0.0), B0)) / eps
    assert one_sided == pytest.approx(derivative[0], rel=1e-4)
    square = np.array([margin_derivative(lambda e: mistuned_formation((n + 1, n), e))
                       for n in m])
    ratio = derivative / square
    # 4 (m + 1/2)/(m + 1) to first order: the factor 4 approached like 4 - 2/m.
    assert slope(m, ratio - 4) == pytest.approx(-1, abs=0.05)
    assert (4 - ratio[-1]) * m[-1] == pytest.approx(2, rel=0.03)
    assert lc.dirichlet_mistuned_margin(400, K0, B0, 1e-4) / lc.corollary2_margin(
        400, 2, K0, B0, 1e-4) == pytest.approx(4, rel=1e-14)


# -- Theorem 3 -----------------------------------------------------------------------------
def profile_formation(shape, eps, km=0.0, ks=0.0, k0=K0, b0=B0):
    """Gains k0 + eps k~^f, k0 + eps k~^b along x1 with k~^f = (ks + km)/2, k~^b = (ks - km)/2."""
    lat = lc.Lattice(shape)
    shape = lat.shape

    def part(sign):
        def profile(*x):
            m = km(*x) if callable(km) else km
            s = ks(*x) if callable(ks) else ks
            return k0 + eps * (s + sign * m) / 2 + 0 * x[0]
        return profile

    forward = [part(+1)] + [k0] * (len(shape) - 1)
    backward = [part(-1)] + [k0] * (len(shape) - 1)
    return lc.Formation(lat, lc.profile_gains(lat, forward, backward, b0))


def exact_derivative(shape, km=0.0, ks=0.0, dense=False, eps=1e-4 * K0):
    """d s_min / d eps at 0 by central differences (error O(eps^2))."""
    values = []
    for e in (eps, -eps):
        f = profile_formation(shape, e, km, ks)
        if dense:
            lam = np.linalg.eigvals(f.laplacian.toarray()).real.min()
        else:
            lam = exact_least_eigenvalue(f)
        values.append(-margin(lam, B0))
    return (values[0] - values[1]) / (2 * eps)


def theorem3_derivative(shape, km=0.0, ks=0.0):
    eps = 1e-3
    return (lc.theorem3_eigenvalue(shape, K0, B0, eps, km, ks)
            - lc.theorem3_eigenvalue(shape, K0, B0, 0.0)) / eps


def test_theorem3_recovers_theorem2_and_the_symmetric_part():
    for n1 in (11, 101):
        s0 = lc.theorem3_eigenvalue(n1, K0, B0, 0.0)
        assert -s0 == pytest.approx(lc.lemma_margin(n1, K0, B0, model='pde'), rel=1e-13)
        s = lc.theorem3_eigenvalue((n1, 7), K0, B0, 1e-4, km1=2.0)
        assert (s - s0) / 1e-4 == pytest.approx(-2 / (B0 * (n1 - 1)), rel=1e-10)
        # k~^s = 1 multiplies the Laplacian by (1 + eps/(2 k0)): - pi^2/(8 b0 (n1-1)^2).
        s = lc.theorem3_eigenvalue(n1, K0, B0, 1e-4, ks1=lambda x: 1.0 + 0 * x)
        assert (s - s0) / 1e-4 == pytest.approx(-np.pi ** 2 / (8 * B0 * (n1 - 1) ** 2),
                                                rel=1e-10)


def test_theorem3_profile_x1_matches_exact_eigenvalues_with_rate_1_over_n1():
    # k~_1^m(x) = x1: int x sin(pi x) dx = 1/pi, so d s/d eps = -1/(2 b0 (n1 - 1)).
    m = np.array([20, 40, 80, 160])
    exact = np.array([exact_derivative(n + 1, km=lambda x: x) for n in m])
    formula = np.array([theorem3_derivative(n + 1, km=lambda x: x) for n in m])
    assert formula == pytest.approx(-1 / (2 * B0 * m), rel=1e-9)
    relative = exact / formula - 1
    assert slope(m, relative) == pytest.approx(-1, abs=0.1)
    assert np.all(np.abs(relative) < 1.5 / m)


def test_theorem3_ks_term_against_exact_eigenvalues():
    # k~_1^s = 1 - x1/2 (cos^2-weighted integral 1/2 - (1/4 - 1/pi^2)/2); the term is
    # O(1/n1^2) and its PDE-vs-discrete error relative O(1/n1), like Theorem 1's.
    ks = lambda x: 1 - x / 2                                      # noqa: E731
    for n in (40, 160):
        exact = exact_derivative(n + 1, ks=ks)
        formula = theorem3_derivative(n + 1, ks=ks)
        integral = 0.5 - 0.5 * (0.25 - 1 / np.pi ** 2)
        assert formula == pytest.approx(-np.pi ** 2 / (4 * B0 * n ** 2) * integral, rel=1e-9)
        assert exact / formula - 1 == pytest.approx(-1 / n, abs=0.3 / n)


def test_theorem3_integrates_over_the_whole_cell():
    # k~_1^m(x1, x2) = 1 + x2: its x2-average 3/2 enters, so the eps coefficient is 3/2 that
    # of k~^m = 1 (reading the theorem's dx1 as x2 = 0 would give 1).  Checked against dense
    # eigenvalues of the non-separable formation.
    n1, n2 = 41, 6
    km = lambda x1, x2: 1 + x2                                    # noqa: E731
    formula = theorem3_derivative((n1, n2), km=km)
    assert formula == pytest.approx(1.5 * theorem3_derivative((n1, n2), km=1.0), rel=1e-10)
    exact = exact_derivative((n1, n2), km=km, dense=True)
    assert exact / formula - 1 == pytest.approx(-1 / (2 * (n1 - 1)), abs=0.5 / (n1 - 1))


def test_theorem3_heaviside_profile_in_x1():
    # A jump at x1 = 1/2 (adaptive quadrature with a breakpoint): k~^m = 2 H(x1 - 1/2)
    # gives int_{1/2}^1 2 sin(pi x) dx = 2/pi.
    km = lambda x: 2.0 * np.heaviside(x - 0.5, 0.5)               # noqa: E731
    n1 = 161
    formula = theorem3_derivative(n1, km=km)
    assert formula == pytest.approx(-np.pi / (2 * B0 * (n1 - 1)) * 2 / np.pi, rel=1e-9)
    assert exact_derivative(n1, km=km) / formula - 1 == pytest.approx(0, abs=3 / (n1 - 1))


def test_theorem3_warns_when_the_unperturbed_pair_is_underdamped():
    with pytest.warns(UserWarning, match="underdamped"):
        s = lc.theorem3_eigenvalue(3, 1.0, 0.1, 0.0)
    assert s == -0.05


# -- exact symmetric closed forms ------------------------------------------------------------
FACES = [f"x{d + 1}{s}" for d in range(3) for s in '-+']


@st.composite
def face_lattices(draw):
    D = draw(st.integers(1, 3))
    shape = tuple(draw(st.lists(st.integers(1, 7), min_size=D, max_size=D)))
    faces = draw(st.one_of(st.just('all'),
                           st.lists(st.sampled_from(FACES[:2 * D]), unique=True,
                                    max_size=2 * D)))
    try:
        lattice = lc.Lattice(shape, references=faces)
    except ValueError:
        assume(False)
    return lattice


@given(face_lattices(), st.floats(0.01, 10.0), st.floats(0.05, 5.0))
def test_symmetric_closed_forms_equal_dense_eigenvalues(lattice, k0, b0):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)          # ungrounded lattices
        f = lc.Formation(lattice, lc.symmetric_gains(lattice, k0, b0))
        for op, n, faces in zip(f.axis_operators(), lattice.shape, lattice.face_sides):
            assert np.allclose(lc.symmetric_axis_eigenvalues(n, k0, faces),
                               np.linalg.eigvalsh(op.toarray()), rtol=1e-12, atol=1e-14 * k0)
        dense = np.linalg.eigvalsh(f.laplacian.toarray())
        assert np.allclose(lc.symmetric_laplacian_eigenvalues(lattice, k0), dense,
                           rtol=1e-12, atol=1e-13 * k0)
        lam_min = lc.symmetric_laplacian_eigenvalue_min(lattice, k0)
        assert lam_min == pytest.approx(dense[0], rel=1e-12, abs=1e-13 * k0)
        exact = lc.symmetric_margin_exact(lattice, k0, b0)
        A = f.state_matrix().toarray()
        assert exact == pytest.approx(-np.linalg.eigvals(A).real.max(), rel=1e-8, abs=1e-12)


def test_symmetric_axis_eigenvalues_tables():
    k0 = 2.0
    # One vehicle tied to one reference: L = k0.  Two references: 2 k0.  None: 0.
    assert lc.symmetric_axis_eigenvalues(2, k0, (False, True)) == pytest.approx([k0])
    assert lc.symmetric_axis_eigenvalues(2, k0, (True, False)) == pytest.approx([k0])
    assert lc.symmetric_axis_eigenvalues(3, k0, (True, True)) == pytest.approx([2 * k0])
    assert lc.symmetric_axis_eigenvalues(1, k0, (False, False)) == pytest.approx([0.0])
    # Tiny eigenvalues keep full relative accuracy (Lemma's closed form, no cancellation).
    n = 10 ** 6
    assert lc.symmetric_axis_eigenvalues(n, k0)[0] == pytest.approx(
        4 * k0 * np.sin(np.pi / (2 * (2 * n - 1))) ** 2, rel=1e-15)


def test_symmetric_margin_exact_complex_and_ungrounded_cases():
    # b0^2 < 4 lambda_min: every pair is complex and the margin is b0/2.
    assert lc.symmetric_margin_exact(lc.Lattice(2), 1.0, 0.5) == 0.25
    with pytest.warns(UserWarning, match="no reference vehicles"):
        assert lc.symmetric_margin_exact(lc.Lattice((4, 3), references=None), 1.0, 0.5) == 0
    assert lc.symmetric_margin_exact((5, 4), 0.01, 0.5, references='x2-') == pytest.approx(
        lc.lemma_margin(4, 0.01, 0.5), rel=1e-14)


# -- bad input -------------------------------------------------------------------------------
def test_bad_input_errors():
    with pytest.raises(ValueError, match="n1 must be >= 2"):
        lc.theorem1_margin(1, K0, B0)
    with pytest.raises(ValueError, match="k0 must be positive"):
        lc.theorem1_margin(10, -1.0, B0)
    with pytest.raises(TypeError, match="b0 must be a real number"):
        lc.theorem1_margin(10, K0, 'fast')
    with pytest.raises(ValueError, match="Unknown value 'exact' for variant"):
        lc.theorem1_margin(10, K0, B0, variant='exact')
    with pytest.raises(ValueError, match=r"eps must satisfy 0 <= eps < k0"):
        lc.theorem2_margin(10, K0, B0, 0.02)
    with pytest.raises(ValueError, match=r"eps must satisfy 0 <= eps < k0"):
        lc.dirichlet_mistuned_margin(100, K0, B0, -1e-3)
    with pytest.raises(ValueError, match="D must be a positive integer"):
        lc.corollary1_margin(100, 0, K0, B0)
    with pytest.raises(ValueError, match="N must be >= 1"):
        lc.corollary2_margin(0.5, 2, K0, B0, 1e-3)
    with pytest.raises(ValueError, match="Unknown value 'ode' for model"):
        lc.lemma_least_eigenvalue(10, K0, model='ode')
    with pytest.raises(ValueError, match="n1 must be >= 2"):
        lc.theorem3_eigenvalue((1, 4), K0, B0, 1e-3)
    with pytest.raises(ValueError, match="eps must be a finite real number >= 0"):
        lc.theorem3_eigenvalue(10, K0, B0, -1e-3)
    with pytest.raises(TypeError, match="km1 must accept the 2 coordinates"):
        lc.theorem3_eigenvalue((10, 4), K0, B0, 1e-3, km1=lambda x: x)
    with pytest.raises(TypeError, match="km1 must be a callable"):
        lc.theorem3_eigenvalue(10, K0, B0, 1e-3, km1=[1.0, 2.0])
    with pytest.raises(ValueError, match="order must be a positive integer"):
        lc.theorem3_eigenvalue(10, K0, B0, 1e-3, order=0)
    with pytest.raises(ValueError, match="has no vehicles"):
        lc.symmetric_axis_eigenvalues(2, K0, (True, True))
    with pytest.raises(ValueError, match="n must be a positive integer"):
        lc.symmetric_axis_eigenvalues(2.5, K0)
    with pytest.raises(TypeError, match="faces must be a pair"):
        lc.symmetric_axis_eigenvalues(5, K0, 'x1+')
    with pytest.raises(ValueError, match="explicit set of nodes"):
        lc.symmetric_margin_exact(lc.Lattice((3, 3), references=[0, 4]), K0, B0)
    with pytest.raises(TypeError, match="references must not be given with a Lattice"):
        lc.symmetric_laplacian_eigenvalue_min(lc.Lattice((3, 3)), K0, references='x1-')
    with pytest.raises(ValueError, match="b0 must be positive"):
        lc.symmetric_margin_exact((3, 3), K0, 0.0)


# -- laws of the follow-up literature at fixed eps -------------------------------------------
B0_LIGHT = 0.05             # the paper's H-infinity figure (lightly damped)


def exact_platoon_margin(n1, eps, k0=K0, b0=B0):
    """Margin of Theorem 2's 1-D design from the symmetrized operator (LAPACK stebz)."""
    diagonal = np.full(n1 - 1, 2 * k0)
    diagonal[0] = k0 + eps
    off = np.full(n1 - 2, -np.sqrt((k0 + eps) * (k0 - eps)))
    lam = la.eigh_tridiagonal(diagonal, off, eigvals_only=True, select='i',
                              select_range=(0, 0))[0]
    return 2 * lam / (b0 + np.sqrt(b0 ** 2 - 4 * lam))


@pytest.mark.parametrize('eps_ratio', [0.05, 0.2, 0.5])
def test_asymmetric_margin_limit_is_the_large_platoon_margin(eps_ratio):
    eps = eps_ratio * K0
    limit = lc.asymmetric_margin_limit(K0, B0, eps)
    margins = [exact_platoon_margin(n, eps) for n in (200, 800, 3200)]
    assert all(m > limit for m in margins)                   # approached from above
    assert np.all(np.diff(margins) < 0)
    assert margins[-1] == pytest.approx(limit, rel=2e-3)
    # eps^2 / (k0 b0) for eps << k0 (Hao and Barooah, arXiv 1108.1844).
    if eps_ratio == 0.05:
        assert limit == pytest.approx(eps ** 2 / (K0 * B0), rel=0.01)


@pytest.mark.parametrize('k0, b0', [(K0, B0_LIGHT), (1.0, 0.5)])
def test_hinf_growth_rate_threshold_and_rate(k0, b0):
    threshold = b0 * np.sqrt(k0) / 2           # eps* of the symbol-curve argument
    assert lc.hinf_growth_rate(k0, b0, 0.95 * threshold) == (0.0, 0.0)
    eps = min(1.6 * threshold, 0.9 * k0)
    rate, frequency = lc.hinf_growth_rate(k0, b0, eps)
    assert rate > 0 and 0 < frequency < 2 * np.sqrt(k0)
    # Fitted growth of the exact norm (hinfnorm's structured 1-D path) over n1 = 160 .. 320.
    gains = [lc.hinfnorm(lc.lattice_formation(n, k0=k0, b0=b0, eps=eps)) for n in (161, 321)]
    assert np.log(gains[1].gain / gains[0].gain) / 160 == pytest.approx(rate, rel=0.02)
    assert gains[1].frequency == pytest.approx(frequency, rel=0.05)
    # Below the threshold the peak stays at DC and grows linearly.
    below = [lc.hinfnorm(lc.lattice_formation(n, k0=k0, b0=b0, eps=0.8 * threshold))
             for n in (161, 321)]
    assert below[1].frequency == 0.0
    assert below[1].gain / below[0].gain == pytest.approx(2.0, rel=0.02)


def test_hinf_growth_rate_is_the_2d_rate():
    """With Assumption 2 the worst block is constant along x2: same growth in 2-D."""
    rate, _ = lc.hinf_growth_rate(K0, B0_LIGHT, 0.5 * K0)
    gains = [lc.hinfnorm(lc.lattice_formation((n, 4), k0=K0, b0=B0_LIGHT, eps=0.5 * K0)).gain
             for n in (41, 61)]
    assert np.log(gains[1] / gains[0]) / 20 == pytest.approx(rate, rel=0.02)


def test_follow_up_laws_check_eps():
    with pytest.raises(ValueError, match=r"eps must satisfy 0 <= eps < k0"):
        lc.asymmetric_margin_limit(K0, B0, 0.02)
    with pytest.raises(ValueError, match=r"eps must satisfy 0 <= eps < k0"):
        lc.hinf_growth_rate(K0, B0, -0.001)
