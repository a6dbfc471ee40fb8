"""Time responses: modal and sparse methods against python-control's dense simulations."""

import warnings

import control as ct
import matplotlib
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import lattice_control as lc
from lattice_control import timeresp

matplotlib.use('Agg')

# Accuracy target (relative) for responses against python-control and mpmath references.
RTOL = 1e-8


def _relative_error(got, reference):
    scale = np.abs(reference).max()
    return np.abs(np.asarray(got) - np.asarray(reference)).max() / (scale if scale else 1.0)


def _random_formation(draw_seed, case):
    """A small random formation of the given `case` (separable cases can use 'modal')."""
    rng = np.random.default_rng(draw_seed)
    ndim = int(rng.integers(1, 4))
    shape = tuple(int(n) for n in rng.integers(3, 6 if ndim < 3 else 5, size=ndim))
    faces = [f"x{d + 1}{side}" for d in range(ndim) for side in '+-']
    references = list(rng.choice(faces, size=int(rng.integers(1, 3)), replace=False))
    if case == 'node_references':
        # References as explicit node numbers (not faces): the general sparse path.
        count = int(np.prod(shape))
        references = rng.choice(count, size=int(rng.integers(1, count // 2 + 1)),
                                replace=False)
    lattice = lc.Lattice(shape, references=references)
    k0 = float(rng.choice([0.01, 0.3, 1.0]))
    b0 = float(rng.choice([0.05, 0.5, 2.0]))
    if case in ('symmetric', 'node_references'):
        gains = lc.symmetric_gains(lattice, k0, b0)
    elif case == 'mistuned':
        gains = lc.mistuned_gains(lattice, k0, b0, eps=float(rng.uniform(0, 0.3)) * k0,
                                  axis=int(rng.integers(ndim)))
    elif case == 'profile':
        # Separable per-axis profiles: forward/backward gains depend on i_d only.
        forward = [rng.uniform(0.5, 1.5, n).reshape([-1 if e == d else 1 for e in range(ndim)])
                   * k0 for d, n in enumerate(shape)]
        backward = [rng.uniform(0.5, 1.5, n).reshape([-1 if e == d else 1
                                                      for e in range(ndim)]) * k0
                    for d, n in enumerate(shape)]
        gains = lc.Gains(lattice, forward, backward, b0)
    elif case == 'random_edges':
        gains = lc.Gains(lattice, [rng.uniform(0.5, 1.5, shape) * k0 for _ in shape],
                         [rng.uniform(0.5, 1.5, shape) * k0 for _ in shape], b0)
    else:                                   # non-uniform damping
        gains = lc.Gains(lattice, k0, k0, rng.uniform(0.5, 1.5, shape) * b0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')     # an ungrounded draw warns; its response is fine
        return lc.Formation(lattice, gains), rng


def _near_critical(formation, rng):
    """The formation re-damped so one mode has b0^2 = 4 lambda (1 +- 1e-9 or exactly)."""
    lam = np.sort(np.linalg.eigvals(formation.laplacian.toarray()).real)
    lam = lam[lam > 1e-12]
    target = float(rng.choice(lam))
    b0 = 2 * np.sqrt(target) * float(rng.choice([1.0, 1 + 1e-9, 1 - 1e-9]))
    lattice = formation.lattice
    gains = formation.gains
    return lc.Formation(lattice, lc.Gains(lattice, list(gains.forward), list(gains.backward),
                                          b0))


CASES = ['symmetric', 'mistuned', 'profile', 'random_edges', 'nonuniform_damping',
         'critical', 'node_references']


@settings(max_examples=60)
@given(seed=st.integers(0, 2 ** 31), case=st.sampled_from(CASES))
def test_responses_equal_python_control(seed, case):
    formation, rng = _random_formation(seed, 'profile' if case == 'critical' else case)
    if case == 'critical':
        formation = _near_critical(formation, rng)
    N = formation.N
    t = np.linspace(0, float(rng.choice([20.0, 200.0])), 121)
    x0 = lc.random_initial_state(formation, rng=rng)
    sys = formation.to_ss()
    methods = ['sparse'] + (['modal'] if formation.is_separable
                            and formation.uniform_damping is not None else [])
    ref_initial = ct.initial_response(sys, t, x0)
    U = rng.standard_normal((N, t.size)) * 0.01
    ref_forced = ct.forced_response(sys, t, U, x0)
    k = int(rng.integers(N))
    ref_step = ct.step_response(sys, t, input_indices=k)
    for method in methods:
        got = lc.initial_response(formation, t, x0, method=method)
        assert _relative_error(got.outputs, ref_initial.outputs) < RTOL, method
        assert _relative_error(got.states, ref_initial.states) < RTOL, method
        got = lc.forced_response(formation, t, U, x0, method=method)
        assert _relative_error(got.outputs, ref_forced.outputs) < RTOL, method
        got = lc.step_response(formation, t, input_indices=k, method=method)
        assert _relative_error(got.outputs, ref_step.outputs) < RTOL, method


@pytest.mark.parametrize('method', ['modal', 'sparse'])
@pytest.mark.parametrize('v0', [0.0, 0.3])
def test_critically_damped_vehicle_matches_closed_form(method, v0):
    # One vehicle tied to a leader: p'' = -k p - b p' with b = 2 sqrt(k) (critical damping),
    # whose solution is p(t) = (p0 + (v0 + a p0) t) exp(-a t), a = b / 2.
    k = 0.25
    formation = lc.Formation(lc.Lattice(2), lc.Gains(lc.Lattice(2), k, k, 2 * np.sqrt(k)))
    t = np.linspace(0, 40, 81)
    p0, a = 1.0, np.sqrt(k)
    resp = lc.initial_response(formation, t, [p0, v0], method=method)
    exact = (p0 + (v0 + a * p0) * t) * np.exp(-a * t)
    assert np.allclose(resp.outputs, exact, rtol=1e-12, atol=1e-15)


def test_overdamped_slow_mode_step_matches_closed_form():
    # Step on one vehicle tied to a leader: p(t) = (1 - (s2 e^{s1 t} - s1 e^{s2 t})/(s2 - s1))/k
    # with the roots s1, s2 of s^2 + b s + k.  k << b^2: the slow root s1 ~ -k/b.
    k, b = 1e-6, 2.0
    formation = lc.Formation(lc.Lattice(2), lc.Gains(lc.Lattice(2), k, k, b))
    t = np.linspace(0, 5000, 501)
    s1, s2 = (-b + np.sqrt(b * b - 4 * k)) / 2, (-b - np.sqrt(b * b - 4 * k)) / 2
    s1 = k / s2                              # the product of the roots is k: no cancellation
    exact = (1 - (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)) / k
    for method in ('modal', 'sparse'):
        resp = lc.step_response(formation, t, method=method)
        assert _relative_error(resp.outputs, exact) < 1e-10, method


@pytest.mark.parametrize('spatial_dim', [1, 2])
def test_model_options_of_a_package_statespace(spatial_dim):
    formation = lc.lattice_formation((5, 4), k0=0.5, b0=0.3, eps=0.1)
    sys = formation.to_ss(disturbance_vehicles=[1, 7, 10], output_vehicles=[0, 3, 11],
                          velocity_outputs=True, spatial_dim=spatial_dim)
    t = np.linspace(0, 30, 151)
    rng = np.random.default_rng(1234)
    x0 = rng.uniform(-0.01, 0.01, sys.nstates)
    U = rng.standard_normal((sys.ninputs, t.size))
    for method in ('modal', 'sparse', 'dense'):
        got = lc.forced_response(sys, t, U, x0, method=method)
        ref = ct.forced_response(sys, t, U, x0)
        assert got.output_labels == sys.output_labels
        assert got.input_labels == sys.input_labels
        assert got.state_labels == sys.state_labels
        assert _relative_error(got.outputs, ref.outputs) < RTOL
        assert _relative_error(got.states, ref.states) < RTOL
        got = lc.initial_response(sys, t, x0, method=method)
        assert _relative_error(got.outputs, ct.initial_response(sys, t, x0).outputs) < RTOL
    got = lc.step_response(sys, t)
    ref = ct.step_response(sys, t)
    assert got.outputs.shape == ref.outputs.shape
    assert _relative_error(got.outputs, ref.outputs) < RTOL
    assert got.trace_labels == ref.trace_labels


def test_strongly_mistuned_long_axis_falls_back_to_sparse():
    # 0.5 log((k0 + eps)/(k0 - eps)) = 0.1003 per vehicle over 299 vehicles: the eigenvector
    # scaling spans e^30 > MODAL_MAX_CONDITION, so 'modal' refuses and 'auto' goes sparse.
    formation = lc.lattice_formation(300, k0=1.0, b0=0.5, eps=0.1)
    with pytest.raises(ValueError, match='MODAL_MAX_CONDITION'):
        lc.initial_response(formation, np.linspace(0, 10, 11), 0.01, method='modal')
    assert not isinstance(timeresp._solver(timeresp._model(formation),
                                           'auto'), timeresp._ModalSolver)
    t = np.linspace(0, 100, 101)
    x0 = lc.random_initial_state(formation, rng=1234)
    got = lc.initial_response(formation, t, x0, method='sparse')
    ref = ct.initial_response(formation.to_ss(), t, x0)
    assert _relative_error(got.outputs, ref.outputs) < RTOL


def test_auto_method_choice():
    def chosen(formation):
        return type(timeresp._solver(timeresp._model(formation), 'auto'))
    assert chosen(lc.lattice_formation((5, 4), k0=1, b0=1, eps=0.1)) is timeresp._ModalSolver
    lattice = lc.Lattice((5, 4))
    small = lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0, np.linspace(1, 2, 20).reshape(5, 4)))
    assert chosen(small) is timeresp._DenseSolver
    lattice = lc.Lattice((41, 40))
    large = lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0,
                                           np.linspace(1, 2, 1640).reshape(41, 40)))
    assert chosen(large) is timeresp._SparseSolver


