"""Directed formations: zero edge gains, eps = k0 and predecessor following.

Every expected value comes from outside the package: the Laplacian is assembled in
:mod:`tests._mpdirected` from the definitions, eigenvalues are mpmath's at ``40 + 25 N``
digits (enough for Jordan blocks of any size up to ``N``), the predecessor platoon's
H-infinity and H2 norms come from its explicit transfer ``(z I - k S)^{-1}`` in mpmath, and
the exact spectrum of a triangular axis is its diagonal, the sum of each vehicle's gains.
"""

import warnings

import mpmath as mp
import numpy as np
import pytest

import lattice_control as lc
from lattice_control.exceptions import MethodNotApplicableError

from _mpdirected import closed_loop, eigenvalues, laplacian, platoon_gain, platoon_h2
from _mpreference import reference_mask

FACES = ['x1+', 'x1-', ['x1-', 'x1+'], 'all', ['x2+'], ['x1+', 'x2-']]


def platoon(n, k0, b0):
    lattice = lc.Lattice(n + 1)
    return lc.Formation(lattice, lc.predecessor_gains(lattice, k0, b0))


def peak_frequency(k0, b0):
    # ||G(j w)|| = phi(|k/z|) / |z| with phi increasing (a unitary diagonal similarity removes
    # the phase of k/z), so the peak is where |z| = |k - w^2 + j b w| is least.
    return np.sqrt(k0 - b0 * b0 / 2) if k0 > b0 * b0 / 2 else 0.0


def reference_spectrum(L, b):
    """Both closed-loop roots of every eigenvalue of L (uniform b), as complex numbers."""
    return np.array([complex(s) for s in closed_loop(eigenvalues(L), b)])


def assert_same_multiset(got, expected, rtol):
    got = list(np.asarray(got, dtype=complex))
    expected = list(np.asarray(expected, dtype=complex))
    assert len(got) == len(expected)
    scale = max(max(abs(v) for v in expected), 1e-300)
    for value in got:
        distances = np.abs(np.array(expected) - value)
        j = int(np.argmin(distances))
        assert distances[j] <= rtol * scale, (value, expected)
        expected.pop(j)


def random_directed(rng):
    """A small random lattice formation with zero gains: separable or not, any faces."""
    D = int(rng.integers(1, 3))
    shape = (int(rng.integers(3, 9)),) if D == 1 else tuple(
        int(n) for n in rng.integers(3, 5, size=2))
    faces = [f for f in FACES if D == 2 or '2' not in str(f)]
    references = faces[int(rng.integers(len(faces)))]
    lattice = lc.Lattice(shape, references=references)
    separable = bool(rng.integers(2))
    forward, backward = [], []
    for d, n in enumerate(shape):
        profile_shape = [1] * D
        profile_shape[d] = n
        size = tuple(profile_shape) if separable else shape
        for arrays in (forward, backward):
            gains = rng.choice([0.25, 0.5, 1.0, 2.0], size=size)
            gains[rng.random(size) < 0.4] = 0.0
            arrays.append(gains)
    uniform = bool(rng.random() < 0.75)
    # b^2/4 is no sum of the gains drawn (multiples of 1/4): no critically damped
    # one-vehicle block, whose double root no double-precision method resolves below 1e-8.
    damping = 0.8 if uniform else rng.choice([0.7, 1.3, 2.9], size=shape)
    gains = lc.Gains(lattice, forward, backward, damping)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        formation = lc.Formation(lattice, gains)
    full_forward = [np.broadcast_to(a, shape) for a in forward]
    full_backward = [np.broadcast_to(a, shape) for a in backward]
    L = laplacian(shape, reference_mask(shape, references), full_forward, full_backward)
    b = np.broadcast_to(damping, shape).reshape(-1)[~reference_mask(shape, references).ravel()]
    return formation, L, np.asarray(b, dtype=float)


def reachable(L):
    """Vehicles with a path of positive gains to a reference (row sum > 0), by plain BFS."""
    N = L.shape[0]
    grounded = {i for i in range(N) if L[i].sum() > 1e-12}
    frontier = list(grounded)
    while frontier:
        j = frontier.pop()
        for i in range(N):
            if i != j and L[i, j] < 0 and i not in grounded:
                grounded.add(i)
                frontier.append(i)
    return len(grounded) == N


