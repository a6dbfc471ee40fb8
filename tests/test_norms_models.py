"""H-infinity and H2 norms of the follow-up models (relative velocity feedback, actuator lag,
delays) against python-control/slycot and scipy on state matrices assembled here, and for
delays against the exact frequency response evaluated densely."""

import re
import warnings

import control as ct
import numpy as np
import pytest
import scipy.linalg as la
from scipy.optimize import minimize_scalar

import lattice_control as lc
from lattice_control import _dynamics, _limits, _modelnorms, _modelroots
from lattice_control._threads import single_threaded_blas
from lattice_control.exceptions import MethodNotApplicableError

CASES = 200


# -- references assembled here ---------------------------------------------------------------
def parts(f):
    """``(L_p, L_v + diag(b), tau)`` as dense arrays (tau None without lag)."""
    Lp = f.laplacian.toarray()
    Kv = np.diag(np.asarray(f.damping, dtype=float))
    if f.velocity_laplacian is not None:
        Kv = Kv + f.velocity_laplacian.toarray()
    return Lp, Kv, (None if f.lag_times is None else np.asarray(f.lag_times, dtype=float))


def assembled(f, velocity=False):
    """``(A, B, C)`` of the delay-free model from the module docstring of _dynamics:
    ``p' = v, v' = a + w, tau a' = -(L_p p + K_v v) - a`` (``v' = u + w`` without lag)."""
    Lp, Kv, tau = parts(f)
    N = Lp.shape[0]
    Z, I = np.zeros((N, N)), np.eye(N)
    if tau is None:
        A = np.block([[Z, I], [-Lp, -Kv]])
    else:
        T = np.diag(1.0 / tau)
        A = np.block([[Z, I, Z], [Z, Z, I], [-T @ Lp, -T @ Kv, -T]])
    n = A.shape[0]
    B = np.zeros((n, N))
    B[N:2 * N] = I
    C = np.zeros((2 * N if velocity else N, n))
    C[:N, :N] = I
    if velocity:
        C[N:, N:2 * N] = I
    return A, B, C


def transfer(f, w, velocity=False):
    """``G_we(j w)`` for an array of frequencies, from the definition ``M(s)^{-1} n(s)``,
    ``M(s) = s^2 (tau s + 1) I + E_f [s B + E_r (L_p + s L_v)]`` (batched)."""
    Lp, Kv, tau = parts(f)
    N = Lp.shape[0]
    b = np.diag(np.asarray(f.damping, dtype=float))
    Lv = Kv - b
    tau = np.zeros(N) if tau is None else tau
    s = 1j * np.asarray(w, dtype=float)[:, None, None]
    e = np.exp(-s * (f.delay or 0.0))
    relative = Lp + s * Lv
    if f.delay is None or f.delay_on == 'relative':
        feedback = s * b + e * relative
    else:
        feedback = e * (s * b + relative)
    M = s * s * np.diag(1.0 + 0 * tau) + s ** 3 * np.diag(tau) + feedback
    G = np.linalg.solve(M, np.diag(np.ones(N)) * (1.0 + s * tau[None, None, :]))
    if velocity:
        G = np.concatenate([G, s * G], axis=1)
    return G


def dense_peak(f, w_high, velocity=False, points=4000):
    """The peak of ``sigma_max(G_we(j w))`` on a fine grid of ``[0, w_high]``, refined."""
    w = np.linspace(0.0, w_high, points)
    gains = np.linalg.svd(transfer(f, w, velocity), compute_uv=False)[:, 0]
    best = -np.inf
    for k in np.argsort(gains)[::-1][:4]:
        low, high = w[max(k - 1, 0)], w[min(k + 1, points - 1)]
        gain = lambda x: -np.linalg.svd(transfer(f, [x], velocity), compute_uv=False)[0, 0]
        found = minimize_scalar(gain, bounds=(low, high), method='bounded',
                                options={'xatol': 1e-12 * max(high, 1e-300)})
        best = max(best, -found.fun, gains[k])
    return best


