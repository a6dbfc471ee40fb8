"""The one place of every size limit: documented, exported, and read when called."""

import re

import numpy as np
import pytest

import lattice_control as lc
from lattice_control import (_display, _h2, _hinf, _limits, _sensitivity, _verdicts, plotting,
                             stability, statesp, sysnorm, timeresp)


def _limit_names():
    return sorted(name for name in vars(_limits) if re.fullmatch(r'[A-Z][A-Z0-9_]*', name)
                  and name not in ('LIMITS', 'UNITS'))


def test_every_limit_is_documented_with_unit_and_reason():
    names = _limit_names()
    assert names == sorted(_limits.LIMITS)
    for name in names:
        value = getattr(_limits, name)
        unit, reason = _limits.LIMITS[name]
        assert isinstance(value, int) and value > 0, name
        assert unit in _limits.UNITS, name
        assert reason and '\n' not in reason, name
        assert f"``{name}``" in _limits.__doc__, name


@pytest.mark.parametrize('module, public, name', [
    (statesp, 'DENSE_MAX_STATES', 'DENSE_MAX_STATES'),
    (stability, 'MODE_SHAPE_MAX_NODES', 'MODE_SHAPE_MAX_NODES'),
    (timeresp, 'DENSE_AUTO_STATES', 'DENSE_AUTO_STATES'),
    (plotting, 'EIGENVALUE_PLOT_ALL_STATES', 'EIGENVALUE_PLOT_ALL_STATES'),
    (_display, 'PANEL_MAX_OUTPUTS', 'PANEL_MAX_OUTPUTS'),
])
def test_public_names_read_the_one_place(monkeypatch, module, public, name):
    assert getattr(module, public) == getattr(_limits, name)
    monkeypatch.setattr(_limits, name, 7)
    assert getattr(module, public) == 7
    with pytest.raises(AttributeError, match=f"has no attribute 'NO_{public}'"):
        getattr(module, f"NO_{public}")


def test_package_namespace_exports_the_public_limits():
    assert (lc.DENSE_MAX_STATES, lc.MODE_SHAPE_MAX_NODES, lc.DENSE_AUTO_STATES) == \
        (8192, 10_000_000, 800)


def test_norm_limits_patched_in_limits(monkeypatch):
    # The norms' cores read their cut-offs from _limits when called: no copies to drift.
    for module in (sysnorm, _hinf, _h2, _verdicts):
        for name in ('_DENSE_VEHICLES', '_EXPLICIT_MAX', '_TRIDIAGONAL_SCAN_LAPACK',
                     '_CERTIFY_MAX_STATES', '_CLOSED_FORM_AXIS', '_SPECTRUM_MAX_LENGTH',
                     '_DENSE_STABILITY_VEHICLES'):
            assert not hasattr(module, name), (module.__name__, name)
    assert not hasattr(stability, '_RESCUE_DENSE_STATES')
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, eps=0.2)      # case (b), 3-node axis
    assert lc.hinfnorm(f).certified is True
    monkeypatch.setattr(_limits, 'NORM_CERTIFY_MAX_STATES', 5)
    assert lc.hinfnorm(f).certified is False


def test_dense_statespace_limit_patched_in_limits(monkeypatch):
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)     # 18 states
    assert f.to_ss().nstates == 18
    monkeypatch.setattr(_limits, 'DENSE_MAX_STATES', 17)
    with pytest.raises(lc.FormationTooLargeError, match="more than max_states=17"):
        f.to_ss()
    with pytest.raises(ValueError, match="more than DENSE_MAX_STATES=17 states"):
        lc.stability_margin(f, method='dense')


def test_margin_auto_dense_limit_patched_in_limits(monkeypatch):
    # References as explicit nodes: not separable, so 'auto' picks by size.
    lattice = lc.Lattice((4, 3), references=[9, 10, 11, 5])
    f = lc.Formation(lattice, lc.symmetric_gains(lattice, 1.0, 0.5))
    assert lc.stability_margin(f).method == 'dense'
    monkeypatch.setattr(_limits, 'MARGIN_AUTO_DENSE_STATES', 10)
    result = lc.stability_margin(f)
    assert result.method == 'sparse'
    dense = np.linalg.eigvals(f.state_matrix().toarray())
    assert result.margin == pytest.approx(-dense.real.max(), rel=1e-10)


def test_mode_shape_limit_patched_in_limits(monkeypatch):
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)
    monkeypatch.setattr(_limits, 'MODE_SHAPE_MAX_NODES', 11)
    with pytest.raises(ValueError, match="MODE_SHAPE_MAX_NODES=11"):
        lc.stability_margin(f, mode_shape=True)


