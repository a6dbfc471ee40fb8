"""Gain sensitivities against finite differences of dense references (lattice_control.sensitivity)."""

import warnings

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

import lattice_control as lc
from lattice_control import _sensitivity
from lattice_control.sensitivity import gain_sensitivity
from design_cases import (B0, B0_LIGHT, K0, REFERENCES, SHAPES, dense_gain_peaks, dense_margin,
                          perturbed, random_gains, slycot_hinf, used_entries)


# -- sensitivities against finite differences of the dense references ---------------------------
@given(shape=st.sampled_from(SHAPES), references=st.sampled_from(REFERENCES),
       seed=st.integers(0, 10**6), spread=st.sampled_from([0.0, 0.4]))
def test_margin_sensitivity_matches_dense_finite_differences(shape, references, seed, spread):
    if len(shape) == 1 and references == ['x1+', 'x2-']:
        references = ['x1+', 'x1-']
    assume(not (references == 'all' and min(shape) < 3))     # no vehicles left
    lattice = lc.Lattice(shape, references=references)
    assume(lattice.N >= 2)
    rng = np.random.default_rng(seed)
    gains = random_gains(lattice, rng, 0.5 * K0, damping_spread=spread)
    formation = lc.Formation(lattice, gains)
    values = np.sort(np.linalg.eigvals(formation.state_matrix().toarray()).real)[::-1]
    assume(values[0] - values[1] > 1e-6)          # a simple, isolated least stable mode
    sens = gain_sensitivity(formation, 'margin')
    assert np.isclose(sens.value, dense_margin(formation), rtol=1e-10)
    h = 1e-7
    for which, axis, index in used_entries(lattice, rng, 6):
        fd = (dense_margin(lc.Formation(lattice, perturbed(gains, which, axis, index, h)))
              - dense_margin(lc.Formation(lattice, perturbed(gains, which, axis, index, -h)))) \
            / (2 * h)
        analytic = sens.damping[index] if which == 'damping' else \
            getattr(sens, which)[axis][index]
        # Central differences: O(h^2) truncation, rounding ~1e-16 / h of the margin.
        assert analytic == pytest.approx(fd, rel=1e-5, abs=1e-7), (which, axis, index)


@settings(max_examples=30)
@given(shape=st.sampled_from([(5,), (3, 3), (4, 3)]), seed=st.integers(0, 10**6),
       spread=st.sampled_from([0.0, 0.4]), b0=st.sampled_from([B0, B0_LIGHT]))
def test_hinf_sensitivity_matches_slycot_finite_differences(shape, seed, spread, b0):
    lattice = lc.Lattice(shape)
    rng = np.random.default_rng(seed)
    gains = random_gains(lattice, rng, 0.5 * K0, damping_spread=spread, b0=b0)
    formation = lc.Formation(lattice, gains)
    peaks = dense_gain_peaks(formation, 96)
    assume(len(peaks) < 2 or peaks[1] < 0.99 * peaks[0])   # one dominant peak
    sens = gain_sensitivity(formation, 'hinf')
    reference = slycot_hinf(formation)
    assert sens.value == pytest.approx(reference, rel=1e-9)
    h = 1e-7
    for which, axis, index in used_entries(lattice, rng, 4):
        up = slycot_hinf(lc.Formation(lattice, perturbed(gains, which, axis, index, h)))
        down = slycot_hinf(lc.Formation(lattice, perturbed(gains, which, axis, index, -h)))
        analytic = sens.damping[index] if which == 'damping' else \
            getattr(sens, which)[axis][index]
        # AB13DD's 1e-12 relative accuracy of gamma ~ 1e3 over 2h: 1e-2 absolute.
        assert analytic == pytest.approx((up - down) / (2 * h), rel=1e-5, abs=5e-2)


def test_profile_sensitivity_is_the_derivative_of_a_profile_value():
    """Moving k_1^f(x_1) at one i_1 for all i_2 at once: the sum over the other axis."""
    lattice = lc.Lattice((6, 4))
    rng = np.random.default_rng(1234)
    gains = lc.Gains(lattice, [K0 + 0.005 * rng.uniform(-1, 1, (6, 1)),
                               K0 + 0.005 * rng.uniform(-1, 1, (1, 4))],
                     [K0 + 0.005 * rng.uniform(-1, 1, (6, 1)),
                      K0 + 0.005 * rng.uniform(-1, 1, (1, 4))], B0)
    formation = lc.Formation(lattice, gains)
    sens = gain_sensitivity(formation)                      # structured (separable)
    dense = gain_sensitivity(formation, solver='dense')
    for d in range(2):
        np.testing.assert_allclose(sens.forward[d], dense.forward[d], rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(sens.backward[d], dense.backward[d], rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(sens.damping, dense.damping, rtol=1e-6, atol=1e-12)
    dforward, _ = sens.profile(0)
    h = 1e-7
    for a in (0, 2, 4):
        shifted = []
        for s in (h, -h):
            f0 = np.array(gains.forward[0])
            f0[a] += s
            shifted.append(dense_margin(lc.Formation(
                lattice, lc.Gains(lattice, [f0, gains.forward[1]], gains.backward, B0))))
        assert dforward[a] == pytest.approx((shifted[0] - shifted[1]) / (2 * h), rel=1e-5)


def test_sparse_pieces_match_dense_pieces():
    lattice = lc.Lattice((7, 5))
    rng = np.random.default_rng(1234)
    for spread in (0.0, 0.3):
        formation = lc.Formation(lattice, random_gains(lattice, rng, 0.005, spread))
        damping = spread > 0
        dense = _sensitivity.dense_margin_pieces(formation, 3, damping)
        sparse = _sensitivity.sparse_margin_pieces(formation, 3, damping)
        for a, b in zip(dense, sparse):
            assert a.value == pytest.approx(b.value, rel=1e-10)
            for d in range(2):
                scale = np.abs(a.gradient.forward[d]).max()
                np.testing.assert_allclose(a.gradient.forward[d], b.gradient.forward[d],
                                           rtol=1e-6, atol=1e-9 * scale)


def test_sensitivity_errors():
    formation = lc.lattice_formation((4, 3), k0=K0, b0=B0)
    with pytest.raises(TypeError, match="formation must be a lattice_control.Formation"):
        gain_sensitivity(formation.to_ss())
    with pytest.raises(ValueError, match="Unknown value 'h2' for quantity"):
        gain_sensitivity(formation, 'h2')
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        ungrounded = lc.lattice_formation((4, 3), k0=K0, b0=B0, references=None)
    with pytest.raises(ValueError, match="not grounded"):
        gain_sensitivity(ungrounded)