def pade_abscissa(f, order=10):
    """Rightmost pole of the delay formation with an order-`order` Pade delay, assembled
    here through python-control interconnections (independent of _dynamics)."""
    Lp, Kv, tau = parts(f)
    N = Lp.shape[0]
    b = np.diag(np.asarray(f.damping, dtype=float))
    Lv = Kv - b
    num, den = ct.pade(f.delay, order)
    delay = ct.ss(ct.tf(num, den))
    block = ct.append(*([delay] * N))
    lag = np.zeros(N) if tau is None else tau
    # Vehicle chain: input u (N), states p, v (and a); outputs p, v.
    Z, I = np.zeros((N, N)), np.eye(N)
    if tau is None:
        Av = np.block([[Z, I], [Z, Z]])
        Bv = np.vstack([Z, I])
    else:
        T = np.diag(1.0 / lag)
        Av = np.block([[Z, I, Z], [Z, Z, I], [Z, Z, -T]])
        Bv = np.vstack([Z, Z, T])
    Cv = np.zeros((2 * N, Av.shape[0]))
    Cv[:, :2 * N] = np.eye(2 * N)
    plant = ct.ss(Av, Bv, Cv, np.zeros((2 * N, N)))
    if f.delay_on == 'relative':
        delayed, direct = np.hstack([Lp, Lv]), np.hstack([Z, b])
    else:
        delayed, direct = np.hstack([Lp, Kv]), np.zeros((N, 2 * N))
    # u = -direct [p; v] - delay(delayed [p; v])
    controller = ct.parallel(ct.series(ct.ss([], [], [], delayed), block),
                             ct.ss([], [], [], direct))
    loop = ct.feedback(plant, controller, sign=-1)
    return float(np.max(np.linalg.eigvals(loop.A).real))


def stable_or_skip(A):
    """+1 stable, -1 unstable, 0 too close to decide."""
    margin = float(np.max(np.linalg.eigvals(A).real))
    return 1 if margin < -1e-6 else (-1 if margin > 1e-6 else 0)


# -- random formations -----------------------------------------------------------------------
def random_shape(rng):
    if rng.random() < 0.5:
        return (int(rng.integers(2, 7)),)
    return (int(rng.integers(2, 4)), int(rng.integers(2, 4)))


def structured_formation(rng, delay=False):
    kind = rng.choice(['relative', 'mixed', 'absolute'])
    kwargs = dict(k0=float(rng.uniform(0.3, 2.0)), b0=float(rng.uniform(0.3, 1.5)),
                  velocity=str(kind))
    if kind == 'mixed':
        kwargs['bv0'] = float(rng.uniform(0.1, 1.0))
    if kind == 'absolute' or rng.random() < 0.6:
        kwargs['lag'] = float(rng.uniform(0.02, 0.4))
    if delay:
        kwargs['delay'] = float(rng.uniform(0.02, 0.4))
        kwargs['delay_on'] = str(rng.choice(['relative', 'feedback']))
        if kind == 'absolute' and rng.random() < 0.5:
            kwargs.pop('lag')
    return lc.lattice_formation(random_shape(rng), **kwargs)


def general_formation(rng, delay=False):
    """Mistuned position or velocity gains, or per-vehicle lags: no modal decoupling."""
    shape = random_shape(rng)
    kind = str(rng.choice(['relative', 'mixed']))
    k0 = float(rng.uniform(0.5, 2.0))
    kwargs = dict(k0=k0, b0=float(rng.uniform(0.4, 1.5)), velocity=kind)
    if kind == 'mixed':
        kwargs['bv0'] = bv = float(rng.uniform(0.2, 1.0))
    else:
        bv = kwargs['b0']
    choice = rng.integers(3)
    if choice == 0:
        kwargs['eps'] = float(rng.uniform(0.05, 0.5)) * k0
    elif choice == 1:
        kwargs['eps_v'] = float(rng.uniform(0.1, 0.8)) * bv
    if delay:
        kwargs['delay'] = float(rng.uniform(0.02, 0.3))
        kwargs['delay_on'] = str(rng.choice(['relative', 'feedback']))
    f = lc.lattice_formation(shape, **kwargs)
    if choice == 2 or rng.random() < 0.3:
        lag = rng.uniform(0.02, 0.3, f.lattice.shape)
        f = lc.Formation(f.lattice, f.gains, velocity=f.velocity,
                         velocity_gains=f.velocity_gains, lag=lag, delay=f.delay,
                         delay_on=f.delay_on)
    return f


