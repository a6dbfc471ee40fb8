import numpy as np
import pytest
from hypothesis import given, strategies as st

import lattice_control as lc


def test_paper_example_1_edge_list():
    # Example 1 of the paper: V = {1..9}, real vehicles 1..6, references 7, 8, 9 on x1+.
    paper_edges = {(1, 2), (1, 4), (1, 7), (2, 3), (2, 5), (2, 8), (3, 6), (3, 9), (4, 5),
                   (5, 6), (7, 8), (8, 9)}
    # The paper draws vehicles 4-6 at i1 = 0, 1-3 at i1 = 1 and references 7-9 at i1 = 2.
    paper_coordinate = {4: (0, 0), 5: (0, 1), 6: (0, 2), 1: (1, 0), 2: (1, 1), 3: (1, 2),
                        7: (2, 0), 8: (2, 1), 9: (2, 2)}
    lat = lc.Lattice((3, 3))
    to_node = {p: int(np.ravel_multi_index(c, (3, 3))) for p, c in paper_coordinate.items()}
    expected = {frozenset((to_node[a], to_node[b])) for a, b in paper_edges}
    assert {frozenset(e) for e in lat.edges().tolist()} == expected
    assert set(lat.reference_nodes.tolist()) == {to_node[7], to_node[8], to_node[9]}
    assert lat.N == 6


def test_numbering_is_c_order_and_positions_match_drawing():
    lat = lc.Lattice((3, 4, 2))
    nodes = np.arange(lat.num_nodes).reshape(lat.shape)
    assert lat.coordinates([nodes[2, 1, 0]]).tolist() == [[2, 1, 0]]
    assert np.allclose(lat.positions([nodes[2, 1, 1]]), [[1.0, 1 / 3, 1.0]])
    assert lat.vehicle_nodes.tolist() == nodes[:2].ravel().tolist()


def test_neighbors_match_coordinates():
    lat = lc.Lattice((3, 4))
    node = int(np.ravel_multi_index((1, 2), lat.shape))
    assert lat.neighbors(node, 0, +1) == np.ravel_multi_index((2, 2), lat.shape)
    assert lat.neighbors(node, 1, -1) == np.ravel_multi_index((1, 1), lat.shape)
    assert lat.neighbors(int(np.ravel_multi_index((0, 3), lat.shape)), 1, +1) == -1
    assert lat.neighbors(np.array([0, 1]), 0, -1).tolist() == [-1, -1]


@pytest.mark.parametrize('references, count', [
    ('x1+', 2 * 4), (['x1+', 'x1-'], 1 * 4), ('all', 1 * 2), (['x2-'], 3 * 3), ([], 12),
    (None, 12), ([0, 5, 11], 9)])
def test_vehicle_counts(references, count):
    assert lc.Lattice((3, 4), references=references).N == count


@given(st.lists(st.integers(1, 5), min_size=1, max_size=3), st.data())
def test_face_references_match_their_definition(shape, data):
    D = len(shape)
    faces = data.draw(st.lists(st.sampled_from([f"x{d + 1}{s}" for d in range(D)
                                                for s in '+-']), unique=True))
    coords = np.indices(shape).reshape(D, -1).T
    expected = np.zeros(len(coords), dtype=bool)
    for face in faces:
        axis, high = int(face[1:-1]) - 1, face[-1] == '+'
        expected |= coords[:, axis] == (shape[axis] - 1 if high else 0)
    if expected.all():
        with pytest.raises(ValueError, match='no vehicles'):
            lc.Lattice(shape, references=faces)
        return
    lat = lc.Lattice(shape, references=faces)
    assert lat.reference_mask.ravel().tolist() == expected.tolist()
    assert lat.N == int((~expected).sum())
    box = np.indices([b - a for a, b in lat.vehicle_box]).reshape(D, -1).T + \
        np.array([a for a, _ in lat.vehicle_box])
    assert np.ravel_multi_index(box.T, shape).tolist() == lat.vehicle_nodes.tolist()


@pytest.mark.parametrize('shape, error, match', [
    ((3, 0), ValueError, r'shape entries must be >= 1, got 0 in shape=\(3, 0\)'),
    ((3, 2.5), TypeError, r'shape entries must be integers, got 2.5'),
    ((), ValueError, 'at least one entry'),
    ('ab', TypeError, 'shape entries must be integers'),
])
def test_bad_shapes(shape, error, match):
    with pytest.raises(error, match=match):
        lc.Lattice(shape)


def test_bad_references():
    with pytest.raises(ValueError, match=r"Unknown face 'x3\+' for a 2-D lattice; valid faces"
                                         r" are x1-, x1\+, x2-, x2\+"):
        lc.Lattice((3, 3), references='x3+')
    with pytest.raises(ValueError, match=r"references='all' cover every node"):
        lc.Lattice((2, 2), references='all')
    with pytest.raises(ValueError, match='no vehicles'):
        lc.Lattice((3,), references=[0, 1, 2])
    with pytest.raises(ValueError, match=r'reference node 9 is outside 0..8'):
        lc.Lattice((3, 3), references=[9])
    with pytest.raises(TypeError, match='not a mixture'):
        lc.Lattice((3, 3), references=['x1+', 2])


