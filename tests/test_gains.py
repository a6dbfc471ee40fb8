import numpy as np
import pytest

import lattice_control as lc


def test_mistuned_gains_follow_theorem_2():
    lat = lc.Lattice((4, 3, 2))
    g = lc.mistuned_gains(lat, k0=0.01, b0=0.5, eps=0.002, axis=1)
    assert np.all(g.full('forward', 1) == 0.012) and np.all(g.full('backward', 1) == 0.008)
    for axis in (0, 2):
        assert np.all(g.full('forward', axis) == 0.01)
        assert np.all(g.full('backward', axis) == 0.01)
    assert g.is_separable and g.uniform_damping == 0.5
    assert g.parameters == {'kind': 'mistuned', 'k0': 0.01, 'b0': 0.5, 'eps': 0.002, 'axis': 1}


def test_dirichlet_mistuning_heaviside_for_any_dimension():
    lat = lc.Lattice((5, 4, 3), references='all')
    k0, eps = 1.0, 0.1
    g = lc.dirichlet_mistuned_gains(lat, k0=k0, b0=1.0, eps=eps)
    for axis, n in enumerate(lat.shape):
        x = np.arange(n) / (n - 1)
        H = np.where(x > 0.5, 1.0, np.where(x < 0.5, 0.0, 0.5))   # H(0) = 0.5
        forward, backward = g.axis_profile(axis)
        assert np.allclose(forward, k0 + 2 * eps * (H - 0.5))
        assert np.allclose(backward, k0 - 2 * eps * (H - 0.5))


def test_profile_gains_sample_at_the_drawing_and_stay_compact():
    lat = lc.Lattice((6, 5))
    g = lc.profile_gains(lat, forward=lambda x1, x2: 1 + x1 * x2,
                         backward=[lambda x1, x2: 2 + 0 * x1, 3.0],
                         damping=lambda x1, x2: 0.5 + x2)
    x = lat.positions()
    assert np.allclose(g.full('forward', 0).ravel(), 1 + x[:, 0] * x[:, 1])
    assert np.allclose(g.full('damping').ravel(), 0.5 + x[:, 1])
    assert g.forward[0].shape == (6, 5) and g.backward[1].shape == (1, 1)
    assert g.backward[0].shape == (1, 1)   # constant arrays are compressed
    assert not g.is_separable and g.uniform_damping is None


def test_explicit_arrays_are_compressed_when_they_separate():
    lat = lc.Lattice((4, 3))
    f0 = np.repeat(np.arange(1.0, 5.0)[:, None], 3, axis=1)
    g = lc.Gains(lat, forward=[f0, 1.0], backward=[1.0, 2.0], damping=np.full((4, 3), 0.2))
    assert g.forward[0].shape == (4, 1) and g.is_separable and g.uniform_damping == 0.2
    assert np.allclose(g.axis_profile(0)[0], [1, 2, 3, 4])


def test_unused_entries_are_ignored():
    # forward[0] on the face i1 = n1 - 1 names no edge: zero there is legal.
    lat = lc.Lattice((3,))
    g = lc.Gains(lat, forward=[np.array([1.0, 1.0, 0.0])], backward=[np.array([0.0, 1, 1])],
                 damping=1.0)
    assert g.axis_profile(0)[0].tolist() == [1.0, 1.0, 0.0]


@pytest.mark.parametrize('bad', [0.0, -1.0, np.nan, np.inf])
def test_bad_scalar_gains(bad):
    lat = lc.Lattice((3, 3))
    with pytest.raises(ValueError, match='k0 must be positive and finite'):
        lc.symmetric_gains(lat, k0=bad, b0=1.0)
    with pytest.raises(ValueError, match='b0 must be positive and finite'):
        lc.mistuned_gains(lat, k0=1.0, b0=bad, eps=0.1)


@pytest.mark.parametrize('bad', [np.nan, np.inf, 0.0, -2.0])
def test_bad_array_gains(bad):
    lat = lc.Lattice((3, 3))
    array = np.ones((3, 3))
    array[0, 1] = bad
    if bad == 0:
        # A zero edge gain is a one-directional edge (tests/test_directed.py); damping is not.
        assert lc.Gains(lat, forward=[1.0, array], backward=1.0, damping=1.0).is_directed
    else:
        with pytest.raises(ValueError, match=r'forward\[1\] must be positive and finite'):
            lc.Gains(lat, forward=[1.0, array], backward=1.0, damping=1.0)
    with pytest.raises(ValueError, match='damping must be positive and finite'):
        lc.Gains(lat, forward=1.0, backward=1.0, damping=array)


@pytest.mark.parametrize('eps', [-0.1, 1.5, np.nan])   # eps = k0: tests/test_directed.py
def test_eps_outside_range(eps):
    with pytest.raises(ValueError, match=r'eps must be in \[0, k0\) = \[0, 1.0\)'):
        lc.mistuned_gains(lc.Lattice((3, 3)), k0=1.0, b0=1.0, eps=eps)


