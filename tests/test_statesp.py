import time

import control as ct
import numpy as np
import pytest
from hypothesis import given, strategies as st

import lattice_control as lc


def test_model_matrices_and_labels():
    f = lc.lattice_formation((4, 3), k0=0.5, b0=0.2, eps=0.1)
    sys = f.to_ss(name='f43')
    N = f.N
    L = f.laplacian.toarray()
    assert np.array_equal(sys.A, np.block([[np.zeros((N, N)), np.eye(N)],
                                           [-L, -0.2 * np.eye(N)]]))
    assert np.array_equal(sys.B, np.vstack([np.zeros((N, N)), np.eye(N)]))
    assert np.array_equal(sys.C, np.hstack([np.eye(N), np.zeros((N, N))]))
    assert np.array_equal(sys.D, np.zeros((N, N)))
    assert sys.state_labels[:2] == ['p[0]', 'p[1]'] and sys.state_labels[N] == 'v[0]'
    assert sys.input_labels == [f'w[{i}]' for i in range(N)]
    assert sys.output_labels == [f'e[{i}]' for i in range(N)]
    assert sys.name == 'f43'


def test_subsets_and_velocity_outputs():
    f = lc.lattice_formation((5, 2), k0=1.0, b0=1.0)
    sys = f.to_ss(disturbance_vehicles=[3, 1], output_vehicles=[0, 7], velocity_outputs=True)
    assert sys.input_labels == ['w[3]', 'w[1]']
    assert sys.output_labels == ['e[0]', 'e[7]', 'edot[0]', 'edot[7]']
    full = f.to_ss(velocity_outputs=True)
    N = f.N
    rows = [0, 7, N + 0, N + 7]
    assert np.array_equal(sys.C, full.C[rows]) and np.array_equal(sys.B, full.B[:, [3, 1]])
    with pytest.raises(ValueError, match=r'output_vehicles must be vehicle numbers in 0..7, '
                                         r'got 8'):
        f.to_ss(output_vehicles=[8])
    with pytest.raises(ValueError, match='must not repeat'):
        f.to_ss(disturbance_vehicles=[1, 1])


@given(st.integers(1, 3), st.integers(2, 4), st.integers(1, 3))
def test_spatial_copies_are_block_diagonal(spatial_dim, n1, n2):
    f = lc.lattice_formation((n1, n2), k0=1.0, b0=0.5, eps=0.2)
    one = f.to_ss()
    many = f.to_ss(spatial_dim=spatial_dim)
    n = one.nstates
    for c in range(spatial_dim):
        block = slice(c * n, (c + 1) * n)
        assert np.array_equal(many.A[block, block], one.A)
        off = np.ones(many.nstates, dtype=bool)
        off[block] = False
        assert not many.A[block][:, off].any()
    if spatial_dim > 1:
        assert many.input_labels[0] == 'w[0,0]' and many.output_labels[-1] == \
            f'e[{f.N - 1},{spatial_dim - 1}]'


def test_python_control_interoperation():
    sys = lc.formation_ss((3, 2), k0=1.0, b0=1.0)
    N = sys.ninputs
    gain = 0.1 * np.eye(N)
    # ct.feedback and ct.series give the textbook matrices (python-control 0.10.2 renames
    # their signals to u[i], y[i]; name-based ct.interconnect keeps ours).
    closed = ct.feedback(sys, gain)
    assert np.allclose(closed.A, sys.A - sys.B @ gain @ sys.C)
    series = ct.series(sys, 2 * np.eye(N))
    assert np.allclose(series.C, 2 * sys.C)
    controller = ct.ss([], [], [], -gain, inputs=sys.output_labels,
                       outputs=[f'u[{i}]' for i in range(N)], name='K')
    summer = ct.summing_junction(inputs=['d', 'u'], outputs='w', dimension=N, name='sum')
    loop = ct.interconnect([sys, controller, summer], inputs=[f'd[{i}]' for i in range(N)],
                           outputs=sys.output_labels)
    assert loop.output_labels == sys.output_labels
    assert np.allclose(np.sort(np.linalg.eigvals(loop.A)), np.sort(np.linalg.eigvals(closed.A)))
    step = ct.step_response(sys, timepts=np.linspace(0, 5, 11), input=0, squeeze=True)
    assert step.output_labels == sys.output_labels and step.outputs.shape == (4, 11)
    assert {'w[0]', 'e[0]', 'e[3]'} <= set(step.to_pandas().columns)
    # The DC gain of G_we is L^{-1} (steady state of p'' + b p' + L p = w).
    L = lc.formation_model(sys).formation.laplacian.toarray()
    assert np.allclose(ct.dcgain(sys), np.linalg.inv(L))


def test_formation_model_is_dropped_when_matrices_change():
    sys = lc.formation_ss(4, k0=1.0, b0=1.0)
    assert lc.formation_model(sys) is not None
    # The matrices are read-only: an edit in place is refused, a replaced matrix makes the
    # system foreign (its structure can no longer be trusted).
    with pytest.raises(ValueError, match="read-only"):
        sys.A[0, 0] = 1.0
    assert lc.formation_model(sys) is not None
    edited = sys.A.copy()
    edited[0, 0] = 1.0
    sys.A = edited
    assert lc.formation_model(sys) is None


