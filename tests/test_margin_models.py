"""Margins and delay margins of the follow-up models (relative velocity, lag, delay).

Every expected value is computed here independently: numpy eig of a state matrix assembled
in the test from L_p, L_v, b and tau; a Chebyshev collocation of the delay equation written
in the test; mpmath roots at 40 digits; the closed forms derived in the docstrings of
lattice_control.delays (Routh-Hurwitz, the crossing frequency).
"""

import warnings

import mpmath
import numpy as np
import pytest

import lattice_control as lc
from lattice_control import _dynamics
from lattice_control._threads import single_threaded_blas
from lattice_control.exceptions import MethodNotApplicableError


# -- independent references -----------------------------------------------------------------
def assembled_A(f):
    """The closed-loop A from L_p, L_v, b, tau (states [p; v] or [p; v; a])."""
    N = f.N
    Lp = f.laplacian.toarray()
    Lv = f.velocity_laplacian.toarray() if f.velocity_laplacian is not None else 0 * Lp
    K = Lv + np.diag(f.damping)
    I, Z = np.eye(N), np.zeros((N, N))
    if f.lag is None:
        return np.block([[Z, I], [-Lp, -K]])
    T = np.diag(1.0 / f.lag_times)
    return np.block([[Z, I, Z], [Z, Z, I], [-T @ Lp, -T @ K, -T]])


def rightmost(values):
    return values[np.argmax(values.real)]


def cheb(M):
    x = np.cos(np.pi * np.arange(M + 1) / M)
    c = np.hstack([2, np.ones(M - 1), 2]) * (-1) ** np.arange(M + 1)
    X = np.tile(x, (M + 1, 1)).T
    D = np.outer(c, 1 / c) / (X - X.T + np.eye(M + 1))
    return D - np.diag(D.sum(axis=1))


def collocated_rightmost(A0, A1, h, M=32):
    """Rightmost eigenvalue of the collocated generator of x' = A0 x + A1 x(t - h), refined
    by Newton on det(sI - A0 - A1 e^{-sh})."""
    with single_threaded_blas():
        return _collocated_rightmost(A0, A1, h, M)


def _collocated_rightmost(A0, A1, h, M):
    n = A0.shape[0]
    G = np.kron(cheb(M) * 2 / h, np.eye(n))
    G[:n, :] = 0
    G[:n, :n] = A0
    G[:n, -n:] = A1
    s = rightmost(np.linalg.eigvals(G))
    for _ in range(8):
        Ms = s * np.eye(n) - A0 - A1 * np.exp(-s * h)
        dM = np.eye(n) + h * A1 * np.exp(-s * h)
        try:
            step = 1 / np.trace(np.linalg.solve(Ms, dM))
        except np.linalg.LinAlgError:
            break                   # s is a root to working precision
        s = s - step
        if abs(step) < 1e-15 * abs(s):
            break
    return s


def mode_blocks(lam, b, kappa, tau, on):
    """The scalar mode's delay equation, states [p, v(, a)]."""
    if tau:
        A0 = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]], float)
        A1 = np.zeros((3, 3))
        row, scale = 2, 1 / tau
    else:
        A0, A1 = np.array([[0, 1], [0, 0]], float), np.zeros((2, 2))
        row, scale = 1, 1.0
    A1[row, 0] = -scale * lam
    A1[row, 1] = -scale * kappa
    if on == 'relative':
        A0[row, 1] -= scale * b
    else:
        A1[row, 1] -= scale * b
    return A0, A1


def symmetrized_spectrum(L):
    """Eigenvalues of a tridiagonal L with positive off-diagonal products, through the
    similar symmetric matrix with off-diagonals -sqrt(L[i, i+1] L[i+1, i]) (dense eig of a
    mistuned L is ill-conditioned)."""
    off = -np.sqrt(np.diag(L, 1) * np.diag(L, -1))
    return np.linalg.eigvalsh(np.diag(np.diag(L)) + np.diag(off, 1) + np.diag(off, -1))