@pytest.mark.parametrize('method', ['modal', 'sparse'])
def test_output_subsets_equal_rows_of_the_full_response(method):
    formation = lc.lattice_formation((7, 6, 5), k0=0.2, b0=0.3, eps=0.02,
                                     references=['x1+', 'x3-'])
    t = np.linspace(0, 50, 101)
    x0 = lc.random_initial_state(formation, rng=1234)
    full = lc.initial_response(formation, t, x0, method=method, velocity_outputs=True)
    vehicles = np.random.default_rng(1234).choice(formation.N, 9, replace=False)
    sub = lc.initial_response(formation, t, x0, method=method, velocity_outputs=True,
                              output_vehicles=vehicles)
    rows = np.r_[vehicles, formation.N + vehicles]
    assert sub.output_labels == [full.output_labels[r] for r in rows]
    assert np.allclose(sub.outputs, full.outputs[rows], rtol=0, atol=1e-15)
    assert sub.states.shape == (0, t.size)      # an output subset keeps no states
    picked = lc.initial_response(formation, t, x0, method=method, output_indices=[5, 2])
    assert np.allclose(picked.outputs, full.outputs[[5, 2]], rtol=0, atol=1e-15)
    single = lc.initial_response(formation, t, x0, method=method, output=3)
    assert single.outputs.shape == (t.size,)       # an int index squeezes, as in ct
    assert np.allclose(single.outputs, full.outputs[3], rtol=0, atol=1e-15)
    # Inputs on a few vehicles: the per-axis scatter equals the full model's columns.
    dist = vehicles[:4]
    U = np.random.default_rng(1).standard_normal((4, t.size))
    got = lc.forced_response(formation, t, U, x0, disturbance_vehicles=dist,
                             output_vehicles=vehicles, method=method)
    ref = ct.forced_response(formation.to_ss(disturbance_vehicles=dist), t, U, x0)
    assert _relative_error(got.outputs, ref.outputs[vehicles]) < RTOL


