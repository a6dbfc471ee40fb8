"""Displays: short reprs, Jupyter tables and thumbnails, and the envelope plot of responses.

Every display must leave python-control's behaviour and every computed number unchanged;
the references here are plain ``control.StateSpace`` systems built in the test from the
same matrices.
"""

import pickle
import re
import time
import warnings

import matplotlib

matplotlib.use('Agg')

import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import lattice_control as lc  # noqa: E402
from lattice_control._display import (FormationResponse, lattice_edge_count,  # noqa: E402
                                      signal_pattern)


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close('all')


def plain_copy(sys, name=None):
    """The same system as a plain python-control StateSpace (the reference)."""
    return ct.ss(sys.A.copy(), sys.B.copy(), sys.C.copy(), sys.D.copy(),
                 states=sys.state_labels, inputs=sys.input_labels, outputs=sys.output_labels,
                 name=name or sys.name)


def mime_bundle(obj):
    """What Jupyter stores for a displayed object: every format IPython computes."""
    formatters = pytest.importorskip('IPython.core.formatters')
    data, _ = formatters.DisplayFormatter().format(obj)
    return data


# -- signal patterns -----------------------------------------------------------------------
@pytest.mark.parametrize('labels, expected', [
    ([f"w[{i}]" for i in range(625)], 'w[0..624]'),
    (['w[3]', 'w[1]'], 'w[3], w[1]'),
    (['e[0]', 'e[1]', 'edot[0]', 'edot[1]'], 'e[0], e[1], edot[0], edot[1]'),
    ([f"p[{i},{c}]" for c in range(2) for i in range(5)], 'p[0..4,0], p[0..4,1]'),
    (['x', 'y[0]', 'y[1]', 'y[2]'], 'x, y[0..2]'),
    ([], ''),
])
def test_signal_pattern(labels, expected):
    assert signal_pattern(labels) == expected


def test_signal_pattern_counts_what_it_hides():
    labels = [f"s{i}" for i in range(10)]
    assert signal_pattern(labels, max_runs=4) == 's0, s1, s2, ... (7 more)'


@pytest.mark.parametrize('shape', [(2,), (7,), (3, 3), (6, 5), (2, 3, 4), (5, 1), (3, 1, 4)])
def test_edge_count_without_building_edges(shape):
    assert lattice_edge_count(lc.Lattice(shape)) == len(lc.Lattice(shape).edges())


# -- package-built StateSpace systems --------------------------------------------------------
def test_short_repr_and_html_at_625_vehicles():
    f = lc.lattice_formation((26, 25), k0=0.01, b0=0.05, eps=0.001)
    sys = f.to_ss()
    assert isinstance(sys, ct.StateSpace) and isinstance(sys, lc.FormationStateSpace)
    text = repr(sys)
    assert len(text) < 300 and '\n' not in text
    for part in ('1250 states', 'p[0..624], v[0..624]', '625 inputs [w[0..624]]',
                 '625 outputs [e[0..624]]', '26 x 25 lattice', 'N=625', 'k0=0.01',
                 'b0=0.05', 'eps=0.001', sys.name):
        assert part in text
    # python-control's own repr of the same system lists every matrix and signal.
    assert len(repr(plain_copy(sys))) > 20000
    bundle = mime_bundle(sys)
    assert set(bundle) <= {'text/plain', 'text/html', 'text/markdown'}
    assert sum(len(value) for value in bundle.values()) < 6000
    assert bundle['text/plain'] == text
    page = bundle['text/html']
    assert page.startswith('<div>') and '<table>' in page and 'w[0..624]' in page
    assert re.search(r'<th[^>]*>eps</th><td[^>]*>0.001</td>', page)


def test_small_system_display_and_subsets():
    f = lc.lattice_formation((5, 2), k0=1.0, b0=1.0)
    sys = f.to_ss(disturbance_vehicles=[3, 1], output_vehicles=[0, 7], velocity_outputs=True,
                  name='subset')
    assert repr(sys) == (
        "<FormationStateSpace subset: 16 states [p[0..7], v[0..7]], 2 inputs [w[3], w[1]] "
        "-> 4 outputs [e[0], e[7], edot[0], edot[7]]; 5 x 2 lattice, N=8 vehicles, "
        "references x1+, gains symmetric(k0=1, b0=1), disturbances on 2 of 8 vehicles, "
        "outputs of 2 of 8 vehicles>")
    copies = f.to_ss(spatial_dim=2, name='two')
    assert '32 states [p[0..7,0], v[0..7,0], p[0..7,1], v[0..7,1]]' in repr(copies)
    assert 'spatial_dim=2' in repr(copies)


def test_print_and_eval_repr_stay_python_controls():
    sys = lc.formation_ss((3, 3), k0=0.01, b0=0.05, name='f33')
    plain = plain_copy(sys)
    assert str(sys) == str(plain).replace('<StateSpace>', '<FormationStateSpace>', 1)
    assert 'A = [[' in str(sys)
    sys.repr_format = 'eval'
    assert repr(sys) == repr(plain)
    sys.repr_format = 'info'
    assert repr(sys) == plain._repr_info_().replace('<StateSpace', '<FormationStateSpace', 1)