def random_formation(rng, family):
    n = int(rng.integers(2, 7))
    shape = (n,) if rng.random() < 0.5 else (n, int(rng.integers(2, 5)))
    k0 = float(rng.uniform(0.2, 2.0))
    b0 = float(rng.uniform(0.2, 2.0))
    kw = {}
    if family == 'relative':
        kw['velocity'] = 'relative'
    elif family == 'mixed':
        kw.update(velocity='mixed', bv0=float(rng.uniform(0.1, 2.0)))
    elif family == 'lag':
        kw['velocity'] = str(rng.choice(['absolute', 'relative', 'mixed']))
        if kw['velocity'] == 'mixed':
            kw['bv0'] = float(rng.uniform(0.1, 2.0))
        kw['lag'] = float(rng.uniform(0.01, 0.5))
    if rng.random() < 0.3:
        kw['eps'] = float(rng.uniform(0, 0.9)) * k0
    if kw.get('velocity', 'absolute') != 'absolute' and rng.random() < 0.3:
        bv = kw.get('bv0', b0)
        kw['eps_v'] = float(rng.uniform(0, 0.9)) * bv        # velocity mistuned differently
    return lc.lattice_formation(shape, k0=k0, b0=b0, **kw)


# -- without delay: structured = dense = assembled eig -------------------------------------
@pytest.mark.parametrize('family', ['relative', 'mixed', 'lag'])
def test_random_models_against_assembled_eig(family):
    rng = np.random.default_rng(1234)
    structured = 0
    for _ in range(200):
        f = random_formation(rng, family)
        values = np.linalg.eigvals(assembled_A(f))
        expected = rightmost(values)
        scale = np.abs(values).max()
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            result = lc.stability_margin(f)
            dense = lc.stability_margin(f, method='dense')
        structured += result.method == 'structured'
        assert result.method == ('structured' if _dynamics.modal_model(f) else 'dense')
        assert abs(result.margin + expected.real) <= 1e-9 * scale
        assert abs(dense.margin + expected.real) <= 1e-9 * scale
        k = min(4, values.size)
        ours = lc.least_stable_eigenvalues(f, k)
        reference = values[np.argsort(-values.real)][:k]
        assert np.allclose(np.sort(ours.real), np.sort(reference.real), atol=1e-9 * scale)
    assert structured > 50


def test_structured_margin_relatively_accurate_mpmath():
    # A long chain: lambda_min = 4 k0 sin^2(pi / (2 (2 n - 1))) (the paper's Lemma at eps = 0),
    # a margin of about 1e-9 beside O(1) roots of the cubic.
    mpmath.mp.dps = 40
    n, k0, b0, tau = 4001, 1.0, 0.5, 0.1
    for velocity in ('relative', 'mixed', 'absolute'):
        kw = {'bv0': 0.3} if velocity == 'mixed' else {}
        f = lc.lattice_formation(n, k0=k0, b0=b0, velocity=velocity, lag=tau, **kw)
        model = _dynamics.modal_model(f)
        lam = 4 * k0 * mpmath.sin(mpmath.pi / (2 * (2 * n - 1))) ** 2
        roots = mpmath.polyroots([tau, 1, model.b + model.c + model.beta * lam, lam],
                                 maxsteps=100, extraprec=60)
        expected = max(roots, key=lambda z: mpmath.re(z))
        result = lc.stability_margin(f)
        assert abs(result.margin + float(mpmath.re(expected))) <= 1e-13 * result.margin
        assert 0 < result.margin < 1e-6


def test_billion_vehicles_structured_under_a_second():
    import time
    f = lc.lattice_formation((31624, 31623), k0=0.01, b0=0.5, velocity='relative', lag=0.1)
    start = time.perf_counter()
    result = lc.stability_margin(f)
    assert time.perf_counter() - start < 5        # 0.2 s measured; loaded machines
    assert result.method == 'structured' and result.margin > 0


def test_directed_lattice_structured():
    # Relative velocity gains cannot be one-directional (eps_v < bv0): the lag alone.
    f = lc.lattice_formation((5, 3), k0=1.0, b0=0.5, eps=1.0, lag=0.05)
    expected = rightmost(np.linalg.eigvals(assembled_A(f)))
    result = lc.stability_margin(f)
    assert result.method == 'structured'
    # The predecessor-following axis is one Jordan block: dense eig scatters by eps^(1/n).
    assert abs(result.margin + expected.real) <= 1e-3