def test_modal_equals_sparse_at_moderate_size():
    # N = 1600 (dense python-control would take a 3200 x 3200 expm): the two fast methods
    # agree on a subset of outputs.
    formation = lc.lattice_formation((41, 40), k0=0.01, b0=0.05, eps=0.0005)
    t = np.linspace(0, 400, 101)
    x0 = lc.random_initial_state(formation, rng=1234)
    vehicles = [0, 39, 800, 1599]
    modal = lc.initial_response(formation, t, x0, output_vehicles=vehicles, method='modal')
    sparse = lc.initial_response(formation, t, x0, output_vehicles=vehicles, method='sparse')
    assert _relative_error(modal.outputs, sparse.outputs) < RTOL


def test_step_semantics():
    formation = lc.lattice_formation((4, 3), k0=1.0, b0=0.8)
    t = np.linspace(0, 20, 201)
    sys = formation.to_ss()
    each = lc.step_response(formation, t)
    ref = ct.step_response(sys, t)
    assert each.outputs.shape == ref.outputs.shape == (9, 9, t.size)
    assert each.inputs.shape == ref.inputs.shape
    one = lc.step_response(formation, t, input=4, output=2)
    ref_one = ct.step_response(sys, t, input=4, output=2)
    assert one.outputs.shape == ref_one.outputs.shape == (t.size,)
    assert _relative_error(one.outputs, ref_one.outputs) < RTOL
    together = lc.step_response(formation, t, vehicles=[1, 4, 8])
    assert together.outputs.shape == (9, t.size)
    assert np.array_equal(together.inputs[[1, 4, 8]], np.ones((3, t.size)))
    assert _relative_error(together.outputs, each.outputs[:, [1, 4, 8]].sum(axis=1)) < RTOL
    with pytest.raises(TypeError, match='vehicles or input_indices'):
        lc.step_response(formation, t, vehicles=[1], input_indices=1)
    part = lc.lattice_formation((4, 3), k0=1.0, b0=0.8).to_ss(disturbance_vehicles=[0, 1])
    with pytest.raises(ValueError, match='vehicles must be disturbance vehicles'):
        lc.step_response(part, t, vehicles=[5])


def test_labels_pandas_and_plot():
    formation = lc.lattice_formation((3, 3), k0=0.5, b0=0.5)
    t = np.linspace(0, 10, 21)
    resp = lc.initial_response(formation, t, 'random', rng=1234, velocity_outputs=True)
    assert resp.output_labels == [f"e[{i}]" for i in range(6)] + [f"edot[{i}]"
                                                                   for i in range(6)]
    assert resp.state_labels == [f"p[{i}]" for i in range(6)] + [f"v[{i}]" for i in range(6)]
    frame = resp.to_pandas()
    assert list(frame.columns[:3]) == ['time', 'e[0]', 'e[1]']
    assert frame.shape == (21, 1 + 12 + 12)
    assert isinstance(resp.plot(), ct.ControlPlot)
    forced = lc.forced_response(formation, t, np.ones((12, 21)), spatial_dim=2)
    assert forced.input_labels[:2] == ['w[0,0]', 'w[1,0]']
    assert forced.output_labels[-1] == 'e[5,1]'
    assert 'w[5,1]' in forced.to_pandas().columns
    few = lc.forced_response(formation, t, np.ones((1, 21)), disturbance_vehicles=[2],
                             output_vehicles=[0, 1])
    assert isinstance(few.plot(), ct.ControlPlot)
    step = lc.step_response(formation, t, vehicles=[0], output_vehicles=[0, 1])
    assert isinstance(step.plot(), ct.ControlPlot)
    assert step.to_pandas().shape[0] == 21
    assert isinstance(lc.step_response(formation, t, input_indices=[0, 3]).plot(),
                      ct.ControlPlot)
    t_, y_, x_ = lc.initial_response(formation, t, 0.01, return_x=True)
    assert x_.shape == (12, 21)
    matplotlib.pyplot.close('all')


