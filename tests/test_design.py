"""Tests of gain design (lattice_control.design).

Independent references: the margin is -max Re of numpy's dense eigenvalues of A (through
lc.stability_margin(method='dense'), which is eig and nothing else), the H-infinity norm is
SLICOT AB13DD through control.linfnorm, and 1-D spectra are LAPACK's symmetric tridiagonal
solver on the hand-symmetrized operator.  Sensitivities are checked against central
differences of those references, not of the code under test.
"""

import control as ct
import numpy as np
import pytest

import lattice_control as lc
from lattice_control.design import GainDesign, design_gains
from lattice_control.gains import transfer_gains
from lattice_control.sensitivity import gain_sensitivity
from design_cases import B0, B0_LIGHT, K0, dense_margin, random_gains, slycot_hinf
from lattice_control import _gain_arrays, _sensitivity, design as _design


@pytest.mark.parametrize('kind', ['edge', 'profile'])
@pytest.mark.parametrize('damping', [False, True])
@pytest.mark.parametrize('quantity', ['margin', 'hinf'])
def test_design_variables_gradient_matches_finite_differences(kind, damping, quantity):
    """The scaled-variable gradient the optimizer sees (structured, dense, H-inf scan)."""
    lattice = lc.Lattice((5, 3))
    param = _design._Parametrization(lattice, kind, K0, B0_LIGHT if quantity == 'hinf' else B0,
                                     0.5 * K0, (0.03, 0.6) if damping else None, 0)
    evaluate = _design._Evaluator(param, {quantity}, 2, 2, 'auto')
    if kind == 'profile' and not damping and quantity == 'margin':
        assert evaluate.margin_solver == 'structured'
    z = np.random.default_rng(1234).uniform(-0.8, 0.8, param.n)
    gradient = evaluate(z)[quantity][1][0]
    h = 1e-6
    for k in np.linspace(0, param.n - 1, 7).astype(int):
        step = np.zeros(param.n)
        step[k] = h
        fresh = _design._Evaluator(param, {quantity}, 2, 2, 'auto')
        up, down = fresh(z + step)[quantity][0][0], fresh(z - step)[quantity][0][0]
        scale = np.abs(gradient).max()
        assert gradient[k] == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=1e-6 * scale)


# -- Theorem 2 recovered ------------------------------------------------------------------
@pytest.mark.parametrize('eps_ratio', [1e-3, 1e-2, 0.5])
def test_recovers_theorem2_on_a_platoon_from_random_gains(eps_ratio):
    eps = eps_ratio * K0
    design = design_gains(lc.Lattice(16), K0, B0, eps, start='random', rng=1234)
    forward, backward = design.gains.axis_profile(0)
    # Used gains: forward at i = 0..14 (14 -> reference), backward at 1..14.
    np.testing.assert_allclose(forward[:15] - K0, eps, rtol=0, atol=1e-6 * eps)
    np.testing.assert_allclose(backward[1:15] - K0, -eps, rtol=0, atol=1e-6 * eps)
    assert design.margin == pytest.approx(design.paper_margin, rel=1e-10)


@pytest.mark.parametrize('eps_ratio', [1e-3, 0.1])
def test_recovers_theorem2_on_a_2d_lattice(eps_ratio):
    """From symmetric gains: +-eps along x1, x2 gains untouched (their gradient vanishes)."""
    eps = eps_ratio * K0
    lattice = lc.Lattice((9, 6))
    design = design_gains(lattice, K0, B0, eps, start='symmetric')
    forward, backward, _ = _gain_arrays.edge_masks(lattice)
    f1 = np.broadcast_to(design.gains.forward[0], lattice.shape)
    b1 = np.broadcast_to(design.gains.backward[0], lattice.shape)
    np.testing.assert_allclose((f1 - b1)[backward[0]], 2 * eps, rtol=0, atol=1e-6 * eps)
    np.testing.assert_allclose((f1 + b1)[backward[0]], 2 * K0, rtol=0, atol=1e-6 * eps)
    np.testing.assert_allclose(f1[forward[0]], K0 + eps, rtol=0, atol=1e-6 * eps)
    for array in (design.gains.forward[1], design.gains.backward[1]):
        np.testing.assert_allclose(array, K0, rtol=0, atol=1e-9 * eps)
    assert design.margin == pytest.approx(design.paper_margin, rel=1e-10)
    # and the margin is Theorem 2's to first order in eps (the regime eps n1 / k0 << 1):
    if eps_ratio == 1e-3:
        symmetric = lc.stability_margin(lc.lattice_formation((9, 6), k0=K0, b0=B0)).margin
        slope = (design.margin - symmetric) / eps
        assert slope == pytest.approx(lc.theorem2_margin(9, K0, B0, eps) / eps, rel=0.1)


