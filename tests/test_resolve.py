"""The resolver: every input kind to one model, the signal labels, and its cost."""

import time

import control as ct
import numpy as np
import pytest

import lattice_control as lc
from lattice_control import _resolve


def expected_labels(N, inputs, outputs, velocity, Ds):
    """The documented signal names, written out independently of the package."""
    def name(prefix, i, c):
        return f"{prefix}[{i}]" if Ds == 1 else f"{prefix}[{i},{c}]"
    states, ins, outs = [], [], []
    for c in range(Ds):
        states += [name('p', i, c) for i in range(N)] + [name('v', i, c) for i in range(N)]
        ins += [name('w', i, c) for i in inputs]
        outs += [name('e', i, c) for i in outputs]
        if velocity:
            outs += [name('edot', i, c) for i in outputs]
    return states, ins, outs


@pytest.mark.parametrize('inputs, outputs, velocity, Ds', [
    (None, None, False, 1), ([1, 3], [0], True, 1), ([2], [0, 3], False, 3)])
def test_labels_of_statespace_and_resolver_agree_with_the_convention(inputs, outputs,
                                                                     velocity, Ds):
    f = lc.lattice_formation((3, 2), k0=1.0, b0=0.5)        # N = 4 vehicles
    sys = f.to_ss(disturbance_vehicles=inputs, output_vehicles=outputs,
                  velocity_outputs=velocity, spatial_dim=Ds)
    every = list(range(f.N))
    states, ins, outs = expected_labels(f.N, every if inputs is None else inputs,
                                        every if outputs is None else outputs, velocity, Ds)
    assert (sys.state_labels, sys.input_labels, sys.output_labels) == (states, ins, outs)
    model = _resolve.resolve(sys)
    assert (model.state_labels, model.input_labels, model.output_labels) == \
        (states, ins, outs)
    assert (model.nstates, model.ninputs, model.noutputs) == \
        (sys.nstates, sys.ninputs, sys.noutputs)


def test_formation_resolves_without_vehicle_arrays():
    f = lc.lattice_formation((31624, 31623), k0=0.01, b0=0.5)    # 10^9 vehicles
    model = _resolve.resolve(f)
    assert model.formation is f and model.sys is f and not model.foreign
    assert model.inputs is None and model.outputs is None
    assert model.full_inputs and model.full_outputs and not model.empty
    assert (model.velocity, model.spatial_dim, model.continuous) == (False, 1, True)
    assert model.nstates == 2 * f.N


def test_formation_with_options_equals_the_statespace_built_with_them():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)
    model = _resolve.resolve(f, disturbance_vehicles=[0, 5], velocity_outputs=True,
                             spatial_dim=2)
    sys = f.to_ss(disturbance_vehicles=[0, 5], velocity_outputs=True, spatial_dim=2)
    dense = model.state_space()
    for name in 'ABCD':
        np.testing.assert_array_equal(getattr(dense, name), getattr(sys, name))
    assert dense.input_labels == sys.input_labels == model.input_labels
    assert model.state_space() is dense                # built once
    with pytest.raises(ValueError, match="spatial_dim must be an integer >= 1, got "
                                         "spatial_dim=0"):
        _resolve.resolve(f, spatial_dim=0)


def test_package_statespace_resolves_to_its_formation_and_options():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)
    sys = f.to_ss(output_vehicles=[1, 2], velocity_outputs=True, spatial_dim=2)
    model = _resolve.resolve(sys)
    assert model.formation is f and model.sys is sys and model.state_space() is sys
    assert model.full_inputs and not model.full_outputs
    np.testing.assert_array_equal(model.outputs, [1, 2])
    assert (model.velocity, model.spatial_dim, model.name) == (True, 2, sys.name)
    # An explicit list of every vehicle is every vehicle.
    assert _resolve.resolve(f.to_ss(output_vehicles=list(range(f.N)))).full_outputs
    with pytest.raises(TypeError, match="velocity_outputs cannot be given with a StateSpace"):
        _resolve.resolve(sys, velocity_outputs=True)


def test_changed_or_copied_systems_are_foreign():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)
    sys = f.to_ss()
    sys.A = sys.A.copy()                               # rebinding: the structure is unknown
    assert _resolve.resolve(sys).foreign
    copy = ct.ss(f.to_ss())
    model = _resolve.resolve(copy)
    assert model.foreign and model.formation is None and model.state_space() is copy
    assert model.output_labels == copy.output_labels and model.nstates == copy.nstates
    with pytest.raises(TypeError, match="spatial_dim need a lattice_control Formation"):
        _resolve.resolve(copy, spatial_dim=2)


def test_other_systems_and_objects():
    tf = ct.tf([1], [1, 1])
    with pytest.raises(TypeError, match="sys must be a lattice_control.Formation or a "
                                        "control.StateSpace, got TransferFunction"):
        _resolve.resolve(tf)
    model = _resolve.resolve(tf, systems=(ct.LTI,), expected='an LTI system')
    assert model.foreign and model.nstates == 1
    with pytest.raises(TypeError, match="data must be an LTI system, got str"):
        _resolve.resolve('f', name='data', systems=(ct.LTI,), expected='an LTI system')
    discrete = _resolve.resolve(ct.ss([[0.5]], [[1]], [[1]], 0, dt=0.1))
    assert not discrete.continuous and discrete.dt == 0.1


def test_every_analysis_reads_the_same_model():
    # The same package system through each analysis: the subsets it was built with count.
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)
    sys = f.to_ss(disturbance_vehicles=[0], output_vehicles=[8])
    assert lc.stability_margin(sys) == lc.stability_margin(f)
    dense = ct.ss(sys)                                 # foreign: python-control's path
    assert lc.hinfnorm(sys).gain == pytest.approx(ct.linfnorm(dense)[0], rel=1e-9)
    t = np.linspace(0, 5, 11)
    resp = lc.step_response(sys, t)
    assert resp.output_labels == ['e[8]'] and resp.input_labels == ['w[0]']
    np.testing.assert_allclose(resp.outputs, ct.step_response(dense, t).outputs, atol=1e-12)
    np.testing.assert_array_equal(lc.pde_eigenvalues(sys, nbasis=4),
                                  lc.pde_eigenvalues(f, nbasis=4))


def _best(call, repeats):
    best = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return best


def test_resolving_costs_under_one_percent_of_the_cheapest_analysis_at_8192_states():
    sys = lc.formation_ss((65, 64), k0=0.01, b0=0.5)
    assert sys.nstates == 8192
    lc.stability_margin(sys)                           # warm caches of the formation
    margin = _best(lambda: lc.stability_margin(sys), 30)
    resolve = _best(lambda: _resolve.resolve(sys), 300)
    assert resolve < 0.01 * margin, (resolve, margin)
