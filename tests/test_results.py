"""Result objects behave like the numbers they carry (lattice_control._results)."""

import pickle

import numpy as np
import pytest

import lattice_control as lc


@pytest.fixture(scope='module')
def formation():
    return lc.lattice_formation((6, 5), k0=0.01, b0=0.05, eps=0.001)


def test_stability_margin_is_a_float(formation):
    m = lc.stability_margin(formation)
    dense = -np.linalg.eigvals(formation.to_ss().A).real.max()
    assert isinstance(m, float)
    assert m == pytest.approx(dense, rel=1e-9)
    assert m > 0 and 0 < m and m >= m.margin and not m < 0
    for value in (m * 2, 2 * m, m + 1, 1 - m, m / 3, m ** 2, -m, abs(m), round(m, 3)):
        assert type(value) is float
    assert 2 * m == 2 * m.margin
    assert f"{m:.3g}" == f"{dense:.3g}"
    assert f"{m}" == repr(m) == str(m)
    assert np.asarray(m).dtype == np.float64 and float(np.log(m)) == np.log(m.margin)
    assert m.value == m.margin and type(m.value) is float


def test_results_are_frozen_and_pickle(formation):
    m = lc.stability_margin(formation)
    with pytest.raises(AttributeError, match="immutable"):
        m.method = 'dense'
    h = lc.hinfnorm(formation)
    with pytest.raises(AttributeError, match="immutable"):
        h.method = 'dense'
    for result in (m, h, lc.H2Norm(2.0, method='structured')):
        again = pickle.loads(pickle.dumps(result))
        assert type(again) is type(result) and again == result
        assert again.method == result.method and repr(again) == repr(result)
    assert pickle.loads(pickle.dumps(m)).eigenvalue == m.eigenvalue


def test_hinfnorm_unpacks_like_linfnorm_and_acts_as_its_gain(formation):
    import control as ct
    h = lc.hinfnorm(formation)
    gpeak, fpeak = ct.linfnorm(formation.to_ss(), 1e-12)
    gain, frequency = h
    assert gain == pytest.approx(gpeak, rel=1e-8) and len(h) == 2
    assert float(h) == h.gain == h.value == gain and h.frequency == frequency
    # Arithmetic acts on the gain, never tuple repetition or concatenation.
    assert 2 * h == h * 2 == 2 * gain and h + 1 == gain + 1 and 1 - h == 1 - gain
    assert h / 2 == gain / 2 and h ** 2 == gain ** 2 and -h == -gain
    assert h > gain / 2 and gain / 2 < h and h >= gain and h == gain and h != gain + 1
    assert f"{h:.4g}" == f"{gain:.4g}" and f"{h}" == repr(h)
    assert float(20 * np.log10(h)) == pytest.approx(20 * np.log10(gain))
    assert np.asarray(h).shape == () and max(h, gain / 2) is h
    with pytest.raises(TypeError):
        h + (1, 2)


def test_unknown_result_attributes_are_refused():
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.H2Norm(1.0, methd='structured')