def test_2d_random_start_reaches_the_paper_margin():
    """Per-edge from random gains: the x1 gains reach +-eps; x2 gains are free at the optimum."""
    lattice = lc.Lattice((7, 5))
    design = design_gains(lattice, K0, B0, 0.5 * K0, start='random', rng=1234)
    forward, backward, _ = _gain_arrays.edge_masks(lattice)
    f1 = np.broadcast_to(design.gains.forward[0], lattice.shape)
    b1 = np.broadcast_to(design.gains.backward[0], lattice.shape)
    np.testing.assert_allclose(f1[forward[0]], 1.5 * K0, atol=1e-6 * K0)
    np.testing.assert_allclose(b1[backward[0]], 0.5 * K0, atol=1e-6 * K0)
    assert design.margin == pytest.approx(design.paper_margin, rel=1e-9)
    assert design.margin == pytest.approx(dense_margin(design.formation), rel=1e-10)


# -- finite eps on the 10 x 10 lattice --------------------------------------------------------
def test_eps_half_k0_on_10x10_gains_reach_the_paper_optimum():
    """Improvement of the optimized gains over Theorem 2 at eps = 0.5 k0, measured.

    The Collatz-Wielandt bound of the module docstring says Theorem 2's design is the exact
    optimum over the box for Assumption 2 with fixed uniform damping: the measured
    improvement must be 0 up to rounding, reached here from symmetric gains (margin 15x
    smaller) and, on a 7 x 5 lattice above, from random gains.
    """
    lattice = lc.Lattice((11, 10))              # 10 x 10 vehicles, references on x1+
    design = design_gains(lattice, K0, B0, 0.5 * K0, start='symmetric')
    exact = dense_margin(design.formation)
    print(f"10x10, eps=0.5 k0, gains: S={design.margin:.10g}, paper {design.paper_margin:.10g}, "
          f"improvement {design.improvement:+.3e}")
    assert design.margin == pytest.approx(exact, rel=1e-10)
    assert design.margin >= design.paper_margin * (1 - 1e-9), design.improvement
    assert abs(design.improvement) < 1e-8, design.improvement
    assert design.history[0] < 0.1 * design.paper_margin      # it started far away
    assert design.value == pytest.approx(max(design.history), rel=1e-9)


def test_eps_half_k0_with_damping_improves_the_margin():
    """Damping within [0.8 b0, 1.2 b0] as well (6 x 5 vehicles; the 10 x 10 case is in the
    benchmarks: +26.0% measured)."""
    lattice = lc.Lattice((7, 5))
    bounds = (0.4, 0.6)
    design = design_gains(lattice, K0, B0, 0.5 * K0, damping_bounds=bounds)
    exact = dense_margin(design.formation)
    # Lower bound: Theorem 2's gains with the smallest allowed uniform damping (the slow,
    # overdamped mode s ~ -lambda / b speeds up as b decreases).
    uniform_low = lc.stability_margin(lc.lattice_formation(
        lattice.shape, k0=K0, b0=bounds[0], eps=0.5 * K0)).margin
    print(f"6x5, eps=0.5 k0, b in {bounds}: S={design.margin:.6g}, paper "
          f"{design.paper_margin:.6g}, improvement {100 * design.improvement:+.2f}%")
    assert design.margin == pytest.approx(exact, rel=1e-9)
    assert design.margin >= uniform_low * (1 - 1e-9)
    assert design.improvement > 0.2, design.improvement
    damping = np.broadcast_to(design.gains.damping, lattice.shape)
    assert damping.min() >= bounds[0] - 1e-12 and damping.max() <= bounds[1] + 1e-12