# -- delays ----------------------------------------------------------------------------------
def test_random_delay_modes_against_collocation():
    rng = np.random.default_rng(1234)
    for case in range(200):
        n = int(rng.integers(2, 6))
        on = str(rng.choice(['relative', 'feedback']))
        velocity = str(rng.choice(['absolute', 'relative', 'mixed']))
        kw = {'bv0': float(rng.uniform(0.1, 1.0))} if velocity == 'mixed' else {}
        lag = float(rng.uniform(0.02, 0.3)) if rng.random() < 0.4 else None
        h = float(rng.uniform(0.01, 0.6))
        f = lc.lattice_formation(n, k0=float(rng.uniform(0.2, 1.5)),
                                 b0=float(rng.uniform(0.3, 1.5)), velocity=velocity,
                                 lag=lag, delay=h, delay_on=on, **kw)
        model = _dynamics.modal_model(f)
        lams = np.linalg.eigvalsh(f.laplacian.toarray())
        expected = max((collocated_rightmost(*mode_blocks(lam, model.b,
                                                            model.beta * lam + model.c,
                                                            model.tau, on), h)
                        for lam in lams), key=lambda z: z.real)
        result = lc.stability_margin(f)
        assert result.method == 'structured' and result.certified
        assert abs(result.margin + expected.real) <= 1e-8 * max(1.0, abs(expected)), case


def test_delay_dense_equals_structured_and_collocation():
    rng = np.random.default_rng(1234)
    for _ in range(3):
        f = lc.lattice_formation((3, 3), k0=1.0, b0=float(rng.uniform(0.3, 1.0)),
                                 velocity='mixed', bv0=0.3, lag=0.1,
                                 delay=float(rng.uniform(0.05, 0.3)))
        dense = lc.stability_margin(f, method='dense')
        structured = lc.stability_margin(f, method='structured')
        N = f.N
        Lp, Lv = f.laplacian.toarray(), f.velocity_laplacian.toarray()
        I, Z = np.eye(N), np.zeros((N, N))
        A0 = np.block([[Z, I, Z], [Z, Z, I], [Z, -np.diag(f.damping) / 0.1, -I / 0.1]])
        A1 = np.block([[Z, Z, Z], [Z, Z, Z], [-Lp / 0.1, -Lv / 0.1, Z]])
        expected = collocated_rightmost(A0, A1, f.delay, M=24)
        assert dense.certified
        assert abs(dense.margin + expected.real) <= 1e-8
        assert abs(structured.margin - dense.margin) <= 1e-9


def test_delay_margin_closed_form_crossing():
    rng = np.random.default_rng(1234)
    for case in range(200):
        lam = float(rng.uniform(0.01, 8.0))
        b = float(rng.uniform(0.1, 2.0))
        beta = float(rng.uniform(0, 1.0)) if rng.random() < 0.6 else 0.0
        tau = float(rng.uniform(0.01, 0.3)) if rng.random() < 0.4 else 0.0
        on = str(rng.choice(['relative', 'feedback']))
        h = lc.mode_delay_margin(lam, b, beta=beta, tau=tau, delay_on=on)
        kappa = beta * lam
        stable = b + kappa > 0 and (tau == 0 or b + kappa > tau * lam)
        if not stable:
            assert h == 0
            continue
        assert 0 < h < np.inf
        below = collocated_rightmost(*mode_blocks(lam, b, kappa, tau, on), h * (1 - 1e-3))
        above = collocated_rightmost(*mode_blocks(lam, b, kappa, tau, on), h * (1 + 1e-3))
        assert below.real < 0 < above.real, case


def test_delay_margin_formation_sides():
    for kw in ({}, {'velocity': 'relative'}, {'lag': 0.05}, {'velocity': 'mixed', 'bv0': 0.2}):
        for on in ('relative', 'feedback'):
            f = lc.lattice_formation((4, 3), k0=1.0, b0=0.6, delay_on=on, **kw)
            hm = lc.delay_margin(f)
            lams = np.linalg.eigvalsh(f.laplacian.toarray())
            model = _dynamics.modal_model(f)
            per_mode = lc.mode_delay_margin(lams, model.b, beta=model.beta, c=model.c,
                                            tau=model.tau, delay_on=on)
            assert np.isclose(hm, per_mode.min(), rtol=1e-12)
            for factor, sign in ((0.98, 1), (1.02, -1)):
                g = lc.lattice_formation((4, 3), k0=1.0, b0=0.6, delay_on=on,
                                         delay=factor * hm, **kw)
                assert sign * lc.stability_margin(g).margin > 0