def mp_closed_loop(L, b):
    """All eigenvalues of A = [[0, I], [-L, -diag(b)]] in mpmath (any damping)."""
    N = L.shape[0]
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(b)]])
    # A Jordan block of L of size m gives blocks of size m of A: 40 + 25 N digits suffice.
    with mp.workdps(40 + 25 * N):
        return np.array([complex(v) for v in mp.eig(mp.matrix(A.tolist()), left=False,
                                                     right=False)])


# -- building directed formations ------------------------------------------------------------
def test_eps_equal_to_k0_is_a_one_directional_axis():
    lat = lc.Lattice((4, 3))
    g = lc.mistuned_gains(lat, k0=1.0, b0=0.5, eps=1.0)
    assert g.backward[0].item() == 0.0 and g.forward[0].item() == 2.0 and g.is_directed
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, eps=1.0)
    assert f.is_directed and f.is_grounded
    d = lc.dirichlet_mistuned_gains(lc.Lattice(5, references='all'), 1.0, 1.0, 1.0)
    assert d.forward[0].ravel().tolist() == [0.0, 0.0, 1.0, 2.0, 2.0]
    for build in (lambda: lc.mistuned_gains(lat, 1.0, 0.5, 1.5),
                  lambda: lc.lattice_formation(4, k0=1.0, b0=0.5, eps=1.0 + 1e-12)):
        with pytest.raises(ValueError, match=r'eps must be in \[0, k0\) = \[0, 1.0\) or eps = '
                                             r'k0 \(a one-directional axis\), got eps=1'):
            build()
    with pytest.raises(ValueError, match=r'eps = k0 must keep the gain k0 \+ eps'):
        lc.mistuned_gains(lat, 1e150, 1.0, 1e150)
    # The gain design keeps its open box (its sensitivities need simple eigenvalues).
    with pytest.raises(ValueError, match=r'eps must be in \(0, k0\)'):
        lc.design_gains((4, 3), 1.0, 0.5, 1.0)


def test_zero_edge_gains_are_accepted_and_negative_ones_refused():
    lat = lc.Lattice((3, 3))
    g = lc.Gains(lat, forward=[0.0, 1.0], backward=1.0, damping=1.0)
    assert g.is_directed and not lc.symmetric_gains(lat, 1.0, 1.0).is_directed
    assert lc.profile_gains(lat, forward=[lambda x1, x2: 0 * x1, 1.0], backward=1.0,
                            damping=1.0).is_directed
    with pytest.raises(ValueError, match=r'forward\[0\] must be positive and finite everywhere '
                                         r'it is used, or exactly 0 .* for example .*-1.0'):
        lc.Gains(lat, forward=[-1.0, 1.0], backward=1.0, damping=1.0)
    with pytest.raises(ValueError, match='damping must be positive and finite'):
        lc.Gains(lat, forward=1.0, backward=1.0, damping=0.0)
    with pytest.raises(ValueError, match=r'backward\[1\] must be in the valid gain range'):
        lc.Gains(lat, forward=1.0, backward=[1.0, 1e-200], damping=1.0)
    nx = pytest.importorskip('networkx')
    graph = lc.InformationGraph(nx.path_graph(3), references=[2])
    gg = lc.GraphGains(graph, {(0, 1): 0.0, (1, 0): 1.0, (1, 2): 1.0, (2, 1): 0.0}, damping=1.0)
    assert gg.is_directed
    with pytest.raises(ValueError, match=r'edge_gains must be positive and finite everywhere '
                                         r'it is used, or exactly 0'):
        lc.GraphGains(graph, {(0, 1): -1.0, (1, 2): 1.0}, damping=1.0)


@pytest.mark.parametrize('references, forward, backward', [
    ('x1+', [1, 1, 1, 1, 1], [0, 0, 0, 0, 0]),
    ('x1-', [0, 0, 0, 0, 0], [1, 1, 1, 1, 1]),
    ('all', [0, 0, 0.5, 1, 1], [1, 1, 0.5, 0, 0]),
    (['x1-', 'x1+'], [0, 0, 0.5, 1, 1], [1, 1, 0.5, 0, 0]),
])
def test_predecessor_gains_look_toward_the_references(references, forward, backward):
    g = lc.predecessor_gains(lc.Lattice(5, references=references), k0=1.0, b0=0.5)
    assert np.broadcast_to(g.forward[0], (5,)).tolist() == forward
    assert np.broadcast_to(g.backward[0], (5,)).tolist() == backward
    f = lc.Formation(g.lattice, g)
    # Each vehicle's gain sum along the axis is k0: the exact spectrum is {k0}.
    assert np.all(f.laplacian.diagonal() == 1.0) and f.is_grounded