def test_random_initial_state_is_reproducible_and_in_range():
    formation = lc.lattice_formation((16, 15), k0=0.01, b0=0.05)
    a = lc.random_initial_state(formation, rng=1234)
    b = lc.random_initial_state(formation, rng=np.random.default_rng(1234))
    assert np.array_equal(a, b) and a.shape == (450,)
    assert np.abs(a).max() <= 0.01 and np.abs(a).max() > 0.009   # 450 draws fill [-0.01, 0.01]
    assert not np.array_equal(a, lc.random_initial_state(formation, rng=1235))
    t = np.linspace(0, 10, 3)
    resp = lc.initial_response(formation, t, initial_state='random', rng=1234)
    assert np.array_equal(resp.states[:, 0], a)
    assert lc.random_initial_state(formation, rng=1, spatial_dim=3).shape == (1350,)
    assert np.abs(lc.random_initial_state(formation, rng=1, amplitude=2.0)).max() > 1.0
    with pytest.raises(ValueError, match="rng is used only with initial_state='random'"):
        lc.initial_response(formation, t, 0.0, rng=1)
    with pytest.raises(ValueError, match="Unknown value 'uniform' for initial_state"):
        lc.initial_response(formation, t, 'uniform')


def test_keyword_aliases_and_errors():
    formation = lc.lattice_formation((4, 3), k0=0.5, b0=0.5)
    t = np.linspace(0, 10, 11)
    x0 = lc.random_initial_state(formation, rng=1234)
    U = np.ones((9, 11))
    base = lc.forced_response(formation, t, U, x0)
    alias = lc.forced_response(formation, T=t, U=U, X0=x0, return_x=True)
    assert np.array_equal(base.outputs, alias.outputs) and alias.return_x
    assert np.array_equal(lc.initial_response(formation, T=t, X0=x0, output=2).outputs,
                          lc.initial_response(formation, t, x0, output_indices=2).outputs)
    assert lc.initial_response(formation, T=20.0, T_num=7, X0=x0).time.size == 7
    assert np.array_equal(lc.step_response(formation, T=t, input=1).outputs,
                          lc.step_response(formation, t, input_indices=1).outputs)
    with pytest.raises(TypeError, match="got both 'timepts' and its alias 'T'"):
        lc.initial_response(formation, t, x0, T=t)
    with pytest.raises(TypeError, match="got both 'initial_state' and its alias 'X0'"):
        lc.initial_response(formation, t, x0, X0=x0)
    with pytest.raises(TypeError, match="got both 'inputs' and its alias 'U'"):
        lc.forced_response(formation, t, U, U=U)
    with pytest.raises(TypeError, match="got both 'return_states' and its alias 'return_x'"):
        lc.forced_response(formation, t, U, return_states=True, return_x=True)
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.initial_response(formation, t, x0, tfinal=3)
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.step_response(formation, t, bogus=1)
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.forced_response(formation, t, U, bogus=1)
    with pytest.raises(ValueError, match="Unknown value 'fast' for method"):
        lc.initial_response(formation, t, x0, method='fast')
    with pytest.raises(ValueError, match='equally spaced'):
        lc.initial_response(formation, [0, 1, 3], x0)
    with pytest.raises(ValueError, match='timepts is required'):
        lc.forced_response(formation, None, U)
    with pytest.raises(ValueError, match=r'inputs must have shape \(ninputs, len\(timepts\)\)'):
        lc.forced_response(formation, t, np.ones((3, 11)))
    with pytest.raises(ValueError, match=r'initial_state must have one entry per state \(18\)'):
        lc.initial_response(formation, t, np.ones(5))
    with pytest.raises(TypeError, match='output_indices or output_vehicles'):
        lc.initial_response(formation, t, x0, output=1, output_vehicles=[1])
    with pytest.raises(ValueError, match='output_vehicles must be vehicles with outputs'):
        lc.initial_response(formation.to_ss(output_vehicles=[0, 1]), t, x0,
                            output_vehicles=[4])
    with pytest.raises(ValueError, match='output_indices must index the 9'):
        lc.initial_response(formation, t, x0, output_indices=[9])
    with pytest.raises(TypeError, match='cannot be given with a StateSpace'):
        lc.initial_response(formation.to_ss(), t, x0, velocity_outputs=True)
    with pytest.raises(TypeError, match='sysdata must be a lattice_control.Formation'):
        lc.initial_response('formation', t, x0)
    lattice = lc.Lattice((4, 3))
    damped = lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0, np.linspace(1, 2, 12)
                                            .reshape(4, 3)))
    with pytest.raises(ValueError, match="'structured' needs uniform damping"):
        lc.initial_response(damped, t, 0.01, method='modal')


def test_foreign_systems_are_handed_to_python_control():
    sys = ct.rss(4, 2, 2, strictly_proper=True)
    t = np.linspace(0, 5, 51)
    x0 = np.arange(4.0)
    assert np.array_equal(lc.initial_response(sys, t, x0).outputs,
                          ct.initial_response(sys, t, x0).outputs)
    assert np.array_equal(lc.step_response(sys, t).outputs, ct.step_response(sys, t).outputs)
    U = np.ones((2, 51))
    assert np.array_equal(lc.forced_response(sys, t, U, output_indices=[1]).outputs,
                          ct.forced_response(sys, t, U).outputs[[1]])
    random = lc.initial_response(sys, t, 'random', rng=1234)
    assert np.array_equal(random.states[:, 0],
                          np.random.default_rng(1234).uniform(-0.01, 0.01, 4))
    with pytest.raises(TypeError, match='need a lattice_control Formation'):
        lc.initial_response(sys, t, x0, output_vehicles=[0])
    with pytest.raises(ValueError, match="method='modal' needs a formation"):
        lc.initial_response(sys, t, x0, method='modal')