def test_delay_margin_dense_graph():
    graph = lc.lattice_formation((4, 3), k0=1.0, b0=0.6).lattice
    gains = lc.symmetric_gains(graph, 1.0, 0.6)
    f = lc.Formation(graph, gains)
    assert lc.delay_margin(f, method='dense') == pytest.approx(lc.delay_margin(f), rel=1e-12)


def test_delay_margin_billion_and_limit():
    import time
    start = time.perf_counter()
    big = lc.lattice_formation((31624, 31623), k0=1.0, b0=0.5)
    h = lc.delay_margin(big)
    assert time.perf_counter() - start < 5        # 0.1 s measured
    # The limit: lambda_max -> 4 k0 D = 8; omega^2 = (sqrt(b^4 + 4 lam^2) - b^2) / 2.
    omega = np.sqrt((np.sqrt(0.5 ** 4 + 4 * 64) - 0.25) / 2)
    assert h == pytest.approx(np.arctan(0.5 / omega) / omega, rel=1e-6)


# -- closed forms ----------------------------------------------------------------------------
def test_rprv_roots_and_margin_scaling():
    rng = np.random.default_rng(1234)
    for _ in range(200):
        lam, beta, b = rng.uniform(1e-3, 5), rng.uniform(0.05, 2), rng.uniform(0, 1)
        ours = lc.rprv_roots(lam, beta, b)
        expected = np.roots([1, beta * lam + b, lam])
        assert np.allclose(sorted(ours, key=lambda z: (z.real, z.imag)),
                           sorted(expected, key=lambda z: (z.real, z.imag)), atol=1e-12)
    # Symmetric RPRV: S = beta lambda_min / 2 = O(1/n^2).  Mistuned both gain sets alike
    # (eps_v = beta eps): the symmetrized chain is Toeplitz with diagonal 2 k0 and
    # off-diagonal -sqrt(k0^2 - eps^2), so lambda_min -> 2 (k0 - sqrt(k0^2 - eps^2)) and the
    # margin tends to beta (k0 - sqrt(k0^2 - eps^2)), a positive constant.
    sizes = np.array([200, 400, 800])
    for eps in (0.0, 0.5):
        margins = []
        for n in sizes:
            f = lc.lattice_formation(n, k0=1.0, b0=0.5, velocity='relative', eps=eps,
                                     eps_v=0.5 * eps)
            lam_min = symmetrized_spectrum(f.laplacian.toarray()).min()
            S = lc.stability_margin(f).margin
            assert S == pytest.approx(lc.rprv_margin(lam_min, 0.5), rel=1e-8)
            margins.append(S)
        if eps == 0:
            fitted = np.polyfit(np.log(sizes), np.log(margins), 1)[0]
            assert abs(fitted + 2) < 0.05
        else:
            limit = 0.5 * (1.0 - np.sqrt(1.0 - eps ** 2))
            gaps = np.abs(np.array(margins) - limit)
            assert np.all(np.diff(gaps) < 0) and gaps[-1] < 1e-3 * limit


def test_lag_threshold_routh_hurwitz():
    rng = np.random.default_rng(1234)
    for _ in range(200):
        tau, b, beta = rng.uniform(0.05, 1), rng.uniform(0.1, 2), rng.uniform(0, 1)
        threshold = lc.lag_stability_threshold(tau, b=b, beta=beta)
        for lam in (0.5 * threshold, 2 * threshold) if np.isfinite(threshold) else (10.0,):
            stable = np.roots([tau, 1, b + beta * lam, lam]).real.max() < 0
            assert stable == (lam < threshold)
    with pytest.raises(ValueError, match='b \\+ c >= 0'):
        lc.lag_stability_threshold(0.1, b=-1.0)


