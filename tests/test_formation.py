import functools
import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, strategies as st

import lattice_control as lc
from conftest import brute_force_laplacian


def test_grounded_laplacian_of_the_paper_1d_mistuned():
    # eq. (grounded_laplacian): rows k0+eps, -k0-eps / -k0+eps, 2k0, -k0-eps / ...
    k0, eps, n1 = 1.0, 0.3, 6
    f = lc.lattice_formation(n1, k0=k0, b0=1.0, eps=eps)
    expected = (np.diag([k0 + eps] + [2 * k0] * (n1 - 2))
                + np.diag([-k0 - eps] * (n1 - 2), 1) + np.diag([-k0 + eps] * (n1 - 2), -1))
    assert np.array_equal(f.laplacian.toarray(), expected)


@pytest.mark.parametrize('n1', [2, 3, 7, 40])
def test_1d_symmetric_least_eigenvalue_is_the_lemma(n1):
    k0 = 0.37
    L = lc.lattice_formation(n1, k0=k0, b0=1.0).laplacian.toarray()
    # Lemma (eq. least_eigenvalue_discrete1 at eps = 0), from Yueh's tridiagonal closed form.
    expected = 4 * k0 * np.sin(np.pi / (2 * (2 * n1 - 1))) ** 2
    assert np.linalg.eigvalsh(L)[0] == pytest.approx(expected, rel=1e-12)


def test_3d_separable_laplacian_is_a_kronecker_sum():
    rng = np.random.default_rng(1234)
    lat = lc.Lattice((5, 4, 3), references=['x1+', 'x3-'])
    profiles = [rng.uniform(0.5, 2.0, size=n) for n in lat.shape]
    shapes = [[-1 if e == d else 1 for e in range(3)] for d in range(3)]
    forward = [p.reshape(s) for p, s in zip(profiles, shapes)]
    backward = [rng.uniform(0.5, 2.0, size=n).reshape(s) for n, s in zip(lat.shape, shapes)]
    f = lc.Formation(lat, lc.Gains(lat, forward, backward, damping=0.3))
    assert f.is_separable
    ops = [op.to_sparse() for op in f.axis_operators()]
    assert [op.shape[0] for op in ops] == [4, 4, 2]
    kron_sum = functools.reduce(sp.kronsum, ops[::-1])   # kronsum(A, B) = B⊗I + I⊗A
    assert np.allclose(kron_sum.toarray(), f.laplacian.toarray(), rtol=0, atol=1e-14)
    reference = brute_force_laplacian(lat.shape, lat.reference_mask, forward, backward)
    assert np.allclose(f.laplacian.toarray(), reference, rtol=0, atol=1e-14)


@st.composite
def formations(draw):
    D = draw(st.integers(1, 3))
    shape = tuple(draw(st.lists(st.integers(1, 4), min_size=D, max_size=D)))
    kind = draw(st.sampled_from(['faces', 'nodes']))
    size = int(np.prod(shape))
    if kind == 'faces':
        references = draw(st.lists(st.sampled_from([f"x{d + 1}{s}" for d in range(D)
                                                    for s in '+-']), min_size=1, unique=True))
    else:
        references = draw(st.lists(st.integers(0, size - 1), unique=True, max_size=size - 1))
    try:
        lat = lc.Lattice(shape, references=references)
    except ValueError:
        lat = lc.Lattice(shape, references=[])
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    forward = [rng.uniform(0.1, 3.0, size=shape) for _ in range(D)]
    backward = [rng.uniform(0.1, 3.0, size=shape) for _ in range(D)]
    damping = rng.uniform(0.1, 2.0, size=shape)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        formation = lc.Formation(lat, lc.Gains(lat, forward, backward, damping))
    return formation, forward, backward, damping


@given(formations())
def test_laplacian_and_state_matrix_match_the_edge_list(case):
    formation, forward, backward, damping = case
    lat = formation.lattice
    L = brute_force_laplacian(lat.shape, lat.reference_mask, forward, backward)
    assert np.allclose(formation.laplacian.toarray(), L, rtol=0, atol=1e-13)
    b = damping.ravel()[lat.vehicle_nodes]
    N = lat.N
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(b)]])
    assert np.allclose(formation.state_matrix().toarray(), A, rtol=0, atol=1e-13)
    # Grounded iff L is nonsingular (gains are positive: L is an M-matrix).
    smallest = np.min(np.abs(np.linalg.eigvals(L))) if N else 1.0
    assert formation.is_grounded == (smallest > 1e-9)
    assert np.allclose(formation.ground_weights, L.sum(axis=1), atol=1e-12)


