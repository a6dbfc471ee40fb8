"""Random bad input thrown at every builder: it works correctly or raises a clear error.

Each builder argument is drawn either from a pool of valid values (Python and numpy
numbers, integral floats, arrays) or from a pool of invalid ones (booleans, NaN, inf,
negative, zero, huge and tiny numbers, strings, None, wrong shapes, complex, objects).  A call
that succeeds must give what the arguments mean; a call that fails must raise ValueError or
TypeError with a message naming one of the invalid arguments, never any other exception.
With only valid arguments every call must succeed.
"""

import re
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import lattice_control as lc
from conftest import brute_force_laplacian

nx = pytest.importorskip('networkx')

LOW, HIGH = lc.GAIN_RANGE

# Values that are wrong wherever a gain or a damping is expected.
BAD_GAINS = [True, False, np.bool_(True), np.nan, np.inf, -np.inf, -1.0, 0.0, 0, 1e200,
             1e151, 1e-300, 5e-324, 1e-151, np.float64(-2.0), 'a', '1', None, 1j,
             [1.0, 2.0, 3.0, 4.0, 5.0], np.ones((2, 7)), np.array([[np.nan]]), object(),
             np.ones(3, dtype=bool)]
GOOD_GAINS = [1.0, 2, np.float64(1.5), np.float32(0.5), np.int64(3), LOW, HIGH]
# k0 >= 1 and eps <= 0.5: valid values never combine into eps >= k0.
GOOD_K0 = [1.0, 2, np.float64(1.5), np.int64(3), np.float32(4.0)]
GOOD_EPS = [0, 0.0, 0.25, np.float32(0.5), np.float64(0.125)]
BAD_EPS = [True, False, np.nan, np.inf, -0.1, 1e200, 'a', None, 1j, [0.1], object()]
GOOD_AXIS = [0, np.int64(0), 0.0, np.float64(0.0)]
BAD_AXIS = [True, 0.5, -1, 7, 'x1', None, np.nan, [0]]

# Shapes with n_1 >= 2, so that the good references below always leave a vehicle.
GOOD_SHAPES = [3, (2, 3), np.int64(4), 4.0, (np.float64(3.0), 2), np.array([2, 2]),
               (3, 1, 2), (np.int32(2), 2.0, 3)]
BAD_SHAPES = [(True, 3), (np.bool_(True), 2), True, (0, 3), (-1,), 4.5, (4.5,), 'ab', None,
              (), np.nan, (np.inf,), [[3]], object(), (3, '2'), 1j]
GOOD_REFERENCES = ['x1+', None, [], [0], 1, np.int64(0), 1.0, np.array([0, 1]), ('x1-',)]
BAD_REFERENCES = [True, 3.5, object(), [True], [1.5], [[0]], [None], 'x9+', 'X1+', 'x01+', -1,
                  10**6, ['x1+', 2], np.nan, 'all', [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]]

# Substrings by which a message names each argument.
TOKENS = {'shape': 'shape', 'references': 'reference', 'lattice': 'lattice', 'graph': 'graph',
          'forward': 'forward', 'backward': 'backward', 'damping': 'damping', 'k0': 'k0',
          'b0': 'b0', 'eps': 'eps', 'axis': 'axis', 'edge_gains': 'edge_gains',
          'velocity_outputs': 'velocity_outputs', 'spatial_dim': 'spatial_dim',
          'disturbance_vehicles': 'disturbance_vehicles', 'output_vehicles': 'output_vehicles',
          'max_states': 'max_states', 'name': 'name'}


def argument(good, bad):
    """Strategy for (value, is_bad): an invalid value one time in four, else a valid one.

    One in four keeps calls with one bad argument among several valid ones frequent.
    """
    return st.integers(0, 3).flatmap(
        lambda pick: st.sampled_from(bad).map(lambda v: (v, True)) if pick == 0
        else st.sampled_from(good).map(lambda v: (v, False)))


def call(function, arguments, **fixed):
    """Call `function` with the drawn arguments; return the result or None after a good error.

    A failure must be a ValueError or TypeError naming an argument drawn from a bad pool.
    """
    values = {key: value for key, (value, _) in arguments.items()}
    bad = [key for key, (_, is_bad) in arguments.items() if is_bad]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            return function(**fixed, **values)
    except (ValueError, TypeError) as error:
        message = str(error)
        assert bad, f"valid arguments {values!r} raised {error!r}"
        assert any(TOKENS[key] in message for key in bad), \
            f"{type(error).__name__}({message!r}) names none of the bad arguments {bad}"
        return None