def test_default_names_are_meaningful_and_distinct():
    first = lc.formation_ss((6, 5), k0=0.01, b0=0.05)
    second = lc.formation_ss((6, 5), k0=0.01, b0=0.05, eps=0.001)
    assert re.fullmatch(r'formation 6x5( \(\d+\))?', first.name)
    assert re.fullmatch(r'formation 6x5 \(\d+\)', second.name)
    assert first.name != second.name
    assert re.fullmatch(r'formation 7( \(\d+\))?', lc.formation_ss(7, k0=1, b0=1).name)
    assert not first._generic_name_check()
    # Two formations in one interconnection: no duplicate-name warning, and the same
    # closed loop as with explicitly named plain systems.
    connections = [[f'{second.name}.w[{i}]', f'{first.name}.e[{i}]'] for i in range(25)]
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        chain = ct.interconnect([first, second], connections=connections,
                                inplist=[f'{first.name}.w[0]'],
                                outlist=[f'{second.name}.e[24]'], check_unused=False)
    a, b = plain_copy(first, 'a'), plain_copy(second, 'b')
    reference = ct.interconnect(
        [a, b], connections=[[f'b.w[{i}]', f'a.e[{i}]'] for i in range(25)],
        inplist=['a.w[0]'], outlist=['b.e[24]'], check_unused=False)
    for matrix in 'ABCD':
        assert np.array_equal(getattr(chain, matrix), getattr(reference, matrix))


def test_python_control_functions_give_the_same_numbers():
    sys = lc.formation_ss((4, 3), k0=0.5, b0=0.2, eps=0.1)
    plain = plain_copy(sys)
    N = sys.ninputs
    gain = 0.1 * np.eye(N)
    pairs = [(ct.feedback(sys, gain), ct.feedback(plain, gain)),
             (ct.c2d(sys, 0.5), ct.c2d(plain, 0.5)),
             (sys[2, 5], plain[2, 5]),
             (ct.ss(sys), ct.ss(plain)),
             (sys * 2, plain * 2),
             (ct.series(sys, 2 * np.eye(N)), ct.series(plain, 2 * np.eye(N)))]
    for derived, expected in pairs:
        assert type(derived) is ct.StateSpace
        for matrix in 'ABCD':
            assert np.array_equal(getattr(derived, matrix), getattr(expected, matrix))
    assert ct.c2d(sys, 0.5).dt == 0.5
    assert sys[2, 5].input_labels == ['w[5]'] and sys[2, 5].output_labels == ['e[2]']
    for name in ('A', 'B', 'C', 'D'):
        assert np.array_equal(getattr(sys, name), getattr(plain, name))
    assert np.array_equal(ct.dcgain(sys), ct.dcgain(plain))
    t = np.linspace(0, 5, 21)
    x0 = np.linspace(-1, 1, sys.nstates)
    assert np.array_equal(ct.initial_response(sys, t, x0).outputs,
                          ct.initial_response(plain, t, x0).outputs)
    loop = ct.interconnect([sys], inputs=sys.input_labels, outputs=sys.output_labels)
    assert np.array_equal(loop.A, plain.A)


def test_pickle_round_trip_keeps_the_model():
    sys = lc.formation_ss((4, 3), k0=0.5, b0=0.2, eps=0.1, name='pickled')
    again = pickle.loads(pickle.dumps(sys))
    assert type(again) is lc.FormationStateSpace and again.name == 'pickled'
    for matrix in 'ABCD':
        assert np.array_equal(getattr(again, matrix), getattr(sys, matrix))
    assert again.input_labels == sys.input_labels and repr(again) == repr(sys)
    assert lc.formation_model(again) is not None
    assert lc.formation_model(again).formation.N == 9
    t = np.linspace(0, 5, 11)
    x0 = np.linspace(-1, 1, sys.nstates)
    # The rebuilt update and output functions (python-control's nonlinear simulator).
    assert np.allclose(ct.input_output_response(again, t, 0, x0).outputs,
                       ct.input_output_response(plain_copy(sys), t, 0, x0).outputs,
                       rtol=1e-12, atol=1e-12)


def test_changed_matrices_drop_the_formation_from_the_display():
    sys = lc.formation_ss(4, k0=1.0, b0=1.0, name='changed')
    edited = sys.A.copy()
    edited[0, 0] = 1.0
    sys.A = edited
    assert lc.formation_model(sys) is None
    assert repr(sys) == ("<FormationStateSpace changed: 6 states [p[0..2], v[0..2]], "
                         "3 inputs [w[0..2]] -> 3 outputs [e[0..2]]>")
    assert 'gains' not in sys._repr_html_()