# -- H-infinity -----------------------------------------------------------------------------
@pytest.mark.parametrize('parametrization', ['edge', 'profile'])
def test_hinf_objective_lowers_the_norm_where_it_can(parametrization):
    """Light damping: the paper's design peaks at a resonance; the design lowers it."""
    lattice = lc.Lattice((8, 4))
    design = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0, objective='hinf',
                          parametrization=parametrization)
    optimized, paper = slycot_hinf(design.formation), slycot_hinf(lc.Formation(
        lattice, design.paper_gains))
    print(f"8x4, b0=0.05, eps=0.5 k0 ({parametrization}): hinf {optimized:.6g} vs paper "
          f"{paper:.6g} ({100 * design.improvement:.1f}% lower)")
    assert design.hinf == pytest.approx(optimized, rel=1e-6)
    assert design.paper_hinf == pytest.approx(paper, rel=1e-6)
    # Measured 32.8% on this machine (640.46 vs 953.07); require a clear reduction.
    assert optimized < 0.75 * paper
    # The margin is b0/2 (underdamped) for both: lowering the peak cost nothing here.
    assert design.margin == pytest.approx(B0_LIGHT / 2, rel=1e-9)
    if parametrization == 'profile':
        assert design.gains.is_separable


def test_hinf_objective_keeps_the_paper_design_where_it_is_stationary():
    """Heavy damping: a DC peak 1/sigma_min(L) at which Theorem 2's design is a KKT point."""
    design = design_gains(lc.Lattice((6, 5)), K0, B0, 0.5 * K0, objective='hinf')
    assert design.improvement >= -1e-12
    assert design.hinf <= design.paper_hinf * (1 + 1e-9)


def test_weighted_and_callable_objectives_agree():
    lattice = lc.Lattice((8, 4))
    weighted = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0,
                            objective={'margin': 1.0, 'hinf': 1.0}, parametrization='profile')

    def log_ratio(margin, hinf):
        return -np.log(margin) + np.log(hinf)

    custom = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0, objective=log_ratio,
                          parametrization='profile')
    expected = -np.log(weighted.margin / weighted.paper_margin) + np.log(
        weighted.hinf / weighted.paper_hinf)
    assert weighted.value == pytest.approx(expected, rel=1e-12)
    assert weighted.paper_value == 0.0 and weighted.value < -0.3    # measured -0.398
    assert custom.value - custom.paper_value == pytest.approx(weighted.value, abs=1e-3)
    assert custom.objective == 'log_ratio'


def test_lbfgsb_matches_slsqp_on_a_smooth_problem():
    lattice = lc.Lattice((8, 4))
    slsqp = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0, objective='hinf',
                         parametrization='profile')
    lbfgsb = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0, objective='hinf',
                          parametrization='profile', method='lbfgsb', smoothing=1e-4)
    assert lbfgsb.method == 'lbfgsb'
    assert lbfgsb.hinf == pytest.approx(slsqp.hinf, rel=2e-3)


# -- profiles and transfer --------------------------------------------------------------------
def test_profile_design_transfers_to_a_larger_lattice():
    small = design_gains((8, 4), K0, B0_LIGHT, 0.5 * K0, objective='hinf',
                         parametrization='profile')
    big_lattice = lc.Lattice((29, 12))
    big = transfer_gains(small, big_lattice)
    # The design keeps every forward x1 gain at k0 + eps (compressed to one value) and
    # varies the backward ones along x1.
    assert big.is_separable and big.backward[0].shape == (29, 1)
    np.testing.assert_array_equal(big.forward[0], [[1.5 * K0]])
    for array in big.forward + big.backward:
        assert array.min() >= 0.5 * K0 - 1e-15 and array.max() <= 1.5 * K0 + 1e-15
    # x2 gains stay exactly k0 (symmetric), so hinfnorm's structured 1-D reduction applies.
    assert np.array_equal(big.forward[1], [[K0]]) and np.array_equal(big.backward[1], [[K0]])
    # Transferred, the design still beats Theorem 2's at the larger size (336 vehicles;
    # measured 7.3e3 against 8.7e4).
    moved = lc.hinfnorm(lc.Formation(big_lattice, big))
    paper = lc.hinfnorm(lc.Formation(big_lattice, lc.mistuned_gains(big_lattice, K0,
                                                                   B0_LIGHT, 0.5 * K0)))
    assert moved.method == paper.method == 'structured'
    assert moved.gain < 0.2 * paper.gain