def test_wrong_shapes_and_types():
    lat = lc.Lattice((3, 3))
    with pytest.raises(ValueError, match=r'forward\[0\] must be shaped like the lattice '
                                         r'\(3, 3\).*got shape \(2, 3\)'):
        lc.Gains(lat, forward=np.ones((2, 3)), backward=1.0, damping=1.0)
    with pytest.raises(ValueError, match='one entry for each of the 2 axes, got 3'):
        lc.Gains(lat, forward=[1.0, 1.0, 1.0], backward=1.0, damping=1.0)
    with pytest.raises(TypeError, match='must be real'):
        lc.Gains(lat, forward=1j, backward=1.0, damping=1.0)
    with pytest.raises(TypeError, match='k0 must be a positive real number'):
        lc.symmetric_gains(lat, k0='1', b0=1.0)
    with pytest.raises(ValueError, match=r'axis must be an integer in 0..1 .* got axis=2'):
        lc.mistuned_gains(lat, 1.0, 1.0, 0.1, axis=2)
    with pytest.raises(TypeError, match='profile must accept'):
        lc.profile_gains(lat, forward=lambda x: x, backward=1.0, damping=1.0)
    with pytest.raises(TypeError, match='unexpected keyword'):
        lc.mistuned_gains(lat, 1.0, 1.0, 0.1, axes=0)


def test_graph_gains_and_direction_free_graphs():
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.cycle_graph(4), references=[0])
    with pytest.raises(ValueError, match='direction-dependent gains are unavailable'):
        lc.mistuned_gains(graph, 1.0, 1.0, 0.1)
    with pytest.raises(ValueError, match='no gain for the edge'):
        lc.GraphGains(graph, {(0, 1): 1.0}, damping=1.0)
    with pytest.raises(ValueError, match=r'names \(0, 2\), which is not an edge'):
        lc.GraphGains(graph, {(0, 2): 1.0}, damping=1.0)
    with pytest.raises(ValueError, match='edge_gains must be positive'):
        lc.GraphGains(graph, -1.0, damping=1.0)
    g = lc.symmetric_gains(graph, 2.0, 0.5)
    assert np.all(g.values == 2.0) and g.uniform_damping == 0.5


@pytest.mark.parametrize('value, match', [
    (1e-300, r'k0 must be in the valid gain range \[1e-150, 1e\+150\].*got k0=1e-300'),
    (1e200, r'k0 must be in the valid gain range \[1e-150, 1e\+150\].*got k0=1e\+200'),
    (5e-324, r'k0 must be in the valid gain range.*got k0=5e-324'),
])
def test_gains_outside_the_valid_range(value, match):
    lat = lc.Lattice((3, 3))
    with pytest.raises(ValueError, match=match):
        lc.symmetric_gains(lat, k0=value, b0=1.0)
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.path_graph(3), [2])
    with pytest.raises(ValueError, match=match.replace('k0', 'edge_gains')):
        lc.GraphGains(graph, value, damping=1.0)


@pytest.mark.parametrize('bad', [1e-300, 1e200, 5e-324, 1e151])
def test_array_gains_outside_the_valid_range_name_the_array(bad):
    lat = lc.Lattice((3, 3))
    array = np.ones((3, 3))
    array[1, 1] = bad
    with pytest.raises(ValueError, match=r'backward\[0\] must be in the valid gain range '
                                         r'\[1e-150, 1e\+150\] everywhere it is used; found 1 '
                                         r'entry outside it'):
        lc.Gains(lat, forward=1.0, backward=[array, 1.0], damping=1.0)
    with pytest.raises(ValueError, match='damping must be in the valid gain range'):
        lc.Gains(lat, forward=1.0, backward=1.0, damping=array)
    # Entries naming no edge are not checked: forward[0] on the face i1 = n1 - 1.
    unused = np.ones((3, 3))
    unused[-1] = bad
    assert lc.Gains(lat, forward=[unused, 1.0], backward=1.0, damping=1.0).forward[0][-1, 0] \
        == bad


def test_range_limits_are_accepted():
    low, high = lc.GAIN_RANGE
    assert (low, high) == (1e-150, 1e150)
    lat = lc.Lattice((3, 3))
    g = lc.Gains(lat, forward=low, backward=high, damping=[low, high, 1.0])
    assert g.forward[0].item() == low and g.backward[1].item() == high
    assert lc.symmetric_gains(lat, k0=high, b0=low).parameters['k0'] == high


def test_eps_keeps_both_gains_in_range():
    lat = lc.Lattice((3, 3))
    with pytest.raises(ValueError, match=r'eps must keep the gains k0 - eps = .* and k0 \+ eps '
                                         r'= .* in the valid gain range'):
        lc.mistuned_gains(lat, k0=1e150, b0=1.0, eps=0.5e150)
    with pytest.raises(ValueError, match=r'eps must keep the gains'):
        lc.dirichlet_mistuned_gains(lc.Lattice(5, references='all'), k0=1e-149, b0=1.0,
                                    eps=0.99e-149)
    assert lc.mistuned_gains(lat, k0=1e149, b0=1.0, eps=0.5e149).forward[0].item() == 1.5e149