def test_predecessor_gains_other_axes_and_directions():
    lat = lc.Lattice((4, 3), references='x2+')
    with pytest.raises(ValueError, match=r'no reference side along axis 0: the references '
                                         r"'x2\+' include no face x1- or x1\+; give direction"):
        lc.predecessor_gains(lat, 1.0, 1.0)
    g = lc.predecessor_gains(lat, 1.0, 1.0, direction=-1)
    assert g.forward[0].item() == 0.0 and g.forward[1].item() == 1.0
    with pytest.warns(UserWarning, match='connected to no reference'):
        f = lc.Formation(lc.Lattice(4), lc.predecessor_gains(lc.Lattice(4), 1.0, 1.0,
                                                              direction=-1))
    assert not f.is_grounded
    with pytest.raises(ValueError, match=r'direction must be None, \+1 or -1, got direction=2'):
        lc.predecessor_gains(lc.Lattice(4), 1.0, 1.0, direction=2)
    with pytest.raises(ValueError, match='predecessor_gains needs lattice axes'):
        nx = pytest.importorskip('networkx')
        lc.predecessor_gains(lc.InformationGraph(nx.path_graph(3), [0]), 1.0, 1.0)


# -- grounding ------------------------------------------------------------------------------
@pytest.mark.parametrize('seed', range(4))
def test_grounding_follows_directed_paths(seed):
    rng = np.random.default_rng([1234, seed])
    for _ in range(60):
        formation, L, _ = random_directed(rng)
        assert formation.is_grounded == reachable(L), formation


def test_ungrounded_directed_margin_is_zero_and_mode_refused():
    with pytest.warns(UserWarning):
        f = lc.Formation(lc.Lattice(4), lc.predecessor_gains(lc.Lattice(4), 1.0, 1.0,
                                                              direction=-1))
    with pytest.warns(UserWarning, match='not grounded'):
        assert lc.stability_margin(f).margin == 0.0
    with pytest.warns(UserWarning), pytest.raises(MethodNotApplicableError,
                                                  match='mode_shape=True on a directed'):
        lc.stability_margin(f, mode_shape=True)


# -- spectra: structured = sparse = dense-or-refused = mpmath --------------------------------
@pytest.mark.parametrize('seed', range(4))
def test_random_directed_spectra_against_mpmath(seed):
    rng = np.random.default_rng([4321, seed])
    checked = 0
    while checked < 55:
        formation, L, b = random_directed(rng)
        if not formation.is_grounded:
            continue
        checked += 1
        if np.all(b == b[0]):
            expected = reference_spectrum(L, float(b[0]))
        else:
            expected = mp_closed_loop(L, b)
        margin = -max(expected.real)
        count = 2 * formation.N
        methods = ['sparse', 'dense'] + (['structured'] if formation.is_separable
                                         and formation.uniform_damping is not None else [])
        for method in methods:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter('error')
                    values = lc.least_stable_eigenvalues(formation, count, method=method)
                    result = lc.stability_margin(formation, method=method)
            except MethodNotApplicableError as error:
                assert method == 'dense' and "use method='sparse'" in str(error)
                continue
            assert_same_multiset(values, expected, rtol=1e-9)
            # Directed gains can destabilise a formation: the margin may be negative.
            assert abs(result.margin - margin) <= 1e-9 * abs(margin), (method, formation)
        assert lc.stability_margin(formation).margin == pytest.approx(margin, rel=1e-9)


@pytest.mark.parametrize('n', [2, 5, 20, 60])
def test_dense_eig_scatters_but_the_margin_is_exact(n):
    k0, b0 = 0.3, 0.5                   # underdamped: s = -b0/2 +- j sqrt(k0 - b0^2/4)
    f = platoon(n, k0, b0)
    exact = b0 / 2
    scattered = np.linalg.eigvals(f.state_matrix().toarray())
    if n >= 20:
        # An n-fold defective eigenvalue: eig spreads it by about eps^(1/n).
        assert np.max(np.abs(scattered.real + exact)) > 1e-3
    for method in ('auto', 'structured', 'sparse', 'dense'):
        result = lc.stability_margin(f, method=method)
        assert result.margin == exact and result.certified
        assert result.eigenvalue == complex(-b0 / 2, np.sqrt(k0 - b0 * b0 / 4))