def test_default_time_vector_is_python_controls():
    sys = lc.formation_ss((4, 3), k0=0.3, b0=0.4)
    x0 = np.full(sys.nstates, 0.01)
    assert np.array_equal(lc.initial_response(sys, X0=x0).time,
                          ct.initial_response(sys, X0=x0).time)
    assert np.array_equal(lc.step_response(sys).time, ct.step_response(sys).time)
    # Large: python-control's rule from the slowest root, log(1000)/sigma.
    big = lc.lattice_formation((41, 40), k0=0.01, b0=0.05)
    t = lc.initial_response(big, initial_state=0.01, output_vehicles=[0]).time
    lam = np.pi ** 2 * 0.01 / (4 * 40 ** 2)       # ~ the paper's least eigenvalue ...
    assert t[-1] == pytest.approx(np.log(1000) * 0.05 / lam, rel=0.05)  # ... / (lam / b0)
    assert 100 <= t.size <= 5000


def test_physical_positions():
    formation = lc.lattice_formation((3, 4), k0=0.5, b0=0.5, references='x1-')
    t = np.linspace(0, 10, 11)
    resp = lc.initial_response(formation, t, 'random', rng=1234, spatial_dim=2,
                               velocity_outputs=True)
    p = lc.physical_positions(resp, formation, spacing=[2.0, 3.0], velocity=[1.0, 0.0],
                              origin=[5.0, -1.0])
    assert p.shape == (16, 11)          # the e rows only, not edot
    coords = formation.lattice.coordinates(formation.lattice.vehicle_nodes)
    expected_x = 5.0 + 2.0 * coords[:, 0][:, None] + t
    expected_y = -1.0 + 3.0 * coords[:, 1][:, None] + 0 * t
    errors = np.asarray(resp.y)
    assert np.allclose(p[:8], expected_x + errors[:8])
    assert np.allclose(p[8:], expected_y + errors[16:24])
    platoon = np.arange(formation.N) * 7.0       # a 1-D platoon for the 2-D graph
    one = lc.initial_response(formation, t, 'random', rng=1)
    q = lc.physical_positions(one, formation, desired=platoon, velocity=2.0)
    assert np.allclose(q, platoon[:, None] + 2.0 * t + one.outputs)
    with pytest.raises(ValueError, match='no position-error outputs'):
        lc.physical_positions(lc.initial_response(formation, t, 0.01, velocity_outputs=True,
                                                  output_indices=[8]), formation)
    with pytest.raises(ValueError, match=r'desired must have shape \(N,\)'):
        lc.physical_positions(one, formation, desired=np.ones(3))


# ---------------------------------------------------------------------------------------------
# Accuracy of ill-conditioned formations, the growth-bound check, resource estimates, errors
# ---------------------------------------------------------------------------------------------
def _mpmath_foh_reference(formation, t, x0, vehicle, u, dps=50):
    """Initial, forced and step responses (positions) from a 50-digit exponential.

    With ``u=None`` only the initial response.

    ``expm([[A h, b h, 0], [0, 0, 1], [0, 0, 0]])`` holds ``exp(A h)`` and the integrals of
    the exact solution for an input linear between samples (the first-order hold): with its
    blocks ``E``, ``g1``, ``g2``, ``x_{k+1} = E x_k + (g1 - g2) u_k + g2 u_{k+1}``.
    """
    import mpmath
    A = formation.state_matrix().toarray()
    n, N = A.shape[0], formation.N
    h = t[1] - t[0]
    with mpmath.workdps(dps):
        M = mpmath.zeros(n + 2, n + 2)
        for i, j in zip(*np.nonzero(A)):
            M[i, j] = mpmath.mpf(A[i, j]) * mpmath.mpf(h)
        M[N + vehicle, n] = mpmath.mpf(h)
        M[n, n + 1] = 1
        expM = mpmath.expm(M)
        E = expM[:n, :n]
        g1, g2 = expM[:n, n], expM[:n, n + 1]
        results = []
        cases = ((x0, None),) if u is None else ((x0, None), (x0, u),
                                                 (np.zeros(n), np.ones(t.size)))
        for x, inputs in cases:
            state = mpmath.matrix([mpmath.mpf(v) for v in x])
            columns = [state]
            for k in range(t.size - 1):
                state = E * state
                if inputs is not None:
                    state += (g1 - g2) * mpmath.mpf(inputs[k]) + g2 * mpmath.mpf(inputs[k + 1])
                columns.append(state)
            results.append(np.array([[float(c[i]) for c in columns] for i in range(N)]))
    return results


def _relative_error_per_time(got, reference):
    scale = np.abs(reference).max(axis=0)
    return (np.abs(np.asarray(got) - reference).max(axis=0) / np.where(scale, scale, 1)).max()


def test_strongly_mistuned_platoon_auto_matches_extended_precision():
    # Margin 0.1, eigenvector scaling cond(S) = (1999 / 0.001)^(25/2) ~ 1e41: the response
    # grows transiently to 4e25 before it decays.  python-control's dense stepping returned
    # 3e286 at t = 2000 for this formation; the reference is a 50-digit exponential.
    f = lc.lattice_formation(26, k0=6.3, b0=0.2, eps=0.999 * 6.3)
    x0 = lc.random_initial_state(f, rng=1)
    t = np.linspace(0, 2000, 101)
    u = 0.01 * np.sin(0.3 * t)
    initial, forced, step = _mpmath_foh_reference(f, t, x0, 12, u)
    assert abs(initial[:, -1]).max() < 1e-40 and abs(initial).max() > 1e20
    model = timeresp._model(f)
    assert timeresp._solver(model, 'auto').name == 'sparse'
    got = lc.initial_response(f, t, x0)
    assert _relative_error_per_time(got.outputs, initial) < RTOL
    got = lc.forced_response(f, t, u[None, :], x0, disturbance_vehicles=[12])
    assert _relative_error_per_time(got.outputs, forced) < RTOL
    got = lc.step_response(f, t, input_indices=12)
    assert _relative_error_per_time(np.reshape(got.outputs, (f.N, t.size)), step) < RTOL
    # The dense path violates the bound the exact response obeys, and says so.
    with pytest.raises(lc.ResponseBoundError, match=r"method='dense'.*use method='sparse'"):
        lc.initial_response(f, t, x0, method='dense')