def test_booleans_are_not_gains():
    lat = lc.Lattice((3, 3))
    for kwargs, name in [(dict(forward=True, backward=1.0, damping=1.0), r'forward\[0\]'),
                         (dict(forward=1.0, backward=[1.0, np.bool_(True)], damping=1.0),
                          r'backward\[1\]'),
                         (dict(forward=1.0, backward=1.0, damping=[True, 1.0, 1.0]), 'damping'),
                         (dict(forward=np.ones((3, 3), dtype=bool), backward=1.0, damping=1.0),
                          r'forward\[0\]')]:
        with pytest.raises(TypeError, match=name + ' must be a real number or array of real '
                                                   'numbers, not booleans'):
            lc.Gains(lat, **kwargs)
    with pytest.raises(TypeError, match='b0 must be a positive real number, got True'):
        lc.mistuned_gains(lat, 1.0, True, 0.1)
    with pytest.raises(TypeError, match='eps must be a real number, got True'):
        lc.mistuned_gains(lat, 1.0, 1.0, True)
    with pytest.raises(TypeError, match=r'axis must be an integer in 0..1 .* got axis=True'):
        lc.mistuned_gains(lat, 1.0, 1.0, 0.1, axis=True)
    with pytest.raises(TypeError, match=r'forward\[0\] must be a real number or array'):
        lc.profile_gains(lat, forward=lambda x1, x2: x1 > 0.5, backward=1.0, damping=1.0)


def test_numpy_scalars_and_integral_axes():
    lat = lc.Lattice((3, 3))
    g = lc.mistuned_gains(lat, np.float32(1.0), np.int64(2), np.float64(0.25), axis=np.int8(1))
    assert g.parameters == {'kind': 'mistuned', 'k0': 1.0, 'b0': 2.0, 'eps': 0.25, 'axis': 1}
    assert lc.mistuned_gains(lat, 1.0, 1.0, 0.25, axis=1.0).parameters['axis'] == 1
    with pytest.raises(TypeError, match=r'axis must be an integer in 0..1 .* got axis=0.5'):
        lc.mistuned_gains(lat, 1.0, 1.0, 0.25, axis=0.5)


def test_graph_gains_mappings_are_checked_entry_by_entry():
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.path_graph(3), references=[2])
    with pytest.raises(TypeError, match=r'edge_gains\[\(0, 1\)\] must be a positive real '
                                        r'number, got True'):
        lc.GraphGains(graph, {(0, 1): True, (1, 2): 1.0}, damping=1.0)
    with pytest.raises(TypeError, match=r'edge_gains keys must be pairs'):
        lc.GraphGains(graph, {0: 1.0}, damping=1.0)
    with pytest.raises(ValueError, match=r'damping names 7, which is not a node'):
        lc.GraphGains(graph, 1.0, damping={7: 1.0})
    with pytest.raises(TypeError, match=r"damping\[0\] must be a positive real number, got 'a'"):
        lc.GraphGains(graph, 1.0, damping={0: 'a', 1: 1.0})
    with pytest.raises(ValueError, match=r'damping given as a mapping has no value for the '
                                         r'vehicle 1'):
        lc.GraphGains(graph, 1.0, damping={0: 1.0})
    with pytest.raises(TypeError, match='damping must be a real number or array of real '
                                        'numbers, not booleans'):
        lc.GraphGains(graph, 1.0, damping=True)
    g = lc.GraphGains(graph, {(0, 1): np.float64(2.0), (1, 2): 1}, damping={0: 1.0, 1: 0.5})
    assert g.damping[:2].tolist() == [1.0, 0.5] and sorted(g.values.tolist()) == [1, 1, 2, 2]


def test_profiles_that_differ_only_where_no_edge_is_named():
    # A (4, 3) forward[0] array that depends on i1 except on the face i1 = n1 - 1.
    lat = lc.Lattice((4, 3))
    forward = np.repeat(np.array([1.0, 2.0, 3.0, 4.0])[:, None], 3, axis=1)
    forward[-1] = [5.0, 6.0, 7.0]
    backward = np.ones((4, 3))
    backward[0] = [8.0, 9.0, 10.0]
    g = lc.Gains(lat, forward=[forward, 1.0], backward=[backward, 1.0], damping=1.0)
    assert g.is_separable
    f_profile, b_profile = g.axis_profile(0)
    assert f_profile[:3].tolist() == [1.0, 2.0, 3.0] and b_profile[1:].tolist() == [1, 1, 1]
    forward[1, 2] = 2.5                                  # names an edge: not separable
    assert not lc.Gains(lat, forward=[forward, 1.0], backward=1.0, damping=1.0).is_separable
