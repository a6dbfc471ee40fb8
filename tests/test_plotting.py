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


@pytest.mark.parametrize('shape', [(3, 3), (6, 5), (12,), (4, 12), (20, 3)])
def test_lattice_plot_legend_survives_a_plain_savefig(shape, tmp_path):
    lat = lc.Lattice(shape)
    cplt = lc.lattice_plot(lc.Formation(lat, lc.mistuned_gains(lat, 0.01, 0.5, 0.001)))
    cplt.figure.savefig(tmp_path / 'lattice.png')        # no bbox_inches='tight'
    renderer = cplt.figure.canvas.get_renderer()
    legend = cplt.legend.get_window_extent(renderer)
    figure = cplt.figure.bbox
    assert figure.x0 <= legend.x0 and legend.x1 <= figure.x1
    assert figure.y0 <= legend.y0 and legend.y1 <= figure.y1
    # ... and it covers no vehicle: every node is drawn outside the legend box.
    ax = cplt.axes[0, 0]
    position = lat.positions()
    if lat.ndim == 1:
        position = np.column_stack([position[:, 0], np.zeros(lat.num_nodes)])
    pixels = ax.transData.transform(position)
    assert not np.any((pixels[:, 0] > legend.x0 - 4) & (pixels[:, 0] < legend.x1 + 4)
                      & (pixels[:, 1] > legend.y0 - 4) & (pixels[:, 1] < legend.y1 + 4))


def test_eigenvalue_plot_of_a_formation_and_a_system():
    f = lc.lattice_formation((4, 3), k0=0.5, b0=0.2, eps=0.1)
    N = f.N
    L = f.laplacian.toarray()
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -0.2 * np.eye(N)]])
    expected = np.linalg.eigvals(A)

    def drawn(cplt, k=0):
        line = cplt.lines[0, 0][k]
        return line.get_xdata() + 1j * line.get_ydata()

    def same(values, reference):
        key = lambda z: (round(z.real, 9), round(z.imag, 9))  # noqa: E731
        return np.allclose(sorted(values, key=key), sorted(reference, key=key), atol=1e-10)

    cplt = lc.eigenvalue_plot(f, reference=f.to_ss())
    assert same(drawn(cplt, 0), expected) and same(drawn(cplt, 1), expected)
    # A foreign system (dense poles) and a transfer function.
    foreign = ct.ss(A, np.eye(2 * N)[:, :1], np.eye(2 * N)[:1], 0)
    assert same(drawn(lc.eigenvalue_plot(foreign)), expected)
    assert same(drawn(lc.eigenvalue_plot(ct.tf([1.0], [1.0, 3.0, 2.0]))), [-1.0, -2.0])
    # A package system with two coordinates: the eigenvalues of one copy of A.
    assert same(drawn(lc.eigenvalue_plot(f.to_ss(spatial_dim=2))), expected)
    # count: the rightmost few.
    rightmost = expected[np.argsort(-expected.real, kind='stable')][:6]
    assert np.allclose(np.sort(drawn(lc.eigenvalue_plot(f, count=6)).real),
                       np.sort(rightmost.real), atol=1e-10)
    with pytest.raises(TypeError, match='eigenvalues must be an array of complex numbers, a '
                                        'lattice_control.Formation or a python-control '
                                        'system, got str'):
        lc.eigenvalue_plot('poles')


def test_eigenvalue_plot_of_a_large_formation_draws_the_rightmost():
    big = lc.lattice_formation((1001, 1000), k0=0.01, b0=0.5)     # 2 N = 2 10^6 states
    cplt = lc.eigenvalue_plot(big, count=20)
    real = cplt.lines[0, 0][0].get_xdata()
    assert real.size == 20
    # s = -b0/2 + sqrt(b0^2/4 - lambda_min) with lambda_min the least eigenvalue of the
    # m = n1 - 1 vehicle path grounded at one end, 4 k0 sin^2(pi / (2 (2 m + 1))) in closed
    # form (the x2 axis, without references, contributes its zero eigenvalue).
    lam = 4 * 0.01 * np.sin(np.pi / (2 * (2 * 1000 + 1))) ** 2
    assert real.max() == pytest.approx(-0.25 + np.sqrt(0.0625 - lam), rel=1e-9)


def test_error_plot_labels_velocity_outputs():
    sys = lc.formation_ss(4, k0=1.0, b0=1.0, velocity_outputs=True)
    response = ct.initial_response(sys, np.linspace(0, 5, 11), np.ones(sys.nstates))
    cplt = lc.error_plot(response)
    assert 'dot' in cplt.axes[0, 0].get_ylabel()


def test_margin_plot_formula_takes_its_series_colour():
    import matplotlib.pyplot as plt
    _, ax = plt.subplots()
    N = np.array([25.0, 100.0, 400.0])
    first = lc.margin_plot(N, 1.0 / N, formula=lambda n: 1.1 / n, ax=ax, color='C3')
    second = lc.margin_plot(N, 2.0 / N, formula=lambda n: 2.1 / n, ax=ax)
    for cplt in (first, second):
        points, formula = cplt.lines[0, 0]
        assert formula.get_color() == points.get_color()
    assert first.lines[0, 0][0].get_color() != second.lines[0, 0][0].get_color()
    plt.close(ax.figure)


def test_eigenvalue_plot_of_a_lagged_formation_draws_every_state():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, lag=0.1)
    N = f.N
    I, Z = np.eye(N), np.zeros((N, N))
    A = np.block([[Z, I, Z], [Z, Z, I],
                  [-f.laplacian.toarray() / 0.1, -0.5 * I / 0.1, -I / 0.1]])
    expected = np.linalg.eigvals(A)
    cp = lc.eigenvalue_plot(f)
    drawn = cp.axes[0, 0].lines[0]
    points = np.asarray(drawn.get_xdata()) + 1j * np.asarray(drawn.get_ydata())
    assert points.size == 3 * N
    assert np.abs(points[:, None] - expected[None, :]).min(axis=1).max() < 1e-9
    with pytest.raises(lc.MethodNotApplicableError, match="eigenvalue_plot does not handle"):
        lc.eigenvalue_plot(lc.lattice_formation((4, 3), k0=1.0, b0=0.5, delay=0.1))