def test_mistuned_platoon_099_auto_choice_is_accurate():
    # eps = 0.99 k0: python-control's dense stepping gave 1e231 at t = 2000.
    f = lc.lattice_formation(26, k0=6.3, b0=0.2, eps=0.99 * 6.3)
    x0 = lc.random_initial_state(f, rng=1)
    t = np.linspace(0, 2000, 101)
    initial = _mpmath_foh_reference(f, t, x0, 0, None)[0]
    assert _relative_error_per_time(lc.initial_response(f, t, x0).outputs, initial) < RTOL


def test_auto_choice_without_a_symmetrizing_scaling():
    # Direction-dependent gains on every edge: no diagonal scaling symmetrizes L, and the
    # eigenvector matrix's condition number decides (5 here, 1e10 with backward gains 1e-3
    # along a 12-vehicle axis).
    rng = np.random.default_rng(1234)

    def chosen(shape, backward_scale):
        lattice = lc.Lattice(shape)
        gains = lc.Gains(lattice, [rng.uniform(0.5, 1.5, shape) for _ in shape],
                         [rng.uniform(0.5, 1.5, shape) * (backward_scale if d == 0 else 1)
                          for d in range(len(shape))], 0.5)
        formation = lc.Formation(lattice, gains)
        assert timeresp._GrowthBound.of(formation) is None
        return timeresp._solver(timeresp._model(formation), 'auto').name
    assert chosen((4, 3), 1.0) == 'dense'
    assert chosen((12, 3), 1e-3) == 'sparse'


def test_kreiss_bound_of_a_formation_without_a_symmetrizing_scaling():
    # Direction-dependent gains that make a grounded formation unstable (margin -0.0295,
    # from dense eigenvalues below): the responses grow, within the Kreiss-type bound, and
    # python-control, 'sparse' and 'auto' pass the check.
    rng = np.random.default_rng(0)
    lattice = lc.Lattice((4, 5))
    f = lc.Formation(lattice, lc.Gains(lattice, [rng.uniform(.5, 2, (4, 5)) for _ in range(2)],
                                       [rng.uniform(.5, 2, (4, 5)) for _ in range(2)], 0.01))
    alpha = np.linalg.eigvals(f.state_matrix().toarray()).real.max()
    assert alpha == pytest.approx(0.0295, abs=1e-4)
    bound = timeresp._EigenBound(f)
    t = np.linspace(0, 200, 201)
    x0 = lc.random_initial_state(f, rng=1)
    u = np.sin(t)
    ref = ct.forced_response(f.to_ss(disturbance_vehicles=[2]), t, u, x0, return_states=True)
    norms = np.linalg.norm(ref.states, axis=0)
    assert norms[-1] > 100 * norms[0]                          # it grows
    log_bound = bound.log_bound(t, x0, u[None, :], np.array([2]))
    assert np.all(np.log(norms) <= log_bound - timeresp._EigenBound.slack + 1e-12)
    for method in ('sparse', 'auto', 'dense'):
        got = lc.forced_response(f, t, u[None, :], x0, disturbance_vehicles=[2], method=method)
        assert _relative_error(got.outputs, ref.outputs) < RTOL, method


def test_growth_bound_holds_for_python_control_and_catches_blowups():
    # The bound is rigorous: python-control's accurate responses of well-conditioned
    # formations (symmetric, mistuned, non-uniform damping, node references) satisfy it.
    lattice = lc.Lattice((5, 4))
    cases = [lc.lattice_formation((5, 4), k0=0.5, b0=0.3, eps=0.2),
             lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0, np.linspace(0.1, 2, 20)
                                            .reshape(5, 4))),
             lc.Formation(lc.Lattice((5, 4), references=[0, 7]),
                          lc.symmetric_gains(lc.Lattice((5, 4), references=[0, 7]), 1.0, 0.5))]
    t = np.linspace(0, 300, 301)
    rng = np.random.default_rng(1234)
    for f in cases:
        bound = timeresp._GrowthBound.of(f)
        assert bound is not None
        sys = f.to_ss(disturbance_vehicles=[3])
        x0 = lc.random_initial_state(f, rng=rng)
        u = rng.standard_normal(t.size)
        ref = ct.forced_response(sys, t, u, x0, return_states=True)
        log_bound = bound.log_bound(t, x0, u[None, :], np.array([3]))
        assert np.all(np.log(np.linalg.norm(ref.states, axis=0)) <= log_bound + 1e-12)
    # The uniform-damping bound decays at the stability margin: a response that stopped
    # decaying (a corrupted late sample) is caught.
    f = cases[0]
    solver = timeresp._solver(timeresp._model(f), 'modal')
    x0 = lc.random_initial_state(f, rng=1)
    Yp, Yv, _ = solver.solve(t, x0, None, np.arange(f.N), np.arange(f.N), np.array([], int),
                             False)
    timeresp._check_response(solver, t, x0, None, np.arange(f.N), (Yp, Yv), None)
    margin = -np.linalg.eigvals(f.state_matrix().toarray()).real.max()
    Yp[:, -1] = Yp[:, 0] * np.exp(-0.5 * margin * t[-1])     # decays at half the margin
    with pytest.raises(lc.ResponseBoundError, match=r"method='structured'.*at t=300"):
        timeresp._check_response(solver, t, x0, None, np.arange(f.N), (Yp, Yv), None)
    Yp[:, 5] = np.nan
    with pytest.raises(lc.ResponseBoundError, match='non-finite values at t=5'):
        timeresp._check_response(solver, t, x0, None, np.arange(f.N), (Yp, Yv), None)