def test_transfer_reproduces_bilinear_per_edge_gains():
    source = lc.Lattice((5, 4), references='x1+')
    x1, x2 = source.grid()
    forward = K0 * (1 + 0.2 * x1 + 0.1 * x2 + 0.05 * x1 * x2)
    gains = lc.Gains(source, forward, K0, B0)
    target = lc.Lattice((9, 7), references='x1+')
    moved = transfer_gains(gains, target)
    y1, y2 = target.grid()
    expected = np.broadcast_to(K0 * (1 + 0.2 * y1 + 0.1 * y2 + 0.05 * y1 * y2), target.shape)
    # Exact where the source has used samples on both sides (x1 <= 3/4, x2 < 1).
    inside = (np.broadcast_to(y1, target.shape) <= 0.75) & (np.broadcast_to(y2, target.shape) < 1)
    np.testing.assert_allclose(np.broadcast_to(moved.forward[0], target.shape)[inside],
                               expected[inside], rtol=1e-13)


def test_transfer_of_the_paper_design_is_the_paper_design():
    lattice = lc.Lattice((30, 20))
    moved = transfer_gains(lc.mistuned_gains(lc.Lattice((5, 4)), K0, B0, 0.001), lattice)
    assert lc.stability_margin(lc.Formation(lattice, moved)).margin == pytest.approx(
        lc.stability_margin(lc.lattice_formation((30, 20), k0=K0, b0=B0, eps=0.001)).margin,
        rel=1e-14)


def test_profile_and_edge_designs_compare():
    """Edge gains include every profile, so the edge optimum is at least as good."""
    lattice = lc.Lattice((7, 4))
    edge = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0, objective='hinf')
    profile = design_gains(lattice, K0, B0_LIGHT, 0.5 * K0, objective='hinf',
                           parametrization='profile')
    assert edge.hinf <= profile.hinf * (1 + 1e-4)
    assert profile.nfev > 0 and edge.nfev > 0


# -- results ---------------------------------------------------------------------------------
def test_result_repr_and_fields():
    design = design_gains((6, 4), K0, B0, 0.005, maxiter=5, start='symmetric')
    assert isinstance(design, GainDesign)
    text = repr(design)
    assert text.startswith('<GainDesign margin (edge):') and len(text) < 200
    assert design.nit <= 5 and len(design.history) == design.nit + 1
    assert design.hinf is None and design.solver == 'dense'
    assert isinstance(design.formation, lc.Formation)
    sens = gain_sensitivity(design.formation)
    assert repr(sens).startswith('<GainSensitivity of the margin')


def test_start_gains_are_honoured():
    lattice = lc.Lattice((6, 4))
    start = lc.mistuned_gains(lattice, K0, B0, 0.002)
    design = design_gains(lattice, K0, B0, 0.005, start=start, maxiter=0)
    assert design.history[0] == pytest.approx(
        lc.stability_margin(lc.Formation(lattice, start)).margin, rel=1e-10)