def test_ungrounded_formation_warns_and_says_so():
    with pytest.warns(UserWarning, match='connected to no reference vehicle'):
        f = lc.lattice_formation((3, 3), k0=1.0, b0=1.0, references=[])
    assert not f.is_grounded
    assert np.allclose(f.laplacian.toarray().sum(axis=1), 0)
    # A general graph with a component that sees no reference vehicle.
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.Graph([(0, 1), (1, 2), (3, 4)]), references=[0])
    with pytest.warns(UserWarning, match='not asymptotically stable'):
        f = lc.Formation(graph, lc.symmetric_gains(graph, 1.0, 1.0))
    assert not f.is_grounded
    assert f.ground_weights.tolist() == [1.0, 0.0, 0.0, 0.0]


def test_general_graph_formation():
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.cycle_graph(5), references=[0])
    gains = lc.GraphGains(graph, {(0, 1): 1.0, (1, 2): 2.0, (2, 1): 3.0, (2, 3): 1.0,
                                  (3, 4): 1.0, (4, 0): 1.5}, damping=[9, 1, 2, 3, 4])
    f = lc.Formation(graph, gains)
    expected = np.array([[1 + 2, -2, 0, 0],
                         [-3, 3 + 1, -1, 0],
                         [0, -1, 1 + 1, -1],
                         [0, 0, -1, 1 + 1.5]])
    assert np.array_equal(f.laplacian.toarray(), expected)
    assert f.damping.tolist() == [1, 2, 3, 4] and f.is_grounded and not f.is_separable
    with pytest.raises(ValueError, match='axis_operators needs a separable formation'):
        f.axis_operators()


def test_formation_is_lazy_and_small():
    f = lc.lattice_formation((100001, 10000), k0=0.01, b0=0.5, eps=0.001)
    assert f.N == 10**9 and f.is_separable and f.is_grounded
    assert '_assembled' not in f.__dict__
    assert len(repr(f)) < 160
    ops = f.axis_operators()
    assert [op.size for op in ops] == [100000, 10000]


def test_formation_argument_errors():
    lat = lc.Lattice((3, 3))
    with pytest.raises(TypeError, match='gains for a Lattice must be a Gains object'):
        lc.Formation(lat, 1.0)
    with pytest.raises(ValueError, match='gains were made for'):
        lc.Formation(lat, lc.symmetric_gains(lc.Lattice((4, 3)), 1.0, 1.0))


def test_python_control_block_diagrams_accept_a_formation():
    import control as ct
    formation = lc.lattice_formation((4, 3), k0=0.01, b0=0.05)
    sys = formation.to_ss()
    K = ct.ss([], [], [], 0.5 * np.eye(sys.noutputs))
    closed, expected = ct.feedback(formation, K), ct.feedback(sys, K)
    assert np.array_equal(closed.A, expected.A) and np.array_equal(closed.B, expected.B)
    assert np.array_equal(ct.series(formation, K).A, ct.series(sys, K).A)
    assert np.array_equal(ct.series(K, formation).C, ct.series(K, sys).C)
    assert np.array_equal(ct.parallel(formation, K).D, ct.parallel(sys, K).D)
    assert np.array_equal((formation - K).D, (sys - K).D)
    assert np.array_equal((-formation).C, (-sys).C)
    assert np.allclose(np.sort_complex(ct.poles(formation)), np.sort_complex(sys.poles()))


def _dense_margin(L, b):
    """-max Re of the eigenvalues of [[0, I], [-L, -diag(b)]], by dense numpy."""
    N = L.shape[0]
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(b)]])
    return -np.linalg.eigvals(A).real.max()


