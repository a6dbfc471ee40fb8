"""Scaling studies of gain designs (lattice_control.studies)."""

import numpy as np
import pytest

import lattice_control as lc
from lattice_control.design import design_gains
from lattice_control.studies import scaling_study
from design_cases import B0, K0


def test_scaling_study_uses_the_package_values():
    study = scaling_study([(6, 3), (11, 3)], {
        'paper': lambda lat: lc.mistuned_gains(lat, K0, B0, 0.002),
        'designed': design_gains((6, 3), K0, B0, 0.002, parametrization='profile')})
    f = lc.lattice_formation((11, 3), k0=K0, b0=B0, eps=0.002)
    assert study.margin['paper'][1] == lc.stability_margin(f).margin
    assert study.hinf['paper'][1] == lc.hinfnorm(f).gain
    np.testing.assert_allclose(study.margin['designed'], study.margin['paper'], rtol=1e-12)
    assert study.N.tolist() == [15, 30]
    assert 'ScalingStudy' in repr(study)
    table = study.to_pandas()
    assert list(table.columns[:3]) == ['N', 'n1', 'margin paper']


def test_scaling_study_errors():
    with pytest.raises(TypeError, match="designs must be a non-empty dict"):
        scaling_study([(4, 3)], [])
    with pytest.raises(TypeError, match="design 'x' must be a callable, Gains or GainDesign"):
        scaling_study([(4, 3)], {'x': 3})


def test_scaling_study_progress_counts_pairs():
    calls = []
    scaling_study([5, 7], {'a': lambda lat: lc.symmetric_gains(lat, K0, B0),
                           'b': lambda lat: lc.mistuned_gains(lat, K0, B0, 0.002)},
                  hinf=False, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]
    with pytest.raises(TypeError, match='progress must be None, True, False or a callable'):
        scaling_study([5], {'a': lambda lat: lc.symmetric_gains(lat, K0, B0)}, progress=3)