@pytest.mark.parametrize('dim', [1, 2, 3])
def test_critical_size_both_sides(dim):
    n = lc.critical_size(1.0, 0.5, 0.4, beta=0.1, dim=dim, velocity='mixed')
    assert n is not None

    def rightmost_real(m):
        f = lc.lattice_formation((m,) * dim, k0=1.0, b0=0.5, velocity='mixed', bv0=0.1,
                                 lag=0.4)
        return np.linalg.eigvals(assembled_A(f)).real.max()
    assert rightmost_real(n) >= -1e-12
    if n > 2:
        assert rightmost_real(n - 1) < 0
    assert lc.critical_size(1.0, 0.5, 0.1, beta=0.2, velocity='mixed') is None


# -- refusals --------------------------------------------------------------------------------
def test_refusals():
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, velocity='relative', lag=0.1, eps=1.0)
    with pytest.raises(MethodNotApplicableError, match="method='sparse' of the follow-up "
                                                       "models needs positive gains"):
        lc.stability_margin(f, method='sparse')
    g = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, velocity='relative', eps_v=0.2)
    with pytest.raises(MethodNotApplicableError, match='modes that decouple'):
        lc.stability_margin(g, method='structured')
    with pytest.raises(MethodNotApplicableError, match='modes that decouple'):
        lc.delay_margin(g, method='structured')
    big = lc.lattice_formation((10, 10), k0=1.0, b0=0.5, velocity='relative', eps_v=0.2,
                               delay=0.1)
    with pytest.raises(MethodNotApplicableError, match='DELAY_DENSE_MAX_VEHICLES=16'):
        lc.stability_margin(big)
    d = lc.lattice_formation(5, k0=1.0, b0=0.5, delay=0.1)
    with pytest.raises(ValueError, match='mode_shape=True'):
        lc.stability_margin(d, mode_shape=True)


def test_mode_shape_where_exact():
    f = lc.lattice_formation((5, 4), k0=0.1, b0=0.5, velocity='mixed', bv0=0.05, lag=0.1)
    result = lc.stability_margin(f, mode_shape=True)
    dense = lc.stability_margin(f, method='dense', mode_shape=True)
    assert np.allclose(np.abs(result.mode_shape), np.abs(dense.mode_shape), atol=1e-8)


def _closed_form_spectrum(m1, n2, k0):
    """Eigenvalues of the symmetric (m1 + 1) x n2 lattice, references x1+: the Dirichlet-
    Neumann chain 4 k0 sin^2((2j - 1) pi / (2 (2 m1 + 1))) plus the free chain
    4 k0 sin^2(j pi / (2 n2))."""
    first = 4 * k0 * np.sin((2 * np.arange(1, m1 + 1) - 1) * np.pi / (2 * (2 * m1 + 1))) ** 2
    second = 4 * k0 * np.sin(np.arange(n2) * np.pi / (2 * n2)) ** 2
    return np.add.outer(first, second).ravel()


def test_sampled_spectrum_against_every_mode():
    # 199 x 100 modes: beyond enumeration, the sampled search against every mode's roots.
    k0, b0, tau, bv0 = 1.0, 0.8, 0.15, 0.1
    f = lc.lattice_formation((200, 100), k0=k0, b0=b0, velocity='mixed', bv0=bv0, lag=tau)
    lam = _closed_form_spectrum(199, 100, k0)
    beta = bv0 / k0
    companion = np.zeros((lam.size, 3, 3))
    companion[:, 0, :] = -np.stack([np.full(lam.size, 1 / tau), (b0 + beta * lam) / tau,
                                    lam / tau], axis=1)
    companion[:, 1, 0] = companion[:, 2, 1] = 1
    with single_threaded_blas():
        expected = np.linalg.eigvals(companion).real.max()
    assert lc.stability_margin(f).margin == pytest.approx(-expected, rel=1e-9)


def test_sampled_delay_spectrum_against_every_mode():
    k0, b0, h = 1.0, 0.6, 0.25
    f = lc.lattice_formation((40, 30), k0=k0, b0=b0, velocity='relative', delay=h,
                             delay_on='feedback')
    lam = _closed_form_spectrum(39, 30, k0)
    beta = b0 / k0
    expected = max((collocated_rightmost(*mode_blocks(x, 0.0, beta * x, 0.0, 'feedback'), h,
                                         M=24) for x in lam), key=lambda z: z.real)
    result = lc.stability_margin(f)
    assert result.certified
    assert result.margin == pytest.approx(-expected.real, rel=1e-8, abs=1e-12)