def test_time_response_limits_patched_in_limits(monkeypatch):
    lattice = lc.Lattice((4, 3))
    f = lc.Formation(lattice, lc.Gains(lattice, 1.0, 1.0, np.linspace(1, 2, 12).reshape(4, 3)))
    model = timeresp._model(f)
    assert timeresp._solver(model, 'auto').name == 'dense'
    monkeypatch.setattr(_limits, 'DENSE_AUTO_STATES', 4)
    assert timeresp._solver(model, 'auto').name == 'sparse'
    monkeypatch.setattr(_limits, 'STEP_MAX_TRACE_VALUES', 10)
    with pytest.raises(ValueError, match="step_response would return"):
        lc.step_response(f, np.linspace(0, 1, 3))


def test_plot_and_display_limits_patched_in_limits(monkeypatch):
    f = lc.lattice_formation((12, 11), k0=1.0, b0=0.5)    # 242 states
    assert plotting._eigenvalues('eigenvalues', f, None).size == 242
    monkeypatch.setattr(_limits, 'EIGENVALUE_PLOT_ALL_STATES', 10)
    assert plotting._eigenvalues('eigenvalues', f, None).size == 200   # the 200 rightmost
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)
    assert _display.lattice_svg(f.lattice) != ''
    monkeypatch.setattr(_limits, 'THUMBNAIL_MAX_NODES', 11)
    assert _display.lattice_svg(f.lattice) == ''


def test_sensitivity_limits_patched_in_limits(monkeypatch):
    lattice = lc.Lattice((4, 3), references=[9, 10, 11, 5])
    f = lc.Formation(lattice, lc.symmetric_gains(lattice, 1.0, 0.5))
    assert _sensitivity.margin_solver(f, 'auto', False, False) == 'dense'
    monkeypatch.setattr(_limits, 'SENSITIVITY_AUTO_DENSE_VEHICLES', 3)
    assert _sensitivity.margin_solver(f, 'auto', False, False) == 'sparse'
    monkeypatch.setattr(_limits, 'SENSITIVITY_DENSE_MAX_VEHICLES', 3)
    with pytest.raises(ValueError, match="solver='dense' is limited to N <= 3 vehicles"):
        _sensitivity.margin_solver(f, 'dense', False, False)


def test_model_and_norm_limits_patched_in_limits(monkeypatch):
    # The follow-up models' per-mode maxima: enumerated (certified) up to
    # MODAL_ENUMERATE_MAX eigenvalues, sampled beyond.
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, velocity='relative', lag=0.2)
    assert lc.hinfnorm(f).certified is True
    monkeypatch.setattr(_limits, 'MODAL_ENUMERATE_MAX', 5)
    assert lc.hinfnorm(f).certified is False
    monkeypatch.setattr(_limits, 'DELAY_STABILITY_VEHICLES', 3)
    monkeypatch.setattr(_limits, 'DELAY_SPARSE_STABILITY_VEHICLES', 3)
    g = lc.lattice_formation((3, 2), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, eps_v=0.1,
                             delay=0.1)
    with pytest.raises(lc.MethodNotApplicableError, match="DELAY_STABILITY_VEHICLES=3"):
        lc.hinfnorm(g)
    monkeypatch.setattr(_limits, 'H2_MAX_TERMS', 8)               # N = 9
    with pytest.raises(lc.FormationTooLargeError, match="more than H2_MAX_TERMS=8"):
        lc.h2norm(f)


def test_dense_stability_limit_patched_in_limits(monkeypatch):
    # Direction-dependent gains (not symmetrisable): stability from the dense eigenvalues
    # of L up to NORM_DENSE_STABILITY_VEHICLES, else from the stability margin.
    lattice = lc.Lattice((4, 3), references='x1-')
    rng = np.random.default_rng(1234)
    k = [rng.uniform(0.5, 1.5, lattice.shape) for _ in range(4)]
    f = lc.Formation(lattice, lc.Gains(lattice, k[:2], k[2:], 0.5))
    calls = []
    original = sysnorm.stability_margin
    monkeypatch.setattr(sysnorm, 'stability_margin',
                        lambda *args, **kw: calls.append(1) or original(*args, **kw))
    first = lc.hinfnorm(f)
    assert calls == []
    monkeypatch.setattr(_limits, 'NORM_DENSE_STABILITY_VEHICLES', 5)
    assert lc.hinfnorm(f).gain == first.gain and calls == [1]