def norm_quietly(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return function(*args, **kwargs)


# -- delay-free: slycot and scipy on the A assembled here ------------------------------------
@pytest.mark.parametrize('family', ['structured', 'general'])
def test_hinf_and_h2_against_slycot(family):
    rng = np.random.default_rng(1234 if family == 'structured' else 4321)
    compared = general = 0
    for case in range(CASES):
        f = (structured_formation if family == 'structured' else general_formation)(rng)
        assert (_dynamics.modal_model(f) is not None) or family == 'general'
        velocity = bool(rng.random() < 0.3)
        A, B, C = assembled(f, velocity)
        verdict = stable_or_skip(A)
        if verdict == 0:
            continue
        sys = ct.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])))
        ours = norm_quietly(lc.hinfnorm, lc.formation_to_ss(f, velocity_outputs=velocity))
        h2 = norm_quietly(lc.h2norm, lc.formation_to_ss(f, velocity_outputs=velocity))
        if verdict < 0:
            assert ours.gain == np.inf and h2 == np.inf, (case, f)
            continue
        expected = ct.linfnorm(sys, 1e-12)[0]
        assert ours.gain == pytest.approx(expected, rel=1e-8), (case, f, ours)
        P = la.solve_continuous_lyapunov(A, -B @ B.T)
        assert h2 == pytest.approx(np.sqrt(np.trace(C @ P @ C.T)), rel=1e-8), (case, f)
        if family == 'structured':
            assert ours.method == 'structured' and ours.certified
            assert h2.method == 'structured'
        elif ours.method == 'sparse':
            # A random mistuning can leave the formation structured (one vehicle per axis).
            assert h2.method == 'lyapunov'
            general += 1
        compared += 1
    assert compared >= CASES * 0.6
    assert family == 'structured' or general >= CASES * 0.5


def test_structured_sparse_and_slycot_agree():
    rng = np.random.default_rng(77)
    for case in range(40):
        f = structured_formation(rng)
        A, _, _ = assembled(f)
        if stable_or_skip(A) <= 0:
            continue
        structured = lc.hinfnorm(f)
        sparse = lc.hinfnorm(f, method='sparse')
        slycot = lc.hinfnorm(f, method='slycot')
        assert sparse.gain == pytest.approx(structured.gain, rel=1e-9), (case, f)
        assert slycot.gain == pytest.approx(structured.gain, rel=1e-8), (case, f)
        assert sparse.certified
        assert lc.h2norm(f, method='slycot') == pytest.approx(lc.h2norm(f), rel=1e-8)