# -- errors ----------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, error, match', [
    (dict(eps=0.0), ValueError, r"eps must be in \(0, k0\)"),
    (dict(eps=0.02), ValueError, r"eps must be in \(0, k0\)"),
    (dict(eps='0.1'), TypeError, "eps must be a real number"),
    (dict(objective='h2'), ValueError, "Unknown value 'h2' for objective"),
    (dict(objective={'margin': -1}), ValueError, "objective weight 'margin' must be"),
    (dict(objective={'speed': 1}), ValueError, r"unknown key\(s\) \['speed'\]"),
    (dict(objective={'margin': 0}), ValueError, "must include a positive one"),
    (dict(objective=3), TypeError, "objective must be 'margin', 'hinf'"),
    (dict(parametrization='node'), ValueError, "Unknown value 'node' for parametrization"),
    (dict(method='bfgs'), ValueError, "Unknown value 'bfgs' for method"),
    (dict(solver='magic'), ValueError, "Unknown value 'magic' for solver"),
    (dict(solver='structured'), ValueError, "solver='structured' needs"),
    (dict(damping_bounds=(0.6, 0.8)), ValueError, "must contain b0=0.5"),
    (dict(damping_bounds=(0.8, 0.6)), ValueError, "0 < low < high"),
    (dict(damping_bounds=3), TypeError, "damping_bounds must be a pair"),
    (dict(axis=2), ValueError, r"axis must be an integer in 0..1"),
    (dict(start='best'), ValueError, "Unknown value 'best' for start"),
    (dict(k_rightmost=0), ValueError, "k_rightmost must be an integer >= 1"),
    (dict(maxiter=-1), ValueError, "maxiter must be an integer >= 0"),
    (dict(tol=0), ValueError, "tol must be positive"),
    (dict(speed=1), TypeError, "unrecognized keyword"),
])
def test_design_errors(kwargs, error, match):
    arguments = dict(lattice=lc.Lattice((4, 3)), k0=K0, b0=B0, eps=0.005)
    arguments.update(kwargs)
    with pytest.raises(error, match=match):
        design_gains(**arguments)


def test_design_errors_on_lattices_and_starts():
    with pytest.raises(ValueError, match="has no reference vehicles"):
        design_gains(lc.Lattice((4, 3), references=None), K0, B0, 0.005)
    with pytest.raises(TypeError, match="lattice must be a lattice_control.Lattice"):
        design_gains('4x3', K0, B0, 0.005)
    lattice = lc.Lattice((4, 3))
    with pytest.raises(ValueError, match=r"outside the box \|k - k0\| <= eps"):
        design_gains(lattice, K0, B0, 0.001, start=lc.mistuned_gains(lattice, K0, B0, 0.005))
    with pytest.raises(ValueError, match="start gains were made for"):
        design_gains(lattice, K0, B0, 0.005, start=lc.symmetric_gains(lc.Lattice(5), K0, B0))
    with pytest.raises(ValueError, match="must depend on x_d alone"):
        design_gains(lattice, K0, B0, 0.005, parametrization='profile',
                     start=random_gains(lattice, np.random.default_rng(1234), 0.005))


def test_transfer_errors():
    formation = lc.lattice_formation((4, 3), k0=K0, b0=B0)
    with pytest.raises(TypeError, match="gains must be a lattice_control.Gains"):
        transfer_gains(formation, lc.Lattice((5, 3)))
    with pytest.raises(ValueError, match="must have the dimension of the gains' lattice"):
        transfer_gains(formation.gains, lc.Lattice(7))


# -- the follow-up models -----------------------------------------------------------------
FOLLOW_UP = [dict(velocity='relative'), dict(velocity='mixed', bv0=0.3), dict(lag=0.5),
             dict(velocity='mixed', bv0=0.2, lag=0.3)]


def _hand_state_matrix(formation):
    """``A`` of a follow-up model assembled here from ``L_p``, ``L_v``, ``b`` and ``tau``."""
    N = formation.N
    Lp = formation.laplacian.toarray()
    Lv = (np.zeros((N, N)) if formation.velocity_laplacian is None
          else formation.velocity_laplacian.toarray())
    K = Lv + np.diag(formation.damping)
    I, Z = np.eye(N), np.zeros((N, N))
    if formation.lag is None:
        return np.block([[Z, I], [-Lp, -K]])
    T = np.diag(1.0 / formation.lag_times)
    return np.block([[Z, I, Z], [Z, Z, I], [-T @ Lp, -T @ K, -T]])