def test_gains_differing_only_where_no_edge_is_named_stay_separable():
    # Axis x2 has length 1 (no edge along it at all); forward[d] on i_d = n_d - 1 and
    # backward[d] on i_d = 0 name no edge.  Junk there must not change anything.
    lat = lc.Lattice((5, 1, 4), references=['x1+', 'x3-'])
    k0, eps, b0 = 1.0, 0.3, 0.4
    twin = lc.Formation(lat, lc.mistuned_gains(lat, k0=k0, b0=b0, eps=eps))
    rng = np.random.default_rng(1234)
    forward = [np.full(lat.shape, k0 + eps), rng.uniform(0.5, 2.0, lat.shape),
               np.full(lat.shape, k0)]
    backward = [np.full(lat.shape, k0 - eps), rng.uniform(0.5, 2.0, lat.shape),
                np.full(lat.shape, k0)]
    forward[0][-1] = rng.uniform(0.5, 2.0, (1, 4))
    backward[0][0] = rng.uniform(0.5, 2.0, (1, 4))
    forward[2][..., -1] = rng.uniform(0.5, 2.0, (5, 1))
    backward[2][..., 0] = rng.uniform(0.5, 2.0, (5, 1))
    f = lc.Formation(lat, lc.Gains(lat, forward, backward, damping=b0))
    assert twin.is_separable and f.is_separable
    L = brute_force_laplacian(lat.shape, lat.reference_mask, forward, backward)
    assert np.array_equal(f.laplacian.toarray(), L)
    assert np.array_equal(twin.laplacian.toarray(), L)
    expected = _dense_margin(L, np.full(f.N, b0))
    result, result_twin = lc.stability_margin(f), lc.stability_margin(twin)
    assert result.method == result_twin.method == 'structured'
    assert result.margin == result_twin.margin
    assert result.margin == pytest.approx(expected, rel=1e-10)


def test_damping_of_reference_vehicles_does_not_break_uniform_damping():
    lat = lc.Lattice((4, 3))
    damping = np.full(lat.shape, 0.5)
    damping[-1] = [7.0, 8.0, 9.0]                      # the reference face x1+
    f = lc.Formation(lat, lc.Gains(lat, 1.0, 1.0, damping))
    assert f.uniform_damping == 0.5 and f.is_separable
    L = brute_force_laplacian(lat.shape, lat.reference_mask, [1.0, 1.0], [1.0, 1.0])
    result = lc.stability_margin(f)
    assert result.method == 'structured'
    assert result.margin == pytest.approx(_dense_margin(L, np.full(f.N, 0.5)), rel=1e-10)
    explicit = lc.Lattice((4, 3), references=[9, 10, 11])
    assert lc.Formation(explicit, lc.Gains(explicit, 1.0, 1.0, damping)).uniform_damping == 0.5
    damping[0, 0] = 0.6                                # a vehicle: no longer uniform
    assert lc.Formation(lat, lc.Gains(lat, 1.0, 1.0, damping)).uniform_damping is None


def test_lattice_formation_checks_every_argument():
    with pytest.raises(ValueError, match=r'k0 must be in the valid gain range \[1e-150, '
                                         r'1e\+150\].*got k0=1e-300'):
        lc.lattice_formation(4, k0=1e-300, b0=1.0)
    with pytest.raises(ValueError, match=r'b0 must be in the valid gain range.*got b0=1e\+200'):
        lc.lattice_formation(4, k0=1.0, b0=1e200)
    with pytest.raises(ValueError, match=r'axis must be an integer in 0..0 for a 1-D lattice, '
                                         r'got axis=3'):
        lc.lattice_formation(4, k0=1.0, b0=1.0, axis=3)
    with pytest.raises(TypeError, match='eps must be a real number, got False'):
        lc.lattice_formation(4, k0=1.0, b0=1.0, eps=False)
    with pytest.raises(TypeError, match=r"shape entries must be integers, got True in "
                                        r"shape=\(True, 3\)"):
        lc.lattice_formation((True, 3), k0=1.0, b0=1.0)
    f = lc.lattice_formation(np.float64(5.0), k0=np.float64(1.0), b0=1, eps=np.float32(0.25),
                             axis=np.int64(0))
    assert f.lattice.shape == (5,) and f.gains.parameters['eps'] == 0.25