def test_mode_peak_against_mpmath():
    """The per-mode peak (roots of d|chi|^2/dw) against a 40-digit maximisation."""
    import mpmath
    mpmath.mp.dps = 40
    rng = np.random.default_rng(5)
    for _ in range(30):
        model = _dynamics.ModalModel(b=float(rng.uniform(0, 1)), beta=float(rng.uniform(0, 1)),
                                     tau=float(rng.choice([0.0, rng.uniform(0.01, 0.3)])))
        lam = float(10 ** rng.uniform(-3, 1))
        if model.b + model.beta * lam - model.tau * lam <= 0.05 or model.b + model.beta * lam <= 0.05:
            continue
        gain, w = _modelnorms.mode_peaks(model, np.array([lam]), False)
        # |chi(jw)|^2 = (lam - x)^2 + x (a - tau x)^2 and |n|^2 = 1 + tau^2 x at 40 digits:
        # the peak of |n|^2 / |chi|^2 is at x = 0 or a real root of its derivative.
        tau, a, l = (mpmath.mpf(model.tau), mpmath.mpf(model.b + model.beta * lam),
                     mpmath.mpf(lam))
        q = lambda x: (l - x) ** 2 + x * (a - tau * x) ** 2
        ratio = lambda x: (1 + tau * tau * x) / q(x)
        coefficients = [tau ** 2, 1 - 2 * a * tau, a * a - 2 * l, l * l]   # q, highest first
        dq = [3 * tau ** 2, 2 * (1 - 2 * a * tau), a * a - 2 * l]
        # p' q - p q' with p = 1 + tau^2 x, highest first.
        r = [tau ** 2 * coefficients[0] - tau ** 2 * dq[0],
             tau ** 2 * coefficients[1] - tau ** 2 * dq[1] - dq[0],
             tau ** 2 * coefficients[2] - tau ** 2 * dq[2] - dq[1],
             tau ** 2 * coefficients[3] - dq[2]]
        while r and r[0] == 0:
            r = r[1:]
        candidates = [mpmath.mpf(0)]
        for root in mpmath.polyroots(r[::-1], maxsteps=400, extraprec=400, asc=True):
            if abs(mpmath.im(root)) < mpmath.mpf(10) ** -30 and mpmath.re(root) > 0:
                candidates.append(mpmath.re(root))
        expected = mpmath.sqrt(max(ratio(c) for c in candidates))
        assert gain[0] == pytest.approx(float(expected), rel=1e-12)


def test_h2_mode_formulas_against_lyapunov():
    rng = np.random.default_rng(11)
    for _ in range(CASES):
        tau = float(rng.choice([0.0, rng.uniform(0.01, 1.0)]))
        model = _dynamics.ModalModel(b=float(rng.uniform(0.01, 2)), beta=float(rng.uniform(0, 1)),
                                     c=0.0, tau=tau)
        lam = float(10 ** rng.uniform(-3, 1))
        a = model.b + model.beta * lam
        if a - tau * lam <= 1e-3:
            continue
        position, speed = _modelnorms.mode_h2_squared(model, np.array([lam]), True)
        if tau == 0:
            A = np.array([[0, 1], [-lam, -a]])
            B = np.array([[0.0], [1.0]])
            Cp, Cv = np.array([[1.0, 0]]), np.array([[0, 1.0]])
        else:
            A = np.array([[0, 1, 0], [0, 0, 1], [-lam / tau, -a / tau, -1 / tau]])
            B = np.array([[0.0], [1.0], [0.0]])   # w enters v' (p'' = a + w)
            Cp, Cv = np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]])
        P = la.solve_continuous_lyapunov(A, -B @ B.T)
        assert position[0] == pytest.approx((Cp @ P @ Cp.T)[0, 0], rel=1e-9)
        assert speed[0] == pytest.approx((Cv @ P @ Cv.T)[0, 0], rel=1e-9)


# -- delays: the exact frequency response, densely ---------------------------------------------
def _delay_reference(f, velocity):
    Lp, Kv, _ = parts(f)
    kp = float(np.abs(Lp).sum(axis=1).max())
    kv = float(np.abs(Kv).sum(axis=1).max())
    g0 = float(np.linalg.svd(np.linalg.inv(Lp), compute_uv=False)[0])
    a = kv + (1.0 / g0 if velocity else 0.0)
    c = kp + 1.0 / g0
    w_high = (a + np.sqrt(a * a + 4 * c)) / 2     # above it the gain is below G(0)
    return dense_peak(f, w_high, velocity)


