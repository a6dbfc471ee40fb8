import matplotlib

matplotlib.use('Agg')

import control as ct  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import lattice_control as lc  # noqa: E402


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close('all')


def test_margin_plot_lines_labels_and_slopes():
    N = np.array([25.0, 100, 400, 1600])
    cplt = lc.margin_plot(N, 2.0 / N**2, formula=lambda n: 2.1 / n**2, formula_label='Thm 1')
    assert isinstance(cplt, ct.ControlPlot)
    ax = cplt.axes[0, 0]
    assert len(cplt.lines[0, 0]) == 2 and ax.get_xscale() == 'log'
    assert ax.get_xlabel() and ax.get_ylabel() == 'stability margin $S$'
    texts = [t.get_text() for t in cplt.legend.get_texts()]
    assert texts == ['computed (slope -2.00)', 'Thm 1 (slope -2.00)']
    # Series can be added to the same axes.
    again = lc.margin_plot(N, 1.0 / N, ax=ax, label='square')
    assert len(ax.get_lines()) == 3 and again.figure is cplt.figure


def test_fitted_slope_uses_the_tail():
    N = np.array([1.0, 10, 100, 1000])
    y = np.array([5.0, 1.0, 0.1, 0.01])    # slope -1 over the last three points only
    assert lc.fitted_slope(N, y, tail=3) == pytest.approx(-1.0)
    with pytest.raises(ValueError, match='equal length >= 2'):
        lc.fitted_slope([1.0], [2.0])


def test_eigenvalue_and_hinf_plots():
    cplt = lc.eigenvalue_plot(np.array([-1 + 2j, -1 - 2j, -0.5]), reference=[-0.9 + 2j])
    assert len(cplt.lines[0, 0]) == 2
    assert cplt.axes[0, 0].get_xlabel() == 'real part'
    h = lc.hinf_plot([25, 100, 400], [10.0, 40.0, 160.0], label='1D')
    assert len(h.lines[0, 0]) == 1 and h.axes[0, 0].get_xlabel() == 'number of vehicles $N$'


def test_error_plot_traces_and_envelope():
    sys = lc.formation_ss((4, 3), k0=1.0, b0=1.0)
    rng = np.random.default_rng(1234)
    response = ct.initial_response(sys, np.linspace(0, 10, 101),
                                   rng.uniform(-0.01, 0.01, sys.nstates))
    cplt = lc.error_plot(response)
    assert len(cplt.lines[0, 0]) == 9
    assert cplt.axes[0, 0].get_xlabel() == 'time $t$'
    envelope = lc.error_plot(response, max_traces=4)
    assert len(envelope.lines[0, 0]) == 5
    assert len(envelope.axes[0, 0].collections) == 1


def test_lattice_plot_marks_references_and_arrows():
    lat = lc.Lattice((3, 3))
    f = lc.Formation(lat, lc.mistuned_gains(lat, 0.01, 0.5, 0.001))
    cplt = lc.lattice_plot(f)
    ax = cplt.axes[0, 0]
    assert len(cplt.lines[0, 0]) == len(lat.edges())
    # One arrow per directed edge leaving a vehicle:
    directed = sum(lat.neighbors(int(n), a, d) >= 0 for n in lat.vehicle_nodes
                   for a in range(2) for d in (1, -1))
    assert len(ax.texts) == directed
    assert [t.get_text() for t in cplt.legend.get_texts()] == ['vehicle', 'reference vehicle']
    with pytest.raises(ValueError, match='1-D and 2-D lattices only'):
        lc.lattice_plot(lc.Lattice((3, 3, 3)))


def test_mode_plot_blanks_references():
    lat = lc.Lattice((4, 3))
    cplt = lc.mode_plot(np.arange(lat.N, dtype=float), lat)
    image = cplt.lines[0, 0][0]
    data = image.get_array()
    assert data.shape == (3, 4) and data.mask[:, -1].all() and not data.mask[:, :-1].any()
    with pytest.raises(ValueError, match='one entry per vehicle'):
        lc.mode_plot(np.arange(5), lat)