# -- the sparse certified path of the follow-up models (no delay) --------------------------
def random_symmetric_graph_formation(rng):
    """A random connected graph with symmetric per-edge gains (positions, and velocities
    unlike them), per-vehicle damping and lags: modes that do not decouple."""
    import networkx as nx
    n = int(rng.integers(12, 26))
    G = nx.connected_watts_strogatz_graph(n, 4, 0.3, seed=int(rng.integers(1 << 30)))
    graph = lc.InformationGraph(G, references=[0])
    labels = graph.labels
    edges = [(labels[i], labels[j]) for i, j in graph.edges()]
    damping = (rng.uniform(0.0, 1.0, graph.num_nodes) if rng.random() < 0.7
               else float(rng.uniform(0.1, 1.0)))
    gains = lc.GraphGains(graph, {e: float(rng.uniform(0.05, 2.0)) for e in edges}, damping)
    family = rng.choice(['mixed', 'relative', 'lag', 'mixed lag'])
    kw = {}
    if family != 'lag':
        kw['velocity'] = 'relative' if family == 'relative' else 'mixed'
        kw['velocity_gains'] = lc.GraphGains(
            graph, {e: float(rng.uniform(0.01, 1.0)) for e in edges}, 1.0)
    if 'lag' in family:
        kw['lag'] = (rng.uniform(0.005, 0.2, graph.num_nodes) if rng.random() < 0.6
                     else float(rng.uniform(0.01, 0.2)))
    return lc.Formation(graph, gains, **kw)


def test_sparse_random_models_against_assembled_eig():
    rng = np.random.default_rng(1234)
    certified = 0
    for _ in range(200):
        f = random_symmetric_graph_formation(rng)
        assert _dynamics.modal_model(f) is None
        with single_threaded_blas():
            values = np.linalg.eigvals(assembled_A(f))
        expected = rightmost(values)
        scale = np.abs(values).max()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            result = lc.stability_margin(f, method='sparse')
        assert result.method == 'sparse'
        assert abs(result.margin + expected.real) <= 1e-9 * scale
        messages = [str(w.message) for w in caught]
        if result.certified:
            certified += 1
            assert not any('could not be certified' in m for m in messages)
        else:
            # Never silently: the warning says so, and any bound it proves holds.
            assert any('could not be certified' in m for m in messages)
            bound = [m for m in messages if 'a margin of at least' in m]
            if bound:
                proved = float(bound[0].split('a margin of at least ')[1].split(';')[0])
                assert proved <= -expected.real + 1e-9 * scale
    # The overdamped (real rightmost) cases are certified.
    assert certified >= 20


def overdamped_grid(shape, lag=None, seed=0):
    """Per-vehicle damping (no decoupling) with symmetric relative velocity gains."""
    lattice = lc.Lattice(shape)
    damping = np.random.default_rng(seed).uniform(0.4, 0.6, shape)
    return lc.Formation(lattice, lc.Gains(lattice, 0.01, 0.01, damping), velocity='mixed',
                        velocity_gains=lc.symmetric_gains(lattice, 0.05, 0.05), lag=lag)


def test_sparse_against_dense_eig_2000_states():
    f = overdamped_grid((40, 25))
    result = lc.stability_margin(f, method='sparse')
    assert result.certified and f.N == 975
    values = np.linalg.eigvals(assembled_A(f))
    order = np.argsort(-values.real)
    assert result.margin == pytest.approx(-values[order[0]].real, rel=1e-9)
    four = lc.least_stable_eigenvalues(f, 4, method='sparse')
    assert np.allclose(four, values[order[:4]], rtol=1e-8)


@pytest.mark.parametrize('lag', [None, 0.1])
def test_sparse_against_structured_where_modes_decouple(lag):
    # 12 000 / 18 000 states; uniform damping and velocity gains proportional to the
    # position gains, so the structured path applies and is independent of the sparse one.
    f = lc.lattice_formation((101, 60), k0=0.01, b0=0.5, velocity='mixed', bv0=0.02,
                             lag=lag)
    assert _dynamics.modal_model(f) is not None
    sparse = lc.stability_margin(f, method='sparse')
    structured = lc.stability_margin(f, method='structured')
    assert sparse.certified
    assert sparse.margin == pytest.approx(structured.margin, rel=1e-10)
    if lag is None:
        k = lc.least_stable_eigenvalues(f, 3, method='sparse')
        assert np.allclose(k, lc.least_stable_eigenvalues(f, 3, method='structured'),
                           rtol=1e-9)


