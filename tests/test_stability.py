"""Stability margins: exact == sparse == dense, the paper's scaling claims, and the API.

Every structured result is checked against ``numpy.linalg.eig`` of the dense ``A`` (built
here from the sparse Laplacian, independently of the package's dense path).  Formula values
are computed inline from the paper's equations (cited by label) so that these tests do not
depend on ``lattice_control.formulas``.
"""

import warnings

import control as ct
import numpy as np
import pytest
import scipy.sparse.linalg as spla
from hypothesis import given, settings, strategies as st

import lattice_control as lc
from lattice_control import _eigensearch, _separable, stability

K0, B0 = 0.01, 0.5             # the paper's gains for Figs. Eig-trend-early and mistuning
K0_UNDER, B0_UNDER = 1.0, 0.05  # lightly damped: complex least stable modes


def dense_spectrum(formation):
    """All eigenvalues of A = [[0, I], [-L, -diag(b)]], by numpy, rightmost first."""
    N = formation.N
    L = formation.laplacian.toarray()
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(formation.damping)]])
    values = np.linalg.eigvals(A)
    return values[np.argsort(-values.real)]


def assert_same_eigenvalues(got, expected, rtol=1e-9):
    """Same multisets of eigenvalues, matched greedily (order-independent)."""
    got, expected = np.asarray(got), list(np.asarray(expected))
    scale = max(np.abs(got).max(), 1e-300)
    assert len(got) == len(expected)
    for value in got:
        distances = np.abs(np.array(expected) - value)
        j = int(np.argmin(distances))
        assert distances[j] <= rtol * scale, (value, expected)
        expected.pop(j)


# -- strategies ------------------------------------------------------------------------------
def _faces(D, draw):
    names = [f"x{d + 1}{side}" for d in range(D) for side in '-+']
    choice = draw(st.sampled_from(['x1+', 'x1-', 'all', 'subset']))
    if choice != 'subset':
        return choice
    return draw(st.lists(st.sampled_from(names), min_size=1, max_size=len(names),
                         unique=True))


@st.composite
def separable_formations(draw):
    """Separable gains (symmetric, mistuned, Dirichlet-mistuned, random per-axis profiles)
    with uniform damping, on 1-D..3-D lattices with reference faces."""
    D = draw(st.integers(1, 3))
    top = {1: 40, 2: 8, 3: 5}[D]
    # At least 3 nodes per axis, so that references on both faces leave vehicles.
    shape = tuple(draw(st.lists(st.integers(3, top), min_size=D, max_size=D)))
    references = _faces(D, draw)
    lattice = lc.Lattice(shape, references=references)
    under = draw(st.booleans())
    k0, b0 = (K0_UNDER, B0_UNDER) if under else (K0, B0)
    kind = draw(st.sampled_from(['symmetric', 'mistuned', 'dirichlet', 'profile']))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == 'symmetric':
        gains = lc.symmetric_gains(lattice, k0, b0)
    elif kind == 'mistuned':
        gains = lc.mistuned_gains(lattice, k0, b0, 0.3 * k0, axis=draw(st.integers(0, D - 1)))
    elif kind == 'dirichlet':
        gains = lc.dirichlet_mistuned_gains(lattice, k0, b0, 0.2 * k0)
    else:
        def profile():
            return [k0 * rng.uniform(0.3, 2.0, n).reshape([-1 if e == d else 1
                                                           for e in range(D)])
                    for d, n in enumerate(shape)]
        gains = lc.Gains(lattice, profile(), profile(), b0)
    return lc.Formation(lattice, gains)