def test_dense_conversion_refuses_large_formations_quickly():
    f = lc.lattice_formation((101, 1000), k0=1.0, b0=1.0)
    start = time.perf_counter()
    with pytest.raises(lc.FormationTooLargeError,
                       match=r'200000 states \(N=100000 vehicles.*formation.laplacian'):
        f.to_ss()
    assert time.perf_counter() - start < 1.0     # nothing N^2-sized was attempted
    assert '_assembled' not in f.__dict__
    with pytest.raises(ValueError, match='more than max_states=8'):
        lc.formation_ss(6, k0=1.0, b0=1.0, max_states=8)


def test_formation_ss_errors():
    with pytest.raises(TypeError, match=r'unrecognized keyword\(s\): velocity_output'):
        lc.formation_ss(4, k0=1.0, b0=1.0, velocity_output=True)
    with pytest.raises(ValueError, match='spatial_dim must be an integer >= 1'):
        lc.formation_ss(4, k0=1.0, b0=1.0, spatial_dim=0)
    with pytest.raises(ValueError, match=r'eps must be in \[0, k0\)'):
        lc.formation_ss(4, k0=1.0, b0=1.0, eps=2.0)


@pytest.mark.parametrize('flag, rows', [(True, 8), (False, 4), (np.bool_(True), 8)])
def test_velocity_outputs_is_a_flag(flag, rows):
    assert lc.formation_ss(5, k0=1.0, b0=1.0, velocity_outputs=flag).noutputs == rows


@pytest.mark.parametrize('flag', ['no', 'yes', 1, 0, None, np.array([True])])
def test_velocity_outputs_refuses_other_values(flag):
    with pytest.raises(TypeError, match='velocity_outputs must be True or False, got '
                                        'velocity_outputs='):
        lc.formation_ss(5, k0=1.0, b0=1.0, velocity_outputs=flag)


def test_integer_options_accept_integral_values_only():
    assert lc.formation_ss(3, k0=1.0, b0=1.0, spatial_dim=np.int64(2)).nstates == 8
    assert lc.formation_ss(3, k0=1.0, b0=1.0, spatial_dim=2.0).nstates == 8
    assert lc.formation_ss(3, k0=1.0, b0=1.0, output_vehicles=1.0).output_labels == ['e[1]']
    assert lc.formation_ss(3, k0=1.0, b0=1.0, output_vehicles=np.array([1.0, 0.0])
                           ).output_labels == ['e[1]', 'e[0]']
    for value in (True, '2', 2.5):
        with pytest.raises(TypeError, match=r'spatial_dim must be an integer >= 1, got '
                                            r'spatial_dim='):
            lc.formation_ss(3, k0=1.0, b0=1.0, spatial_dim=value)
    with pytest.raises(TypeError, match='max_states must be an integer >= 0, got max_states=True'):
        lc.formation_ss(3, k0=1.0, b0=1.0, max_states=True)
    with pytest.raises(ValueError, match='max_states must be an integer >= 0, got max_states=-1'):
        lc.formation_ss(3, k0=1.0, b0=1.0, max_states=-1)
    for value in ([True], [0.5], 'a', [[0]]):
        with pytest.raises(TypeError, match='disturbance_vehicles must be a 1-D sequence of '
                                            'vehicle numbers'):
            lc.formation_ss(3, k0=1.0, b0=1.0, disturbance_vehicles=value)
    with pytest.raises(TypeError, match='name must be a string or None, got name=3'):
        lc.formation_ss(3, k0=1.0, b0=1.0, name=3)


def test_empty_vehicle_subsets():
    sys = lc.formation_ss((3, 2), k0=1.0, b0=1.0, disturbance_vehicles=[])
    assert sys.ninputs == 0 and sys.noutputs == 4
    assert lc.formation_ss((3, 2), k0=1.0, b0=1.0, output_vehicles=[]).noutputs == 0
    with pytest.raises(ValueError, match=r'disturbance_vehicles=\[\] with a single output is a '
                                         r'system python-control cannot represent'):
        lc.formation_ss((3, 2), k0=1.0, b0=1.0, disturbance_vehicles=[], output_vehicles=[2])


def test_package_systems_are_named_state_space_subclasses():
    f = lc.lattice_formation((4, 3), k0=0.5, b0=0.2)
    sys = f.to_ss()
    assert isinstance(sys, lc.FormationStateSpace) and isinstance(sys, ct.StateSpace)
    assert sys.name.startswith('formation 4x3')
    assert f.to_ss().name != sys.name
    assert lc.formation_model(sys).formation is f
    assert len(repr(sys)) < 250
    # Systems python-control derives are plain StateSpace objects without the model.
    derived = ct.feedback(sys, np.eye(sys.ninputs))
    assert type(derived) is ct.StateSpace and lc.formation_model(derived) is None