def _hand_gain(formation, w):
    """``sigma_max(M(j w)^{-1} diag(tau j w + 1))``, ``M`` assembled here (numpy SVD)."""
    N, s = formation.N, 1j * w
    tau = np.zeros(N) if formation.lag is None else formation.lag_times
    Lv = (np.zeros((N, N)) if formation.velocity_laplacian is None
          else formation.velocity_laplacian.toarray())
    M = (np.diag(tau * s ** 3 + s * s) + s * np.diag(formation.damping)
         + formation.laplacian.toarray() + s * Lv)
    return np.linalg.svd(np.linalg.solve(M, np.diag(1.0 + tau * s)), compute_uv=False)[0]


@pytest.mark.parametrize('model', FOLLOW_UP)
@pytest.mark.parametrize('kind', ['edge', 'profile'])
@pytest.mark.parametrize('quantity', ['margin', 'hinf'])
def test_follow_up_model_gradients_match_finite_differences(model, kind, quantity):
    """Margin: central differences of numpy's rightmost eigenvalue of the hand-built A.
    H-infinity: of sigma_max(G(j w*)) at the peak (the envelope theorem), numpy SVDs."""
    lattice = lc.Lattice((4, 3))
    b0 = B0 if quantity == 'margin' else B0_LIGHT
    damping = model.get('velocity') != 'relative'
    options = _design._model_options(lattice, b0, model.get('velocity', 'absolute'),
                                     model.get('bv0'), model.get('lag'), None, None)
    param = _design._Parametrization(lattice, kind, K0, b0, 0.5 * K0,
                                     (0.03, 0.6) if damping else None, 0)
    evaluate = _design._Evaluator(param, {quantity}, 2, 2, 'auto', options)
    assert evaluate.margin_solver == 'dense'
    z = np.random.default_rng(1234).uniform(-0.8, 0.8, param.n)
    out = evaluate(z)[quantity]
    gradient = out[1][0]
    peak = None
    if quantity == 'hinf':
        formation = lc.Formation(lattice, param.to_gains(z), **options)
        peak = _sensitivity.hinf_pieces(formation, lc.hinfnorm(formation, tol=1e-12), 1,
                                        damping)[0].frequency

    def reference(zz):
        formation = lc.Formation(lattice, param.to_gains(zz), **options)
        if quantity == 'margin':
            return -np.linalg.eigvals(_hand_state_matrix(formation)).real.max()
        return _hand_gain(formation, peak)

    assert out[0][0] == pytest.approx(reference(z), rel=1e-9)
    h = 1e-6
    for k in np.linspace(0, param.n - 1, 7).astype(int):
        step = np.zeros(param.n)
        step[k] = h
        difference = (reference(z + step) - reference(z - step)) / (2 * h)
        assert gradient[k] == pytest.approx(difference, rel=1e-5,
                                            abs=1e-6 * np.abs(gradient).max())


def test_follow_up_sparse_margin_pieces_match_dense():
    lattice = lc.Lattice((5, 4))
    options = _design._model_options(lattice, B0, 'mixed', 0.3, 0.5, None, None)
    param = _design._Parametrization(lattice, 'edge', K0, B0, 0.5 * K0, None, 0)
    z = np.random.default_rng(1234).uniform(-0.8, 0.8, param.n)
    dense = _design._Evaluator(param, {'margin'}, 2, 2, 'dense', options)(z)['margin']
    sparse = _design._Evaluator(param, {'margin'}, 2, 2, 'sparse', options)(z)['margin']
    np.testing.assert_allclose(sparse[0], dense[0], rtol=1e-10)
    for a, b in zip(sparse[1], dense[1]):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * np.abs(b).max())