# -- Formation, Lattice, Gains -------------------------------------------------------------
def test_formation_html_table_and_thumbnail():
    lattice = lc.Lattice((6, 5))
    f = lc.Formation(lattice, lc.mistuned_gains(lattice, k0=0.01, b0=0.05, eps=0.001))
    page = f._repr_html_()
    assert len(page) < 8000
    for row in ('6 x 5 (D = 2)', '>25<', 'x1+', 'mistuned', '>0.01<', '>0.001<'):
        assert row in page
    svg = re.search(r'<svg.*</svg>', page).group(0)
    circles = re.findall(r'<circle[^>]*>', svg)
    assert len(circles) == lattice.num_nodes
    assert sum("fill='#d62728'" in c for c in circles) == lattice.reference_nodes.size
    directed = sum(lattice.neighbors(int(n), a, d) >= 0 for n in lattice.vehicle_nodes
                   for a in range(2) for d in (1, -1))
    assert svg.count('M') == len(lattice.edges()) + directed       # one segment each
    assert '_assembled' not in f.__dict__
    lattice_page = lattice._repr_html_()
    assert '<svg' in lattice_page and '>30<' in lattice_page and '>49<' in lattice_page
    gains_page = f.gains._repr_html_()
    assert 'mistuned' in gains_page and '<svg' not in gains_page


def test_large_displays_are_instant_and_draw_nothing():
    figures = plt.get_fignums()
    big = lc.lattice_formation((31624, 31623), k0=0.01, b0=0.5)
    start = time.perf_counter()
    page = big._repr_html_()
    lattice_page = big.lattice._repr_html_()
    assert time.perf_counter() - start < 0.5
    assert '<svg' not in page and '<svg' not in lattice_page
    assert f">{31623 * 31623}<" in page and '_assembled' not in big.__dict__
    assert lattice_edge_count(big.lattice) == 31623 * 31624 * 2 - 31624 - 31623
    assert plt.get_fignums() == figures
    # No thumbnail beyond two dimensions either.
    assert '<svg' not in lc.Lattice((3, 3, 3))._repr_html_()


def test_graph_displays():
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.cycle_graph(5), references=[0])
    gains = lc.GraphGains(graph, 1.0, 0.5)
    page = lc.Formation(graph, gains)._repr_html_()
    assert 'Formation' in page and '>4<' in page and '<svg' not in page
    assert 'GraphGains' in gains._repr_html_()
    assert '>5<' in graph._repr_html_()


def test_profile_gains_display_skips_functions():
    lattice = lc.Lattice((11, 4))
    gains = lc.profile_gains(lattice, forward=lambda x1, x2: 1 + 0.1 * x1, backward=1.0,
                             damping=0.5)
    page = gains._repr_html_()
    assert 'profile' in page and 'lambda' not in page and 'function' not in page


# -- responses -------------------------------------------------------------------------------
def response(outputs, traces=None):
    t = np.linspace(0.0, 1.0, 11)
    rng = np.random.default_rng(1234)
    shape = (outputs, t.size) if traces is None else (outputs, traces, t.size)
    return FormationResponse(t, rng.standard_normal(shape), issiso=False,
                             output_labels=[f"e[{i}]" for i in range(outputs)])


def test_many_outputs_plot_the_envelope():
    resp = response(25)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        cplt = resp.plot()
    assert cplt.axes.shape == (1, 1)
    edge = cplt.axes[0, 0].collections[0].get_paths()[0].vertices[:, 1]
    # The band runs along the pointwise maximum and minimum over the 25 outputs.
    for extreme in (resp.outputs.max(axis=0), resp.outputs.min(axis=0)):
        assert all(np.any(np.abs(edge - value) < 1e-12) for value in extreme)
    assert 'envelope of 25 vehicles' in [t.get_text() for t in cplt.legend.get_texts()]


def test_few_outputs_or_python_control_options_plot_python_controls_way():
    assert response(4).plot().axes.shape == (4, 1)
    assert response(8).plot(envelope=False).axes.shape == (8, 1)
    assert response(8).plot(plot_inputs=False).axes.shape == (8, 1)
    assert response(3).plot(envelope=True).axes.shape == (1, 1)
    with pytest.raises(TypeError, match=r"only the keywords ax, outputs and max_traces; got "
                                        r"0 positional argument\(s\) and keyword\(s\) "
                                        r"\['title'\]"):
        response(8).plot(envelope=True, title='x')


def test_envelope_options_pass_through():
    fig, ax = plt.subplots()
    cplt = response(30).plot(ax=ax, outputs=range(10), max_traces=20)
    assert cplt.axes[0, 0] is ax and len(cplt.lines[0, 0]) == 10


def test_multi_trace_envelope_labels():
    resp = response(6, traces=2)
    cplt = resp.plot()
    labels = [t.get_text() for t in cplt.legend.get_texts()]
    assert labels[0] == 'envelope of 12 traces'
    assert labels[1].startswith('e[0], ')


def test_package_responses_plot_the_envelope():
    f = lc.lattice_formation((6, 5), k0=0.01, b0=0.05)
    resp = lc.initial_response(f, np.linspace(0, 50, 51), initial_state='random', rng=1234)
    if not isinstance(resp, FormationResponse):
        pytest.skip('lattice_control.timeresp builds plain control.TimeResponseData')
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        cplt = resp.plot()
    assert cplt.axes.shape == (1, 1)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')       # python-control's cramped 25 panels
        assert resp.plot(envelope=False).axes.shape == (25, 1)