def integral(value):
    return int(np.asarray(value, dtype=float).item())


def expected_shape(shape):
    if np.ndim(shape) == 0:
        return (integral(shape),)
    return tuple(integral(entry) for entry in shape)


def check_gains(gains):
    """Every stored gain that names an edge, and every damping, is a float in GAIN_RANGE."""
    lattice = gains.lattice
    for d, n in enumerate(lattice.shape):
        for array, used in ((gains.full('forward', d), slice(None, -1)),
                            (gains.full('backward', d), slice(1, None))):
            assert array.dtype == np.float64
            index = [slice(None)] * lattice.ndim
            index[d] = used
            values = array[tuple(index)]
            # An edge gain of exactly 0 is a one-directional edge (tests/test_directed.py).
            assert np.all((values == 0) | ((values >= LOW) & (values <= HIGH)))
    damping = gains.full('damping')
    assert damping.dtype == np.float64 and np.all((damping >= LOW) & (damping <= HIGH))


@settings(max_examples=300)
@given(argument(GOOD_SHAPES, BAD_SHAPES), argument(GOOD_REFERENCES, BAD_REFERENCES))
def test_lattice(shape, references):
    lattice = call(lc.Lattice, {'shape': shape, 'references': references})
    if lattice is None:
        return
    assert lattice.shape == expected_shape(shape[0])
    assert all(type(n) is int for n in lattice.shape)
    refs = references[0]
    if refs is None or (not isinstance(refs, str) and np.size(refs) == 0):
        assert lattice.N == lattice.num_nodes
    elif np.ndim(refs) == 0 and not isinstance(refs, str):
        assert lattice.reference_nodes.tolist() == [integral(refs)]


def lattices():
    return st.sampled_from([lc.Lattice(3), lc.Lattice((2, 3), references='x2+'),
                            lc.Lattice((3, 1, 2), references='x1-'),
                            lc.Lattice((1, 4), references=[0]), lc.Lattice((4, 3))])