@pytest.mark.parametrize('family', ['structured', 'general'])
def test_delay_hinf_against_dense_frequency_response(family):
    rng = np.random.default_rng(2024 if family == 'structured' else 2025)
    compared = 0
    cases = CASES if family == 'structured' else 60
    for case in range(cases):
        f = (structured_formation if family == 'structured' else general_formation)(rng, True)
        abscissa = pade_abscissa(f)
        if abs(abscissa) < 1e-3:
            continue
        # A delay has no StateSpace, so no velocity outputs: position outputs only.
        velocity = False
        ours = norm_quietly(lc.hinfnorm, f)
        if abscissa > 0:
            assert ours.gain == np.inf, (case, f, abscissa)
            continue
        expected = _delay_reference(f, velocity)
        assert ours.gain == pytest.approx(expected, rel=1e-7), (case, f, ours)
        assert ours.gain >= expected * (1 - 1e-9)
        if family == 'structured':
            assert ours.method == 'structured'
            if case % 10 == 0:
                sparse = norm_quietly(lc.hinfnorm, f, method='sparse')
                assert sparse.gain == pytest.approx(expected, rel=1e-7)
        compared += 1
    assert compared >= cases * 0.4


def test_delay_structured_stability_matches_pade():
    """The argument-principle count of a delayed mode against the roots of its Pade
    polynomial (order 12, np.roots)."""
    rng = np.random.default_rng(8)
    for _ in range(CASES):
        model = _dynamics.ModalModel(b=float(rng.uniform(0, 1)), beta=float(rng.uniform(0, 1)),
                                     tau=float(rng.choice([0.0, rng.uniform(0.01, 0.3)])),
                                     delay=float(rng.uniform(0.05, 1.0)),
                                     delay_on=str(rng.choice(['relative', 'feedback'])))
        lam = float(10 ** rng.uniform(-2, 1))
        num, den = ct.pade(model.delay, 12)
        num, den = np.poly1d(num), np.poly1d(den)
        inertia = np.poly1d([model.tau, 1.0, 0.0, 0.0])
        relative = np.poly1d([model.beta * lam + model.c, lam])
        damping = np.poly1d([model.b, 0.0])
        if model.delay_on == 'relative':
            poly = den * (inertia + damping) + num * relative
        else:
            poly = den * inertia + num * (damping + relative)
        roots = np.roots(poly.coeffs)
        # Pade roots far from the origin are artefacts: only those in the range it resolves.
        near = roots[np.abs(roots) * model.delay < 6]
        if np.min(np.abs(near.real)) < 1e-3:
            continue
        expected = int(np.sum(near.real > 0))
        count = _modelnorms.delayed_unstable_roots(model, np.array([lam]))[0]
        assert count == expected, (model, lam, near)


# -- refusals and routing --------------------------------------------------------------------
def test_refusals():
    f = lc.lattice_formation((4,), k0=1.0, b0=0.8, velocity='relative', delay=0.1)
    with pytest.raises(MethodNotApplicableError, match="method='slycot' needs a finite state"):
        lc.hinfnorm(f, method='slycot')
    with pytest.raises(MethodNotApplicableError, match="h2norm: a delay .* which this is not"):
        lc.h2norm(lc.lattice_formation((4,), k0=1.0, b0=0.8, eps=0.3, velocity='relative',
                                       delay=0.1))
    with pytest.raises(MethodNotApplicableError, match="h2norm: a delay .* needs a state"):
        lc.h2norm(f, method='lyapunov')
    g = lc.lattice_formation((4,), k0=1.0, b0=0.8, eps=0.3, velocity='relative')
    with pytest.raises(ValueError, match="method='structured' does not apply: the modes do not"):
        lc.hinfnorm(g, method='structured')
    with pytest.raises(ValueError, match="method='structured' for h2norm does not apply"):
        lc.h2norm(g, method='structured')