def test_dense_refuses_an_ill_conditioned_block():
    # Axis 1 mistuned toward the wrong end inside each strongly connected line (eps just
    # below k0), axis 0 predecessor following: blocks of 30 exponentially non-normal vehicles.
    lat = lc.Lattice((4, 31), references=['x1+', 'x2+'])
    g = lc.Gains(lat, forward=[1.0, 0.001], backward=[0.0, 1.999], damping=1.0)
    f = lc.Formation(lat, g)
    with pytest.raises(MethodNotApplicableError, match=r"method='dense': a strongly connected "
                                                       r"group of 30 vehicles"):
        lc.stability_margin(f, method='dense')
    exact = lc.stability_margin(f).margin
    L = laplacian((4, 31), reference_mask((4, 31), ['x1+', 'x2+']),
                  [np.full((4, 31), 1.0), np.full((4, 31), 0.001)],
                  [np.zeros((4, 31)), np.full((4, 31), 1.999)])
    # One line's block (31 x 31 tridiagonal, up to the coupling): its least eigenvalue in
    # mpmath; the predecessor axis adds its diagonal 1 to every eigenvalue of the line.
    line = L[:30, :30] - np.eye(30) * 1.0
    lam = min(mp.re(v) for v in eigenvalues(line, dps=200)) + 1
    with mp.workdps(60):
        s = -(1 - mp.sqrt(1 - 4 * lam)) / 2 if lam <= 0.25 else mp.mpf(-0.5)
    assert exact == pytest.approx(float(-s), rel=1e-9)


def test_large_separable_directed_margin_is_exact():
    lat = lc.Lattice((31624, 31623))
    f = lc.Formation(lat, lc.predecessor_gains(lat, k0=0.01, b0=0.5))
    assert f.N == 1000014129
    with mp.workdps(40):
        expected = float(mp.mpf(0.5) / 2 - mp.sqrt(mp.mpf(0.5) ** 2 / 4 - mp.mpf(0.01)))
    assert lc.stability_margin(f).margin == pytest.approx(expected, rel=1e-15)
    # The sparse method on 10^5 vehicles in a line: one-vehicle components, closed forms.
    g = platoon(10 ** 5, 0.01, 0.5)
    assert lc.stability_margin(g, method='sparse').margin == pytest.approx(expected, rel=1e-15)


# -- H-infinity and H2 -------------------------------------------------------------------------
@pytest.mark.parametrize('seed', range(3))
def test_platoon_hinf_against_mpmath(seed):
    rng = np.random.default_rng([99, seed])
    for _ in range(8):
        n = int(rng.integers(1, 30))
        k0 = float(rng.choice([0.1, 0.5, 1.0, 2.0]))
        b0 = float(rng.choice([0.5, 1.0, 1.5, 2.5]))
        w = peak_frequency(k0, b0)
        expected = float(platoon_gain(n, k0, b0, w))
        f = platoon(n, k0, b0)
        for method in ('structured', 'sparse', 'slycot'):
            result = lc.hinfnorm(f, method=method)
            assert result.gain == pytest.approx(expected, rel=1e-9), (method, n, k0, b0)
        if k0 <= b0 * b0 / 2:
            assert lc.predecessor_hinfnorm(n, k0, b0) == pytest.approx(expected, rel=1e-12)


def test_two_dimensional_predecessor_hinf_is_the_platoon_norm():
    # References x1+ only: axis 2 is Neumann-Neumann (least eigenvalue 0), so the worst
    # block is the platoon itself.
    lat = lc.Lattice((13, 5))
    f = lc.Formation(lat, lc.predecessor_gains(lat, 1.0, 1.0))
    expected = float(platoon_gain(12, 1.0, 1.0, peak_frequency(1.0, 1.0)))
    assert lc.hinfnorm(f).gain == pytest.approx(expected, rel=1e-10)
    assert lc.hinfnorm(f, method='sparse').gain == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize('n, k0, b0', [(1, 1.0, 1.0), (6, 1.0, 1.0), (12, 0.5, 1.5),
                                       (25, 2.0, 1.0)])
def test_platoon_h2_against_mpmath(n, k0, b0):
    expected = float(platoon_h2(n, k0, b0))
    f = platoon(n, k0, b0)
    for method in ('structured', 'lyapunov', 'slycot'):
        assert lc.h2norm(f, method=method) == pytest.approx(expected, rel=1e-8), method