def gain_arrays(lattice):
    """Valid array gains, and invalid arrays with one bad entry on an edge."""
    rng = np.random.default_rng(1234)
    good = rng.uniform(0.5, 2.0, lattice.shape)
    bad = []
    for value in (np.nan, -1.0, 0.0, 1e-300, 1e200, np.inf):
        array = good.copy()
        array.reshape(-1)[lattice.num_nodes // 2] = value
        bad.append(array)
    return [good, good.tolist(), good.astype(np.float32)], bad


@settings(max_examples=300)
@given(lattices(), st.data())
def test_gains(lattice, data):
    good_arrays, bad_arrays = gain_arrays(lattice)
    # Bad arrays hold their bad entry in the middle, where an edge exists along axis 0 for
    # every lattice drawn, so they are bad as forward, backward (any axis) or damping only
    # when that entry names an edge; use them only where it does.
    middle = np.unravel_index(lattice.num_nodes // 2, lattice.shape)
    forward_names_edge = lattice.shape[0] > 1 and middle[0] < lattice.shape[0] - 1
    backward_names_edge = lattice.shape[0] > 1 and middle[0] > 0
    pools = {}
    for name, used in (('forward', forward_names_edge), ('backward', backward_names_edge),
                       ('damping', True)):
        bad = BAD_GAINS + (bad_arrays if used else [])
        if name == 'damping':
            pools[name] = data.draw(argument(GOOD_GAINS + good_arrays, bad))
        else:
            # Per axis as a list whose axis-0 entry is drawn, or one value for every axis.
            value, is_bad = data.draw(argument(GOOD_GAINS + good_arrays, bad))
            if data.draw(st.booleans()):
                value = [value] + [1.0] * (lattice.ndim - 1)
            elif isinstance(value, list):
                # An unwrapped list is read per axis (the documented meaning of a list).
                is_bad = is_bad or len(value) != lattice.ndim
            pools[name] = (value, is_bad)
    gains = call(lc.Gains, {'lattice': (lattice, False), **pools})
    if gains is not None:
        check_gains(gains)
        lc.Formation(lattice, gains)


@settings(max_examples=300)
@given(lattices(), argument(GOOD_K0, BAD_GAINS), argument(GOOD_GAINS, BAD_GAINS),
       argument(GOOD_EPS, BAD_EPS), argument(GOOD_AXIS, BAD_AXIS),
       st.sampled_from(['symmetric', 'mistuned', 'dirichlet']))
def test_gain_factories(lattice, k0, b0, eps, axis, kind):
    if kind == 'symmetric':
        gains = call(lc.symmetric_gains, {'k0': k0, 'b0': b0}, graph=lattice)
    elif kind == 'mistuned':
        gains = call(lc.mistuned_gains, {'k0': k0, 'b0': b0, 'eps': eps, 'axis': axis},
                     lattice=lattice)
    else:
        gains = call(lc.dirichlet_mistuned_gains, {'k0': k0, 'b0': b0, 'eps': eps},
                     lattice=lattice)
    if gains is None:
        return
    check_gains(gains)
    assert gains.parameters['k0'] == float(k0[0]) and gains.parameters['b0'] == float(b0[0])
    if kind == 'mistuned':
        a = integral(axis[0])
        assert np.all(gains.full('forward', a) == float(k0[0]) + float(eps[0]))
        assert np.all(gains.full('backward', a) == float(k0[0]) - float(eps[0]))


@settings(max_examples=300)
@given(argument(GOOD_SHAPES, BAD_SHAPES), argument(GOOD_K0, BAD_GAINS),
       argument(GOOD_GAINS, BAD_GAINS), argument(GOOD_EPS, BAD_EPS),
       argument(GOOD_REFERENCES, BAD_REFERENCES), argument(GOOD_AXIS, BAD_AXIS))
def test_lattice_formation(shape, k0, b0, eps, references, axis):
    f = call(lc.lattice_formation, {'shape': shape, 'k0': k0, 'b0': b0, 'eps': eps,
                                    'references': references, 'axis': axis})
    if f is None:
        return
    lat = f.lattice
    k, e = float(k0[0]), float(eps[0])
    forward = [np.full(lat.shape, k) for _ in lat.shape]
    backward = [np.full(lat.shape, k) for _ in lat.shape]
    forward[0], backward[0] = np.full(lat.shape, k + e), np.full(lat.shape, k - e)
    L = brute_force_laplacian(lat.shape, lat.reference_mask, forward, backward)
    assert np.allclose(f.laplacian.toarray(), L, rtol=1e-15, atol=0)
    assert np.all(f.damping == float(b0[0]))


VEHICLES_GOOD = [None, [0], 0, np.array([1, 0]), [0.0], np.int64(1)]
VEHICLES_BAD = [[True], [0.5], 'a', [[0]], [99], [-1], [0, 0], np.nan, True, object()]


@settings(max_examples=300)
@given(argument([True, False, np.bool_(False)], ['no', 'yes', 1, 0, None, 1.0]),
       argument([1, 2, np.int64(2), 2.0], [0, -1, True, 2.5, '2', None, np.inf]),
       argument(VEHICLES_GOOD, VEHICLES_BAD), argument(VEHICLES_GOOD, VEHICLES_BAD),
       argument([lc.DENSE_MAX_STATES, 1000, np.int64(1000), 100.0], [True, -1, 'a', 2.5, 1]),
       argument([None, 'sys'], [3, b'x', ['a']]))
def test_formation_ss(velocity, spatial_dim, disturbances, outputs, max_states, name):
    sys = call(lc.formation_ss, {'velocity_outputs': velocity, 'spatial_dim': spatial_dim,
                                 'disturbance_vehicles': disturbances,
                                 'output_vehicles': outputs, 'max_states': max_states,
                                 'name': name}, shape=(3, 2), k0=1.0, b0=0.5)
    if sys is None:
        return
    N, Ds = 4, integral(spatial_dim[0])

    def count(vehicles):
        return N if vehicles is None else np.size(vehicles)

    assert sys.nstates == 2 * N * Ds
    assert sys.ninputs == count(disturbances[0]) * Ds
    assert sys.noutputs == count(outputs[0]) * Ds * (2 if velocity[0] else 1)


GRAPH = nx.path_graph(4)
EDGE_GAINS_GOOD = [1.0, np.float64(2.0), 3, {(0, 1): 1.0, (1, 2): 2, (2, 3): np.float32(0.5)}]
EDGE_GAINS_BAD = BAD_GAINS[:14] + ['a', None, {(0, 1): True, (1, 2): 1.0, (2, 3): 1.0},
                                   {(0, 1): np.nan, (1, 2): 1.0, (2, 3): 1.0},
                                   {(0, 1): 1.0}, {(0, 3): 1.0}, {0: 1.0}, [1.0, 2.0]]
DAMPING_GOOD = [1.0, np.int64(2), [1.0, 2.0, 0.5, 1.0], {0: 1.0, 1: 1.0, 2: 1.0, 3: 1.0}]
DAMPING_BAD = BAD_GAINS[:14] + ['a', None, [1.0, 2.0], {9: 1.0}, {0: 'a'}, {0: True},
                                [True, 1.0, 1.0, 1.0]]


@settings(max_examples=300)
@given(argument([[3], 3, np.int64(0), None, [], (0, 3)],
                [True, [True], [7], [[0]], object(), [0, 1, 2, 3]]),
       argument(EDGE_GAINS_GOOD, EDGE_GAINS_BAD), argument(DAMPING_GOOD, DAMPING_BAD))
def test_information_graph_and_graph_gains(references, edge_gains, damping):
    graph = call(lc.InformationGraph, {'references': references}, graph=GRAPH)
    if graph is None:
        return
    gains = call(lc.GraphGains, {'edge_gains': edge_gains, 'damping': damping}, graph=graph)
    if gains is None:
        return
    assert np.all((gains.values >= LOW) & (gains.values <= HIGH))
    vehicle_damping = gains.damping[graph.vehicle_nodes]
    assert np.all((vehicle_damping >= LOW) & (vehicle_damping <= HIGH))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        lc.Formation(graph, gains)


@settings(max_examples=200)
@given(st.sampled_from([lambda x1, x2: 1 + x1, lambda x1, x2: x1, lambda x1, x2: x1 > 0.5,
                        lambda x1, x2: 'a', lambda x1: x1, lambda x1, x2: np.nan + x1,
                        lambda x1, x2: 1e200 * (1 + x2), lambda x1, x2: np.ones((7, 7)),
                        2.0, True, None]),
       st.sampled_from(['forward', 'backward', 'damping']))
def test_profile_gains(profile, which):
    lattice = lc.Lattice((4, 3))
    arguments = {'forward': 1.0, 'backward': 1.0, 'damping': 1.0}
    arguments[which] = profile
    try:
        gains = lc.profile_gains(lattice, **arguments)
    except (ValueError, TypeError) as error:
        assert which in str(error)
        return
    check_gains(gains)


@pytest.mark.parametrize('k0', [LOW, HIGH])
@pytest.mark.parametrize('b0', [LOW, HIGH])
def test_exact_analyses_stay_accurate_at_the_limits_of_the_gain_range(k0, b0):
    # The structured analyses square and multiply gains; at the corners of GAIN_RANGE they
    # must neither overflow nor underflow.  References: the 1-D spectrum in closed form
    # (Yueh's tridiagonal formula: 4 k0 sin^2((2j - 1) pi / (2 (2 n1 - 1))), j = 1..n1-1) and
    # the modal roots of s^2 + b0 s + mu, in mpmath at 60 digits.
    mp = pytest.importorskip('mpmath')
    n1 = 7
    with mp.workdps(60):
        k, b = mp.mpf(k0), mp.mpf(b0)
        mus = [4 * k * mp.sin((2 * j - 1) * mp.pi / (2 * (2 * n1 - 1))) ** 2
               for j in range(1, n1)]

        def decay(mu):
            if b * b < 4 * mu:
                return b / 2
            return 2 * mu / (b + mp.sqrt(b * b - 4 * mu))

        def peak(mu):
            return 1 / mu if mu <= b * b / 2 else 1 / (b * mp.sqrt(mu - b * b / 4))

        margin = float(min(decay(mu) for mu in mus))
        hinf = float(max(peak(mu) for mu in mus))
        # Theorem 2 gains k0 +- eps with the larger (smaller) one at the range limit: L is
        # similar to the symmetric tridiagonal matrix with off-diagonal
        # -sqrt((k0 + eps)(k0 - eps)); its eigenvalues by mpmath.
        km = k0 / 1.25 if k0 == HIGH else k0 / 0.75
        k, eps = mp.mpf(km), mp.mpf(0.25) * mp.mpf(km)
        T = mp.matrix(n1 - 1, n1 - 1)
        for i in range(n1 - 1):
            T[i, i] = k + eps if i == 0 else 2 * k
            if i + 1 < n1 - 1:
                T[i, i + 1] = T[i + 1, i] = -mp.sqrt((k + eps) * (k - eps))
        mistuned = float(min(decay(mp.re(mu)) for mu in mp.eigsy(T)[0]))
    symmetric = lc.lattice_formation(n1, k0=k0, b0=b0)
    assert lc.stability_margin(symmetric).margin == pytest.approx(margin, rel=1e-12)
    assert lc.hinfnorm(symmetric).gain == pytest.approx(hinf, rel=1e-12)
    f = lc.lattice_formation(n1, k0=km, b0=b0, eps=0.25 * km)
    assert max(f.gains.forward[0].item(), f.gains.backward[0].item()) <= HIGH
    assert min(f.gains.forward[0].item(), f.gains.backward[0].item()) >= LOW
    assert lc.stability_margin(f).margin == pytest.approx(mistuned, rel=1e-12)


# -- one method vocabulary, unknown keywords and tol, across every analysis ------------------
def _small_separable_cases(count=6):
    """Seeded random separable formations with uniform damping (structured methods apply)."""
    rng = np.random.default_rng(1234)
    cases = []
    for _ in range(count):
        shape = tuple(int(n) for n in rng.integers(3, 6, size=int(rng.integers(1, 3))))
        k0, b0 = float(rng.uniform(0.5, 2)), float(rng.uniform(0.2, 1.5))
        eps = float(rng.uniform(0, 0.4 * k0)) if rng.random() < 0.5 else 0.0
        cases.append((shape, k0, b0, eps))
    return cases


@pytest.mark.parametrize('shape, k0, b0, eps', _small_separable_cases())
def test_former_method_names_give_the_structured_values(shape, k0, b0, eps):
    formation = lc.lattice_formation(shape, k0=k0, b0=b0, eps=eps)
    dense = np.linalg.eigvals(formation.state_matrix().toarray())
    structured = lc.stability_margin(formation, method='structured')
    # Independent reference: dense eig of A (rounding eps ||A||, ||A|| <= 12 here).
    assert structured.margin == pytest.approx(-dense.real.max(), rel=1e-9, abs=1e-14)
    for alias in ('exact', 'modal', 'closed_form'):
        for result in (lc.stability_margin(formation, alias),
                       lc.stability_margin(formation, method=alias)):
            assert result.method == 'structured'
            assert float(result) == float(structured) and result.eigenvalue == \
                structured.eigenvalue
        np.testing.assert_array_equal(
            lc.least_stable_eigenvalues(formation, 2, alias),
            lc.least_stable_eigenvalues(formation, 2, 'structured'))
        assert lc.h2norm(formation, alias) == lc.h2norm(formation, 'structured')
        assert lc.h2norm(formation, alias).method == 'structured'
        hinf, reference = lc.hinfnorm(formation, alias), lc.hinfnorm(formation, 'structured')
        assert tuple(hinf) == tuple(reference) and hinf.method == 'structured'
    t = np.linspace(0, 4, 9)
    x0 = lc.random_initial_state(formation, rng=1)
    response = lc.initial_response(formation, t, x0, method='structured')
    np.testing.assert_array_equal(lc.initial_response(formation, t, x0, method='modal').outputs,
                                  response.outputs)
    np.testing.assert_allclose(response.outputs,
                               lc.initial_response(formation, t, x0, method='dense').outputs,
                               rtol=0, atol=1e-12)
    # The PDE's closed form needs symmetric gains: the same lattice without mistuning.
    symmetric = lc.lattice_formation(shape, k0=k0, b0=b0)
    np.testing.assert_array_equal(lc.pde_eigenvalues(symmetric, nbasis=4, method='closed_form'),
                                  lc.pde_eigenvalues(symmetric, nbasis=4, method='structured'))
    sensitivity = lc.gain_sensitivity(formation, method='exact')
    assert sensitivity.method == 'structured'
    for other in (lc.gain_sensitivity(formation, method='structured'),
                  lc.gain_sensitivity(formation, solver='structured')):
        assert float(other) == float(sensitivity)
        for a, b in zip(other.forward + other.backward, sensitivity.forward +
                        sensitivity.backward):
            np.testing.assert_array_equal(a, b)


def _analyses(formation):
    """Every analysis with its required arguments, as ``call(**keywords)``."""
    t = np.linspace(0, 1, 3)
    return {
        'stability_margin': lambda **kw: lc.stability_margin(formation, **kw),
        'least_stable_eigenvalues': lambda **kw: lc.least_stable_eigenvalues(formation, 2, **kw),
        'hinfnorm': lambda **kw: lc.hinfnorm(formation, **kw),
        'h2norm': lambda **kw: lc.h2norm(formation, **kw),
        'initial_response': lambda **kw: lc.initial_response(formation, t, 0.01, **kw),
        'step_response': lambda **kw: lc.step_response(formation, t, **kw),
        'forced_response': lambda **kw: lc.forced_response(formation, t, 0.0, **kw),
        'pde_eigenvalues': lambda **kw: lc.pde_eigenvalues(formation, nbasis=3, **kw),
        'gain_sensitivity': lambda **kw: lc.gain_sensitivity(formation, **kw),
    }


ANALYSES = sorted(_analyses(None))


@pytest.mark.parametrize('name', ANALYSES)
def test_unknown_keywords_get_python_controls_message(name):
    call = _analyses(lc.lattice_formation((3, 2), k0=1.0, b0=0.5))[name]
    # python-control 0.10.2's time responses: TypeError("unrecognized keyword(s): ", ...).
    with pytest.raises(TypeError, match=r"^unrecognized keyword\(s\): bogus$"):
        call(bogus=1)


@pytest.mark.parametrize('name', ANALYSES)
@pytest.mark.parametrize('tol', [0, 1, 1.5, -1e-3, np.nan, True, '1e-6', None])
def test_tol_must_be_a_relative_accuracy(name, tol):
    call = _analyses(lc.lattice_formation((3, 2), k0=1.0, b0=0.5))[name]
    with pytest.raises(ValueError, match=r"^tol must be a real number in \(0, 1\), got "
                                         rf"tol={re.escape(repr(tol))}$"):
        call(tol=tol)


@pytest.mark.parametrize('name', ANALYSES)
def test_unknown_methods_name_the_options_and_aliases(name):
    call = _analyses(lc.lattice_formation((3, 2), k0=1.0, b0=0.5))[name]
    with pytest.raises(ValueError, match=r"^Unknown value 'magic' for method; valid options "
                                         r"are 'auto', 'structured', .* \(or 'exact', "
                                         r"'modal', 'closed_form' for 'structured'\)$"):
        call(method='magic')


def test_results_are_frozen_numbers_and_the_norm_unpacks_like_python_control():
    import control as ct
    f = lc.lattice_formation((3, 2), k0=1.0, b0=0.5)
    sys = f.to_ss()
    gain, frequency = lc.hinfnorm(f)
    gpeak, fpeak = ct.linfnorm(sys)
    assert gain == pytest.approx(gpeak, rel=1e-8) and float(lc.hinfnorm(f)) == gain
    assert float(lc.h2norm(f)) == pytest.approx(ct.norm(sys, 2), rel=1e-9)
    margin = lc.stability_margin(f)
    assert float(margin) == pytest.approx(
        -np.linalg.eigvals(sys.A).real.max(), rel=1e-10)
    sensitivity = lc.gain_sensitivity(f)
    assert float(sensitivity) == pytest.approx(float(margin), rel=1e-12)
    for result, attribute in ((margin, 'method'), (lc.hinfnorm(f), 'method'),
                              (lc.h2norm(f), 'method'), (sensitivity, 'method')):
        assert getattr(result, attribute) == 'structured'
        with pytest.raises(AttributeError):
            setattr(result, attribute, 'dense')