@pytest.mark.parametrize('model', FOLLOW_UP)
def test_follow_up_margin_design_beats_its_start(model):
    """Checked with numpy's eigenvalues of the hand-built A of the design and the start."""
    lattice = lc.Lattice((5, 3))
    design = design_gains(lattice, K0, B0, 0.005, start='symmetric', **model)
    assert design.formation.velocity == model.get('velocity', 'absolute')
    designed = -np.linalg.eigvals(_hand_state_matrix(design.formation)).real.max()
    start = lc.Formation(lattice, lc.symmetric_gains(lattice, K0, B0), **design.model)
    started = -np.linalg.eigvals(_hand_state_matrix(start)).real.max()
    assert design.margin == pytest.approx(designed, rel=1e-9)
    assert designed > started


def test_follow_up_hinf_design_lowers_the_paper_norm():
    lattice = lc.Lattice((5, 3))
    design = design_gains(lattice, K0, B0_LIGHT, 0.005, 'hinf', velocity='mixed', bv0=0.3)
    assert design.hinf <= design.paper_hinf
    assert design.hinf == pytest.approx(slycot_hinf(design.formation), rel=1e-7)
    assert design.paper_hinf == pytest.approx(
        slycot_hinf(lc.Formation(lattice, design.paper_gains, **design.model)), rel=1e-7)


@pytest.mark.parametrize('kwargs, error, match', [
    (dict(delay=0.1), ValueError, "does not design delayed formations"),
    (dict(velocity='sideways'), ValueError, "Unknown value 'sideways' for velocity"),
    (dict(velocity='mixed'), ValueError, "velocity='mixed' needs bv0"),
    (dict(bv0=0.3), ValueError, "bv0 applies to velocity='mixed' only"),
    (dict(velocity='relative', damping_bounds=(0.1, 0.6)), ValueError,
     "velocity='relative' has none"),
    (dict(lag=0.5, parametrization='profile', solver='structured'), ValueError,
     "solver='structured' applies to the paper's model"),
])
def test_follow_up_design_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        design_gains(lc.Lattice((4, 3)), K0, B0, 0.005, **kwargs)


@pytest.mark.parametrize('shape, kind', [((6, 5), 'edge'), ((6, 5), 'profile'), ((8,), 'profile'),
                                         ((3, 3, 3), 'edge')])
def test_warm_started_peak_is_the_norm(shape, kind):
    """The design's warm-started H-infinity peak against SLICOT AB13DD, from stale peaks."""
    rng = np.random.default_rng(1234)
    lattice = lc.Lattice(shape)
    for _ in range(3):
        if kind == 'edge':
            gains = random_gains(lattice, rng, 0.005, b0=B0_LIGHT)
        else:
            gains = lc.mistuned_gains(lattice, K0, B0_LIGHT, 0.005 * rng.uniform(0.1, 1))
        formation = lc.Formation(lattice, gains)
        reference, frequency = ct.linfnorm(formation.to_ss(), tol=1e-12)
        stale = [frequency * rng.uniform(0.5, 1.5) + rng.uniform(0.01, 0.1)]
        found = _sensitivity.warm_peak(formation, stale, 1e-12)
        assert found is not None
        assert found[0] == pytest.approx(reference, rel=1e-8)
        assert found[2] == ('sparse' if kind == 'edge' else 'structured')


def test_warm_started_peak_leaves_the_rest_to_hinfnorm():
    lattice = lc.Lattice((6, 5))
    symmetric = lc.Formation(lattice, lc.symmetric_gains(lattice, K0, B0_LIGHT))
    assert _sensitivity.warm_peak(symmetric, [0.1], 1e-12) is None     # closed form
    mistuned = lc.Formation(lattice, lc.mistuned_gains(lattice, K0, B0_LIGHT, 0.005))
    assert _sensitivity.warm_peak(mistuned, [], 1e-12) is None         # no earlier peak
    large = lc.Formation(lc.Lattice((21, 20)),
                         random_gains(lc.Lattice((21, 20)), np.random.default_rng(1), 0.005))
    assert _sensitivity.warm_peak(large, [0.1], 1e-12) is None         # beyond the level set
    lagged = lc.Formation(lattice, lc.mistuned_gains(lattice, K0, B0_LIGHT, 0.005), lag=0.5)
    assert _sensitivity.warm_peak(lagged, [0.1], 1e-12) is None        # another model