def test_large_structured_formations():
    """A million vehicles (every eigenvalue enumerated) and a billion (sampled spectrum):
    the peak is that of one mode, checked against the per-mode maximum at the least
    eigenvalue found independently (closed-form Dirichlet/Neumann spectrum)."""
    f = lc.lattice_formation((1000, 1000, 1000), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3,
                             lag=0.2)
    result = lc.hinfnorm(f)
    # Each per-mode peak is certified, the maximum over the sampled spectrum is not.
    assert result.method == 'structured' and result.certified is False
    # x1+ references ground axis 0 only; the other axes are free (least eigenvalue 0), so
    # lambda_min is that of the 1-D axis, from a dense eigvalsh.
    axis = lc.lattice_formation((1000,), k0=1.0, b0=0.5)
    L = axis.laplacian
    lam = float(la.eigvalsh_tridiagonal(L.diagonal(), L.diagonal(1), select='i',
                                        select_range=(0, 0))[0])
    s = 1j * np.linspace(0, 2, 200001)
    gain = np.abs((0.2 * s + 1) / (0.2 * s ** 3 + s ** 2 + (0.5 + 0.3 * lam) * s + lam))
    assert result.gain == pytest.approx(gain.max(), rel=1e-6)
    assert result.gain >= gain.max() * (1 - 1e-12)


def test_coherence_relative_study():
    """Relative velocity feedback: the 1-D closed form (n + 1)(n^2 + n + 1)/(12 k0 bv) from
    (L^{-1})_ij = min(i, j)/k0, and the exponents 3, 1, 1/3 of Bamieh et al."""
    import lattice_control.literature as lit
    study = lit.coherence_relative_study({1: [100, 1000, 10 ** 4], 2: [30, 100, 300],
                                          3: [10, 20, 40]}, k0=0.5, bv=2.0)
    n = study.series['N, 1D']
    closed = (n + 1) * (n * n + n + 1) / (12 * 0.5 * 2.0)
    np.testing.assert_allclose(study.series['V, 1D'], closed, rtol=1e-12)
    fitted = {law.name: law.fitted for law in study.laws}
    assert fitted['1D'] == pytest.approx(3.0, abs=0.01)
    assert fitted['2D'] == pytest.approx(1.0, abs=0.05)
    assert fitted['3D'] == pytest.approx(1 / 3, abs=0.1)
    # Against the modal sum done here: V = k0 trace(L^-2) / (2 bv N) on a small 2-D lattice.
    f = lc.lattice_formation((7, 6), k0=0.5, b0=2.0, velocity='relative')
    lam = la.eigvalsh(f.laplacian.toarray())
    assert float(lc.h2norm(f)) ** 2 == pytest.approx(np.sum(0.5 / (2 * 2.0 * lam ** 2)),
                                                       rel=1e-12)