def test_requests_needing_too_much_memory_are_refused_before_any_work():
    import tracemalloc
    f = lc.lattice_formation((101, 100), k0=0.01, b0=0.05)    # N = 10^4
    tracemalloc.start()
    try:
        # 10^4 outputs x 10^7 times: 800 GB.
        with pytest.raises(lc.ResponseTooLargeError,
                           match=r'needs about .* GiB .*745 GiB for the result.*'
                                 r'output_vehicles=.*fewer times'):
            lc.initial_response(f, 1e4, 0.01, timepts_num=10 ** 7)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 * 2 ** 20            # no array of the request was allocated
    t = np.linspace(0, 1, 10 ** 7)
    with pytest.raises(lc.ResponseTooLargeError, match='MAX_MEMORY_FRACTION'):
        lc.forced_response(f, t, 1.0, method='sparse')
    with pytest.raises(lc.ResponseTooLargeError, match='MAX_MEMORY_FRACTION'):
        lc.step_response(f, t, vehicles=[0])


def test_memory_estimate_bounds_the_peak(monkeypatch):
    # The estimate is an upper bound of what the simulation allocates, and the modal outputs
    # of every vehicle need no per-vehicle basis rows (formerly N x n_D values).
    import tracemalloc
    f = lc.lattice_formation((51, 50), k0=0.01, b0=0.05)
    t = np.linspace(0, 500, 501)
    x0 = lc.random_initial_state(f, rng=1234)
    model = timeresp._model(f)
    rows = np.arange(f.N)
    for method in ('modal', 'sparse'):
        estimates = []
        original = timeresp._check_request

        def spy(*args, **kwargs):
            estimates.append(original(*args, **kwargs))
            return estimates[-1]

        monkeypatch.setattr(timeresp, '_check_request', spy)
        tracemalloc.start()
        try:
            lc.initial_response(f, t, x0, method=method)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
            monkeypatch.setattr(timeresp, '_check_request', original)
        # Outputs and states (N + 2 N rows) are returned.
        result = 8 * 3 * f.N * t.size
        assert peak <= estimates[-1], method
        assert peak < 3 * result + 2 ** 27, method
    modal = timeresp._ModalSolver(f)
    gather = timeresp._Gather(modal.right, modal._coords(rows), modal.shape)
    assert gather.dense and gather.heads is None
    # A small limit refuses a request that would otherwise run.
    # (The full request's estimate is about 150 MB, one output's about 60 MB.)
    monkeypatch.setattr(timeresp, '_available_memory',
                        lambda: 100 * 2 ** 20 / timeresp.MAX_MEMORY_FRACTION)
    with pytest.raises(lc.ResponseTooLargeError, match=r'times fit at these outputs'):
        lc.initial_response(f, t, x0)
    assert lc.initial_response(f, t, x0, output_vehicles=[0]).outputs.shape == (1, 501)
    del model


