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