def test_subsets_velocity_outputs_and_copies_against_slycot():
    """Disturbance/output subsets (which break the modal structure: the sparse search),
    velocity outputs and D_s copies, against AB13DD and a Lyapunov solve on the A
    assembled here."""
    rng = np.random.default_rng(99)
    for case in range(CASES // 4):
        f = (structured_formation if case % 2 else general_formation)(rng)
        A, B, C = assembled(f, velocity=True)
        if stable_or_skip(A) <= 0:
            continue
        N = f.N
        inputs = np.sort(rng.choice(N, size=int(rng.integers(1, N + 1)), replace=False))
        outputs = np.sort(rng.choice(N, size=int(rng.integers(1, N + 1)), replace=False))
        sys = lc.formation_to_ss(f, disturbance_vehicles=inputs, output_vehicles=outputs,
                                 velocity_outputs=True, spatial_dim=2)
        rows = np.concatenate([outputs, N + outputs])
        Bs, Cs = B[:, inputs], C[rows]
        reference = ct.ss(A, Bs, Cs, np.zeros((rows.size, inputs.size)))
        assert lc.hinfnorm(sys).gain == pytest.approx(ct.linfnorm(reference, 1e-12)[0],
                                                       rel=1e-8), (case, f)
        P = la.solve_continuous_lyapunov(A, -Bs @ Bs.T)
        # Two independent coordinates: the squared H2 norm doubles.
        assert lc.h2norm(sys) == pytest.approx(np.sqrt(2 * np.trace(Cs @ P @ Cs.T)), rel=1e-8)


def test_general_delay_refused_beyond_its_size(monkeypatch):
    f = lc.lattice_formation((9, 9), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, eps_v=0.1,
                             delay=0.1)
    monkeypatch.setattr(_limits, 'DELAY_SPARSE_STABILITY_VEHICLES', f.N - 1)
    with pytest.raises(MethodNotApplicableError, match="DELAY_STABILITY_VEHICLES=64"):
        lc.hinfnorm(f)
    with pytest.raises(MethodNotApplicableError,
                       match=f"DELAY_SPARSE_STABILITY_VEHICLES={f.N - 1}.*N={f.N}"):
        lc.hinfnorm(f)


def _chunked_delay_peak(f, points=600):
    """:func:`dense_peak` of a formation of about a hundred vehicles: the transfer assembled
    here in blocks of frequencies (one BLAS thread: many small dense problems), on a grid of
    ``[0, w_high]`` (the bound of :func:`_delay_reference`), its best maxima refined."""
    Lp, Kv, _ = parts(f)
    kp = float(np.abs(Lp).sum(axis=1).max())
    kv = float(np.abs(Kv).sum(axis=1).max())
    g0 = float(np.linalg.svd(np.linalg.inv(Lp), compute_uv=False)[0])
    c = kp + 1.0 / g0
    w_high = (kv + np.sqrt(kv * kv + 4 * c)) / 2
    w = np.linspace(0.0, w_high, points)
    with single_threaded_blas():
        gains = np.concatenate([np.linalg.svd(transfer(f, w[i:i + 100]), compute_uv=False)[:, 0]
                                for i in range(0, points, 100)])
        best = -np.inf
        for k in np.argsort(gains)[::-1][:4]:
            low, high = w[max(k - 1, 0)], w[min(k + 1, points - 1)]
            gain = lambda x: -np.linalg.svd(transfer(f, [x]), compute_uv=False)[0, 0]
            found = minimize_scalar(gain, bounds=(low, high), method='bounded',
                                    options={'xatol': 1e-12 * max(high, 1e-300)})
            best = max(best, -found.fun, gains[k])
    return best, float(w[np.argmax(gains)])


# Mistuned position gains (a resonance at w = 0.66 on the dense grid) and mistuned
# velocity gains with the delay on the whole feedback (a resonance near w = 0.095).
BEYOND_DENSE_DELAY = [
    ((12, 10), dict(k0=1.0, b0=0.5, velocity='mixed', bv0=0.2, eps=0.5, delay=0.1)),
    ((9, 9), dict(k0=1.0, b0=0.1, velocity='mixed', bv0=0.8, eps_v=0.5, delay=0.1,
                  delay_on='feedback')),
]


@pytest.mark.parametrize('case', range(len(BEYOND_DENSE_DELAY)))
def test_general_delay_hinf_beyond_the_dense_verdict(monkeypatch, case):
    """Beyond DELAY_STABILITY_VEHICLES the verdict is the sparse delay margin's and the
    search runs on the sparse M(jw): against the dense exact response assembled here (its
    Pade poles, order 6, assembled here too, say it is stable)."""
    shape, kwargs = BEYOND_DENSE_DELAY[case]
    f = lc.lattice_formation(shape, **kwargs)
    assert f.N > _limits.DELAY_STABILITY_VEHICLES
    with single_threaded_blas():
        assert pade_abscissa(f, 6) < -0.05
    expected, where = _chunked_delay_peak(f)
    assert where > 0.05                 # a resonance, not the static gain
    if case == 0:
        # An argument-principle count that fails: the norm is still computed, flagged.
        original = _modelroots.sparse_delay_roots
        monkeypatch.setattr(_modelroots, 'sparse_delay_roots',
                            lambda formation: (original(formation)[0], False))
        with pytest.warns(UserWarning, match="stability is not certified.*the peak of the "
                                             "gain over the frequency axis"):
            result = lc.hinfnorm(f)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter('error')
            result = lc.hinfnorm(f)
    assert result.method == 'sparse' and result.certified is False
    assert result.gain == pytest.approx(expected, rel=1e-7)
    assert result.gain >= expected * (1 - 1e-9)


def test_general_delay_unstable_beyond_the_dense_verdict():
    """A relative-velocity formation with mistuned position gains whose rightmost root sits
    just right of the axis: inf with the package's warning, the root against the Pade
    poles assembled here (order 6: the root is slow, |s| h = 0.02)."""
    f = lc.lattice_formation((9, 10), k0=1.5, b0=1.0, velocity='relative', eps=0.3,
                             delay=0.05, delay_on='feedback')
    assert f.N > _limits.DELAY_STABILITY_VEHICLES
    with single_threaded_blas():
        abscissa = pade_abscissa(f, 6)
    assert abscissa > 1e-4
    with pytest.warns(UserWarning, match=r"unstable \(characteristic root [0-9.e-]+\+") as caught:
        result = lc.hinfnorm(f)
    assert result.gain == np.inf
    root = re.search(r"characteristic root ([0-9.e-]+)\+", str(caught[0].message)).group(1)
    # The message prints 6 significant digits; Pade order 6 at |s| h = 0.02 is far closer.
    assert float(root) == pytest.approx(abscissa, rel=1e-5)


def test_structured_delay_million_vehicles():
    """A million-vehicle delayed formation (sampled spectrum) against the per-mode peak at
    lambda_min on a dense frequency grid."""
    f = lc.lattice_formation((1001, 1000), k0=1.0, b0=0.5, velocity='mixed', bv0=0.3,
                             delay=0.1)
    result = lc.hinfnorm(f)
    assert result.method == 'structured'
    L = lc.lattice_formation((1001,), k0=1.0, b0=0.5).laplacian
    lam = float(la.eigvalsh_tridiagonal(L.diagonal(), L.diagonal(1), select='i',
                                        select_range=(0, 0))[0])
    s = 1j * np.linspace(0, 3, 300001)
    gain = np.abs(1 / (s * s + 0.5 * s + np.exp(-0.1 * s) * lam * (1 + 0.3 * s)))
    assert result.gain == pytest.approx(gain.max(), rel=1e-9)


def test_delay_h2_against_quadrature_of_the_frequency_response():
    """The exact H2 norm of a delayed structured formation against scipy's quad of
    ||G_we(jw)||_F^2 / pi over [0, inf) on the transfer assembled here."""
    from scipy.integrate import quad
    rng = np.random.default_rng(31)
    compared = 0
    for case in range(30):
        f = structured_formation(rng, delay=True)
        if pade_abscissa(f) > -1e-3:
            continue
        frobenius = lambda w: float(np.sum(np.abs(transfer(f, [w])) ** 2)) / np.pi
        peaks = np.linspace(0.0, 10.0, 41)[1:]
        with warnings.catch_warnings():
            # quad reports reaching rounding at epsrel=1e-12: the level asked of it.
            warnings.simplefilter('ignore')
            parts = [quad(frobenius, a, b, epsabs=0, epsrel=1e-12, limit=400)[0]
                     for a, b in zip(np.concatenate([[0.0], peaks[:-1]]), peaks)]
            parts.append(quad(frobenius, peaks[-1], np.inf, epsabs=0, epsrel=1e-12,
                              limit=400)[0])
        expected = np.sqrt(sum(parts))
        h2 = norm_quietly(lc.h2norm, f)
        assert h2 == pytest.approx(expected, rel=1e-8), (case, f)
        assert h2.method == 'structured'
        compared += 1
    assert compared >= 10