# -- the closed forms ---------------------------------------------------------------------------
def test_predecessor_margin_against_mpmath():
    for k0, b0 in [(0.01, 0.5), (1.0, 0.5), (0.0625, 0.5), (3.0, 7.0)]:
        lam = eigenvalues(np.diag(np.full(6, k0)) - k0 * np.eye(6, k=1))
        s = closed_loop(lam, b0)
        expected = -max(float(mp.re(v)) for v in s)
        assert lc.predecessor_margin(k0, b0) == pytest.approx(expected, rel=1e-14)
        assert lc.stability_margin(platoon(40, k0, b0)).margin == pytest.approx(expected,
                                                                                rel=1e-14)
    assert np.allclose(lc.predecessor_margin(np.array([0.01, 1.0]), 0.5),
                       [lc.predecessor_margin(0.01, 0.5), 0.25])
    with pytest.raises(ValueError, match='k0 must be positive'):
        lc.predecessor_margin(0.0, 1.0)


def test_growth_rate_is_the_limit_of_the_exact_norms():
    k0, b0 = 1.0, 1.0
    rate, w = lc.predecessor_hinf_growth_rate(k0, b0)
    assert rate == pytest.approx(np.log(2 / np.sqrt(3)), rel=1e-14)
    assert w == pytest.approx(np.sqrt(0.5), rel=1e-14)
    gains = {n: platoon_gain(n, k0, b0, w) for n in (5, 6, 40, 41, 200, 201)}
    # The per-vehicle ratio tends to exp(rate); the formula is asymptotic: at n = 5 the
    # prefactor still moves it by a few percent, at n = 200 by 1e-4 or less.
    errors = [abs(float(mp.log(gains[n + 1] / gains[n])) - rate) for n in (5, 40, 200)]
    assert errors[0] > 1e-3 and errors[0] > errors[1] > errors[2] and errors[2] < 1e-3
    # At and below the threshold k0 <= b0^2 / 2 the growth is linear (rate 0).
    assert lc.predecessor_hinf_growth_rate(0.5, 1.0) == (0.0, 0.0)
    ratio = lc.predecessor_hinfnorm(2000, 0.5, 1.0) / lc.predecessor_hinfnorm(1000, 0.5, 1.0)
    assert ratio == pytest.approx(4001 / 2001, rel=1e-6)
    # Theorem 2's rate at eps -> k0 is the predecessor rate with gain 2 k0.
    assert lc.hinf_growth_rate(0.5, 1.0, 0.5 * (1 - 1e-12))[0] == pytest.approx(rate, rel=1e-6)
    with pytest.raises(ValueError, match=r'exact only for k0 <= b0\^2/2'):
        lc.predecessor_hinfnorm(10, 1.0, 1.0)


# -- every other analysis: exact or refusing ---------------------------------------------------
def test_other_analyses_refuse_or_stay_exact():
    f = platoon(6, 1.0, 1.0)
    with pytest.raises(MethodNotApplicableError, match="mode_shape=True on a directed"):
        lc.stability_margin(f, mode_shape=True)
    with pytest.raises(MethodNotApplicableError, match="mode_shape=True on a directed"):
        lc.stability_margin(f, method='sparse', mode_shape=True)
    with pytest.raises(MethodNotApplicableError, match="use finite differences of"):
        lc.gain_sensitivity(f)
    with pytest.raises(MethodNotApplicableError, match="use finite differences of"):
        lc.gain_sensitivity(f, 'hinf')
    with pytest.raises(MethodNotApplicableError, match=r"the PDE's least eigenvalue .* half "
                                                       r"the lattice's"):
        lc.pde_eigenvalues(f)
    T = np.linspace(0.0, 4.0, 9)
    x0 = np.r_[np.linspace(1.0, 0.5, 6), np.zeros(6)]
    with pytest.raises(MethodNotApplicableError, match="method='sparse'"):
        lc.initial_response(f, T, x0, method='structured')
    N = f.N
    L = laplacian((7,), reference_mask((7,), 'x1+'), [np.ones(7)], [np.zeros(7)])
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.eye(N)]])
    with mp.workdps(40):
        E = mp.expm(mp.matrix(A.tolist()) * mp.mpf(0.5))
        x = mp.matrix(x0.tolist())
        expected = [x]
        for _ in range(8):
            x = E * x
            expected.append(x)
    expected = np.array([[float(col[i]) for col in expected] for i in range(N)])
    for method in ('auto', 'sparse', 'dense'):
        response = lc.initial_response(f, T, x0, method=method)
        assert np.allclose(response.outputs, expected, rtol=1e-9, atol=1e-12), method