def test_sparse_auto_above_dense_size_and_uncertified_warning(monkeypatch):
    from lattice_control import _limits
    f = overdamped_grid((12, 10), lag=0.05)
    monkeypatch.setattr(_limits, 'DENSE_MAX_STATES', 100)
    result = lc.stability_margin(f)
    assert result.method == 'sparse' and result.certified
    values = np.linalg.eigvals(assembled_A(f))
    assert result.margin == pytest.approx(-values.real.max(), rel=1e-9)
    # Velocity gains mistuned unlike the position gains: no symmetrising similarity.
    g = lc.lattice_formation((12, 10), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, eps_v=0.1)
    with pytest.warns(UserWarning, match='could not be certified: the numerical-range '
                                         'certificate needs gains'):
        uncertified = lc.stability_margin(g, method='sparse')
    assert not uncertified.certified
    values = np.linalg.eigvals(assembled_A(g))
    assert uncertified.margin == pytest.approx(-values.real.max(), rel=1e-9)
    directed = lc.lattice_formation((6, 5), k0=1.0, b0=0.5, eps=1.0, velocity='mixed',
                                    bv0=0.3, lag=0.1)
    with pytest.raises(MethodNotApplicableError, match='positive gains on every edge'):
        lc.stability_margin(directed, method='sparse')


# -- delays: the rightmost roots over every mode -------------------------------------------
def every_mode_roots(lams, b, beta, c, tau, on, h, top=4, M=24):
    """The `top` rightmost roots of every mode (the test's own collocation, Newton-refined on
    the scalar quasi-polynomial), merged."""
    found = []
    with single_threaded_blas():
        for lam in lams:
            A0, A1 = mode_blocks(lam, b, beta * lam + c, tau, on)
            n = A0.shape[0]
            G = np.kron(cheb(M) * 2 / h, np.eye(n))
            G[:n, :] = 0
            G[:n, :n] = A0
            G[:n, -n:] = A1
            values = np.linalg.eigvals(G)
            kept = []
            for s in values[np.argsort(-values.real)][:3 * top]:
                for _ in range(8):
                    Ms = s * np.eye(n) - A0 - A1 * np.exp(-s * h)
                    dM = np.eye(n) + h * A1 * np.exp(-s * h)
                    try:
                        step = 1 / np.trace(np.linalg.solve(Ms, dM))
                    except np.linalg.LinAlgError:
                        break
                    s = s - step
                    if abs(step) < 1e-15 * abs(s):
                        break
                Ms = s * np.eye(n) - A0 - A1 * np.exp(-s * h)
                size = abs(s) + np.abs(A0).max() + np.abs(A1).max() * abs(np.exp(-s * h))
                # A root (not a spurious eigenvalue of the discretisation), found once.
                if np.linalg.svd(Ms, compute_uv=False)[-1] <= 1e-9 * size \
                        and all(abs(s - t) > 1e-8 * abs(s) for t in kept):
                    kept.append(s)
            found += kept[:top]
    found = np.array(found)
    return found[np.argsort(-found.real, kind='stable')]


@pytest.mark.parametrize('case', [
    dict(shape=(40, 30), k0=1.0, b0=0.6, velocity='relative', delay=0.25, delay_on='feedback'),
    dict(shape=(60, 25), k0=1.0, b0=0.5, velocity='mixed', bv0=0.2, delay=0.1),
    dict(shape=(9,), k0=1.0, b0=0.5, lag=0.1, delay=0.1),
])
def test_delay_k_rightmost_over_every_mode(case):
    case = dict(case)
    shape = case.pop('shape')
    f = lc.lattice_formation(shape, **case)
    model = _dynamics.modal_model(f)
    if len(shape) == 2:
        lams = _closed_form_spectrum(shape[0] - 1, shape[1], case['k0'])
    else:
        lams = np.linalg.eigvalsh(f.laplacian.toarray())
    expected = every_mode_roots(lams, model.b, model.beta, model.c, model.tau, f.delay_on,
                                f.delay)
    assert lc.stability_margin(f).certified
    ours = lc.least_stable_eigenvalues(f, 6)
    # Real parts in order, and each value among the expected ones.
    assert np.allclose(ours.real, expected.real[:6], rtol=1e-8, atol=1e-12)
    for s in ours:
        assert np.min(np.abs(expected[:12] - s)) <= 1e-8 * abs(s)


