"""H-infinity and H2 norms of G_we against python-control/slycot, closed forms and exact
arithmetic, and the paper's Fig. H-infinity trends."""

import pickle
import time
import warnings
from fractions import Fraction
from unittest import mock

import control as ct
import networkx as nx
import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg  # noqa: F401  (sp.linalg)
from hypothesis import assume, event, given, settings, strategies as st

import lattice_control as lc
from lattice_control import _h2, _hinf, _limits, _peaksearch, _selinv, _verdicts, sysnorm


# -- references -------------------------------------------------------------------------------
def dense_gain(sys, w):
    """sigma_max(C (j w I - A)^{-1} B + D) from the dense matrices."""
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    return float(la.svdvals(G)[0])


def condition(formation, gain):
    """kappa = gain * ||L||_inf: slycot and any LU of the assembled L (whose row sums carry
    rounding errors ~ eps k0) lose about eps * kappa relative accuracy.  Measured here on
    reversed-drift mistuned platoons: slycot is off by 5e-10 at kappa = 3e7, 2.4e-6 at
    kappa = 2e10, 4e-5 at kappa = 1e13 against exact rational arithmetic (see
    test_structured_is_exact_where_slycot_loses_digits)."""
    return gain * float(abs(formation.laplacian).sum(axis=1).max())


def tolerance(kappa, floor):
    return max(floor, 1e-14 * kappa)


def dense_state_matrix(formation):
    """A = [[0, I], [-L, -diag(b)]] assembled here from the formation's L and damping."""
    L = formation.laplacian.toarray()
    N = L.shape[0]
    return np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(formation.damping)]])


def dense_abscissa(formation):
    """max Re of the eigenvalues of A (numpy), and the scale ||L||_inf + max b of A."""
    A = dense_state_matrix(formation)
    scale = float(abs(formation.laplacian).sum(axis=1).max()) + float(formation.damping.max())
    return float(np.linalg.eigvals(A).real.max()), scale


def is_stable(formation):
    """Stable by dense eigenvalues; a margin within 1e-9 of the scale of A is not drawn."""
    abscissa, scale = dense_abscissa(formation)
    assume(abs(abscissa) > 1e-9 * scale)
    return abscissa < 0


def check_infinite(compute, match='unstable'):
    with pytest.warns(UserWarning, match=match):
        value = compute()
    assert np.all(np.isinf(np.atleast_1d(value)[:1]))


def check_against_slycot(sys, result, gpeak, fpeak, rtol):
    assert result.gain == pytest.approx(gpeak, rel=rtol)
    # Frequencies are compared where the peak is unique and sharp.  Otherwise (a flat peak,
    # where slycot's fpeak is only good to ~sqrt(tol), or two tied peaks) both frequencies
    # must attain the same gain to 1e-9: the guard still fails on a wrong local maximum.
    if abs(result.frequency - fpeak) > 1e-6 * max(fpeak, result.frequency):
        ours, theirs = dense_gain(sys, result.frequency), dense_gain(sys, fpeak)
        assert ours == pytest.approx(theirs, rel=max(1e-9, rtol))


# -- random formations --------------------------------------------------------------------------
SIZES = {1: (2, 31), 2: (2, 6), 3: (2, 4)}


@st.composite
def lattices(draw, faces_only=False):
    D = draw(st.integers(1, 3))
    shape = tuple(draw(st.lists(st.integers(*SIZES[D]), min_size=D, max_size=D)))
    kinds = ['x1+', 'x1-', 'all', 'faces'] + ([] if faces_only else ['nodes'])
    kind = draw(st.sampled_from(kinds))
    if kind == 'faces':
        references = draw(st.lists(st.sampled_from([f"x{d + 1}{s}" for d in range(D)
                                                    for s in '+-']), min_size=1, max_size=3,
                                   unique=True))
    elif kind == 'nodes':
        size = int(np.prod(shape))
        references = draw(st.lists(st.integers(0, size - 1), min_size=1, max_size=size - 1,
                                   unique=True))
    else:
        references = kind
    try:
        lat = lc.Lattice(shape, references=references)
    except ValueError:
        assume(False)
    assume(lat.N <= 30)
    return lat


def separable_profile(rng, lat, k0, symmetric_axes):
    forward, backward = [], []
    for d, n in enumerate(lat.shape):
        profile_shape = [1] * lat.ndim
        profile_shape[d] = n
        f = rng.uniform(0.5, 1.5, profile_shape) * k0
        forward.append(f)
        # A symmetric axis has k_(a+1 -> a) = k_(a -> a+1): backward[a + 1] = forward[a].
        backward.append(np.roll(f, 1, axis=d) if d in symmetric_axes
                        else rng.uniform(0.5, 1.5, profile_shape) * k0)
    return forward, backward


@st.composite
def structured_cases(draw):
    """Formations the structured method covers, with the model options it honours."""
    lat = draw(lattices(faces_only=True))
    k0 = draw(st.sampled_from([0.01, 1.0]))
    b0 = draw(st.sampled_from([0.05, 0.5]))
    kind = draw(st.sampled_from(['symmetric', 'mistuned', 'profile-symmetric',
                                 'profile-one-axis']))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    axis = draw(st.integers(0, lat.ndim - 1))
    if kind == 'symmetric':
        gains = lc.symmetric_gains(lat, k0, b0)
    elif kind == 'mistuned':
        gains = lc.mistuned_gains(lat, k0, b0, draw(st.floats(0.0, 0.6)) * k0, axis=axis)
    else:
        symmetric_axes = set(range(lat.ndim)) - ({axis} if kind == 'profile-one-axis' else set())
        gains = lc.Gains(lat, *separable_profile(rng, lat, k0, symmetric_axes), b0)
    formation = lc.Formation(lat, gains)
    L = formation.laplacian.toarray()
    symmetric = np.array_equal(L, L.T)
    options = {'spatial_dim': draw(st.sampled_from([1, 1, 2]))}
    if symmetric:
        options['velocity_outputs'] = draw(st.booleans())
    return formation, options