def test_long_runs_warn_before_work():
    # Step 2e4 s of a formation whose ||A||_1 ~ 1: about 2500 Taylor substeps of degree 55
    # per step, 5000 steps.
    f = lc.lattice_formation((101, 100), k0=0.01, b0=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter('error', lc.LongRunWarning)
        with pytest.raises(lc.LongRunWarning, match=r"method='sparse'.*LONG_RUN_SECONDS"):
            lc.initial_response(f, np.linspace(0, 1e8, 5000), 0.01, output_vehicles=[0],
                                method='sparse')
        # The default grid of a million vehicles: 5000 times over log(1000) / sigma.
        big = lc.lattice_formation((1001, 1000), k0=0.01, b0=0.05)
        with pytest.raises(lc.LongRunWarning, match=r'5000 times, N=1000000'):
            lc.initial_response(big, initial_state=0.01, output_vehicles=[0],
                                method='sparse')
        # An ordinary request does not warn.
        lc.initial_response(f, np.linspace(0, 100, 101), 0.01, output_vehicles=[0],
                            method='sparse')


def test_argument_errors_name_the_argument():
    f = lc.lattice_formation((4, 3), k0=0.5, b0=0.5)
    t = np.linspace(0, 10, 11)
    with pytest.raises(ValueError, match=r'timepts_num must be an integer >= 1 .*got '
                                         r'timepts_num=0'):
        lc.initial_response(f, 10.0, 0.01, timepts_num=0)
    with pytest.raises(ValueError, match=r'timepts_num=-3'):
        lc.step_response(f, 10.0, timepts_num=-3)
    with pytest.raises(TypeError, match=r"timepts_num must be an integer >= 1 .*got "
                                        r"timepts_num='5'"):
        lc.initial_response(f, 10.0, 0.01, timepts_num='5')
    assert lc.initial_response(f, 10.0, 0.01, timepts_num=5.0).time.size == 5
    for bad in (np.nan, np.inf, 0.0, -5.0):
        with pytest.raises(ValueError, match=r'timepts must be an array of times or a final '
                                             rf'time that is finite and > 0, got timepts={bad}'):
            lc.initial_response(f, bad, 0.01)
    with pytest.raises(ValueError, match=r'timepts must be finite times, got timepts\[2\]=nan'):
        lc.initial_response(f, [0, 1, np.nan], 0.01)
    lattice = lc.Lattice((4, 3))
    general = lc.Formation(lattice, lc.Gains(lattice, [np.linspace(1, 2, 12).reshape(4, 3)] * 2,
                                             1.0, 0.5))
    assert not general.is_separable
    with pytest.raises(lc.MethodNotApplicableError,
                       match=r"method='structured' needs a separable formation.*method='sparse'"):
        lc.initial_response(general, t, 0.01, method='modal')
    assert issubclass(lc.MethodNotApplicableError, ValueError)


def test_velocity_outputs_must_be_a_flag():
    formation = lc.lattice_formation((3, 2), k0=0.01, b0=0.05)
    T = np.linspace(0, 10, 5)
    with pytest.raises(TypeError, match="velocity_outputs must be True or False"):
        lc.initial_response(formation, T, 'random', velocity_outputs='no', rng=1)
    with_velocity = lc.initial_response(formation, T, 'random', velocity_outputs=True, rng=1)
    assert with_velocity.noutputs == 2 * formation.N


# -- progress and run-time estimates --------------------------------------------------------
def test_progress_callable_counts_every_time():
    f = lc.lattice_formation((5, 4), k0=1.0, b0=0.5)
    t = np.linspace(0, 10, 41)
    for method in ('modal', 'sparse', 'dense'):
        calls = []
        lc.initial_response(f, t, 'random', rng=1, method=method, spatial_dim=2,
                            progress=lambda done, total: calls.append((done, total)))
        done = [d for d, _ in calls]
        # Two spatial coordinates of 41 times each, reported in increasing counts.
        assert {total for _, total in calls} == {2 * t.size}, method
        assert done == sorted(done) and done[-1] == 2 * t.size, method
    calls = []
    lc.step_response(f, t, input_indices=[0, 3], method='sparse',
                     progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (2 * t.size, 2 * t.size)      # one bar over both traces
    calls = []
    lc.forced_response(f, t, np.ones((1, t.size)), disturbance_vehicles=[0], method='modal',
                       progress=lambda done, total: calls.append((done, total)))
    assert calls[-1] == (t.size, t.size)


def test_progress_argument_is_checked():
    f = lc.lattice_formation((3, 2), k0=1.0, b0=0.5)
    with pytest.raises(TypeError, match=r"progress must be None, True, False or a callable"):
        lc.initial_response(f, np.linspace(0, 1, 3), 0.1, progress='yes')


def test_quiet_when_nobody_watches(capfd):
    f = lc.lattice_formation((3, 2), k0=1.0, b0=0.5)
    lc.initial_response(f, np.linspace(0, 1, 3), 0.1, method='sparse')
    lc.initial_response(f, np.linspace(0, 1, 3), 0.1, method='sparse', progress=False)
    assert capfd.readouterr().err == ''


def _never(*args, **kwargs):
    raise AssertionError("the simulation ran")


def test_default_grid_of_a_million_vehicles_warns_before_work(monkeypatch):
    # python-control's default rule: 5000 times over log(1000) / sigma ~ 1.4e7 s; the modal
    # steps alone move ~100 bytes per mode and time, 5e9 mode-times: tens of seconds at least.
    monkeypatch.setattr(timeresp, '_simulate', _never)
    big = lc.lattice_formation((1001, 1000), k0=0.01, b0=0.05)
    with warnings.catch_warnings():
        warnings.simplefilter('error', lc.LongRunWarning)
        with pytest.raises(lc.LongRunWarning,
                           match=r"5000 times, N=1000000 vehicles, method='structured' on the "
                                 r"default time grid.*DEFAULT_GRID_SECONDS.*choose timepts "
                                 r"or timepts_num"):
            lc.initial_response(big, initial_state='random', rng=0, output_vehicles=[0, 1])
        # All outputs would not fit in memory: refused before any work as well.
        with pytest.raises(lc.ResponseTooLargeError, match=r'1000000 outputs x 5000 times'):
            lc.initial_response(big, initial_state='random', rng=0)


def test_a_chosen_grid_of_the_same_size_only_warns_past_long_run_seconds(monkeypatch):
    # The user chose these times: DEFAULT_GRID_SECONDS does not apply, LONG_RUN_SECONDS does.
    monkeypatch.setattr(timeresp, '_simulate', _never)
    big = lc.lattice_formation((1001, 1000), k0=0.01, b0=0.05)
    model = timeresp._model(big, None, None, None)
    solver = timeresp._solver(model, 'modal')
    seconds = timeresp._estimated_seconds(model, 5000, 2, solver, 1.0)
    assert timeresp.DEFAULT_GRID_SECONDS < seconds < timeresp.LONG_RUN_SECONDS
    with warnings.catch_warnings():
        warnings.simplefilter('error', lc.LongRunWarning)
        with pytest.raises(AssertionError, match='the simulation ran'):
            lc.initial_response(big, np.linspace(0, 1e5, 5000), 0.01, output_vehicles=[0, 1])