def test_k_rightmost_beyond_enumeration_closed_form():
    # 9 million RPRV modes (beyond enumeration): the contour's k rightmost roots against the
    # closed-form spectrum (Dirichlet-Neumann chain (+) free chain) and the quadratic formula.
    huge = lc.lattice_formation((3000, 3000), k0=1.0, b0=0.5, velocity='relative')
    lam = _closed_form_spectrum(2999, 3000, 1.0).reshape(2999, 3000)[:20, :20].ravel()
    B = 0.5 * lam
    roots = (-B + np.sqrt((B * B - 4 * lam).astype(complex))) / 2
    roots = np.concatenate([roots, roots.conj()])
    expected = roots[np.argsort(-roots.real, kind='stable')][:5]
    ours = lc.least_stable_eigenvalues(huge, 5)
    assert np.allclose(ours.real, expected.real, rtol=1e-9)
    assert np.allclose(np.abs(ours.imag), np.abs(expected.imag), rtol=1e-9)


# -- the delay margin of formations whose modes do not decouple ---------------------------
def test_delay_margin_general_sides_and_structured():
    kw = dict(k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, eps_v=0.2, lag=0.05)
    g = lc.lattice_formation((4, 3), **kw)
    assert _dynamics.modal_model(g) is None
    hm = lc.delay_margin(g)
    assert hm.method == 'dense' and 0 < hm < np.inf
    # Either side, the margin of the delayed formation (the N-vehicle collocation, a
    # computation that shares nothing with the pencil scan) changes sign.
    below = lc.stability_margin(lc.lattice_formation((4, 3), delay=0.98 * hm, **kw))
    above = lc.stability_margin(lc.lattice_formation((4, 3), delay=1.02 * hm, **kw))
    assert below > 0 > above
    # At the margin a root sits on the axis at the crossing frequency.
    A0, A1 = _modelroots_blocks(lc.lattice_formation((4, 3), delay=float(hm), **kw))
    s = collocated_rightmost(A0, A1, float(hm))
    assert abs(s.real) < 1e-7 and abs(abs(s.imag) - hm.frequency) < 1e-6 * hm.frequency
    # Where the modes decouple the scan agrees with the per-mode closed form.
    f = lc.lattice_formation((5, 4), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3)
    from lattice_control import _delaymargin
    h, _ = _delaymargin.general_delay_margin(f)
    assert h == pytest.approx(float(lc.delay_margin(f)), rel=1e-10)


def _modelroots_blocks(f):
    """The N-vehicle delay equation's blocks, assembled here from L_p, L_v, b and tau."""
    N = f.N
    Lp = f.laplacian.toarray()
    Lv = f.velocity_laplacian.toarray() if f.velocity_laplacian is not None else 0 * Lp
    B = np.diag(f.damping)
    T = np.diag(1 / f.lag_times)
    I, Z = np.eye(N), np.zeros((N, N))
    A0 = np.block([[Z, I, Z], [Z, Z, I], [Z, -T @ B, -T]])
    A1 = np.block([[Z, Z, Z], [Z, Z, Z], [-T @ Lp, -T @ Lv, Z]])
    return A0, A1


def test_sparse_delay_against_collocation():
    # Modes that do not decouple: the projected collocation refined on the sparse M(s) and
    # counted on det M(s), against the test's own collocation of the N-vehicle equation.
    f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, eps_v=0.2,
                             delay=0.3)
    result = lc.stability_margin(f, method='sparse')
    assert result.method == 'sparse' and result.certified
    N = f.N
    Lp, Lv = f.laplacian.toarray(), f.velocity_laplacian.toarray()
    I, Z = np.eye(N), np.zeros((N, N))
    A0 = np.block([[Z, I], [Z, -np.diag(f.damping)]])
    A1 = np.block([[Z, Z], [-Lp, -Lv]])
    expected = collocated_rightmost(A0, A1, 0.3)
    assert result.margin == pytest.approx(-expected.real, rel=1e-9)