def test_networkx_round_trip():
    nx = pytest.importorskip('networkx')
    lat = lc.Lattice((3, 4))
    graph = lat.to_networkx()
    assert nx.is_isomorphic(graph, nx.grid_2d_graph(3, 4))
    info = lc.InformationGraph(graph, references=lat.reference_nodes.tolist())
    assert info.N == lat.N and info.vehicle_nodes.tolist() == lat.vehicle_nodes.tolist()


def test_information_graph_errors():
    nx = pytest.importorskip('networkx')
    with pytest.raises(ValueError, match='must be undirected'):
        lc.InformationGraph(nx.DiGraph([(0, 1)]), references=[0])
    with pytest.raises(ValueError, match="reference 7 is not a node"):
        lc.InformationGraph(nx.path_graph(3), references=[7])
    with pytest.raises(TypeError, match='must be a networkx graph'):
        lc.InformationGraph([(0, 1)], references=[0])


def test_repr_is_short_for_huge_lattices():
    lat = lc.Lattice((100000, 10000))
    assert len(repr(lat)) < 100
    assert lat.N == 99999 * 10000


@pytest.mark.parametrize('shape, expected', [
    (5.0, (5,)), ((5.0,), (5,)), (np.float64(4.0), (4,)), (np.int64(4), (4,)),
    ((np.int32(3), 2.0), (3, 2)), (np.array([3, 4]), (3, 4)), (np.array(4), (4,))])
def test_integral_values_of_any_numeric_type_are_sizes(shape, expected):
    assert lc.Lattice(shape).shape == expected


@pytest.mark.parametrize('shape, match', [
    ((True, 3), r'shape entries must be integers, got True in shape=\(True, 3\)'),
    ((np.bool_(True), 3), r'shape entries must be integers, got np.True_'),
    (True, r'shape must be an int or a sequence of ints, got True'),
    (4.5, r'shape must be an int or a sequence of ints, got 4.5'),
    ((4.5,), r'shape entries must be integers, got 4.5'),
    ((np.float64(np.nan),), r'shape entries must be integers, got np.float64\(nan\)'),
    ((np.inf, 2), r'shape entries must be integers, got inf'),
])
def test_booleans_and_non_integral_sizes_are_refused(shape, match):
    with pytest.raises(TypeError, match=match):
        lc.Lattice(shape)


@pytest.mark.parametrize('references, nodes', [
    (4, [4]), (np.int64(4), [4]), (4.0, [4]), ([1.0, 2], [1, 2]), (np.array([7, 3]), [3, 7]),
    (np.array(5), [5]), ({2, 8}, [2, 8])])
def test_node_numbers_as_references(references, nodes):
    assert lc.Lattice((3, 3), references=references).reference_nodes.tolist() == nodes


@pytest.mark.parametrize('references, error, match', [
    (True, TypeError, r'references must be a face name, a sequence of face names, node '
                      r'numbers or None, got references=True'),
    (3.5, TypeError, r'references must be a face name.*got references=3.5'),
    (object(), TypeError, r'references must be a face name.*got object'),
    ([True, 2], TypeError, r'references given as nodes must be a 1-D sequence of integers'),
    ([1.5], TypeError, r'references given as nodes must be a 1-D sequence of integers'),
    ([[1, 2]], TypeError, r'references given as nodes must be a 1-D sequence of integers'),
    ([None], TypeError, r'references given as nodes must be a 1-D sequence of integers'),
    (9, ValueError, r'reference node 9 is outside 0..8'),
    ('x01+', ValueError, r"Unknown face 'x01\+' for a 2-D lattice"),
    ('x\uff11+', ValueError, r"Unknown face 'x\uff11\+' for a 2-D lattice"),
])
def test_bad_reference_types(references, error, match):
    with pytest.raises(error, match=match):
        lc.Lattice((3, 3), references=references)


def test_neighbors_argument_types():
    lat = lc.Lattice((3, 4))
    assert lat.neighbors(5, np.int64(1), 1) == lat.neighbors(5, 1.0, 1) == 6
    with pytest.raises(ValueError, match=r'axis must be in 0..1, got axis=True'):
        lat.neighbors(5, True, 1)
    with pytest.raises(ValueError, match=r'direction must be \+1 or -1, got direction=True'):
        lat.neighbors(5, 0, True)


def test_information_graph_references():
    nx = pytest.importorskip('networkx')
    assert lc.InformationGraph(nx.path_graph(3), references=None).N == 3
    assert lc.InformationGraph(nx.path_graph(3), references=np.int64(2)).N == 2
    with pytest.raises(TypeError, match='references must be node labels, got the boolean True'):
        lc.InformationGraph(nx.path_graph(3), references=True)
    with pytest.raises(TypeError, match=r'references must be node labels \(hashable\), '
                                        r'got \[0\]'):
        lc.InformationGraph(nx.path_graph(3), references=[[0]])
    with pytest.raises(TypeError, match='references must be a node label or an iterable'):
        lc.InformationGraph(nx.path_graph(3), references=object())
    boolean = lc.InformationGraph(nx.Graph([(False, True)]), references=[True])
    assert boolean.reference_nodes.tolist() == [1]