@st.composite
def general_cases(draw):
    """Any formation: per-edge gains, non-uniform damping, graphs, subsets, velocity, D_s."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k0 = draw(st.sampled_from([0.01, 1.0]))
    b0 = draw(st.sampled_from([0.05, 0.5]))
    kind = draw(st.sampled_from(['edge', 'edge', 'mistuned', 'profile', 'graph']))
    if kind == 'graph':
        n = draw(st.integers(3, 25))
        graph = nx.connected_watts_strogatz_graph(n, 2 if n < 5 else 4, 0.3,
                                                  seed=int(rng.integers(2**31)))
        count = draw(st.integers(1, min(3, n - 1)))
        references = rng.choice(n, size=count, replace=False).tolist()
        info = lc.InformationGraph(graph, references=references)
        symmetric = draw(st.booleans())
        table = {}
        for u, v in graph.edges():
            table[u, v] = rng.uniform(0.5, 1.5) * k0
            table[v, u] = table[u, v] if symmetric else rng.uniform(0.5, 1.5) * k0
        damping = rng.uniform(0.5, 1.5, n) * b0 if draw(st.booleans()) else b0
        formation = lc.Formation(info, lc.GraphGains(info, table, damping))
    else:
        lat = draw(lattices())
        if kind == 'edge':
            forward = [rng.uniform(0.5, 1.5, lat.shape) * k0 for _ in range(lat.ndim)]
            backward = [rng.uniform(0.5, 1.5, lat.shape) * k0 for _ in range(lat.ndim)]
        elif kind == 'mistuned':
            g = lc.mistuned_gains(lat, k0, b0, draw(st.floats(0.0, 0.6)) * k0,
                                  axis=draw(st.integers(0, lat.ndim - 1)))
            forward, backward = list(g.forward), list(g.backward)
        else:
            forward, backward = separable_profile(rng, lat, k0, set())
        damping = rng.uniform(0.5, 1.5, lat.shape) * b0 if draw(st.booleans()) else b0
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')     # explicit references may leave it ungrounded
            formation = lc.Formation(lat, lc.Gains(lat, forward, backward, damping))
    assume(formation.is_grounded)
    N = formation.N
    options = {'velocity_outputs': draw(st.booleans()),
               'spatial_dim': draw(st.sampled_from([1, 1, 1, 2]))}
    if draw(st.booleans()):
        options['disturbance_vehicles'] = sorted(rng.choice(N, size=int(rng.integers(1, N + 1)),
                                                            replace=False).tolist())
    if draw(st.booleans()):
        options['output_vehicles'] = sorted(rng.choice(N, size=int(rng.integers(1, N + 1)),
                                                       replace=False).tolist())
    return formation, options


# -- H-infinity: every method against slycot -------------------------------------------------
@settings(max_examples=100)
@given(structured_cases())
def test_structured_and_sparse_match_slycot(case):
    formation, options = case
    sys = formation.to_ss(**options)
    gpeak, fpeak = ct.linfnorm(sys, 1e-13)
    rtol = tolerance(condition(formation, gpeak), 1e-6)
    structured = lc.hinfnorm(sys, method='structured')
    check_against_slycot(sys, structured, gpeak, fpeak, rtol)
    check_against_slycot(sys, lc.hinfnorm(sys, method='sparse'), gpeak, fpeak, rtol)
    assert lc.hinfnorm(sys).method == 'structured'


@settings(max_examples=100)
@given(general_cases())
def test_sparse_matches_slycot_on_general_formations(case):
    formation, options = case
    sys = formation.to_ss(**options)
    if not is_stable(formation):
        # Direction-dependent gains can destabilise a grounded formation: every method
        # reports an infinite norm (ct.linfnorm would give the finite L-infinity norm).
        for method in ('auto', 'sparse', 'slycot'):
            check_infinite(lambda: lc.hinfnorm(sys, method=method).gain)
        return
    gpeak, fpeak = ct.linfnorm(sys, 1e-13)
    rtol = tolerance(condition(formation, gpeak), 1e-6)
    check_against_slycot(sys, lc.hinfnorm(sys, method='sparse'), gpeak, fpeak, rtol)
    try:
        structured = lc.hinfnorm(sys, method='structured')
    except ValueError as exc:
        assert 'does not apply' in str(exc)
    else:
        check_against_slycot(sys, structured, gpeak, fpeak, rtol)


@settings(max_examples=40)
@given(general_cases())
def test_sparse_factorisation_and_lanczos_paths_match_slycot(case):
    # Force the large-system code (splu per frequency, shift-invert modes, Lanczos on G^H G)
    # onto small systems, where slycot is the reference.
    formation, options = case
    sys = formation.to_ss(**options)
    stable = is_stable(formation)
    with mock.patch.object(_limits, 'NORM_DENSE_VEHICLES', 0), \
            mock.patch.object(_limits, 'NORM_EXPLICIT_MAX_SIGNALS', 0):
        if not stable:
            check_infinite(lambda: lc.hinfnorm(sys, method='sparse', scan_points=60).gain)
            return
        result = lc.hinfnorm(sys, method='sparse', scan_points=60)
    gpeak, fpeak = ct.linfnorm(sys, 1e-13)
    rtol = tolerance(condition(formation, gpeak), 1e-6)
    check_against_slycot(sys, result, gpeak, fpeak, rtol)


# -- H-infinity: the level-set certificate ---------------------------------------------------
def coarse_scan_case():
    """A 2 x 2 vehicle block surrounded by references on every face (3 x 4 x 4 lattice),
    with direction-dependent profile gains, one disturbed vehicle and two observed with
    velocities: a 60-point scan finds a lower local peak (1.11547 at 2.4312 rad/s) than the
    one slycot finds at 2.468 rad/s."""
    lat = lc.Lattice((3, 4, 4), references='all')
    shapes = [(3, 1, 1), (1, 4, 1), (1, 1, 4)]
    forward = [[1.0739367154835904, 1.0529955703174712, 1.4306715456224564],
               [0.8661303642490812, 1.229780799859336, 1.4163725179732065, 0.6700931492393957],
               [1.4621248769312394, 0.559433772172187, 1.1603439997278406, 1.2052817640670477]]
    backward = [[0.6413931092005408, 0.8256900808023391, 1.1592120483273605],
                [1.1849149274610213, 0.7098485460473074, 0.6118029292191232,
                 0.6753052154882417],
                [0.9349273441457975, 0.8802470371890165, 1.2737121053989557,
                 0.9206546877363705]]
    damping = np.ones((3, 4, 4))
    damping[1, 1:3, 1:3] = [[0.4551222342724372, 0.7311450805554178],
                            [0.736614109474703, 0.5922750923648938]]
    gains = lc.Gains(lat, [np.reshape(f, n) for f, n in zip(forward, shapes)],
                     [np.reshape(b, n) for b, n in zip(backward, shapes)], damping)
    return lc.Formation(lat, gains).to_ss(velocity_outputs=True, disturbance_vehicles=[1],
                                          output_vehicles=[0, 1])


@pytest.mark.parametrize('scan_points', [60, 5, 0])
def test_level_set_certificate_finds_the_peak_a_coarse_scan_misses(scan_points):
    sys = coarse_scan_case()
    gpeak, fpeak = ct.linfnorm(sys, 1e-12)     # 1.1176261867987551 at 2.467977 rad/s
    result = lc.hinfnorm(sys, method='sparse', scan_points=scan_points)
    assert result.gain == pytest.approx(gpeak, rel=1e-9)
    assert result.frequency == pytest.approx(fpeak, rel=1e-6)
    assert result.certified is True
    # Without the certificate the coarse scan stops at the lower local peak.
    with mock.patch.object(_limits, 'NORM_CERTIFY_MAX_STATES', 0):
        scan_only = lc.hinfnorm(sys, method='sparse', scan_points=60)
    assert scan_only.certified is False and scan_only.gain < gpeak * (1 - 1e-3)
    # A level-set search that has not settled when its iterations run out does not certify.
    with mock.patch.object(_peaksearch, 'CERTIFY_ITERATIONS', 0):
        unsettled = lc.hinfnorm(sys, method='sparse', scan_points=60)
    assert unsettled.certified is False and tuple(unsettled) == tuple(scan_only)


@st.composite
def certificate_cases(draw):
    """Small lattice formations with direction-dependent gains, subsets and velocities."""
    lat = draw(lattices(faces_only=True))
    assume(lat.N <= 20)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    k0 = draw(st.sampled_from([0.01, 1.0, 100.0]))
    b0 = draw(st.sampled_from([0.05, 0.5]))
    forward = [rng.uniform(0.5, 1.5, lat.shape) * k0 for _ in range(lat.ndim)]
    backward = [rng.uniform(0.5, 1.5, lat.shape) * k0 for _ in range(lat.ndim)]
    damping = rng.uniform(0.5, 1.5, lat.shape) * b0 if draw(st.booleans()) else b0
    formation = lc.Formation(lat, lc.Gains(lat, forward, backward, damping))
    N = formation.N
    options = {'velocity_outputs': draw(st.booleans())}
    if draw(st.booleans()):
        options['disturbance_vehicles'] = sorted(rng.choice(N, size=int(rng.integers(1, N + 1)),
                                                            replace=False).tolist())
    if draw(st.booleans()):
        options['output_vehicles'] = sorted(rng.choice(N, size=int(rng.integers(1, N + 1)),
                                                       replace=False).tolist())
    return formation, options, draw(st.integers(0, 10)), draw(st.booleans())


# 200 draws: a scan of 0 to 10 points with the modal candidates alone misses the peak (by
# more than 1e-9) in a few of the ~185 stable ones (measured with _CERTIFY_MAX_STATES = 0).
@settings(max_examples=200, deadline=None)
@given(certificate_cases())
def test_level_set_certificate_with_coarse_scans_matches_slycot(case):
    formation, options, scan_points, factorised = case
    sys = formation.to_ss(**options)
    if not is_stable(formation):
        # inf with a warning, as test_sparse_matches_slycot_on_general_formations checks.
        event('unstable draw')
        return
    gpeak, fpeak = ct.linfnorm(sys, 1e-12)
    rtol = tolerance(condition(formation, gpeak), 1e-9)
    # The certificate also checks the large-system evaluators (splu, Lanczos on G^H G).
    with mock.patch.object(_limits, 'NORM_DENSE_VEHICLES',
                           0 if factorised else _limits.NORM_DENSE_VEHICLES), \
            mock.patch.object(_limits, 'NORM_EXPLICIT_MAX_SIGNALS',
                              0 if factorised else _limits.NORM_EXPLICIT_MAX_SIGNALS):
        result = lc.hinfnorm(sys, method='sparse', scan_points=scan_points)
    assert result.certified is True
    check_against_slycot(sys, result, gpeak, fpeak, rtol)


@settings(max_examples=60, deadline=None)
@given(structured_cases(), st.integers(0, 10))
def test_level_set_certificate_of_the_structured_block_matches_slycot(case, scan_points):
    formation, options = case
    sys = formation.to_ss(**options)
    gpeak, fpeak = ct.linfnorm(sys, 1e-12)
    rtol = tolerance(condition(formation, gpeak), 1e-9)
    result = lc.hinfnorm(sys, method='structured', scan_points=scan_points)
    check_against_slycot(sys, result, gpeak, fpeak, rtol)
    # Structured case (a) is a closed form, case (b) a scan of one 1-D block certified where
    # the level-set test resolves the gain, eps kappa <= 1e-6 (_CERTIFY_ACCURACY).
    kappa = condition(formation, gpeak)
    if (formation.laplacian != formation.laplacian.T).nnz == 0 or kappa < 1e9:
        assert result.certified is True
    elif kappa > 1e10:
        event('exponentially ill-conditioned')
        assert result.certified is False


def test_certified_flag_of_large_systems_slycot_and_inf():
    # 225 vehicles (450 states, above _CERTIFY_MAX_STATES): the scan alone decides.
    lat = lc.Lattice((15, 15), references='x1-')
    rng = np.random.default_rng(1234)
    forward = [rng.uniform(0.5, 1.5, lat.shape) for _ in range(2)]
    backward = [rng.uniform(0.5, 1.5, lat.shape) for _ in range(2)]
    formation = lc.Formation(lat, lc.Gains(lat, forward, backward, 0.5))
    assert 2 * formation.N > _limits.NORM_CERTIFY_MAX_STATES
    large = lc.hinfnorm(formation, scan_points=12)
    assert large.method == 'sparse' and large.certified is False
    assert 'certified=False' in repr(large)
    sys = lc.formation_ss((4, 3), k0=1.0, b0=0.5, output_vehicles=[0, 5])
    assert lc.hinfnorm(sys, method='slycot').certified is True
    lat = lc.Lattice((4, 3), references=None)
    with pytest.warns(UserWarning, match='not asymptotically stable'):
        f = lc.Formation(lat, lc.symmetric_gains(lat, 1.0, 0.5))
    with pytest.warns(UserWarning, match='not grounded'):
        ungrounded = lc.hinfnorm(f)
    assert ungrounded.certified is None and 'certified' not in repr(ungrounded)


@pytest.mark.parametrize('k0', [1e-6, 1e6, 1e30])
def test_level_set_certificate_with_velocity_outputs_at_extreme_gains(k0):
    # Velocity outputs are not rescaled: the Hamiltonian's own time scaling keeps it O(1).
    f = lc.lattice_formation((4, 3), k0=k0, b0=0.1 * np.sqrt(k0))
    sys = f.to_ss(velocity_outputs=True, output_vehicles=[1, 2])
    gpeak, fpeak = ct.linfnorm(sys, 1e-12)
    result = lc.hinfnorm(sys, method='sparse', scan_points=3)
    assert result.certified is True
    check_against_slycot(sys, result, gpeak, fpeak, 1e-9)


@pytest.mark.parametrize('eps, certified', [(0.003, True), (0.007, False)])
def test_certificate_needs_the_gain_resolved_by_the_assembled_model(eps, certified):
    # Mistuning pointing away from the reference: kappa = gain ||L|| is 4e6 at eps = 0.003
    # and 3e15 at eps = 0.007 (20 vehicles), beyond the 1e-6 / eps = 4.5e9 that a level-set
    # test on the assembled L resolves; the gain itself is the scan's either way.
    f = lc.lattice_formation((20,), k0=0.01, b0=0.05, eps=eps, references='x1-')
    result = lc.hinfnorm(f)
    kappa = condition(f, result.gain)
    assert (kappa < 1e7) if certified else (kappa > 1e15)
    assert result.method == 'structured' and result.certified is certified
    with mock.patch.object(_limits, 'NORM_CERTIFY_MAX_STATES', 0):
        assert tuple(lc.hinfnorm(f)) == tuple(result)


def test_hinf_result_keeps_certified_through_pickle():
    result = lc.HinfNorm(2.5, 0.1, 'sparse', certified=False)
    again = pickle.loads(pickle.dumps(result))
    assert again.certified is False and again.method == 'sparse' and again == result
    assert repr(again) == "HinfNorm(gain=2.5, frequency=0.1, method='sparse', certified=False)"
    assert repr(lc.HinfNorm(2.5, 0.1, 'sparse')) == \
        "HinfNorm(gain=2.5, frequency=0.1, method='sparse')"
    with pytest.raises(AttributeError, match='immutable'):
        result.certified = True


def test_underdamped_formation_with_many_resonant_peaks():
    # k0 = 1, b0 = 0.05: every mode resonates (lambda_i > b0^2/2) with a peak ~1/(b0 w_i);
    # random per-edge gains and damping make L non-normal, so the tallest peak is not
    # known in advance.
    rng = np.random.default_rng(1234)
    lat = lc.Lattice((6, 5))
    gains = lc.Gains(lat, [rng.uniform(0.5, 1.5, (6, 5)) for _ in range(2)],
                     [rng.uniform(0.5, 1.5, (6, 5)) for _ in range(2)],
                     rng.uniform(0.025, 0.075, (6, 5)))
    sys = lc.Formation(lat, gains).to_ss()
    frequencies = np.linspace(0.01, 3.0, 3000)
    gains_curve = np.array([dense_gain(sys, w) for w in frequencies])
    peaks = np.flatnonzero((gains_curve[1:-1] > gains_curve[:-2])
                           & (gains_curve[1:-1] > gains_curve[2:]))
    assert len(peaks) >= 5
    gpeak, fpeak = ct.linfnorm(sys, 1e-13)
    check_against_slycot(sys, lc.hinfnorm(sys, method='sparse'), gpeak, fpeak, 1e-6)


# -- closed forms and the structure behind them ------------------------------------------------
@pytest.mark.parametrize('b', [0.05, 0.2, 0.3, 0.5, 1.0])
def test_symmetric_regimes_against_brute_force(b):
    # 1-D symmetric platoon with k0 = 0.05: lambda_min = 4 k0 sin^2(pi/(2(2m+1))) (the
    # paper's Lemma) with m = 3 gives 0.0239, so b^2/2 crosses it between b = 0.2 and 0.3.
    k0, m = 0.05, 3
    f = lc.lattice_formation((m + 1,), k0=k0, b0=b)
    lam = 4 * k0 * np.sin(np.pi / (2 * (2 * m + 1))) ** 2
    expected = (1 / lam, 0.0) if lam <= b * b / 2 else (
        1 / (b * np.sqrt(lam - b * b / 4)), np.sqrt(lam - b * b / 2))
    result = lc.hinfnorm(f)
    assert result.method == 'structured'
    assert result.gain == pytest.approx(expected[0], rel=1e-13)
    assert result.frequency == pytest.approx(expected[1], rel=1e-12)
    gpeak, fpeak = ct.linfnorm(f.to_ss(), 1e-13)
    assert gpeak == pytest.approx(expected[0], rel=1e-10)


def test_peak_over_eigenvalues_is_attained_by_the_least():
    # max over x = w^2 of 1/|lam - x + j sqrt(x) b| (and of (1+x)/... with velocity outputs),
    # by brute force on a fine grid, is the closed form and decreases in lam.
    b = 0.3
    lams = np.linspace(0.005, 0.5, 60)
    x = np.linspace(0, 1.0, 400001)
    for velocity in (False, True):
        brute = []
        for lam in lams:
            values = 1 / np.abs(lam - x + 1j * np.sqrt(x) * b)
            if velocity:
                values *= np.sqrt(1 + x)
            brute.append(values.max())
            gain, w = _hinf.symmetric_peak(lam, b, velocity)
            assert gain == pytest.approx(values.max(), rel=1e-7)
            assert gain >= values.max()
        assert np.all(np.diff(brute) < 0)


def test_one_axis_norm_decreases_in_the_symmetric_shift():
    # The maximum-principle argument of case (b): ||(s^2 + b s + mu + L_a)^{-1}||_inf is
    # nonincreasing in mu, for a strongly non-normal random 1-D operator (slycot reference).
    rng = np.random.default_rng(1234)
    lat = lc.Lattice((12,))
    gains = lc.Gains(lat, [rng.uniform(0.2, 1.8, 12)], [rng.uniform(0.2, 1.8, 12)], 0.05)
    La = lc.Formation(lat, gains).laplacian.toarray()
    n = La.shape[0]
    norms = []
    for mu in [0.0, 0.001, 0.01, 0.05, 0.2, 1.0]:
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-(La + mu * np.eye(n)), -0.05 * np.eye(n)]])
        B = np.vstack([np.zeros((n, n)), np.eye(n)])
        C = np.hstack([np.eye(n), np.zeros((n, n))])
        norms.append(ct.linfnorm(ct.ss(A, B, C, 0), 1e-12)[0])
    assert np.all(np.diff(norms) <= 1e-9 * np.array(norms[1:]))


def test_one_axis_blocks_reach_their_peak_at_the_least_shift():
    # A 2-D mistuned formation (x2 axis symmetric, grounded on x2-) split by hand into its
    # 1-D blocks L_1 + mu_j I: the block norms fall with mu_j and the largest is the norm.
    f = lc.lattice_formation((6, 5), k0=1.0, b0=0.05, eps=0.4, references=['x1+', 'x2-'])
    L1, L2 = (op.toarray() for op in f.axis_operators())
    mus = np.linalg.eigvalsh(L2)
    n = L1.shape[0]
    blocks = []
    for mu in mus:
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-(L1 + mu * np.eye(n)), -0.05 * np.eye(n)]])
        B = np.vstack([np.zeros((n, n)), np.eye(n)])
        C = np.hstack([np.eye(n), np.zeros((n, n))])
        blocks.append(ct.linfnorm(ct.ss(A, B, C, 0), 1e-13)[0])
    assert np.all(np.diff(blocks) < 0)
    assert lc.hinfnorm(f).gain == pytest.approx(blocks[0], rel=1e-9)
    assert lc.hinfnorm(f).gain == pytest.approx(ct.linfnorm(f.to_ss(), 1e-13)[0], rel=1e-9)


def exact_inverse(op):
    """Exact rational inverse of a 1-D operator defined by its gains (row sums exact)."""
    u = [Fraction(float(-x)) for x in op.upper]
    l = [Fraction(float(-x)) for x in op.lower]
    g = [Fraction(float(x)) for x in op.ground]
    n = len(g)
    rows = []
    for i in range(n):
        row = [Fraction(0)] * (2 * n)
        row[i] = g[i] + (u[i] if i < n - 1 else 0) + (l[i - 1] if i > 0 else 0)
        if i < n - 1:
            row[i + 1] = -u[i]
        if i > 0:
            row[i - 1] = -l[i - 1]
        row[n + i] = Fraction(1)
        rows.append(row)
    for c in range(n):
        rows[c] = [x / rows[c][c] for x in rows[c]]
        for r in range(n):
            if r != c and rows[r][c] != 0:
                factor = rows[r][c]
                rows[r] = [x - factor * y for x, y in zip(rows[r], rows[c])]
    return np.array([[float(rows[i][n + j]) for j in range(n)] for i in range(n)])


@pytest.mark.parametrize('n1, k0, eps', [(20, 0.01, 0.0055), (20, 0.01, 0.007),
                                         (23, 1.0, 0.55), (23, 1.0, 0.7)])
def test_structured_is_exact_where_slycot_loses_digits(n1, k0, eps):
    # Mistuning that points away from the reference (x1-): ||L^{-1}|| grows like
    # ((k0 + eps)/(k0 - eps))^N, 1e12 to 1e17 here, and the DC gain is the peak.  The
    # structured method's subtraction-free elimination matches exact rational arithmetic on
    # the gains to rounding; slycot on the assembled model is off by up to 4e-5 here.
    f = lc.lattice_formation((n1,), k0=k0, b0=0.05, eps=eps, references='x1-')
    exact = la.svdvals(exact_inverse(f.axis_operators()[0]))[0]
    result = lc.hinfnorm(f)
    assert result.method == 'structured' and result.frequency == 0.0
    assert result.gain == pytest.approx(exact, rel=1e-12)
    assert exact > 1e12


def test_billion_vehicles_without_n_sized_arrays():
    # 31624 x 31623 lattice, x1+ references: lambda_min = 4 k0 sin^2(pi/(2(2m+1))) with
    # m = 31623 vehicles along x1 (the x2 axis has no references, least eigenvalue 0), far
    # below b0^2/2, so the peak is the DC gain 1/lambda_min.
    f = lc.lattice_formation((31624, 31623), k0=0.01, b0=0.05)
    start = time.perf_counter()
    result = lc.hinfnorm(f)
    assert time.perf_counter() - start < 5
    lam = 4 * 0.01 * np.sin(np.pi / (2 * (2 * 31623 + 1))) ** 2
    assert result == pytest.approx((1 / lam, 0.0), rel=1e-12)
    assert f.N == 31623 * 31623


# -- larger systems: structured against sparse ---------------------------------------------------
@pytest.mark.parametrize('shape, k0, eps', [((26, 25), 0.01, 0.0001), ((21, 20), 1.0, 0.3)])
def test_structured_matches_sparse_on_larger_lattices(shape, k0, eps):
    # N = 625 (Fig. H-infinity's largest) and an underdamped N = 400, above the dense limit.
    f = lc.lattice_formation(shape, k0=k0, b0=0.05, eps=eps)
    structured, sparse = lc.hinfnorm(f), lc.hinfnorm(f, method='sparse')
    assert (structured.method, sparse.method) == ('structured', 'sparse')
    assert structured.gain == pytest.approx(sparse.gain, rel=1e-8)
    assert structured.frequency == pytest.approx(sparse.frequency, rel=1e-6, abs=1e-12)


def test_long_platoon_with_a_resonant_peak():
    # eps = 0.3 k0 exceeds b0 sqrt(k0)/2, so the peak is a non-modal resonance at w ~ 0.05;
    # the scan switches to LAPACK zgttrf above NORM_TRIDIAGONAL_LAPACK_NODES vehicles (lowered
    # here from 5000 so the test stays fast).
    f = lc.lattice_formation((1201,), k0=0.01, b0=0.05, eps=0.003)
    with mock.patch.object(_limits, 'NORM_TRIDIAGONAL_LAPACK_NODES', 1000):
        structured = lc.hinfnorm(f)
    sparse = lc.hinfnorm(f, method='sparse')
    assert structured.frequency > 0.04
    assert structured.gain == pytest.approx(sparse.gain, rel=1e-8)
    assert structured.frequency == pytest.approx(sparse.frequency, rel=1e-6)


def test_non_separable_symmetric_uses_sparse_eigenvalues():
    # References as explicit nodes (a face plus a few interior nodes): symmetric L that is
    # not a Kronecker sum; N = 250 > the dense limit, so lambda_min comes from eigsh.
    lat = lc.Lattice((17, 16), references=list(range(256, 272)) + [17, 100, 201])
    f = lc.Formation(lat, lc.symmetric_gains(lat, 1.0, 0.05))
    assert not f.is_separable and f.N > _limits.NORM_DENSE_VEHICLES
    lam = np.linalg.eigvalsh(f.laplacian.toarray())[0]
    result = lc.hinfnorm(f)
    assert result.method == 'structured'
    assert result.gain == pytest.approx(1 / (0.05 * np.sqrt(lam - 0.05**2 / 4)), rel=1e-10)
    assert result.gain == pytest.approx(lc.hinfnorm(f, method='sparse').gain, rel=1e-8)


# -- the paper's trends and where they reverse ---------------------------------------------------
@pytest.mark.parametrize('n', [5, 10, 15, 20, 25])
def test_fig_hinf_trends(n):
    # Fig. H-infinity: k0 = 0.01, b0 = 0.05, eps = 0.0001, N = n^2 up to 625.
    k0, b0 = 0.01, 0.05
    N = n * n
    one = lc.hinfnorm(lc.lattice_formation((N + 1,), k0=k0, b0=b0))
    two = lc.hinfnorm(lc.lattice_formation((n + 1, n), k0=k0, b0=b0))
    mistuned = lc.hinfnorm(lc.lattice_formation((n + 1, n), k0=k0, b0=b0, eps=1e-4))
    # Symmetric at these gains: DC peaks 1/lambda_min with the Lemma's lambda_min (m = N
    # vehicles along x1 in 1-D, m = n in 2-D).
    for result, m in ((one, N), (two, n)):
        assert result.gain == pytest.approx(1 / (4 * k0 * np.sin(np.pi / (2 * (2 * m + 1)))**2),
                                            rel=1e-12)
    assert two.gain < one.gain
    assert mistuned.gain < two.gain


def test_fig_hinf_mistuned_value_against_slycot():
    sys = lc.formation_ss((6, 5), k0=0.01, b0=0.05, eps=1e-4)
    assert lc.hinfnorm(sys).gain == pytest.approx(ct.linfnorm(sys, 1e-13)[0], rel=1e-9)


def ratio(N_or_shape, eps_fraction, k0=0.01, b0=0.05):
    shape = (N_or_shape + 1,) if np.isscalar(N_or_shape) else N_or_shape
    mistuned = lc.hinfnorm(lc.lattice_formation(shape, k0=k0, b0=b0, eps=eps_fraction * k0))
    return mistuned.gain / lc.hinfnorm(lc.lattice_formation(shape, k0=k0, b0=b0)).gain, mistuned


def test_square_lattice_norm_is_the_platoon_norm():
    # With references on x1+ only, the x2 axis' least eigenvalue is 0, so the (n+1) x n
    # lattice's norm is exactly that of an n-vehicle platoon (case (b) with mu_min = 0).
    for eps in (0.0, 1e-4, 0.005):
        square = lc.hinfnorm(lc.lattice_formation((21, 20), k0=0.01, b0=0.05, eps=eps))
        platoon = lc.hinfnorm(lc.lattice_formation((21,), k0=0.01, b0=0.05, eps=eps))
        assert square.gain == pytest.approx(platoon.gain, rel=1e-12)


def test_mistuning_below_the_threshold_always_helps():
    # eps* = b0 sqrt(k0)/2 = 0.25 k0 here: below it the curve w^2 - j w b0 stays outside
    # the ellipse {2k0(1 - cos t) - 2j eps sin t} (the mistuned operator's symbol), the
    # peak stays at DC and mistuned/symmetric falls like 1/N (0.51, 0.32, 0.18 at eps = 0.01 k0
    # and N = 100, 200, 400 in this implementation's exploration).
    for eps_fraction in (0.01, 0.2, 0.25):
        ratios = [ratio(N, eps_fraction)[0] for N in (25, 100, 400)]
        assert ratios[0] < 1 and np.all(np.diff(ratios) < 0)


def test_mistuning_above_the_threshold_reverses_the_ordering():
    # Above eps* the mistuned norm grows exponentially in the mistuned axis' length
    # (arXiv 1409.4605): a resonance near w = 0.05..0.09 takes over.  The crossings below
    # were located by this implementation (1-D: eps = 0.3 k0 crosses between N = 200
    # (ratio 0.75) and 400 (152); 2-D square, eps = 0.5 k0: between N = 400 (0.93) and 900
    # (3.5)).
    below, _ = ratio(200, 0.3)
    above, resonant = ratio(400, 0.3)
    assert below < 1 < above and resonant.frequency > 0.04
    assert ratio((21, 20), 0.5)[0] < 1 < ratio((31, 30), 0.5)[0]
    # Exponential growth: log ratio grows linearly in N (slope within 10 %).
    logs = [np.log(ratio(N, 0.5)[0]) for N in (100, 200, 400)]
    slopes = np.diff(logs) / np.diff([100, 200, 400])
    assert slopes[1] == pytest.approx(slopes[0], rel=0.1)


# -- H2 ------------------------------------------------------------------------------------------
@settings(max_examples=40)
@given(st.one_of(structured_cases(), general_cases()))
def test_h2norm_matches_python_control(case):
    formation, options = case
    sys = formation.to_ss(**options)
    if not is_stable(formation):
        for method in ('auto', 'lyapunov', 'slycot'):
            check_infinite(lambda: lc.h2norm(sys, method=method))
        return
    reference = ct.norm(sys, 2)
    kappa = condition(formation, lc.hinfnorm(sys).gain)
    rtol = tolerance(kappa, 1e-8)
    assert lc.h2norm(sys) == pytest.approx(reference, rel=rtol)
    assert lc.h2norm(sys, method='lyapunov') == pytest.approx(reference, rel=rtol)


def test_h2_closed_form_with_velocity_outputs_and_copies():
    # ||G||_2^2 = D_s sum_i (1/(2 b lambda_i) + 1/(2 b)) for [e; edot] outputs.
    f = lc.lattice_formation((5, 4), k0=1.0, b0=0.3)
    lam = np.linalg.eigvalsh(f.laplacian.toarray())
    sys = f.to_ss(velocity_outputs=True, spatial_dim=3)
    expected = np.sqrt(3 * np.sum(1 / (2 * 0.3 * lam) + 1 / (2 * 0.3)))
    assert lc.h2norm(sys) == pytest.approx(expected, rel=1e-12)
    assert ct.norm(sys, 2) == pytest.approx(expected, rel=1e-9)


def test_h2_separable_sum_against_closed_form_spectra():
    # 1001 x 1000 lattice, x1+ references: axis spectra 4 k0 sin^2((2j-1) pi/(2(2m+1)))
    # (Dirichlet-Neumann, m = 1000) and 4 k0 sin^2(j pi/(2n)) (Neumann-Neumann, n = 1000).
    k0, b0, m, n = 0.01, 0.05, 1000, 1000
    f = lc.lattice_formation((m + 1, n), k0=k0, b0=b0)
    a = 4 * k0 * np.sin((2 * np.arange(1, m + 1) - 1) * np.pi / (2 * (2 * m + 1))) ** 2
    c = 4 * k0 * np.sin(np.arange(n) * np.pi / (2 * n)) ** 2
    expected = np.sqrt(np.sum(1 / (a[:, None] + c[None, :])) / (2 * b0))
    assert lc.h2norm(f) == pytest.approx(expected, rel=1e-10)
    # Bamieh et al.'s per-vehicle variance grows without bound in 2-D (log N for tori);
    # here with a grounded face it is ||G||_2^2 / N.
    small = lc.h2norm(lc.lattice_formation((101, 100), k0=k0, b0=b0)) ** 2 / 1e4
    assert expected ** 2 / 1e6 > small


def test_h2_one_axis_blocks_match_lyapunov():
    f = lc.lattice_formation((6, 5, 3), k0=0.01, b0=0.05, eps=0.004, references=['x1+', 'x3-'])
    sys = f.to_ss(velocity_outputs=True)
    assert lc.h2norm(sys, method='structured') == pytest.approx(ct.norm(sys, 2), rel=1e-9)


# -- infinite norms, foreign systems, results, errors --------------------------------------------
def test_ungrounded_formation_has_infinite_norms():
    lat = lc.Lattice((4, 3), references=None)
    with pytest.warns(UserWarning, match='not asymptotically stable'):
        f = lc.Formation(lat, lc.symmetric_gains(lat, 1.0, 0.5))
    for method in ('auto', 'structured', 'sparse', 'slycot'):
        with pytest.warns(UserWarning, match='not grounded'):
            assert tuple(lc.hinfnorm(f, method=method)) == (np.inf, 0.0)
    with pytest.warns(UserWarning, match='not grounded'):
        assert lc.h2norm(f.to_ss()) == np.inf


def test_foreign_systems_go_to_slycot():
    stable = ct.ss([[-1.0, 2.0], [0.0, -0.1]], [[0.0], [1.0]], [[1.0, 0.0]], 0)
    result = lc.hinfnorm(stable)
    assert result.method == 'slycot'
    assert tuple(result) == pytest.approx(ct.linfnorm(stable))
    assert lc.h2norm(ct.tf([1], [1, 2, 1])) == pytest.approx(ct.norm(ct.tf([1], [1, 2, 1]), 2))
    with pytest.warns(UserWarning, match='unstable'):
        assert lc.hinfnorm(ct.ss([[0.5]], [[1.0]], [[1.0]], 0)).gain == np.inf
    # A package model whose matrices were edited is foreign too.
    sys = lc.formation_ss((3, 2), k0=1.0, b0=0.5)
    edited = sys.A.copy()
    edited[0, 0] = -1.0
    sys.A = edited
    assert lc.hinfnorm(sys).method == 'slycot'


def test_result_is_a_readable_two_tuple():
    result = lc.hinfnorm(lc.lattice_formation((4,), k0=1.0, b0=0.05))
    gain, frequency = result
    assert (gain, frequency) == result
    assert repr(result).startswith('HinfNorm(gain=') and "method='structured'" in repr(result)
    again = pickle.loads(pickle.dumps(result))
    assert again == result and again.method == 'structured'


def test_empty_subsets_have_zero_norm():
    sys = lc.formation_ss((4, 3), k0=1.0, b0=0.5, output_vehicles=[])
    assert tuple(lc.hinfnorm(sys)) == (0.0, 0.0) and lc.h2norm(sys) == 0.0


def test_errors_name_the_argument():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, eps=0.1)
    with pytest.raises(ValueError, match=r"Unknown value 'fast' for method; valid options are "
                                         r"'auto', 'structured', 'sparse', 'slycot'"):
        lc.hinfnorm(f, method='fast')
    with pytest.raises(ValueError, match=r"Unknown value 'dense' for method; valid options are "
                                         r"'auto', 'structured', 'lyapunov', 'slycot'"):
        lc.h2norm(f, method='dense')
    with pytest.raises(ValueError, match=r'tol must be a real number in \(0, 1\), got tol=0'):
        lc.hinfnorm(f, tol=0)
    with pytest.raises(ValueError, match='scan_points must be a nonnegative integer, got -1'):
        lc.hinfnorm(f, scan_points=-1)
    with pytest.raises(TypeError, match='sys must be a lattice_control.Formation or a '
                                        'python-control StateSpace/TransferFunction, got str'):
        lc.hinfnorm('formation')
    with pytest.raises(ValueError, match='does not apply: disturbance or output subsets'):
        lc.hinfnorm(f.to_ss(output_vehicles=[0, 1]), method='structured')
    with pytest.raises(ValueError, match='does not apply: the damping is not uniform'):
        lat = lc.Lattice((4, 3))
        damping = np.linspace(1, 2, 12).reshape(4, 3)
        lc.hinfnorm(lc.Formation(lat, lc.Gains(lat, 1.0, 1.0, damping)), method='structured')
    with pytest.raises(ValueError, match='does not apply: L is neither symmetric nor separable '
                                         'with a single non-symmetric axis'):
        lat = lc.Lattice((4, 3))
        lc.hinfnorm(lc.Formation(lat, lc.Gains(lat, [1.0, 1.0], [0.5, 0.5], 1.0)),
                    method='structured')
    with pytest.raises(ValueError, match='does not apply: velocity outputs with a non-symmetric'):
        lc.hinfnorm(f.to_ss(velocity_outputs=True), method='structured')
    with pytest.raises(ValueError, match=r"method='sparse' needs a Formation or a StateSpace "
                                         r"built by lattice_control"):
        lc.hinfnorm(ct.ss([[-1.0]], [[1.0]], [[1.0]], 0), method='sparse')
    with pytest.raises(ValueError, match="method='structured' for h2norm needs every vehicle"):
        lc.h2norm(f.to_ss(disturbance_vehicles=[0]), method='structured')


# -- stability first: unstable, marginal and discrete-time systems -------------------------------
def unstable_platoon_lattice():
    """The 4 x 5 formation with direction-dependent gains in [0.5, 2] and b0 = 0.01."""
    rng = np.random.default_rng(0)
    lat = lc.Lattice((4, 5))
    return lc.Formation(lat, lc.Gains(lat, [rng.uniform(.5, 2, (4, 5)) for _ in range(2)],
                                      [rng.uniform(.5, 2, (4, 5)) for _ in range(2)], 0.01))


def test_unstable_direction_dependent_gains_have_infinite_norms():
    f = unstable_platoon_lattice()
    # Dense numpy eigenvalues of the assembled A: a pair in the right half-plane.
    abscissa, _ = dense_abscissa(f)
    assert abscissa > 0.02
    assert lc.stability_margin(f).margin == pytest.approx(-abscissa, rel=1e-9)
    for sys in (f, f.to_ss(), f.to_ss(velocity_outputs=True, spatial_dim=2)):
        for method in ('auto', 'sparse', 'slycot'):
            with pytest.warns(UserWarning, match=r'unstable \(stability margin -0.029'):
                result = lc.hinfnorm(sys, method=method)
            assert tuple(result) == (np.inf, 0.0)
        for method in ('auto', 'lyapunov', 'slycot'):
            check_infinite(lambda: lc.h2norm(sys, method=method))
    with pytest.raises(ValueError, match='does not apply'):
        lc.hinfnorm(f, method='structured')
    # The same system handed over as a foreign StateSpace.
    foreign = f.to_ss()
    foreign = ct.ss(foreign.A.copy(), foreign.B, foreign.C, foreign.D)
    assert lc.formation_model(foreign) is None
    check_infinite(lambda: lc.hinfnorm(foreign).gain)
    check_infinite(lambda: lc.h2norm(foreign))
    # The L-infinity norm stays available from python-control.
    assert np.isfinite(ct.linfnorm(foreign)[0])


def test_stability_of_large_unstable_formations_uses_the_sparse_margin():
    # N = 210 > the dense limit of the norm (200 vehicles): the margin comes from the
    # sparse eigenvalue search; dense numpy eigenvalues of A are the reference.
    rng = np.random.default_rng(3)
    lat = lc.Lattice((15, 15))
    f = lc.Formation(lat, lc.Gains(lat, [rng.uniform(.5, 2, (15, 15)) for _ in range(2)],
                                   [rng.uniform(.5, 2, (15, 15)) for _ in range(2)], 0.01))
    abscissa, scale = dense_abscissa(f)
    assert f.N == 210 and abscissa > 1e-6 * scale
    check_infinite(lambda: lc.hinfnorm(f).gain)


def test_marginal_margins_are_not_trusted():
    # A margin inside the accuracy band (here widened to the whole margin) is neither stable
    # nor unstable: inf with a warning that says so.
    rng = np.random.default_rng(1234)
    lat = lc.Lattice((4, 3))
    f = lc.Formation(lat, lc.Gains(lat, [rng.uniform(.5, 1.5, (4, 3)) for _ in range(2)],
                                   [rng.uniform(.5, 1.5, (4, 3)) for _ in range(2)], 0.5))
    abscissa, scale = dense_abscissa(f)
    assert abscissa < 0
    with mock.patch.object(_verdicts, 'MARGIN_RTOL', 2 * -abscissa / scale):
        check_infinite(lambda: lc.hinfnorm(f).gain, 'zero to within its accuracy')
        check_infinite(lambda: lc.h2norm(f), 'zero to within its accuracy')
    # A foreign system with a pole 1e-14 off the imaginary axis (scale 1).
    sys = ct.ss([[-1e-14, 1.0], [-1.0, -1e-14]], [[0.0], [1.0]], [[1.0, 0.0]], 0)
    check_infinite(lambda: lc.hinfnorm(sys).gain, 'zero to within its accuracy')
    check_infinite(lambda: lc.h2norm(ct.tf([1.0], [1.0, 0.0])), 'zero to within')


def test_unknown_stability_is_said():
    f = unstable_platoon_lattice()
    error = lc.MarginNoConvergence("no convergence", [])
    with mock.patch.object(sysnorm, 'stability_margin', side_effect=error):
        with pytest.warns(UserWarning, match='stability could not be established'):
            result = lc.hinfnorm(f, method='sparse')
    assert np.isfinite(result.gain)


def test_discrete_time_foreign_systems():
    # c2d of a stable Theorem 2 formation: every pole inside the unit circle.
    d = ct.c2d(lc.lattice_formation((6, 5), k0=0.01, b0=0.05, eps=0.001).to_ss(), 1.0)
    assert np.max(np.abs(np.linalg.eigvals(d.A))) < 1
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        result = lc.hinfnorm(d)
        h2 = lc.h2norm(d)
    assert result.gain == pytest.approx(ct.norm(d, 'inf'), rel=1e-9)
    assert result.gain == pytest.approx(832.41, rel=1e-5)     # the value python-control gives
    assert h2 == pytest.approx(ct.norm(d, 2), rel=1e-12)
    unstable = ct.ss([[1.5]], [[1.0]], [[1.0]], 0, dt=0.1)
    check_infinite(lambda: lc.hinfnorm(unstable).gain, r'discrete-time system \(dt=0.1\) is '
                                                       'unstable')
    check_infinite(lambda: lc.h2norm(unstable), 'outside the unit circle')
    marginal = ct.tf([1.0], [1.0, -1.0], dt=True)
    check_infinite(lambda: lc.hinfnorm(marginal).gain, 'on the unit circle')


# -- python-control's own limits, explained ------------------------------------------------------
def test_slycot_failure_for_light_damping_names_the_alternative():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=1e-7)
    with pytest.raises(ArithmeticError, match=r"method='slycot': SLICOT AB13DD failed .*use "
                                              r"method='structured' or 'sparse'"):
        lc.hinfnorm(f, method='slycot')
    # The structured closed form of the symmetric case: 1/(b sqrt(lam - b^2/4)) at lam_min.
    lam = np.linalg.eigvalsh(f.laplacian.toarray())[0]
    assert lc.hinfnorm(f).gain == pytest.approx(1 / (1e-7 * np.sqrt(lam - 1e-14 / 4)),
                                                rel=1e-12)


def test_slycot_h2_infinite_for_poles_near_the_axis_is_explained():
    # |Re s| = b0/2 = 5e-10 < 1e-8: python-control's test calls the poles imaginary.
    f = lc.lattice_formation((4, 3), k0=1.0, b0=1e-9)
    with pytest.warns(UserWarning, match=r"python-control reports an infinite H2 norm for a "
                                         r"stable formation .*method='structured' gives"):
        assert lc.h2norm(f, method='slycot') == np.inf
    lam = np.linalg.eigvalsh(f.laplacian.toarray())
    assert lc.h2norm(f) == pytest.approx(np.sqrt(np.sum(1 / (2e-9 * lam))), rel=1e-12)


# -- extreme gains: the scaling law ---------------------------------------------------------------
# Dividing every k by c and every b by sqrt(c) and substituting s = sqrt(c) sigma in
# (s^2 I + s B + L)^{-1} gives G_c(s) = G_1(s / sqrt(c)) / c, so ||G_c||_inf = ||G_1||_inf / c
# at sqrt(c) times the frequency, and ||G_c||_2^2 = (1/2 pi) int |G_1(j w / sqrt(c))|^2 / c^2 dw
# = c^(-3/2) ||G_1||_2^2.  The references are python-control's norms of the O(1) formation.
# The scales reach the ends of lc.GAIN_RANGE (gains 5e-150 .. 1.5e149), where sqrt(u l) and
# lambda^2 would underflow or overflow without the rescaling.
@pytest.mark.parametrize('c', [1e-149, 1e149])
@pytest.mark.parametrize('kind', ['symmetric', 'mistuned', 'edge'])
def test_extreme_gains_follow_the_scaling_law(c, kind):
    rng = np.random.default_rng(7)
    lat = lc.Lattice((4, 3))
    if kind == 'symmetric':
        forward = backward = [np.ones((4, 3)), np.ones((4, 3))]
    elif kind == 'mistuned':
        forward, backward = [np.full((4, 3), 1.3), np.ones((4, 3))], [np.full((4, 3), 0.7),
                                                                      np.ones((4, 3))]
    else:
        forward = [rng.uniform(.5, 1.5, (4, 3)) for _ in range(2)]
        backward = [rng.uniform(.5, 1.5, (4, 3)) for _ in range(2)]
    unit = lc.Formation(lat, lc.Gains(lat, forward, backward, 0.4))
    extreme = lc.Formation(lat, lc.Gains(lat, [a * c for a in forward],
                                         [a * c for a in backward], 0.4 * np.sqrt(c)))
    gpeak, fpeak = ct.linfnorm(unit.to_ss(), 1e-13)
    result = lc.hinfnorm(extreme)
    assert result.gain == pytest.approx(gpeak / c, rel=1e-8)
    assert result.frequency == pytest.approx(fpeak * np.sqrt(c), rel=1e-6, abs=1e-300)
    expected_h2 = ct.norm(unit.to_ss(), 2) * c ** -0.75
    assert lc.h2norm(extreme) == pytest.approx(expected_h2, rel=1e-8)
    assert lc.hinfnorm(extreme, method='sparse').gain == pytest.approx(gpeak / c, rel=1e-8)


# -- H2: fast exact sums, estimates before long runs ----------------------------------------------
def test_h2_long_platoon_closed_form():
    # A symmetric platoon with m vehicles and its reference at one end: (L^{-1})_ii = (i+1)/k
    # (the resistance to the reference), so trace(L^{-1}) = m (m + 1) / (2 k) and
    # ||G_we||_2^2 = trace(L^{-1}) / (2 b).
    k0, b0, m = 0.01, 0.05, 300_000
    f = lc.lattice_formation((m + 1,), k0=k0, b0=b0)
    start = time.perf_counter()
    value = lc.h2norm(f)
    assert time.perf_counter() - start < 5
    assert value == pytest.approx(np.sqrt(m * (m + 1) / (2 * k0) / (2 * b0)), rel=1e-11)


def test_h2_hundred_million_vehicles_exact_in_seconds():
    # 10001 x 10000, x1+ references: the closed-form axis spectra of
    # test_h2_separable_sum_against_closed_form_spectra, summed here by numpy in blocks.
    k0, b0, m, n = 0.01, 0.05, 10_000, 10_000
    f = lc.lattice_formation((m + 1, n), k0=k0, b0=b0)
    start = time.perf_counter()
    value = lc.h2norm(f)
    assert time.perf_counter() - start < 20
    a = 4 * k0 * np.sin((2 * np.arange(1, m + 1) - 1) * np.pi / (2 * (2 * m + 1))) ** 2
    c = 4 * k0 * np.sin(np.arange(n) * np.pi / (2 * n)) ** 2
    total = sum(float(np.sum(1 / (a[i:i + 500, None] + c[None, :]))) for i in range(0, m, 500))
    assert value == pytest.approx(np.sqrt(total / (2 * b0)), rel=1e-11)


@settings(max_examples=40)
@given(structured_cases())
def test_h2_resolvent_trace_plan_matches_python_control(case):
    # Force the recurrence along the longest axis (used for long axes without a closed form)
    # onto small formations, where python-control's Gramian is the reference.
    formation, options = case
    sys = formation.to_ss(**options)
    with mock.patch.object(_limits, 'H2_CLOSED_FORM_AXIS', 1):
        value = lc.h2norm(sys, method='structured')
    kappa = condition(formation, lc.hinfnorm(sys).gain)
    assert value == pytest.approx(ct.norm(sys, 2), rel=tolerance(kappa, 1e-8))


def test_h2_resolvent_traces_against_dense_inverses():
    # Profile gains (symmetric, non-uniform), some of them 1e-6 (L^{-1} ~ 1e7, condition
    # ~ 1e8: numpy's inverse loses digits), against 40-digit mpmath inverses of x I + L
    # assembled from the gains (row sums exact at that precision).
    mpmath = pytest.importorskip('mpmath')
    rng = np.random.default_rng(5)
    lat = lc.Lattice((41,))
    forward = rng.uniform(0.5, 1.5, 41)
    forward[::7] = 1e-6
    f = lc.Formation(lat, lc.Gains(lat, [forward], [np.roll(forward, 1)], 0.5))
    op = f.axis_operators()[0]
    shifts = np.array([0.0, 1e-9, 1e-3, 1.0])
    n = op.size
    expected = []
    with mpmath.workdps(40):
        for x in shifts:
            M = mpmath.zeros(n, n)
            for a in range(n):
                M[a, a] = mpmath.mpf(float(op.ground[a])) + mpmath.mpf(float(x))
                if a < n - 1:
                    M[a, a + 1] = mpmath.mpf(float(op.upper[a]))
                    M[a, a] -= M[a, a + 1]
                if a > 0:
                    M[a, a - 1] = mpmath.mpf(float(op.lower[a - 1]))
                    M[a, a] -= M[a, a - 1]
            inverse = M ** -1
            expected.append(float(sum(inverse[a, a] for a in range(n))))
    assert _h2.resolvent_traces(op, shifts) == pytest.approx(expected, rel=1e-13)
    assert _h2.resolvent_traces(op, shifts[:1]) == pytest.approx(expected[:1], rel=1e-13)


def test_h2_refuses_a_trillion_terms_up_front():
    f = lc.lattice_formation((10**6 + 1, 10**6), k0=0.01, b0=0.05)
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"would take about .* s on this formation \(axis "
                                         r"lengths \(1000000, 1000000\), N = 1000000000000\)"):
        lc.h2norm(f)
    assert time.perf_counter() - start < 10


def test_dense_lyapunov_cost_is_estimated_before_it_runs():
    rng = np.random.default_rng(2)
    lat = lc.Lattice((5, 4))
    f = lc.Formation(lat, lc.Gains(lat, [rng.uniform(.5, 1.5, (5, 4)) for _ in range(2)],
                                   [rng.uniform(.5, 1.5, (5, 4)) for _ in range(2)], 0.5))
    assert lc.stability_margin(f).margin > 0
    # Pretend the machine is 3e5 times slower: order 32 is estimated like order 2200.
    with mock.patch.object(_h2, 'SECONDS_LYAPUNOV', 1e-3):
        with pytest.raises(ValueError, match=r"structured method does not apply .* dense "
                                             r"Lyapunov solve of order 32 would take about 32.8 "
                                             r"s; pass method='lyapunov'"):
            lc.h2norm(f)
        with pytest.warns(UserWarning, match='Lyapunov solve of order 32 will take about 32.8 s'):
            value = lc.h2norm(f, method='lyapunov')
    assert value == pytest.approx(ct.norm(f.to_ss(), 2), rel=1e-9)


# -- property: random direction-dependent gains, tiny gains, extreme damping and scale ------------
@st.composite
def adversarial_cases(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    D = draw(st.integers(1, 2))
    shape = (draw(st.integers(3, 12)),) if D == 1 else (draw(st.integers(3, 5)),
                                                        draw(st.integers(3, 5)))
    lat = lc.Lattice(shape, references=draw(st.sampled_from(['x1+', 'x1-', 'all'])))
    forward = [rng.uniform(0.5, 2.0, shape) for _ in range(D)]
    backward = [rng.uniform(0.5, 2.0, shape) for _ in range(D)]
    if draw(st.booleans()):
        # Tiny gains on a few edges.
        for arrays in (forward, backward):
            arrays[0][rng.random(shape) < 0.2] = 1e-8
    b0 = draw(st.sampled_from([0.01, 0.01, 0.05, 0.5, 1e3]))
    damping = b0 * rng.uniform(0.5, 1.5, shape) if draw(st.booleans()) else b0
    # Scales that keep every gain (1e-8 .. 2 times c) inside lc.GAIN_RANGE.
    c = draw(st.sampled_from([1.0, 1.0, 1e-140, 1e149]))
    formation = lc.Formation(lat, lc.Gains(lat, [a * c for a in forward],
                                           [a * c for a in backward],
                                           np.multiply(damping, np.sqrt(c))))
    unit = lc.Formation(lat, lc.Gains(lat, forward, backward, damping))
    return formation, unit, c


@settings(max_examples=60, deadline=None)
@given(adversarial_cases())
def test_norms_of_random_direction_dependent_gains(case):
    # References on the O(1) formation (numpy eigenvalues of the assembled A, slycot, scipy's
    # Lyapunov solver), carried to the scaled one by the scaling law above.
    formation, unit, c = case
    stable = is_stable(unit)
    event('stable' if stable else 'unstable')
    if not stable:
        for method in ('auto', 'sparse', 'slycot'):
            check_infinite(lambda: lc.hinfnorm(formation, method=method).gain)
        for method in ('auto', 'lyapunov'):
            check_infinite(lambda: lc.h2norm(formation, method=method))
        return
    sys = unit.to_ss()
    gpeak, fpeak = ct.linfnorm(sys, 1e-13)
    rtol = tolerance(condition(unit, gpeak), 1e-6)
    for method in ('auto', 'sparse'):
        result = lc.hinfnorm(formation, method=method)
        assert result.gain == pytest.approx(gpeak / c, rel=rtol)
    A = dense_state_matrix(unit)
    N = unit.N
    B = np.vstack([np.zeros((N, N)), np.eye(N)])
    P = la.solve_continuous_lyapunov(A, -B @ B.T)
    reference = np.sqrt(np.trace(P[:N, :N])) * c ** -0.75
    assert lc.h2norm(formation) == pytest.approx(reference, rel=max(rtol, 1e-8))


def test_velocity_outputs_with_extreme_gains_are_flagged():
    f = lc.lattice_formation((4, 3), k0=1e-140, b0=1e-71)
    with pytest.warns(UserWarning, match='velocity outputs with gains or dampings beyond'):
        lc.h2norm(f.to_ss(velocity_outputs=True))


def test_one_axis_blocks_too_costly_fall_back_to_lyapunov_estimate():
    # A 1-D mistuned platoon of 3000 vehicles: one Lyapunov block of order 6000 (2e12 flops
    # > _H2_BLOCK_FLOPS), so 'auto' goes to the dense solve, whose estimate refuses it.
    f = lc.lattice_formation((3001,), k0=0.01, b0=0.05, eps=0.001)
    with pytest.raises(ValueError, match=r"would solve 1 Lyapunov equations of order 6000"):
        lc.h2norm(f, method='structured')
    with pytest.raises(ValueError, match=r"Lyapunov solve of order 6000 would take about"):
        lc.h2norm(f)


def test_dc_peak_with_a_tiny_ground_gain_keeps_its_digits():
    # A platoon whose only link to the reference is 1e-12: G(0) = L^{-1} has entries ~1e12,
    # cond(L) ~ 1e12, and plain LU loses about 12 digits of the DC gain.  Reference: the
    # largest singular value of L^{-1}, inverted in 50-digit mpmath from the same gains.
    import mpmath as mp
    n = 7
    lat = lc.Lattice(n)
    forward = np.linspace(0.6, 1.4, n)
    backward = np.linspace(1.3, 0.5, n)
    forward[n - 2] = 1e-12                      # vehicle n-2 toward the reference n-1
    damping = np.linspace(2.0, 3.0, n)          # non-uniform: no structured path
    f = lc.Formation(lat, lc.Gains(lat, [forward], [backward], damping))
    result = lc.hinfnorm(f)
    with mp.workdps(50):
        Lm = mp.matrix(n - 1, n - 1)
        for i in range(n - 1):
            if i + 1 < n - 1:
                Lm[i, i + 1] = -mp.mpf(forward[i])
            if i > 0:
                Lm[i, i - 1] = -mp.mpf(backward[i])
            Lm[i, i] = mp.mpf(forward[i]) + (mp.mpf(backward[i]) if i > 0 else 0)
        gain = max(mp.svd_r(mp.inverse(Lm), compute_uv=False))
    assert result.frequency == 0.0
    assert result.gain == pytest.approx(float(gain), rel=1e-12)


def test_rng_sets_the_sparse_search_start_vectors():
    rng = np.random.default_rng(8)
    lat = lc.Lattice((16, 15))                  # 225 vehicles: the sparse-LU response
    gains = lc.Gains(lat, [rng.uniform(.5, 2, (16, 15)) for _ in range(2)],
                     [rng.uniform(.5, 2, (16, 15)) for _ in range(2)], 0.5)
    f = lc.Formation(lat, gains)
    first = lc.hinfnorm(f, method='sparse')
    assert np.isfinite(first.gain) and lc.stability_margin(f) > 0
    # The same seed again: the same search (equal to rounding: numpy's SIMD sums may depend
    # on memory alignment, so bits are not promised).
    assert lc.hinfnorm(f, method='sparse').gain == pytest.approx(first.gain, rel=1e-13)
    other = lc.hinfnorm(f, method='sparse', rng=7)
    assert other.gain == pytest.approx(first.gain, rel=1e-9)
    with pytest.raises(TypeError):
        lc.hinfnorm(f, seed=7)


# -- heterogeneous formations at scale: selected inversion, H2 identity, refusals ----------------
def random_spd_lattice_matrix(rng, shape, ground_fraction, tiny):
    """A symmetric grounded Laplacian of the lattice graph of `shape` (C-order numbering),
    assembled here: random weights in [0.5, 1.5] on every nearest-neighbour edge and ground
    weights on a random set of nodes (``tiny`` ones 1e-3 of the edge weights)."""
    index = np.arange(int(np.prod(shape))).reshape(shape)
    rows, cols, vals = [], [], []
    for d in range(len(shape)):
        head = index.take(np.arange(shape[d] - 1), axis=d).ravel()
        tail = index.take(np.arange(1, shape[d]), axis=d).ravel()
        weight = rng.uniform(0.5, 1.5, head.size)
        rows += [head, tail]
        cols += [tail, head]
        vals += [-weight, -weight]
    n = index.size
    off = sp.csr_array((np.concatenate(vals + [np.zeros(0)]),
                        (np.concatenate(rows + [np.zeros(0, int)]),
                         np.concatenate(cols + [np.zeros(0, int)]))), shape=(n, n))
    ground = np.zeros(n)
    chosen = rng.choice(n, size=max(1, int(ground_fraction * n)), replace=False)
    ground[chosen] = rng.uniform(0.5, 1.5, chosen.size) * (1e-3 if tiny else 1.0)
    degree = -np.asarray(off.sum(axis=1)).ravel()
    return (off + sp.diags_array(degree + ground)).tocsr(), np.argwhere(index >= 0)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from([(7,), (1, 9), (6, 5), (4, 1, 3), (3, 4, 3), (1, 1, 5), (12, 11)]),
       st.floats(0.05, 1.0), st.booleans(), st.booleans(), st.sampled_from([1, 4, 16, 128]),
       st.integers(0, 2**32 - 1))
def test_selected_inversion_diagonal_matches_dense_inverse(shape, fraction, tiny, geometric,
                                                           leaf, seed):
    A, coordinates = random_spd_lattice_matrix(np.random.default_rng(seed), shape, fraction,
                                               tiny)
    dense = A.toarray()
    expected = np.diag(np.linalg.inv(dense))
    diagonal = _selinv.inverse_diagonal(A, coordinates if geometric else None, leaf=leaf)
    # Both are backward stable: relative errors about eps cond(A) each, which tiny ground
    # weights raise above 1e-12 (test_selected_inversion_tiny_ground_against_mpmath checks
    # those against an exact reference).
    rtol = max(1e-12, 20 * np.finfo(float).eps * np.linalg.cond(dense))
    assert np.max(np.abs(diagonal / expected - 1)) <= rtol


def test_selected_inversion_tiny_ground_against_mpmath():
    # A 5 x 4 lattice grounded at one node with weight 1e-6 (condition number ~ 1e8): the
    # diagonal of the inverse is ~1e6; 40-digit inverse as the reference.
    rng = np.random.default_rng(5)
    A, coordinates = random_spd_lattice_matrix(rng, (5, 4), 0.0, False)
    A = (A + sp.diags_array(np.r_[1e-6, np.zeros(19)])).tocsr()
    import mpmath as mp
    with mp.workdps(40):
        exact = mp.inverse(mp.matrix(A.toarray().tolist()))
        expected = np.array([float(exact[i, i]) for i in range(20)])
    diagonal = _selinv.inverse_diagonal(A, coordinates, leaf=4)
    # Backward stable: eps cond(A) relative (cond ~ 6e6 here).
    assert np.max(np.abs(diagonal / expected - 1)) <= 1e-8
    with pytest.raises(np.linalg.LinAlgError, match='symmetric positive definite'):
        _selinv.inverse_diagonal(-A, coordinates)


def symmetric_random_formation(shape, rng, damping=0.05, references='x1+'):
    """One random gain in [0.008, 0.012] per undirected edge (k_ij = k_ji), not separable."""
    lat = lc.Lattice(shape, references=references)
    forward = [rng.uniform(0.008, 0.012, lat.shape) for _ in shape]
    backward = [np.roll(forward[d], 1, axis=d) for d in range(len(shape))]
    return lc.Formation(lat, lc.Gains(lat, forward, backward, damping))


def directed_random_formation(shape, rng, damping=0.05, low=0.008, high=0.012):
    lat = lc.Lattice(shape)
    return lc.Formation(lat, lc.Gains(lat, [rng.uniform(low, high, lat.shape) for _ in shape],
                                      [rng.uniform(low, high, lat.shape) for _ in shape],
                                      damping))


def lyapunov_h2(formation, inputs=None, outputs=None, velocity=False):
    """trace(C P C^T) with A P + P A^T + B B^T = 0 on the A assembled here."""
    A = dense_state_matrix(formation)
    N = formation.N
    inputs = np.arange(N) if inputs is None else np.asarray(inputs)
    outputs = np.arange(N) if outputs is None else np.asarray(outputs)
    B = np.zeros((2 * N, inputs.size))
    B[N + inputs, np.arange(inputs.size)] = 1.0
    rows = np.concatenate([outputs, N + outputs]) if velocity else outputs
    C = np.eye(2 * N)[rows]
    P = la.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.sqrt(np.trace(C @ P @ C.T)))


@settings(max_examples=12, deadline=None)
@given(st.sampled_from([(9, 8), (5, 4, 3), (30,), (4, 1, 6)]),
       st.sampled_from(['x1+', 'all', [0, 7]]), st.sampled_from([0.05, 0.5, 20.0]),
       st.integers(0, 2**32 - 1))
def test_h2_of_symmetric_random_gains_matches_dense_lyapunov(shape, references, b, seed):
    rng = np.random.default_rng(seed)
    try:
        f = symmetric_random_formation(shape, rng, b, references)
    except ValueError:
        assume(False)
    assume(f.is_grounded and not f.is_separable)
    N = f.N
    expected = lyapunov_h2(f)
    h2 = lc.h2norm(f)
    assert h2.method == 'structured'
    assert h2 == pytest.approx(expected, rel=1e-10)
    # Subsets on one side (and velocity outputs) keep the identity; both sides refuse it.
    some = np.sort(rng.choice(N, size=max(1, N // 3), replace=False))
    for options, reference in [
            ({'output_vehicles': some}, lyapunov_h2(f, outputs=some)),
            ({'disturbance_vehicles': some}, lyapunov_h2(f, inputs=some)),
            ({'output_vehicles': some, 'velocity_outputs': True},
             lyapunov_h2(f, outputs=some, velocity=True)),
            ({'disturbance_vehicles': some, 'velocity_outputs': True},
             lyapunov_h2(f, inputs=some, velocity=True))]:
        sys = f.to_ss(**options)
        value = lc.h2norm(sys)
        assert value.method == 'structured'
        assert value == pytest.approx(reference, rel=1e-10)
    both = f.to_ss(output_vehicles=some, disturbance_vehicles=some)
    with pytest.raises(ValueError, match="every vehicle disturbed or every vehicle observed"):
        lc.h2norm(both, method='structured')
    assert lc.h2norm(both).method == 'lyapunov'


def test_h2_of_symmetric_random_gains_matches_python_control():
    f = symmetric_random_formation((9, 8), np.random.default_rng(11))
    sys = f.to_ss(spatial_dim=2)
    assert lc.h2norm(sys) == pytest.approx(ct.norm(sys, 2), rel=1e-9)


def test_h2_of_a_symmetric_information_graph():
    # A non-lattice graph: nested dissection on breadth-first levels.
    graph = nx.random_regular_graph(3, 60, seed=4)
    rng = np.random.default_rng(4)
    ig = lc.InformationGraph(graph, references=[0, 1])
    gains = lc.GraphGains(ig, {edge: float(rng.uniform(0.5, 1.5)) for edge in graph.edges},
                          damping=0.3)
    f = lc.Formation(ig, gains)
    assert lc.h2norm(f) == pytest.approx(lyapunov_h2(f), rel=1e-10)


def test_h2_refuses_before_any_work_and_names_what_applies():
    # N = 4160 > DENSE_MAX_STATES / 2 with direction-dependent gains: nothing applies.
    f = directed_random_formation((66, 64), np.random.default_rng(0))
    assert 2 * f.N > lc.DENSE_MAX_STATES
    expensive = dict(side_effect=AssertionError("ran before the refusal"))
    with mock.patch.object(_verdicts, 'formation_stability', **expensive), \
            mock.patch.object(sysnorm, 'stability_margin', **expensive), \
            mock.patch.object(_h2, 'lyapunov_h2_squared', **expensive), \
            mock.patch.object(_selinv, 'inverse_diagonal', **expensive):
        for method in ('auto', 'structured', 'lyapunov'):
            with pytest.raises(ValueError, match=r"dense Lyapunov method \(method='lyapunov', "
                                                 r"O\(N\^3\), up to 4096 vehicles.*N=4160\).*"
                                                 r"trace\(L\^-1\) / \(2 b\)"):
                lc.h2norm(f, method=method)
        # Symmetric gains but non-uniform damping: the same refusal, saying why.
        lat = f.lattice
        rng = np.random.default_rng(1)
        forward = [rng.uniform(0.008, 0.012, lat.shape) for _ in range(2)]
        damping = rng.uniform(0.04, 0.06, lat.shape)
        g = lc.Formation(lat, lc.Gains(lat, forward, [np.roll(forward[d], 1, axis=d)
                                                      for d in range(2)], damping))
        with pytest.raises(lc.MethodNotApplicableError, match="needs uniform damping"):
            lc.h2norm(g)


def test_cli_hinf_h2_refuses_before_the_hinf_part(capsys):
    from lattice_control import cli
    with mock.patch.object(sysnorm, 'hinfnorm',
                           side_effect=AssertionError("H-infinity ran first")):
        # Mistuned 226 x 225: 225 one-axis Lyapunov blocks of order 452 are too many for the
        # structured H2 (> _H2_BLOCK_FLOPS), and N = 50625 is beyond the dense method.
        status = cli.main(['hinf', '226x225', '--eps', '0.001', '--b0', '0.05', '--h2',
                           '--quiet'])
    assert status != 0
    assert "up to 4096 vehicles" in capsys.readouterr().err


@settings(max_examples=8, deadline=None)
@given(st.sampled_from([(5, 4), (4, 3, 2), (7, 5)]), st.booleans(),
       st.sampled_from([0.05, 0.3, 2.0]), st.integers(0, 2**32 - 1))
def test_hinf_of_heterogeneous_formations_by_the_large_system_path_matches_slycot(
        shape, symmetric, b, seed):
    # The path of large formations: sparse LU per frequency, Lanczos estimates at the scan
    # points, no level-set certificate; gains in [0.8, 1.2] per directed (or undirected) edge.
    rng = np.random.default_rng(seed)
    lat = lc.Lattice(shape)
    forward = [rng.uniform(0.8, 1.2, lat.shape) for _ in shape]
    backward = ([np.roll(forward[d], 1, axis=d) for d in range(len(shape))] if symmetric
                else [rng.uniform(0.8, 1.2, lat.shape) for _ in shape])
    f = lc.Formation(lat, lc.Gains(lat, forward, backward, b))
    if not is_stable(f):
        event('unstable draw')
        return
    sys = f.to_ss()
    gpeak, fpeak = ct.linfnorm(sys, 1e-12)
    with mock.patch.object(_limits, 'NORM_DENSE_VEHICLES', 0), \
            mock.patch.object(_limits, 'NORM_CERTIFY_MAX_STATES', 0):
        result = lc.hinfnorm(f, method='sparse')
    assert result.certified is False
    check_against_slycot(sys, result, gpeak, fpeak, tolerance(condition(f, gpeak), 1e-8))


def test_dense_stability_certificate_replaces_the_sparse_margin():
    # 210 vehicles with direction-dependent gains: stability from the dense eigenvalues of L
    # (the sparse margin is never asked); an unstable draw still goes to the margin
    # (test_stability_of_large_unstable_formations_uses_the_sparse_margin).
    f = directed_random_formation((15, 15), np.random.default_rng(3), damping=0.05)
    assert f.N == 210 and dense_abscissa(f)[0] < 0
    with mock.patch.object(sysnorm, 'stability_margin',
                           side_effect=AssertionError("sparse margin asked")):
        result = lc.hinfnorm(f)
    assert result.method == 'sparse' and np.isfinite(result.gain)
    # Non-uniform damping: the certificate does not apply.
    assert not _verdicts.dense_stability_certificate(
        lc.Formation(f.lattice, lc.Gains(f.lattice, f.gains.forward, f.gains.backward,
                                         np.linspace(0.04, 0.06, 225).reshape(15, 15))),
        1e-12)


def test_symmetric_heterogeneous_hinf_is_structured_at_scale():
    # 10^4 vehicles, one random gain per undirected edge: the closed form of lambda_min,
    # certified; lambda_min from scipy's shift-invert Lanczos on the L assembled here.
    f = symmetric_random_formation((101, 100), np.random.default_rng(0))
    lam = float(sp.linalg.eigsh(sp.csc_matrix(f.laplacian), k=1, sigma=0,
                                return_eigenvectors=False)[0])
    b = 0.05
    expected = 1 / lam if lam <= b * b / 2 else 1 / (b * np.sqrt(lam - b * b / 4))
    result = lc.hinfnorm(f)
    assert result.method == 'structured' and result.certified is True
    assert result.gain == pytest.approx(expected, rel=1e-10)


# -- subset_hinfnorm --------------------------------------------------------------------------
def test_subset_hinfnorm_matches_the_dense_state_space_of_the_subsets():
    from lattice_control.sysnorm import subset_hinfnorm
    lat = lc.Lattice((5, 8), references='x1-')
    rng = np.random.default_rng(1234)
    k = [rng.uniform(0.5, 1.5, lat.shape) for _ in range(4)]
    f = lc.Formation(lat, lc.Gains(lat, k[:2], k[2:], 0.3))
    for inputs, outputs in (([3], [30]), ([0, 7, 20], [5, 31]), (list(range(20)), [1])):
        sys = lc.formation_to_ss(f, disturbance_vehicles=inputs, output_vehicles=outputs)
        expected = ct.linfnorm(sys, 1e-12)[0]
        result = subset_hinfnorm(f, inputs, outputs)
        assert result.method == 'sparse' and result.certified
        assert result.gain == pytest.approx(expected, rel=1e-9)
    with pytest.raises(TypeError, match='formation must be a lattice_control.Formation'):
        subset_hinfnorm(sys, [0], [1])
    with pytest.raises(ValueError, match="output_vehicles must be vehicle numbers in 0..31"):
        subset_hinfnorm(f, [0], [32])


def test_subset_hinfnorm_finds_the_narrow_peak_of_a_long_predecessor_lattice():
    # (1601 x 2), predecessor following along x1: the corner entry from the leader's neighbour
    # to the last vehicle of line 0 is (1/2) k0^(n-1) (1/z^n + 1/(z + 2 k0)^n) over the two
    # x2 modes (mu = 0, 2 k0; u[0]^2 = 1/2), z = k0 - w^2 + j w b0: a peak of relative width
    # ~ 1/sqrt(n) at w = sqrt(k0 - b0^2/2), and far from it the gain underflows to 0.
    from lattice_control.sysnorm import subset_hinfnorm
    n, k0, b0 = 1600, 1.0, 1.0
    lat = lc.Lattice((n + 1, 2))
    f = lc.Formation(lat, lc.predecessor_gains(lat, k0, b0))
    result = subset_hinfnorm(f, 2 * (n - 1), 0)
    # The mu = 0 term peaks at rho^n / (2 k0), rho = k0 / (b0 sqrt(k0 - b0^2/4)), where |z|
    # is least; there |z / (z + 2 k0)|^n < 0.34^1600 leaves the other term below rounding.
    rho = k0 / (b0 * np.sqrt(k0 - b0 * b0 / 4))
    assert result.gain == pytest.approx(0.5 * np.exp(n * np.log(rho)) / k0, rel=1e-11)
    assert result.frequency == pytest.approx(np.sqrt(k0 - b0 * b0 / 2), rel=1e-6)
