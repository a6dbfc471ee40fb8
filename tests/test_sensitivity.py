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


# -- the H-infinity pieces against central differences of hinfnorm -----------------------------
def _profile_gains(lattice, rng, b0, symmetric_rest=True):
    """Separable gains: random profiles along x1, symmetric (non-uniform) ones along the rest."""
    D = lattice.ndim
    shape = lambda d: tuple(n if e == d else 1 for e, n in enumerate(lattice.shape))
    forward = [K0 + 0.5 * K0 * rng.uniform(-1, 1, shape(0))]
    backward = [K0 + 0.5 * K0 * rng.uniform(-1, 1, shape(0))]
    for d in range(1, D):
        k = K0 + 0.5 * K0 * rng.uniform(-1, 1, shape(d))
        forward.append(k)
        backward.append(np.roll(k, 1, axis=d) if symmetric_rest else
                        K0 + 0.5 * K0 * rng.uniform(-1, 1, shape(d)))
    return lc.Gains(lattice, forward, backward, b0)


@pytest.mark.parametrize('shape, references', [((8, 4), 'x1+'), ((5, 4), ['x1+', 'x2-']),
                                               ((4, 3, 3), 'x1+')])
@pytest.mark.parametrize('b0', [B0, B0_LIGHT])
def test_structured_hinf_piece_matches_central_differences_of_hinfnorm(shape, references, b0):
    """Kronecker singular vectors (one non-symmetric axis): per-node and per-profile-value
    derivatives against central differences of hinfnorm (a moved edge gain makes the
    formation non-separable, so those differences go through hinfnorm's sparse method)."""
    lattice = lc.Lattice(shape, references=references)
    rng = np.random.default_rng(1234)
    gains = _profile_gains(lattice, rng, b0)
    formation = lc.Formation(lattice, gains)
    norm = lc.hinfnorm(formation, tol=1e-12)
    assert norm.method == 'structured'
    full = _sensitivity.hinf_pieces(formation, norm, 1, True)[0]
    profile = _sensitivity.hinf_pieces(formation, norm, 1, False, profile=True)[0]
    assert full.value == profile.value == norm.gain and full.frequency == norm.frequency

    def hinf(moved):
        # Up to 200 vehicles every mode is a candidate frequency: a coarse scan suffices.
        return lc.hinfnorm(lc.Formation(lattice, moved), tol=1e-12, scan_points=48).gain

    h = 1e-8
    for which, axis, index in used_entries(lattice, rng, 3):
        fd = (hinf(perturbed(gains, which, axis, index, h))
              - hinf(perturbed(gains, which, axis, index, -h))) / (2 * h)
        analytic = full.gradient.damping[index] if which == 'damping' else \
            getattr(full.gradient, which)[axis][index]
        assert analytic == pytest.approx(fd, rel=1e-5, abs=1e-7 * norm.gain ** 2), \
            (which, axis, index)
    # A profile value k_d^f[i_d] moves the gain of every node with that i_d.
    for d in range(lattice.ndim):
        for which in ('forward', 'backward'):
            first, stop = lattice.vehicle_box[d]
            a = (first + stop) // 2     # a vehicle with both neighbours along d
            shifted = []
            for step in (h, -h):
                arrays = [list(gains.forward), list(gains.backward)]
                k = arrays[which == 'backward'][d].copy()
                k.reshape(-1)[a] += step
                arrays[which == 'backward'][d] = k
                moved = lc.Gains(lattice, arrays[0], arrays[1], b0)
                assert lc.Formation(lattice, moved).is_separable
                shifted.append(hinf(moved))
            fd = (shifted[0] - shifted[1]) / (2 * h)
            assert getattr(profile.gradient, which)[d][a] == pytest.approx(
                fd, rel=1e-5, abs=1e-7 * norm.gain ** 2), (which, d, a)


def test_sparse_singular_pair_and_fixed_frequency_gradient_match_dense():
    """Above DENSE_TRIPLE_STATES the pair comes from one sparse LU and Lanczos: its value and
    its gradient at a fixed frequency against numpy's SVD and central differences of it."""
    lattice = lc.Lattice((19, 18))
    rng = np.random.default_rng(1234)
    gains = random_gains(lattice, rng, 0.5 * K0, damping_spread=0.3, b0=B0_LIGHT)
    formation = lc.Formation(lattice, gains)
    assert formation.N > _sensitivity.DENSE_TRIPLE_STATES

    def sigma(f, w):
        L = f.laplacian.toarray()
        M = L - w * w * np.eye(f.N) + 1j * w * np.diag(f.damping)
        return np.linalg.svd(np.linalg.inv(M), compute_uv=False)[0]

    w = 0.03
    piece = _sensitivity.hinf_piece(formation, w, True)
    assert piece.value == pytest.approx(sigma(formation, w), rel=1e-10)
    h = 1e-8
    for which, axis, index in used_entries(lattice, rng, 3):
        fd = (sigma(lc.Formation(lattice, perturbed(gains, which, axis, index, h)), w)
              - sigma(lc.Formation(lattice, perturbed(gains, which, axis, index, -h)), w)) \
            / (2 * h)
        analytic = piece.gradient.damping[index] if which == 'damping' else \
            getattr(piece.gradient, which)[axis][index]
        assert analytic == pytest.approx(fd, rel=1e-5, abs=1e-7 * piece.value ** 2)


def test_padding_pieces_are_lower_bounds_at_distinct_frequencies():
    lattice = lc.Lattice((6, 4))
    formation = lc.Formation(lattice, random_gains(lattice, np.random.default_rng(1234),
                                                   0.5 * K0, b0=B0_LIGHT))
    pieces = _sensitivity.hinf_pieces(formation, lc.hinfnorm(formation, tol=1e-12), 4, False,
                                      previous=[0.02])
    frequencies = [p.frequency for p in pieces]
    assert len(set(frequencies)) == 4 and frequencies[1] == 0.02
    assert pieces[0].peak and not any(p.peak for p in pieces[1:])
    reference = slycot_hinf(formation)
    assert pieces[0].value == pytest.approx(reference, rel=1e-9)
    assert all(p.value <= reference * (1 + 1e-9) for p in pieces)