@st.composite
def general_formations(draw):
    """Non-separable cases: explicit reference nodes, per-node gains, non-uniform damping."""
    D = draw(st.integers(1, 3))
    top = {1: 40, 2: 8, 3: 4}[D]
    shape = tuple(draw(st.lists(st.integers(3, top), min_size=D, max_size=D)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    nodes = int(np.prod(shape))
    if draw(st.booleans()):
        count = draw(st.integers(1, max(1, nodes // 3)))
        references = np.sort(rng.choice(nodes, size=count, replace=False))
    else:
        references = _faces(D, draw)
    lattice = lc.Lattice(shape, references=references)
    under = draw(st.booleans())
    k0, b0 = (K0_UNDER, B0_UNDER) if under else (K0, B0)
    gains_kind = draw(st.sampled_from(['symmetric', 'mistuned', 'random']))
    damping = draw(st.sampled_from(['uniform', 'random']))
    b = b0 if damping == 'uniform' else b0 * rng.uniform(0.5, 1.5, shape)
    if gains_kind == 'random':
        gains = lc.Gains(lattice, [k0 * rng.uniform(0.5, 1.5, shape) for _ in range(D)],
                         [k0 * rng.uniform(0.5, 1.5, shape) for _ in range(D)], b)
    elif gains_kind == 'mistuned':
        gains = lc.Gains(lattice, [1.2 * k0] + [k0] * (D - 1), [0.8 * k0] + [k0] * (D - 1),
                         b)
    else:
        gains = lc.Gains(lattice, k0, k0, b)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        formation = lc.Formation(lattice, gains)
    return formation


# -- exact == sparse == dense ----------------------------------------------------------------
@settings(max_examples=40)
@given(separable_formations())
def test_exact_sparse_dense_agree_on_separable_formations(formation):
    assert formation.is_separable and formation.uniform_damping is not None
    expected = dense_spectrum(formation)
    k = min(6, 2 * formation.N)
    margins = {}
    for method in ('structured', 'sparse', 'dense'):
        result = lc.stability_margin(formation, method, mode_shape=True)
        margins[method] = result
        assert result.method == method
        # Rounding of dense eig: eps * ||A|| on the real part; ||A|| <= 13 here.
        assert result.margin == pytest.approx(-expected[0].real, rel=1e-9, abs=1e-14)
        values = lc.least_stable_eigenvalues(formation, k, method)
        assert_same_eigenvalues(values, _separable.sort_rightmost(expected)[:k])
        assert values[0] == pytest.approx(result.eigenvalue, rel=1e-12)
    exact = margins['structured']
    assert margins['sparse'].margin == pytest.approx(exact.margin, rel=1e-9)
    # The Perron mode (positive, simple): all methods give the same normalised shape.
    for method in ('sparse', 'dense'):
        np.testing.assert_allclose(margins[method].mode_shape, exact.mode_shape, atol=1e-6)
    assert np.all(exact.mode_shape[formation.lattice.reference_mask] == 0)


@settings(max_examples=40)
@given(general_formations())
def test_sparse_equals_dense_on_general_formations(formation):
    if not formation.is_grounded:
        return
    expected = dense_spectrum(formation)
    k = min(4, 2 * formation.N)
    sparse = lc.stability_margin(formation, 'sparse')
    assert sparse.margin == pytest.approx(-expected[0].real, rel=1e-9, abs=1e-14)
    values = lc.least_stable_eigenvalues(formation, k, 'sparse')
    assert_same_eigenvalues(values, _separable.sort_rightmost(expected)[:k])
    dense = lc.least_stable_eigenvalues(formation, k, 'dense')
    assert_same_eigenvalues(dense, values)


def _lightly_damped_at_one_end(n=40):
    # Assumption 2 on a 1-D lattice: the slowest mode cos(pi x / 2) is largest at x = 0,
    # where the damping is heavy, so it is damped more than faster modes that spread
    # evenly: the rightmost eigenvalue is a high-frequency one, far from the origin.
    lattice = lc.Lattice((n,))
    x = lattice.axis_positions(0)
    return lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0, 0.02 + 0.1 * (1 - x)**4))


def test_sparse_finds_rightmost_mode_that_is_not_nearest_the_origin():
    formation = _lightly_damped_at_one_end()
    expected = dense_spectrum(formation)
    nearest = expected[np.argmin(np.abs(expected))]
    assert nearest.real < expected[0].real - 1e-3      # the nearest is not the rightmost
    result = lc.stability_margin(formation, 'sparse', mode_shape=True)
    assert result.eigenvalue == pytest.approx(_separable.sort_rightmost(expected)[0],
                                              rel=1e-10)
    assert abs(result.eigenvalue.imag) > 10 * abs(nearest.imag)
    dense = lc.stability_margin(formation, 'dense', mode_shape=True)
    np.testing.assert_allclose(result.mode_shape, dense.mode_shape, atol=1e-7)
    assert_same_eigenvalues(lc.least_stable_eigenvalues(formation, 8, 'sparse'),
                            _separable.sort_rightmost(expected)[:8])


def test_sparse_quadratic_path_on_a_larger_underdamped_formation():
    # 2N = 800 states: beyond the dense fallback, so ARPACK scans the strip of Re s.
    rng = np.random.default_rng(1234)
    lattice = lc.Lattice((21, 20))
    formation = lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0,
                                               rng.uniform(0.04, 0.06, lattice.shape)))
    expected = _separable.sort_rightmost(dense_spectrum(formation))
    assert_same_eigenvalues(lc.least_stable_eigenvalues(formation, 3, 'sparse'), expected[:3])


def test_auto_picks_exact_dense_and_sparse():
    separable = lc.lattice_formation((6, 5), k0=K0, b0=B0)
    assert lc.stability_margin(separable).method == 'structured'
    lattice = lc.Lattice((6, 5))
    small = lc.Formation(lattice, lc.Gains(lattice, K0, K0, np.linspace(0.4, 0.6, 5)))
    assert lc.stability_margin(small).method == 'dense'
    lattice = lc.Lattice((21, 20))
    large = lc.Formation(lattice, lc.Gains(lattice, K0, K0, np.linspace(0.4, 0.6, 20)))
    result = lc.stability_margin(large)
    assert result.method == 'sparse'
    assert result.margin == pytest.approx(-dense_spectrum(large)[0].real, rel=1e-9)


# -- machine precision at huge N -------------------------------------------------------------
def test_exact_margin_at_a_billion_vehicles_is_the_discrete_closed_form():
    # Symmetric gains: lambda_min = 4 k0 sin^2(pi / (2 (2 n1 - 1))) (the Lemma,
    # eq. least_eigenvalue_discrete1 at eps = 0; the x2 axis has no references so it adds
    # 0), and S = 2 lambda / (b0 + sqrt(b0^2 - 4 lambda)), free of cancellation.
    n1, n2 = 31624, 31623
    formation = lc.lattice_formation((n1, n2), k0=K0, b0=B0)
    assert formation.N > 10**9
    lam = 4 * K0 * np.sin(np.pi / (2 * (2 * n1 - 1)))**2
    expected = 2 * lam / (B0 + np.sqrt(B0**2 - 4 * lam))
    assert lc.stability_margin(formation).margin == pytest.approx(expected, rel=1e-13)
    # The next ones: x2 modes 4 k0 sin^2(j pi / (2 n2)) ride on lambda_min.
    values = lc.least_stable_eigenvalues(formation, 3)
    lam2 = lam + 4 * K0 * np.sin(np.pi / (2 * n2))**2
    assert -values[1].real == pytest.approx(2 * lam2 / (B0 + np.sqrt(B0**2 - 4 * lam2)),
                                            rel=1e-12)


# -- the paper's symmetric claims ------------------------------------------------------------
def _margin(shape, **options):
    return lc.stability_margin(lc.lattice_formation(shape, k0=K0, b0=B0, **options)).margin


def test_fig_eig_trend_early_slopes():
    # Fig. Eig-trend-early (k0 = 0.01, b0 = 0.5): n1 - 1 = 5 gives S = O(1), n1 - 1 = N/5
    # gives O(1/N^2), the square n1 - 1 = n2 = sqrt(N) gives O(1/N) (Theorem 1, Cor. 1).
    # N up to 10^7 for the thin shapes (axes of 2 * 10^6) and 10^8 for the square.
    N = np.array([10**4, 10**5, 10**6, 10**7])
    few_rows = [_margin((6, n // 5)) for n in N]
    few_columns = [_margin((n // 5 + 1, 5)) for n in N]
    sides = np.array([100, 316, 1000, 3162, 10000])
    square = [_margin((m + 1, m)) for m in sides]
    slope = lambda x, y: np.polyfit(np.log(x), np.log(y), 1)[0]
    assert slope(N, few_rows) == pytest.approx(0.0, abs=0.05)
    assert slope(N, few_columns) == pytest.approx(-2.0, abs=0.05)
    assert slope(sides.astype(float)**2, square) == pytest.approx(-1.0, abs=0.05)
    # And the Theorem 1 constant, pi^2 k0 / (4 b0 (n1-1)^2), at the largest square:
    assert square[-1] == pytest.approx(np.pi**2 * K0 / (4 * B0 * sides[-1]**2), rel=2e-4)


def test_all_dirichlet_factor_over_assumption2_tends_to_8():
    # Sec. Other boundary conditions: 2 pi^2 k0 / (b0 N) (Cor. citeHH1) over Cor. 1's
    # pi^2 k0 / (4 b0 N) is 8.  Exactly: 2 (2m + 1)^2 / (m + 1)^2 -> 8 - 8/m, an O(1/m) rate.
    sides = [10, 100, 1000, 10**4, 10**5]
    ratios = np.array([_margin((m + 2, m + 2), references='all') / _margin((m + 1, m))
                       for m in sides])
    assert np.all(np.diff(ratios) > 0) and np.all(ratios < 8)
    scaled_error = (8 - ratios) * np.array(sides)
    assert np.all((scaled_error > 7) & (scaled_error < 8.1))   # O(1/m), constant -> 8
    assert ratios[-1] == pytest.approx(8, rel=2e-5)


# -- mistuning as a derivative (Theorem 2) ---------------------------------------------------
def test_mistuning_derivative_approaches_theorem2_at_rate_one_over_n1():
    eps = 1e-6 * K0
    sides = np.array([25, 50, 100, 200])
    derivative = np.array([(_margin((m + 1,), eps=eps) - _margin((m + 1,))) / eps
                           for m in sides])
    theorem2 = 2 / (B0 * sides)             # eq. stability-margin-mistuned, per unit eps
    error = derivative / theorem2 - 1
    # O(1/n1): the relative error halves when n1 doubles (slope -1), about -1/(2 (n1-1)).
    assert np.polyfit(np.log(sides), np.log(np.abs(error)), 1)[0] == pytest.approx(-1, abs=0.05)
    np.testing.assert_allclose(sides * error, -0.5, atol=0.02)
    # The Lemma's discrete first-order term (eq. least_eigenvalue_discrete1),
    # d lambda / d eps = 2 (1 + cos(pi/(2 n1 - 1))) / (2 n1 - 1), times dS/dlambda =
    # 1 / sqrt(b0^2 - 4 lambda): the one-sided difference adds O(eps n1 / k0), < 1e-4 here.
    n1 = sides + 1
    lam0 = 4 * K0 * np.sin(np.pi / (2 * (2 * n1 - 1)))**2
    lemma = 2 * (1 + np.cos(np.pi / (2 * n1 - 1))) / (2 * n1 - 1) / np.sqrt(B0**2 - 4 * lam0)
    np.testing.assert_allclose(derivative, lemma, rtol=1e-4)


def test_fixed_mistuning_margin_levels_off_where_theorem2_keeps_falling():
    eps = 0.1 * K0
    sides = [200, 400, 1000, 10**4, 10**5]
    margins = np.array([_margin((m + 1,), eps=eps) for m in sides])
    theorem2 = 2 * eps / (B0 * np.array(sides))   # eq. stability-margin-mistuned
    level = eps**2 / (K0 * B0)                     # 2.0e-4, size-independent
    assert level == pytest.approx(2.0e-4)
    assert theorem2[0] == pytest.approx(2.0e-5)    # what Theorem 2 predicts at n1 - 1 = 200
    np.testing.assert_allclose(margins, level, rtol=0.03)
    assert np.all(margins > 9 * theorem2[0])
    # The exact limit is the band edge of the symmetrised operator, 2 eps^2 / (k0 + c) with
    # c = sqrt(k0^2 - eps^2), through the quadratic; the margins decrease to it.
    c = np.sqrt(K0**2 - eps**2)
    lam_inf = 2 * eps**2 / (K0 + c)
    limit = 2 * lam_inf / (B0 + np.sqrt(B0**2 - 4 * lam_inf))
    assert np.all(np.diff(margins) < 0) and np.all(margins > limit)
    assert margins[-1] == pytest.approx(limit, rel=1e-6)


# -- systems, grounding, conventions ---------------------------------------------------------
def test_package_statespace_uses_its_formation():
    formation = lc.lattice_formation((5, 4), k0=K0, b0=B0, eps=0.001)
    sys = formation.to_ss(spatial_dim=2, disturbance_vehicles=[0, 3], output_vehicles=[1],
                          velocity_outputs=True)
    expected = lc.stability_margin(formation)
    for method in ('auto', 'structured', 'sparse', 'dense'):
        result = lc.stability_margin(sys, method)
        assert result.margin == pytest.approx(expected.margin, rel=1e-9)
    # The dense spectrum of sys.A has each eigenvalue twice (two coordinates); the
    # formation's are those of one copy.
    values = lc.least_stable_eigenvalues(sys, 4, 'dense')
    assert_same_eigenvalues(values, lc.least_stable_eigenvalues(formation, 4, 'structured'))


def test_modified_statespace_is_treated_as_foreign():
    sys = lc.formation_ss((4, 3), k0=K0, b0=B0)
    edited = sys.A.copy()   # package matrices are read-only: replace, then it is foreign
    edited[0, 0] = -1.0
    sys.A = edited
    assert lc.formation_model(sys) is None
    result = lc.stability_margin(sys)
    assert result.method == 'dense'
    assert result.margin == pytest.approx(-np.linalg.eigvals(sys.A).real.max(), rel=1e-12)
    with pytest.raises(ValueError, match="method='exact' needs a Formation or a StateSpace"):
        lc.stability_margin(sys, 'exact')


def test_foreign_statespace_dense_and_difference_from_gain_phase_margins():
    # A closed loop of a plant with a PI controller: its stability margin (Definition 1) is
    # -max Re eig(A), whatever ct.stability_margins says about the loop's gain margin.
    loop = ct.tf([1, 2], [1, 3, 2, 0])
    closed = ct.ss(ct.feedback(loop, 1))
    result = lc.stability_margin(closed, mode_shape=True)
    eigenvalues = np.linalg.eigvals(closed.A)
    assert result.method == 'dense'
    assert result.margin == pytest.approx(-eigenvalues.real.max(), rel=1e-12)
    assert result.mode_shape.shape == (closed.nstates,)
    assert np.linalg.norm(result.mode_shape) == pytest.approx(1.0)
    np.testing.assert_allclose(closed.A @ result.mode_shape,
                               result.eigenvalue * result.mode_shape, atol=1e-10)
    gm, pm = ct.stability_margins(loop)[:2]
    assert not np.isclose(gm, result.margin) and not np.isclose(pm, result.margin)
    unstable = ct.ss([[0.5, 1.0], [0.0, -1.0]], [[0], [1]], [[1, 0]], 0)
    assert lc.stability_margin(unstable).margin == pytest.approx(-0.5)


def test_ungrounded_formation_has_margin_zero_with_a_warning():
    with pytest.warns(UserWarning, match="connected to no reference"):
        formation = lc.lattice_formation((4, 3), k0=K0, b0=B0, references=None)
    for method in ('auto', 'structured', 'sparse', 'dense'):
        with pytest.warns(UserWarning, match="stability margin is 0"):
            result = lc.stability_margin(formation, method, mode_shape=True)
        assert result.margin == 0.0 and result.eigenvalue == 0
        np.testing.assert_allclose(result.mode_shape, np.full((4, 3), 1 / np.sqrt(12)))
    expected = _separable.sort_rightmost(dense_spectrum(formation))[:5]
    for method in ('structured', 'sparse', 'dense'):
        with pytest.warns(UserWarning, match="not grounded"):
            values = lc.least_stable_eigenvalues(formation, 5, method)
        assert abs(values[0]) < 1e-15      # 0, to rounding for the dense method
        assert_same_eigenvalues(values[1:], expected[1:], rtol=1e-9)


def test_ordering_ties_and_conjugates():
    # Underdamped symmetric 1-D: every mode is complex with Re = -b0/2 exactly.
    formation = lc.lattice_formation(11, k0=K0_UNDER, b0=B0_UNDER)
    values = lc.least_stable_eigenvalues(formation, 20)
    assert np.all(values.real == -B0_UNDER / 2)
    assert np.all(values[0::2].imag > 0) and np.all(values[1::2] == values[0::2].conj())
    assert np.all(np.diff(values[0::2].imag) > 0)
    # All 2N eigenvalues in the same order from every method.
    full = lc.least_stable_eigenvalues(formation, 20, 'dense')
    np.testing.assert_allclose(full, values, atol=1e-13)
    # A k that splits a pair keeps the upper member.
    assert lc.least_stable_eigenvalues(formation, 3)[-1].imag > 0


def test_result_object():
    result = lc.stability_margin(lc.lattice_formation((3, 2), k0=K0, b0=B0), mode_shape=True)
    assert repr(result).startswith("StabilityMargin(margin=0.00")
    assert "method='structured'" in repr(result) and "mode_shape=<3 x 2 array>" in repr(result)
    assert float(result) == result.margin
    with pytest.raises(AttributeError):
        result.margin = 1.0
    assert result.mode_shape.dtype == complex
    assert np.abs(result.mode_shape).max() == result.mode_shape.real.max()


def test_mistuned_mode_shape_of_a_long_axis_does_not_overflow():
    # exp(log_scale) of this axis spans e^(0.5 * 2999 * log(1.5/0.5)) ~ 1e715.
    formation = lc.lattice_formation((3000,), k0=1.0, b0=0.5, eps=0.5)
    shape = lc.stability_margin(formation, mode_shape=True).mode_shape
    assert np.all(np.isfinite(shape)) and np.linalg.norm(shape) == pytest.approx(1.0)
    # The right eigenvector exp(-log_scale) q decays toward the reference (x1+) at the
    # rate sqrt(k-/k+) = sqrt(1/3) per vehicle: the mode lives at the far end, x1 = 0.
    assert np.argmax(np.abs(shape)) < 100 and shape[-1] == 0
    assert np.abs(shape[2000]) < 1e-300 or np.abs(shape[2000]) == 0


# -- errors ----------------------------------------------------------------------------------
def test_errors():
    formation = lc.lattice_formation((4, 3), k0=K0, b0=B0)
    with pytest.raises(ValueError, match="Unknown value 'eig' for method; valid options are "
                                         "'auto', 'structured', 'sparse', 'dense'"):
        lc.stability_margin(formation, 'eig')
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.stability_margin(formation, tolerance=1e-3)
    with pytest.raises(TypeError, match="k must be a positive integer, got 2.5"):
        lc.least_stable_eigenvalues(formation, 2.5)
    with pytest.raises(TypeError, match="k must be a positive integer, got True"):
        lc.least_stable_eigenvalues(formation, True)
    with pytest.raises(ValueError, match="k must be a positive integer, got k=0"):
        lc.least_stable_eigenvalues(formation, 0)
    with pytest.raises(ValueError, match=r"k must be at most the number of states \(18\)"):
        lc.least_stable_eigenvalues(formation, 19)
    with pytest.raises(TypeError, match="sys must be a lattice_control.Formation or a "
                                        "control.StateSpace, got TransferFunction"):
        lc.stability_margin(ct.tf([1], [1, 1]))
    with pytest.raises(ValueError, match="continuous-time systems; got a discrete-time"):
        lc.stability_margin(ct.ss([[0.5]], [[1]], [[1]], 0, dt=0.1))
    lattice = lc.Lattice((5, 4), references=[19])
    with pytest.raises(ValueError, match="method='exact' needs a separable formation"):
        lc.stability_margin(lc.Formation(lattice, lc.symmetric_gains(lattice, K0, B0)),
                            'exact')
    with pytest.raises(ValueError, match="method='dense' would build a dense 20000 x 20000 A"):
        lc.stability_margin(lc.lattice_formation((101, 100), k0=K0, b0=B0), 'dense')
    with pytest.raises(ValueError, match="mode_shape=True needs an array over all"):
        lc.stability_margin(lc.lattice_formation((10001, 10000), k0=K0, b0=B0),
                            mode_shape=True)


def _failing_arpack(calls, fail_times):
    real_eigsh = spla.eigsh

    def fake(*args, **kwargs):
        calls.append(kwargs.get('ncv'))
        if len(calls) <= fail_times:
            raise spla.ArpackNoConvergence("no convergence", np.array([0.5]), None)
        return real_eigsh(*args, **kwargs)
    return fake


def test_arpack_non_convergence_is_retried_then_raised_with_partial_result(monkeypatch):
    lattice = lc.Lattice((12, 10), references=[119])   # not separable: the sparse path
    formation = lc.Formation(lattice, lc.symmetric_gains(lattice, K0, B0))
    expected = lc.stability_margin(formation, 'dense').margin
    calls = []
    monkeypatch.setattr(stability.spla, 'eigsh', _failing_arpack(calls, 1))
    assert lc.stability_margin(formation, 'sparse').margin == pytest.approx(expected,
                                                                            rel=1e-9)
    assert len(calls) == 2 and calls[1] > calls[0]      # retried with a larger ncv
    calls.clear()
    monkeypatch.setattr(stability.spla, 'eigsh', _failing_arpack(calls, 100))
    with pytest.raises(lc.MarginNoConvergence, match="did not converge") as info:
        lc.stability_margin(formation, 'sparse')
    assert isinstance(info.value, spla.ArpackNoConvergence)
    # The partial result: the converged theta = 0.5 is lambda = 2, mapped through the
    # quadratic s^2 + b0 s + 2 = 0 (complex pair), upper member first.
    np.testing.assert_allclose(info.value.eigenvalues,
                               np.roots([1, B0, 2.0])[np.argsort(-np.roots([1, B0, 2]).imag)])


def test_uncovered_enclosure_raises_instead_of_guessing(monkeypatch):
    monkeypatch.setattr(stability, '_MAX_SHIFTS', 2)
    formation = _lightly_damped_at_one_end(60)
    with pytest.raises(lc.MarginNoConvergence, match="2 shifts did not cover") as info:
        lc.stability_margin(formation, 'sparse')
    assert info.value.eigenvalues.size > 0


# -- no lost or repeated eigenvalues, relative accuracy, extended-precision references -------
def mpmath_spectrum(formation, dps=40):
    """All eigenvalues of A = [[0, I], [-L, -diag(b)]] by mpmath at `dps` digits.

    A is assembled from the float entries of L and b, exactly, so the reference is free of
    the eps ||A|| floor of double precision."""
    import mpmath as mp
    N = formation.N
    L = formation.laplacian.toarray()
    b = formation.damping
    with mp.workdps(dps):
        A = mp.matrix(2 * N, 2 * N)
        for i in range(N):
            A[i, N + i] = 1
            A[N + i, N + i] = -mp.mpf(float(b[i]))
            for j in np.flatnonzero(L[i]):
                A[N + i, j] = -mp.mpf(float(L[i, j]))
        values = np.array([complex(v) for v in mp.eig(A, left=False, right=False)])
    # Imaginary parts at the working precision's noise are zero (real eigenvalues), or the
    # tie rule of the ordering would sort real eigenvalues by that noise.
    values.imag[np.abs(values.imag) <= 10.0**(5 - dps) * np.abs(values).max()] = 0.0
    return values


def _tiny_ground_gains():
    # Direction-dependent gains (not symmetrisable) whose edges into the reference vehicles
    # carry 1e-8: the shift at the origin meets an eigenvalue ~1e-9 next to O(1) ones.
    rng = np.random.default_rng(0)
    shape = (6, 4)
    lattice = lc.Lattice(shape, references=[2, 3, 6])
    forward = [rng.uniform(.5, 2, shape) for _ in range(2)]
    backward = [rng.uniform(.5, 2, shape) for _ in range(2)]
    m = lattice.reference_mask
    forward[0][:-1][m[1:]] = 1e-8
    backward[0][1:][m[:-1]] = 1e-8
    forward[1][:, :-1][m[:, 1:]] = 1e-8
    backward[1][:, 1:][m[:, :-1]] = 1e-8
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, 0.3))


def test_sparse_returns_each_eigenvalue_once_and_misses_none():
    formation = _tiny_ground_gains()
    expected = _separable.sort_rightmost(dense_spectrum(formation))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        values = lc.least_stable_eigenvalues(formation, 12, method='sparse')
    # Certified complete; only the ~1e-9 real part of the first is not relatively accurate
    # (eps ||L|| next to it), which a warning says.
    assert not any("certified" in str(w.message) for w in caught)
    assert_same_eigenvalues(values, expected[:12])
    # The pair -0.15 +- 0.591j (Re = -b0/2 exactly: a real eigenvalue of L) sits between
    # -0.14618 +- 1.14235j and -0.15 +- 0.745j; no value is listed twice.
    np.testing.assert_allclose(values[7:], expected[7:12], rtol=0, atol=1e-12)
    assert np.min(np.abs(values[:, None] - values[None, :])
                  + np.eye(12) * 10) > 1e-6


def test_distinct_keeps_independent_eigenvectors_of_equal_values():
    # Two copies of one value with parallel vectors are one eigenvalue; a double eigenvalue
    # with independent eigenvectors stays double.
    values = np.array([1.0, 1.0 + 1e-12, 2.0, 2.0])
    vectors = np.array([[1.0, 1.0, 1.0, 0.0], [0.0, 1e-9, 0.0, 1.0]], dtype=complex)
    keep = stability._distinct(values, vectors, np.full(4, 1e-15))
    assert keep.tolist() == [0, 2, 3]


def test_count_right_of_a_cut_is_the_number_of_eigenvalues_there():
    formation = _tiny_ground_gains()
    expected = dense_spectrum(formation)
    solver = stability._SparseSolver(formation)
    # The known points only flatten the argument: exact, perturbed, partial or none.
    perturbed = expected * (1 + 1e-10)
    for cut, poles in ((-0.148, expected), (-0.148, perturbed), (-0.2, perturbed[::2]),
                       (-0.1, np.empty(0)), (-0.2, expected)):
        assert solver._count_right_of(cut, poles) == int(np.sum(expected.real > cut))


def test_auto_is_relatively_accurate_where_dense_eig_is_not():
    # Lattice(20, references=[19]) is the x1+ face: lambda_min = 4 k0 sin^2(pi / (2 (2 n1 -
    # 1))) (the Lemma), S = 2 lambda / (b0 + sqrt(b0^2 - 4 lambda)) without cancellation.
    lattice = lc.Lattice(20, references=[19])
    for k0, b0 in ((1.0, 1e8), (1e-14, 1.0)):
        formation = lc.Formation(lattice, lc.symmetric_gains(lattice, k0, b0))
        lam = 4 * k0 * np.sin(np.pi / (2 * 39))**2
        expected = 2 * lam / (b0 + np.sqrt(b0**2 - 4 * lam))
        with warnings.catch_warnings():
            warnings.simplefilter('error')
            result = lc.stability_margin(formation)
        assert result.method == 'sparse'
        assert result.margin == pytest.approx(expected, rel=1e-12)
        with pytest.warns(UserWarning, match="lost its relative accuracy"):
            dense = lc.stability_margin(formation, 'dense')
        assert abs(dense.margin / expected - 1) > 1e-3    # why auto does not use it


def test_auto_with_huge_damping_matches_mpmath():
    rng = np.random.default_rng(0)
    shape = (5, 4)
    lattice = lc.Lattice(shape, references=[19])
    formation = lc.Formation(lattice, lc.Gains(
        lattice, [rng.uniform(.5, 2, shape) for _ in range(2)],
        [rng.uniform(.5, 2, shape) for _ in range(2)], 1e7))
    expected = -mpmath_spectrum(formation, 50).real.max()       # 7.7188890101868e-09
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        result = lc.stability_margin(formation)
    assert result.method == 'sparse'
    assert result.margin == pytest.approx(expected, rel=1e-12)
    with pytest.warns(UserWarning, match="lost its relative accuracy"):
        lc.stability_margin(formation, 'dense')


def test_marginally_stable_mistuned_platoon_warns_instead_of_a_wrong_sign():
    # Reference at x1- with forward gains 1.9 and backward 0.1: the least stable mode lives
    # at the far end and L's smallest eigenvalue is ~1e-17, far below eps ||L||, so no
    # method working with L's or T's entries resolves it (the exact path would, with
    # uniform damping); both methods must say so.
    lattice = lc.Lattice(20, references='x1-')
    formation = lc.Formation(lattice, lc.Gains(lattice, 1.9, 0.1, np.linspace(0.1, 0.3, 20)))
    # T = S L S^-1 is symmetric positive definite: the formation is (marginally) stable.
    T = stability._SparseSolver(formation).T.toarray()
    assert np.allclose(T, T.T) and np.all(np.linalg.eigvalsh(T) > -1e-15)
    for method in ('auto', 'sparse', 'dense'):
        with pytest.warns(UserWarning, match="relative accuracy"):
            lc.stability_margin(formation, method)


def _tiny_gain_lattice(seed):
    rng = np.random.default_rng(seed)
    shape = tuple(int(x) for x in rng.integers(4, 8, 2))
    references = np.sort(rng.choice(shape[0] * shape[1], size=int(rng.integers(1, 4)),
                                    replace=False))
    lattice = lc.Lattice(shape, references=references)
    forward = [rng.uniform(.5, 2, shape) for _ in range(2)]
    backward = [rng.uniform(.5, 2, shape) for _ in range(2)]
    for array in forward + backward:
        mask = rng.random(shape) < 0.15
        array[mask] = 10.0**rng.uniform(-12, -8, mask.sum())
    damping = rng.choice([0.3, 1.0, 0.05]) if rng.random() < .5 else \
        rng.uniform(0.05, 1, shape)
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, damping))


@pytest.mark.parametrize('seed, k', [(3, 4), (22, 1)])
def test_tiny_gains_at_small_n_converge(seed, k):
    # N = 27 and 33 with gains 1e-8..1e-12 on some edges: ARPACK cannot converge the O(1)
    # values next to an eigenvalue ~1e-10 at the origin shift; the dense, refined and
    # counted spectrum replaces it (a warning says the tiny real part is not relatively
    # accurate).
    formation = _tiny_gain_lattice(seed)
    expected = _separable.sort_rightmost(dense_spectrum(formation))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        values = lc.least_stable_eigenvalues(formation, k, 'sparse')
    np.testing.assert_allclose(values, expected[:k], rtol=0, atol=1e-12)


def test_gains_differing_only_where_no_edge_is_named_stay_on_the_exact_path():
    rng = np.random.default_rng(5)
    # A length-1 axis has no edges: its gains may be anything.
    lattice = lc.Lattice((6, 1))
    gains = lc.Gains(lattice, [np.linspace(1, 2, 6)[:, None], rng.uniform(.5, 2, (6, 1))],
                     [np.linspace(.5, 1, 6)[:, None], rng.uniform(.5, 2, (6, 1))], 0.4)
    formations = [lc.Formation(lattice, gains)]
    # Forward gains on the last face and backward ones on the first name no edge; the
    # damping of the reference row (x1+) enters nothing.
    lattice = lc.Lattice((5, 4))
    forward = np.tile(np.linspace(1, 2, 5)[:, None], (1, 4))
    forward[-1] = rng.uniform(.5, 2, 4)
    backward = np.tile(np.linspace(.5, 1, 5)[:, None], (1, 4))
    backward[0] = rng.uniform(.5, 2, 4)
    damping = np.full((5, 4), 0.4)
    damping[-1] = rng.uniform(.5, 2, 4)
    formations.append(lc.Formation(lattice, lc.Gains(lattice, [forward, 1.0],
                                                     [backward, 1.0], damping)))
    for formation in formations:
        assert formation.is_separable and formation.uniform_damping == 0.4
        result = lc.stability_margin(formation)
        assert result.method == 'structured'
        expected = _separable.sort_rightmost(dense_spectrum(formation))
        assert result.margin == pytest.approx(-expected[0].real, rel=1e-12)
        assert_same_eigenvalues(lc.least_stable_eigenvalues(formation, 4), expected[:4])


@st.composite
def small_adversarial_formations(draw):
    """At most 7 vehicles on 1-D..3-D lattices: random references, direction-dependent gains
    (stable and unstable), gains 1e-8..1e-12 on some edges, damping 1e-6..1e7."""
    D = draw(st.integers(1, 3))
    shape = tuple(draw(st.lists(st.integers(1, {1: 8, 2: 4, 3: 2}[D]), min_size=D,
                                max_size=D)))
    if np.prod(shape) < 2:
        shape = shape[:-1] + (2,)
    nodes = int(np.prod(shape))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    # 1 to 3 references, more where needed to leave at most 7 vehicles.
    count = max(draw(st.integers(1, min(nodes - 1, 3))), nodes - 7)
    references = np.sort(rng.choice(nodes, size=count, replace=False))
    lattice = lc.Lattice(shape, references=references)
    forward = [rng.uniform(.5, 2, shape) for _ in range(D)]
    backward = [rng.uniform(.5, 2, shape) for _ in range(D)]
    if draw(st.booleans()):
        for array in forward + backward:
            mask = rng.random(shape) < 0.2
            array[mask] = 10.0**rng.uniform(-12, -8, mask.sum())
    scale = 10.0**draw(st.sampled_from([-6, -2, 0, 3, 7]))
    damping = scale * (rng.uniform(0.5, 2, shape) if draw(st.booleans()) else 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        return lc.Formation(lattice, lc.Gains(lattice, forward, backward, damping))


@settings(max_examples=15, deadline=None)
@given(small_adversarial_formations())
def test_every_method_matches_mpmath_or_says_it_cannot(formation):
    if not formation.is_grounded:
        return
    expected = _separable.sort_rightmost(mpmath_spectrum(formation))
    margin = -expected.real.max()
    for method in ('auto', 'sparse', 'dense'):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            result = lc.stability_margin(formation, method)
            k = min(3, 2 * formation.N)
            values = lc.least_stable_eigenvalues(formation, k, method)
        warned = any("accura" in str(w.message) or "certified" in str(w.message)
                     for w in caught)
        if not warned:
            # 'dense' warns from an estimated 1e-6 relative error on.
            rtol = 1e-6 if method == 'dense' else 1e-9
            assert result.margin == pytest.approx(margin, rel=rtol, abs=1e-300), method
        # Absolute accuracy (eps ||A|| and the condition) holds in any case.
        scale = float(np.max(np.abs(expected)))
        assert abs(result.margin - margin) <= 1e-6 * scale
        if method != 'dense':
            # Same eigenvalues (multiset) as the k rightmost of the reference, with ties
            # at the cut allowed to differ: compare against a slightly longer list.
            candidates = list(expected[:k + 2])
            for value in values:
                j = int(np.argmin(np.abs(np.array(candidates) - value)))
                assert abs(candidates[j] - value) <= 1e-6 * scale
                candidates.pop(j)


def test_rng_sets_the_krylov_start_vectors():
    rng = np.random.default_rng(5)
    lat = lc.Lattice((9, 8))
    gains = lc.Gains(lat, [rng.uniform(.5, 2, (9, 8)) for _ in range(2)],
                     [rng.uniform(.5, 2, (9, 8)) for _ in range(2)], rng.uniform(.4, .6, (9, 8)))
    f = lc.Formation(lat, gains)
    expected = -np.linalg.eigvals(f.state_matrix().toarray()).real.max()
    first = lc.least_stable_eigenvalues(f, 4, 'sparse')
    np.testing.assert_allclose(lc.least_stable_eigenvalues(f, 4, 'sparse'), first, rtol=1e-13)
    for seed in (0, np.random.default_rng(99)):
        other = lc.stability_margin(f, 'sparse', rng=seed)
        assert other.margin == pytest.approx(expected, rel=1e-9)
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.stability_margin(f, seed=3)


# -- heterogeneous formations: random per-edge gains, random damping --------------------------
def _uniform_damping_reference(formation):
    """Rightmost closed-loop eigenvalue for uniform damping b, from numpy's eigenvalues of L.

    Each eigenvalue lambda of L gives s^2 + b s + lambda = 0; the root s+ = lambda / s-,
    s- = -(b + sqrt(b^2 - 4 lambda)) / 2 (principal root), has no cancellation, so the
    reference is accurate to eps ||L|| over |ds/dlambda|, not eps ||A||."""
    b = formation.uniform_damping
    lam = np.linalg.eigvals(formation.laplacian.toarray()).astype(complex)
    s_minus = -(b + np.sqrt(b * b - 4 * lam)) / 2
    s_plus = lam / s_minus
    return s_plus[np.argmax(s_plus.real)]


@st.composite
def heterogeneous_formations(draw):
    """Gains drawn independently per directed edge, k0 (1 +- spread), on 1-D..3-D lattices
    with reference faces; uniform or random damping, weak or strong."""
    D = draw(st.integers(1, 3))
    top = {1: 30, 2: 7, 3: 4}[D]
    shape = tuple(draw(st.lists(st.integers(3, top), min_size=D, max_size=D)))
    lattice = lc.Lattice(shape, references=_faces(D, draw))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    spread = draw(st.sampled_from([0.0, 0.05, 0.2, 0.5, 0.9]))
    k0 = draw(st.sampled_from([0.01, 1.0]))
    b0 = draw(st.sampled_from([0.05, 0.5, 3.0]))

    def draw_gains():
        return [k0 * rng.uniform(1 - spread, 1 + spread, shape) for _ in range(D)]
    damping = b0 if draw(st.booleans()) else b0 * rng.uniform(0.8, 1.2, shape)
    return lc.Formation(lattice, lc.Gains(lattice, draw_gains(), draw_gains(), damping))


@settings(max_examples=150, deadline=None)
@given(heterogeneous_formations())
def test_sparse_margin_of_heterogeneous_formations_is_dense_or_says_what_it_proved(formation):
    spectrum = dense_spectrum(formation)
    dense = -spectrum.real.max()
    A_norm = max(1.0, float(np.abs(spectrum).max()))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        result = lc.stability_margin(formation, 'sparse')
    messages = [str(w.message) for w in caught]
    uncertified = [m for m in messages if "uncertified" in m]
    assert result.certified == (not uncertified)
    if formation.uniform_damping is not None:
        reference = -_uniform_damping_reference(formation).real
        lam = np.linalg.eigvals(formation.laplacian.toarray())
        slope = abs(np.sqrt(complex(formation.uniform_damping**2
                                    - 4 * lam[np.argmin(lam.real)])))
        # eps ||L|| over |ds/dlambda| = 1 / |2 s + b|, relative to the margin, with room
        # for the eigenvalue's condition number.
        rtol = max(1e-10, 1e3 * np.finfo(float).eps * np.abs(lam).max() / slope / reference)
    else:
        reference = dense
        rtol = max(1e-10, 1e3 * np.finfo(float).eps * A_norm / abs(dense))
    if result.certified:
        assert result.margin == pytest.approx(reference, rel=rtol)
    else:
        # The warning states a lower bound on the margin, which the dense value obeys.
        bound = float(uncertified[0].split("at least ")[1].split(" ")[0])
        assert dense >= bound - 1e-9 * A_norm
        assert "certified=False" in repr(result)
    if formation.uniform_damping is not None and formation.is_grounded:
        b = formation.uniform_damping
        lam_min = float(np.min(np.linalg.eigvals(formation.laplacian.toarray()).real))
        offsets = formation.laplacian - formation.laplacian.T
        spread = float(abs(offsets).max()) / float(formation.laplacian.diagonal().max())
        if lam_min < b * b / 8 and spread <= 0.1:
            # Mild asymmetry and a real, overdamped rightmost mode: the field-of-values
            # certificate applies.
            assert result.certified and not messages


def _directed_lattice(shape, spread, b, seed=0, k0=0.01, references='x1+'):
    lattice = lc.Lattice(shape, references=references)
    rng = np.random.default_rng(seed)
    D = len(shape)
    forward = [rng.uniform(k0 * (1 - spread), k0 * (1 + spread), shape) for _ in range(D)]
    backward = [rng.uniform(k0 * (1 - spread), k0 * (1 + spread), shape) for _ in range(D)]
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, b))


def test_field_of_values_certificate_on_random_directed_gains():
    # The case, scaled down: 2-D lattice, gains uniform in [0.008, 0.012] per
    # directed edge, b = 0.05 (rightmost eigenvalue real: lambda_1 << b^2 / 4).
    formation = _directed_lattice((21, 20), 0.2, 0.05)
    solver = stability._SparseSolver(formation)
    assert not solver.symmetric
    expected = _uniform_damping_reference(formation)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        result = lc.stability_margin(formation, mode_shape=True)
    assert result.method == 'sparse' and result.certified
    assert "certified" not in repr(result)
    assert result.margin == pytest.approx(-expected.real, rel=1e-10)
    assert result.eigenvalue.imag == 0
    # The mode shape is the positive Perron vector of L, against numpy's.
    lam, vectors = np.linalg.eig(formation.laplacian.toarray())
    perron = np.abs(vectors[:, np.argmin(lam.real)].real)
    np.testing.assert_allclose(np.abs(result.mode_shape[:-1].ravel()),
                               perron / np.linalg.norm(perron), atol=1e-9)
    # The certificate found it with one factorisation and two Krylov runs, before the
    # quadratic search (whose shifts would have set discs).
    solver.solve(1, False)
    assert solver.lower_bound == pytest.approx(-expected.real * (1 - 1e-10), rel=1e-13)


def test_field_of_values_certificate_is_exact_at_zero_spread():
    # Symmetric gains: L is symmetric and the certificate applies as well; the value is
    # the Lemma's closed form S = 2 lambda / (b0 + sqrt(b0^2 - 4 lambda)).
    k0, b0, n1 = 0.01, 0.05, 12
    formation = lc.lattice_formation((n1, 9), k0=k0, b0=b0)
    lam = 4 * k0 * np.sin(np.pi / (2 * (2 * n1 - 1)))**2
    exact = 2 * lam / (b0 + np.sqrt(b0**2 - 4 * lam))
    solver = stability._SparseSolver(formation)
    values, _ = solver._fov_margin(False)
    assert -values[0].real == pytest.approx(exact, rel=1e-12)
    assert lc.stability_margin(formation, 'exact').margin == pytest.approx(exact, rel=1e-12)


def test_uncertified_result_says_so_with_a_bound_the_dense_margin_obeys(monkeypatch):
    # Strongly asymmetric gains (+-90 %): the field of values is too fat for the parabola;
    # with a count budget of 10 factorisations the fallback cannot certify either.
    formation = _directed_lattice((9, 8), 0.9, 0.05, seed=3)
    monkeypatch.setattr(_eigensearch, '_COUNT_MAX_FACTORISATIONS', 10)
    with pytest.warns(UserWarning, match=r"uncertified.*margin is proved to be at least"):
        result = lc.stability_margin(formation, 'sparse')
    assert result.certified is False
    assert repr(result).endswith("certified=False)")
    dense = -dense_spectrum(formation).real.max()
    assert result.margin == pytest.approx(dense, rel=1e-8)
    # Certified results compare equal to their number and pickle with the flag.
    import pickle
    assert pickle.loads(pickle.dumps(result)).certified is False


def test_certified_flag_of_exact_and_dense_results():
    formation = lc.lattice_formation((6, 5), k0=0.01, b0=0.5)
    for method in ('exact', 'dense', 'sparse'):
        assert lc.stability_margin(formation, method).certified is True


def test_field_of_values_factorises_where_the_comparison_bound_is_too_weak(monkeypatch):
    # +-30 % gains: the cheap comparison bound of some half planes cuts the parabola; an
    # L D L^H factorisation at those angles proves the half planes the certificate needs.
    formation = _directed_lattice((12, 11), 0.3, 0.05)
    expected = -_uniform_damping_reference(formation).real
    values, _ = stability._SparseSolver(formation)._fov_margin(False)
    assert -values[0].real == pytest.approx(expected, rel=1e-10)
    monkeypatch.setattr(_eigensearch, '_FOV_MAX_FACTORISATIONS', 0)
    assert stability._SparseSolver(formation)._fov_margin(False) is None
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert lc.stability_margin(formation, 'sparse').margin == pytest.approx(expected,
                                                                                rel=1e-10)
