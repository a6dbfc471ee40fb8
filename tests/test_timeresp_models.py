"""Time responses of the follow-up models (relative velocity feedback, actuator lag, delays).

Every reference is computed here from matrices assembled in the test from the formation's
Laplacians, damping and lags (never from ``formation.state_matrix()``): ``scipy.linalg.expm``
for initial responses, ``scipy.signal.lsim`` (linear interpolation of the input, the
first-order hold of python-control) for forced ones, and, for delays, a method-of-steps
integration of the delay equation with an exact first-order-hold step.
"""

import math
import pickle
import warnings

import control as ct
import bisect

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.signal as signal
from hypothesis import given, settings, strategies as st
from scipy.integrate import solve_ivp

import lattice_control as lc
from lattice_control import timeresp
from lattice_control.exceptions import MethodNotApplicableError

FAMILIES = ('velocity', 'lag')
DELAY_FAMILIES = ('delay_relative', 'delay_feedback', 'delay_lag')
CASES = 200


def random_formation(family, rng):
    """A small random formation of `family` (1-D or 2-D, symmetric or mistuned gains).

    ``'velocity'``: relative or mixed velocity feedback; ``'lag'``: any velocity feedback
    with an actuator lag; ``'delay'``: any of these with a delay, on either target."""
    if family == 'velocity':
        family = ('relative', 'mixed')[int(rng.integers(2))]
    elif family == 'lag':
        family = ('lag', 'relative_lag', 'mixed_lag')[int(rng.integers(3))]
    elif family == 'delay':
        family = ('delay_relative', 'delay_feedback', 'delay_lag')[int(rng.integers(3))]
    shape = int(rng.integers(2, 6)) if rng.random() < 0.5 else \
        (int(rng.integers(2, 4)), int(rng.integers(2, 4)))
    k0 = float(rng.uniform(0.3, 2.0))
    b0 = float(rng.uniform(0.5, 2.0))
    eps = float(rng.uniform(0, 0.5 * k0)) if rng.random() < 0.5 else 0.0
    keywords = {}
    if family.startswith('relative') or family.startswith('mixed'):
        keywords['velocity'] = 'relative' if family.startswith('relative') else 'mixed'
        bv = b0
        if keywords['velocity'] == 'mixed':
            bv = float(rng.uniform(0.2, 1.5))
            keywords['bv0'] = bv
        if rng.random() < 0.4:
            keywords['eps_v'] = float(rng.uniform(0, 0.5 * bv))
    if family.endswith('lag') or family == 'lag':
        keywords['lag'] = float(rng.uniform(0.05, 0.4))
    if family.startswith('delay'):
        keywords['delay'] = float(rng.uniform(0.05, 0.25))
        keywords['delay_on'] = 'feedback' if family == 'delay_feedback' else 'relative'
    return lc.lattice_formation(shape, k0=k0, b0=b0, eps=eps, **keywords)


def parts(f):
    """Dense ``L_p``, ``L_v`` (zero for absolute damping), ``diag(b)``, ``tau`` (or None)."""
    N = f.N
    Lp = f.laplacian.toarray()
    Lv = np.zeros((N, N)) if f.velocity_laplacian is None else f.velocity_laplacian.toarray()
    return Lp, Lv, np.diag(f.damping), f.lag_times


def delay_free_matrices(f):
    """``(A, B)`` of the delay-free model, assembled from its parts (states p, v[, a])."""
    Lp, Lv, Bd, tau = parts(f)
    N = f.N
    I, Z = np.eye(N), np.zeros((N, N))
    K = Lv + Bd
    if tau is None:
        A = np.block([[Z, I], [-Lp, -K]])
        B = np.vstack([Z, I])
    else:
        T = np.diag(1.0 / tau)
        A = np.block([[Z, I, Z], [Z, Z, I], [-T @ Lp, -T @ K, -T]])
        B = np.vstack([Z, I, Z])
    return A, B


def delay_parts(f):
    """``(A0, A1, B)``: ``x' = A0 x + A1 x(t - h) + B w`` of a delay formation."""
    Lp, Lv, Bd, tau = parts(f)
    N = f.N
    I, Z = np.eye(N), np.zeros((N, N))
    if f.delay_on == 'relative':
        now_p, now_v, late_p, late_v = Z, Bd, Lp, Lv
    else:
        now_p, now_v, late_p, late_v = Z, Z, Lp, Lv + Bd
    if tau is None:
        A0 = np.block([[Z, I], [-now_p, -now_v]])
        A1 = np.block([[Z, Z], [-late_p, -late_v]])
        B = np.vstack([Z, I])
    else:
        T = np.diag(1.0 / tau)
        A0 = np.block([[Z, I, Z], [Z, Z, I], [-T @ now_p, -T @ now_v, -T]])
        A1 = np.block([[Z, Z, Z], [Z, Z, Z], [-T @ late_p, -T @ late_v, Z]])
        B = np.vstack([Z, I, Z])
    return A0, A1, B


def pade_matrices(f, order):
    """``(A, B)`` of the Pade approximation, with scipy's realization of the Pade factor
    (another realization than the package's: only p, v, a are compared)."""
    A0, A1, B = delay_parts(f)
    num, den = ct.pade(f.delay, order)
    Ad, Bd, Cd, Dd = signal.tf2ss(num, den)
    n, N = A0.shape[0], f.N
    # The delayed signal y = -A1 x enters through the rows A1 has; z per vehicle.
    rows = np.flatnonzero(np.abs(A1).sum(axis=1))
    Y = -A1[rows]                                      # y = Y x (N rows)
    r = order
    A = np.zeros((n + r * N, n + r * N))
    A[:n, :n] = A0 - Dd[0, 0] * (-A1)                  # x' gets -(C z + D y)
    # z_k[i]' = sum_j Ad[k, j] z_j[i] + Bd[k] y[i]
    for k in range(r):
        for j in range(r):
            A[n + k * N + np.arange(N), n + j * N + np.arange(N)] = Ad[k, j]
        A[n + k * N:n + (k + 1) * N, :n] = Bd[k, 0] * Y
        A[rows, n + k * N + np.arange(N)] = -Cd[0, k]
    Bfull = np.vstack([B, np.zeros((r * N, N))])
    return A, Bfull


def dde_response(f, t, inputs, disturbance, steps_per_delay=100):
    """Method of steps for ``x' = A0 x + A1 x(t-h) + B w``, zero history: on a grid of step
    ``dt = h / m`` the delayed term is a stored grid value, and each step is the exact
    first-order-hold step of ``A0`` with ``f = A1 x(t - h) + B w`` linear between grid
    points.  Returns the positions at the times `t` (a multiple of dt apart)."""
    A0, A1, B = delay_parts(f)
    n, N = A0.shape[0], f.N
    h = f.delay
    dt = h / steps_per_delay
    ratio = (t[1] - t[0]) / dt
    every = int(round(ratio))
    assert abs(ratio - every) < 1e-9
    count = (t.size - 1) * every + 1
    fine = np.linspace(t[0], t[-1], count)
    W = np.zeros((N, count))
    for row, vehicle in enumerate(disturbance):
        W[vehicle] = np.interp(fine, t, inputs[row])
    E = sla.expm(np.block([[A0 * dt, np.eye(n) * dt, np.zeros((n, n))],
                           [np.zeros((n, 2 * n)), np.eye(n)],
                           [np.zeros((n, 3 * n))]]))
    Phi, G1, G2 = E[:n, :n], E[:n, n:2 * n], E[:n, 2 * n:]
    X = np.zeros((n, count))
    m = steps_per_delay

    def forcing(k):
        late = X[:, k - m] if k >= m else np.zeros(n)
        return A1 @ late + B @ W[:, k]

    for k in range(count - 1):
        f0, f1 = forcing(k), forcing(k + 1)
        X[:, k + 1] = Phi @ X[:, k] + G1 @ f0 + G2 @ (f1 - f0)
    return X[:N, ::every]


def dde_reference(f, t, x0, inputs=None, disturbance=()):
    """``x' = A0 x + A1 x(s - h) + B w`` with ``x(s) = 0`` for ``s < 0`` and ``x(0) = x0``,
    by scipy's DOP853 (rtol 1e-12) between consecutive breakpoints (the times `t`, where the
    first-order hold of `w` bends, and the multiples of h, where the solution does), the
    delayed state read from the dense output of the earlier pieces.  Returns the states."""
    A0, A1, B = delay_parts(f)
    h, N = f.delay, f.N
    W = np.zeros((N, t.size))
    if inputs is not None:
        W[list(disturbance)] = inputs
    cuts = np.union1d(t, np.arange(0.0, t[-1] + h, h))
    cuts = cuts[cuts <= t[-1]]
    starts, pieces = [], []

    def past(s):
        if s < 0:
            return np.zeros(A0.shape[0])
        if not pieces:                   # s = h to rounding, inside the first piece
            return np.array(x0, dtype=float)
        k = max(bisect.bisect_right(starts, s) - 1, 0)
        return pieces[k](s)

    def rhs(s, x):
        w = np.array([np.interp(s, t, W[i]) for i in range(N)])
        return A0 @ x + A1 @ past(s - h) + B @ w

    x = np.array(x0, dtype=float)
    scale = max(np.abs(x).max(), 1.0)
    for a, b in zip(cuts[:-1], cuts[1:]):
        sol = solve_ivp(rhs, (a, b), x, method='DOP853', rtol=1e-12, atol=1e-15 * scale,
                        dense_output=True)
        starts.append(a)
        pieces.append(sol.sol)
        x = sol.y[:, -1]
    return np.stack([x0 if s == t[0] else past(s) for s in t], axis=1)


def exponential_samples(A, x0, t):
    """``expm(A t_k) x0`` on the equally spaced times `t`: one ``expm`` and its powers."""
    step = sla.expm(A * (t[1] - t[0])) if t.size > 1 else None
    out = np.empty((x0.size, t.size))
    out[:, 0] = sla.expm(A * t[0]) @ x0
    for k in range(1, t.size):
        out[:, k] = step @ out[:, k - 1]
    return out


def l2(values, t):
    """``||y||_2`` over the times `t` (rows summed): the trapezoid rule."""
    return math.sqrt(float(np.trapezoid((values ** 2).sum(axis=0), t)))


# -- delay-free models, exactly -------------------------------------------------------------------
@pytest.mark.parametrize('family', FAMILIES)
def test_initial_and_forced_responses_equal_the_assembled_model(family):
    rng = np.random.default_rng(1234 + FAMILIES.index(family))
    for case in range(CASES):
        f = random_formation(family, rng)
        A, B = delay_free_matrices(f)
        n, N = A.shape[0], f.N
        method = ('auto', 'sparse', 'dense')[case % 3]
        # Shorter spans for the sparse Taylor steps (their work grows with ||A|| t).
        t = np.linspace(0, float(rng.uniform(2, 10 if method != 'sparse' else 4)),
                        int(rng.integers(3, 12)))
        if case % 2:
            x0 = rng.uniform(-1, 1, n)
            resp = lc.initial_response(f, t, x0, method=method, return_states=True)
            ref = exponential_samples(A, x0, t)
            scale = np.abs(ref).max()
            assert np.abs(resp.states - ref).max() <= 1e-10 * scale, (case, f)
            assert np.abs(resp.outputs - ref[:N]).max() <= 1e-10 * scale
        else:
            chosen = np.sort(rng.choice(N, int(rng.integers(1, N + 1)), replace=False))
            U = rng.uniform(-1, 1, (chosen.size, t.size))
            x0 = rng.uniform(-1, 1, n) if case % 4 == 0 else np.zeros(n)
            resp = lc.forced_response(f, t, U, x0, method=method, disturbance_vehicles=chosen,
                                      velocity_outputs=True, return_states=True)
            C = np.vstack([np.eye(n)[:N], np.eye(n)[N:2 * N]])
            _, y, x = signal.lsim((A, B[:, chosen], C, np.zeros((2 * N, chosen.size))),
                                  U.T, t, X0=x0, interp=True)
            scale = max(np.abs(x).max(), 1e-300)
            assert np.abs(resp.states - x.T).max() <= 1e-9 * scale, (case, f)
            assert np.abs(resp.outputs - y.T).max() <= 1e-9 * scale


@pytest.mark.parametrize('family', ('relative_lag', 'mixed'))
def test_signals_follow_formation_to_ss(family):
    f = random_formation(family, np.random.default_rng(7))
    sys = lc.formation_to_ss(f, velocity_outputs=True)
    t = np.linspace(0, 3, 31)
    resp = lc.initial_response(f, t, 0.1, velocity_outputs=True, return_states=True)
    assert resp.state_labels == sys.state_labels
    assert resp.output_labels == sys.output_labels
    kinds = ['p', 'v'] + (['a'] if f.lag is not None else [])
    assert resp.state_labels == [f"{k}[{i}]" for k in kinds for i in range(f.N)]
    # python-control's conventions on the package system: same data.
    ref = ct.initial_response(sys, t, np.full(sys.nstates, 0.1))
    assert np.allclose(resp.outputs, ref.outputs, rtol=0, atol=1e-12)
    assert resp.to_pandas().shape == (t.size, 1 + sys.noutputs + sys.nstates)
    each = lc.step_response(f, t, velocity_outputs=True)
    assert each.outputs.shape == (2 * f.N, f.N, t.size)
    assert np.allclose(each.outputs, ct.step_response(sys, t).outputs, rtol=0, atol=1e-12)


def test_spatial_dimensions_and_random_initial_state():
    f = lc.lattice_formation((3, 2), k0=1.0, b0=0.8, velocity='relative', lag=0.2)
    x0 = lc.random_initial_state(f, rng=3, spatial_dim=2)
    assert x0.shape == (2 * 3 * f.N,)
    resp = lc.initial_response(f, [0, 1, 2], x0, spatial_dim=2, return_states=True)
    A, _ = delay_free_matrices(f)
    n = A.shape[0]
    for c in range(2):
        ref = sla.expm(2 * A) @ x0[n * c:n * (c + 1)]
        assert np.allclose(resp.states[n * c:n * (c + 1), 2], ref, rtol=0, atol=1e-13)
    assert resp.state_labels[n] == 'p[0,1]'


def test_structured_method_refuses_other_models():
    # Velocity gains not proportional to the mistuned position gains: the modes couple.
    f = lc.lattice_formation(4, k0=1.0, b0=0.5, eps=0.2, velocity='relative', lag=0.1)
    with pytest.raises(MethodNotApplicableError, match="method='structured' solves the "
                       "paper's model.*lag tau=0.1.*method='sparse'"):
        lc.initial_response(f, [0, 1], 0.1, method='structured')


# -- decoupled follow-up models, mode by mode ------------------------------------------------------
def decoupled_formation(draw):
    """A small formation of a follow-up model whose modes decouple: velocity gains
    proportional to the (possibly mistuned) position gains, uniform damping and lag."""
    rng = np.random.default_rng(draw)
    shape = int(rng.integers(2, 7)) if rng.random() < 0.5 else \
        (int(rng.integers(2, 5)), int(rng.integers(2, 4)))
    k0 = float(rng.uniform(0.3, 2.0))
    b0 = float(rng.uniform(0.3, 2.0))
    eps = float(rng.uniform(0, 0.5 * k0)) if rng.random() < 0.5 else 0.0
    kind = ('relative', 'mixed', 'lag', 'relative_lag', 'mixed_lag')[int(rng.integers(5))]
    keywords = {}
    if kind.startswith('relative') or kind.startswith('mixed'):
        keywords['velocity'] = 'relative' if kind.startswith('relative') else 'mixed'
        bv = b0 if keywords['velocity'] == 'relative' else float(rng.uniform(0.2, 1.5))
        if keywords['velocity'] == 'mixed':
            keywords['bv0'] = bv
        keywords['eps_v'] = eps * bv / k0          # beta = bv / k0 on every edge
    if kind.endswith('lag'):
        keywords['lag'] = float(rng.uniform(0.05, 0.5))
    return lc.lattice_formation(shape, k0=k0, b0=b0, eps=eps, **keywords), rng


@settings(max_examples=CASES, deadline=None, derandomize=True, database=None)
@given(st.integers(0, 2 ** 32 - 1))
def test_structured_responses_of_decoupled_models_equal_the_assembled_model(draw):
    f, rng = decoupled_formation(draw)
    assert timeresp._solver(timeresp._model(f), 'auto').name == 'structured'
    A, B = delay_free_matrices(f)
    n, N = A.shape[0], f.N
    t = np.linspace(0, float(rng.uniform(2, 15)), int(rng.integers(2, 14)))
    x0 = rng.uniform(-1, 1, n)
    resp = lc.initial_response(f, t, x0, method='structured', return_states=True)
    ref = exponential_samples(A, x0, t)
    assert np.abs(resp.states - ref).max() <= 1e-11 * np.abs(ref).max(), f
    chosen = np.sort(rng.choice(N, int(rng.integers(1, N + 1)), replace=False))
    U = rng.uniform(-1, 1, (chosen.size, t.size))
    x0 = x0 if rng.random() < 0.5 else np.zeros(n)
    resp = lc.forced_response(f, t, U, x0, method='structured', disturbance_vehicles=chosen,
                              velocity_outputs=True, return_states=True)
    C = np.vstack([np.eye(n)[:N], np.eye(n)[N:2 * N]])
    _, y, x = signal.lsim((A, B[:, chosen], C, np.zeros((2 * N, chosen.size))), U.T, t,
                          X0=x0, interp=True)
    scale = max(np.abs(x).max(), 1e-300)
    assert np.abs(resp.states - x.T).max() <= 1e-10 * scale, f
    assert np.abs(resp.outputs - y.T).max() <= 1e-10 * scale


def test_structured_lag_mode_with_a_triple_root_and_a_slow_mode():
    # tau s^3 + s^2 + d s + k = tau (s + r)^3 for r = 1 / (3 tau), d = 3 tau r^2, k = tau r^3:
    # one vehicle behind its leader; x(t) = exp(-r t) (c0 + c1 t + c2 t^2) in closed form.
    tau = 0.25
    r = 1.0 / (3 * tau)
    one = lc.lattice_formation(2, k0=tau * r ** 3, b0=3 * tau * r ** 2, lag=tau)
    t = np.linspace(0, 12, 25)
    p0, v0, a0 = 1.0, -0.5, 0.25
    resp = lc.initial_response(one, t, [p0, v0, a0], method='structured')
    # p = exp(-r t)(c0 + c1 t + c2 t^2) with p(0) = p0, p'(0) = v0, p''(0) = a0.
    c0 = p0
    c1 = v0 + r * c0
    c2 = (a0 - r * r * c0 + 2 * r * c1) / 2
    closed = np.exp(-r * t) * (c0 + c1 * t + c2 * t * t)
    assert np.abs(np.ravel(resp.outputs) - closed).max() <= 1e-13
    # A slow mode (lambda ~ 1e-6, relative velocity feedback) against expm of the test's A.
    slow = lc.lattice_formation(40, k0=1e-3, b0=0.2, velocity='relative', lag=0.1)
    A, _ = delay_free_matrices(slow)
    x0 = np.random.default_rng(3).uniform(-1, 1, A.shape[0])
    t = np.linspace(0, 200, 5)
    resp = lc.initial_response(slow, t, x0, method='structured', return_states=True)
    ref = exponential_samples(A, x0, t)
    assert np.abs(resp.states - ref).max() <= 1e-10 * np.abs(ref).max()


def test_auto_takes_the_modes_of_a_large_decoupled_formation():
    # 10^4 vehicles with a lag, one vehicle observed: the modal solver, against the sparse
    # Taylor steps of the general A on the same request.
    big = lc.lattice_formation((101, 100), k0=1.0, b0=0.5, velocity='relative', lag=0.1)
    model = timeresp._model(big)
    assert timeresp._solver(model, 'auto').name == 'structured'
    x0 = lc.random_initial_state(big, rng=2)
    t = np.linspace(0, 2, 5)
    modal = lc.initial_response(big, t, x0, output_vehicles=[0, 5000])
    sparse = lc.initial_response(big, t, x0, output_vehicles=[0, 5000], method='sparse')
    assert np.abs(modal.outputs - sparse.outputs).max() <= 1e-11 * np.abs(x0).max()


# -- delays: the Pade state space, the delay equation and the reported error ------------------
def test_pade_responses_equal_the_assembled_pade_model():
    rng = np.random.default_rng(99)
    for case in range(CASES):
        f = random_formation('delay', rng)
        if rng.random() < 0.3:
            # Relative velocity feedback under the delay as well.
            f = lc.lattice_formation(f.lattice.shape, k0=1.0, b0=0.6, velocity='relative',
                                     lag=f.uniform_lag, delay=f.delay, delay_on=f.delay_on)
        order = int(rng.integers(1, 7))
        A, B = pade_matrices(f, order)
        N = f.N
        physical = (3 if f.lag is not None else 2) * N
        t = np.linspace(0, float(rng.uniform(2, 8)), int(rng.integers(3, 9)))
        # The sparse Taylor steps take ||h A|| products, large with the Pade poles ~ r / h:
        # run on low orders only, to keep the test fast.
        method = 'sparse' if case % 4 == 0 and order <= 3 else ('dense', 'auto')[case % 2]
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)     # low orders warn, rightly
            if case % 2:
                x0 = rng.uniform(-1, 1, physical)
                resp = lc.initial_response(f, t, x0, method=method, pade_order=order,
                                           return_states=True)
                full = np.r_[x0, np.zeros(A.shape[0] - physical)]
                ref = exponential_samples(A, full, t)
            else:
                U = rng.uniform(-1, 1, (N, t.size))
                resp = lc.forced_response(f, t, U, method=method, pade_order=order,
                                          return_states=True)
                _, _, ref = signal.lsim((A, B, np.eye(A.shape[0])[:1], np.zeros((1, N))),
                                        U.T, t, interp=True)
                ref = ref.T
        scale = np.abs(ref[:physical]).max()
        # The Pade poles (~ r / h) make ||A|| large, and a lag with a delay can destabilise
        # the loop: the reference's own expm is then accurate to about eps cond(V) ||A|| t
        # only (V: eigenvectors of the test's A), which the tolerance follows.
        condition = np.linalg.cond(np.linalg.eig(A)[1])
        allowed = max(1e-9, 1e-12 * condition * np.abs(A).sum(axis=0).max() * t[-1])
        assert np.abs(resp.states[:physical] - ref[:physical]).max() <= allowed * scale, case
        assert resp.pade_order == order
        assert resp.state_labels[physical] == 'd0[0]'


@pytest.mark.parametrize('family', DELAY_FAMILIES)
def test_pade_response_approaches_the_delay_equation_within_the_reported_bound(family):
    rng = np.random.default_rng(5 + DELAY_FAMILIES.index(family))
    stable = 0
    for case in range(20):
        f = random_formation(family, rng)
        # The bound speaks of stable loops (an H-infinity norm); unstable draws are skipped,
        # judged by the eigenvalues of the test's own order-8 Pade matrix.
        if np.linalg.eigvals(pade_matrices(f, 8)[0]).real.max() >= 0:
            continue
        stable += 1
        h = f.delay
        t = np.arange(0, 401) * (h / 10)               # 40 delays; a grid of the DDE's steps
        vehicle = int(rng.integers(f.N))
        w = (np.sin(1.3 * t) * np.exp(-0.3 * t))[None, :]     # finite energy
        # Richardson: the step error of dde_response is O(dt^2) with a smooth expansion.
        exact = (4 * dde_response(f, t, w, [vehicle], 200)
                 - dde_response(f, t, w, [vehicle], 100)) / 3
        energy = l2(w, t)
        for order in (1, 2, 6):
            with warnings.catch_warnings():
                warnings.simplefilter('ignore', UserWarning)
                resp = lc.forced_response(f, t, w, disturbance_vehicles=[vehicle],
                                          pade_order=order)
            error = l2(resp.outputs - exact, t)
            # ||e_exact - e_pade||_2 <= ||G - G_pade||_inf ||w||_2; the DDE's own step error
            # is O(dt^2), measured below 1e-6 of the response.
            bound = resp.pade_error.error * energy
            assert error <= bound * (1 + 1e-3) + 1e-6 * l2(exact, t), (case, order)
        assert np.abs(resp.outputs - exact).max() <= 1e-4 * np.abs(exact).max()
    assert stable >= 8


def dense_difference_norm(f, order, w):
    """``max_w sigma_max(G_exact - G_pade)`` on the grid `w`, from M(s) assembled here."""
    Lp, Lv, Bd, tau = parts(f)
    tau = np.zeros(f.N) if tau is None else tau
    num, den = ct.pade(f.delay, order)
    best = 0.0
    for x in w:
        s = 1j * x
        n = np.diag(1 + tau * s)
        G = []
        for factor in (np.exp(-s * f.delay), np.polyval(num, s) / np.polyval(den, s)):
            outer, inner = (1.0, factor) if f.delay_on == 'relative' else (factor, 1.0)
            M = np.diag(s * s * (1 + tau * s)) + outer * (s * Bd + inner * (Lp + s * Lv))
            G.append(np.linalg.solve(M, n))
        best = max(best, np.linalg.norm(G[0] - G[1], 2))
    return best


@pytest.mark.parametrize('family', DELAY_FAMILIES)
def test_reported_pade_error_is_the_norm_of_the_difference(family):
    rng = np.random.default_rng(11 + DELAY_FAMILIES.index(family))
    for case in range(6):
        f = random_formation(family, rng)
        order = int(rng.integers(1, 5))
        reported = lc.pade_error(f, order)
        # Dense, independent, around the reported peak and on a coarse global grid.
        w = np.r_[np.geomspace(1e-2, 1e3, 400),
                  reported.frequency * np.linspace(0.9, 1.1, 201)]
        ref = dense_difference_norm(f, order, w)
        assert reported.error >= ref * (1 - 1e-6), (case, reported, ref)
        assert reported.error <= ref * (1 + 1e-3), (case, reported, ref)


def test_pade_error_falls_with_the_order_and_warns_when_large():
    f = lc.lattice_formation(2, k0=1.0, b0=1.5, delay=0.3)
    assert lc.stability_margin(f) > 0        # a stable loop: the norm bounds the error
    errors = [lc.pade_error(f, r).error for r in (1, 2, 3, 4)]
    assert all(a > b for a, b in zip(errors, errors[1:]))
    with pytest.warns(UserWarning, match=r"Pade approximation of order 1 .*increase "
                                         r"pade_order"):
        resp = lc.step_response(f, np.linspace(0, 5, 11), pade_order=1, vehicles=[0])
    assert resp.pade_error.relative > lc.PADE_WARN_RELATIVE
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        resp = lc.step_response(f, np.linspace(0, 5, 11), vehicles=[0])
    assert resp.pade_order == lc.DEFAULT_PADE_ORDER


def test_pade_order_is_refused_without_a_delay_and_checked():
    f = lc.lattice_formation(4, k0=1.0, b0=0.5, lag=0.1)
    with pytest.raises(ValueError, match="pade_order applies to a formation with a delay"):
        lc.initial_response(f, [0, 1], 0.1, pade_order=3)
    d = lc.lattice_formation(4, k0=1.0, b0=0.5, delay=0.1)
    with pytest.raises(ValueError, match="pade_order must be an integer >= 1, got "
                                         "pade_order=0"):
        lc.initial_response(d, [0, 1], 0.1, pade_order=0)
    with pytest.raises(ValueError, match=r"initial_state must have one entry per state "
                                         r"\(12\) or one per state without the Pade states "
                                         r"\(6\), got shape \(5,\)"):
        lc.initial_response(d, [0, 1], np.ones(5), pade_order=2)
    with pytest.raises(ValueError, match="pade_error needs a formation with a delay"):
        lc.pade_error(f)
    sys = lc.formation_ss(4, k0=1.0, b0=0.5)
    with pytest.raises(TypeError, match="pade_order need a lattice_control Formation"):
        lc.initial_response(ct.ss(sys), [0, 1], 0.1, pade_order=2)


# -- the StateSpace one-liner, displays, pickling and python-control's functions ----------------
@pytest.mark.parametrize('keywords, kinds', [
    ({'velocity': 'relative'}, ['p', 'v']),
    ({'velocity': 'mixed', 'bv0': 0.3, 'eps_v': 0.1, 'eps': 0.2}, ['p', 'v']),
    ({'lag': 0.2}, ['p', 'v', 'a']),
    ({'delay': 0.1, 'pade_order': 2}, ['p', 'v', 'd0', 'd1']),
    ({'delay': 0.1, 'delay_on': 'feedback', 'lag': 0.1}, ['p', 'v', 'a'] + [f"d{k}" for k in
                                                                           range(6)]),
])
def test_formation_ss_of_each_model(keywords, kinds):
    sys = lc.formation_ss((3, 3), k0=1.0, b0=0.5, **keywords)
    N = 6
    assert sys.state_labels == [f"{k}[{i}]" for k in kinds for i in range(N)]
    assert sys.input_labels == [f"w[{i}]" for i in range(N)]
    model = {key: value for key, value in keywords.items() if key != 'pade_order'}
    f = lc.lattice_formation((3, 3), k0=1.0, b0=0.5, **model)
    if 'delay' not in keywords:
        A, B = delay_free_matrices(f)
        assert np.allclose(sys.A, A, rtol=0, atol=1e-15) and np.array_equal(sys.B, B)
    text = repr(sys)
    assert text.startswith('<FormationStateSpace') and len(text) < 400
    assert lc._dynamics.model_text(f)[2:] in text
    if 'delay' in keywords:
        assert f"Pade order {keywords.get('pade_order', 6)}" in text
    html = sys._repr_html_()
    assert 'vehicle model' in html and 'vehicle model' not in lc.formation_ss(
        3, k0=1.0, b0=0.5)._repr_html_()
    assert '<th' in f._repr_html_() and 'model' in f._repr_html_()
    loaded = pickle.loads(pickle.dumps(sys))
    assert repr(loaded) == text and np.array_equal(loaded.A, sys.A)
    loop = ct.feedback(sys, np.eye(N))
    assert loop.nstates == sys.nstates
    assert np.allclose(loop.A, sys.A - sys.B @ sys.C)


def test_formation_ss_refuses_pade_order_without_delay():
    with pytest.raises(ValueError, match="pade_order applies to a formation with a delay"):
        lc.formation_ss(3, k0=1.0, b0=0.5, lag=0.1, pade_order=2)
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.formation_ss(3, k0=1.0, b0=0.5, tau=0.1)


# -- the other analyses: handled or refused, naming what to use ------------------------------------
def _new_model():
    return lc.lattice_formation((3, 3), k0=1.0, b0=0.5, velocity='relative', lag=0.1)


def test_gain_sensitivity_refuses():
    with pytest.raises(MethodNotApplicableError, match="gain_sensitivity differentiates the "
                       "paper's model.*velocity relative.*finite differences of "
                       "lattice_control.stability_margin"):
        lc.gain_sensitivity(_new_model())


def test_pde_refuses():
    with pytest.raises(MethodNotApplicableError, match="the PDE model is the continuum limit "
                       "of the paper's model.*lag tau=0.1.*use lattice_control.stability_margin"):
        lc.PDEModel.from_formation(_new_model())
    with pytest.raises(MethodNotApplicableError, match="does not handle this formation's "
                       "model.*formation_to_ss"):
        lc.pde_eigenvalues(_new_model())


def test_design_gains_designs_lags_and_refuses_delays():
    # design_gains takes the lag and velocity keywords (tests/test_design.py checks the
    # designs); a delay has no eigenvector sensitivity there and is refused.
    design = lc.design_gains((4, 3), 0.01, 0.5, 0.001, lag=0.1, maxiter=2)
    assert design.formation.uniform_lag == 0.1
    with pytest.raises(ValueError, match="does not design delayed formations"):
        lc.design_gains((4, 3), 0.01, 0.5, 0.001, delay=0.1)


def test_sweep_over_model_keywords():
    from tests.sweep_functions import final_error
    table = lc.sweep(final_error, {'lag': [0.1, 0.3], 'velocity': ['absolute', 'relative']},
                     executor='serial')
    assert len(table) == 4
    for record in table:
        f = lc.lattice_formation(4, k0=1.0, b0=0.8, velocity=record['velocity'],
                                 lag=record['lag'])
        A, _ = delay_free_matrices(f)
        x0 = np.full(A.shape[0], 0.01)
        assert record['error'] == pytest.approx(np.abs(sla.expm(4.0 * A) @ x0)[:f.N].max(),
                                                rel=1e-10)


def test_paper_analysis_point_passes_model_keywords():
    import lattice_control.paper as lp
    record = lp.analysis_point('margin', (5,), k0=1.0, b0=2.0, lag=0.2)
    f = lc.lattice_formation(5, k0=1.0, b0=2.0, lag=0.2)
    A, _ = delay_free_matrices(f)
    assert record['margin'] == pytest.approx(-np.linalg.eigvals(A).real.max(), rel=1e-9)


def test_plots_of_responses_of_new_models():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    f = lc.lattice_formation((4, 3), k0=1.0, b0=2.0, delay=0.1, lag=0.1)
    resp = lc.initial_response(f, np.linspace(0, 5, 21), 'random', rng=1)
    figure = lc.error_plot(resp)
    assert isinstance(figure, ct.ControlPlot)
    assert isinstance(resp.plot(), ct.ControlPlot)
    plt.close('all')


def test_delay_initial_states_per_coordinate():
    f = lc.lattice_formation((3, 2), k0=1.0, b0=0.8, delay=0.1)
    x0 = lc.random_initial_state(f, rng=4, spatial_dim=2)
    assert x0.shape == (2 * 2 * f.N,)                  # p, v per coordinate: no Pade states
    t = np.linspace(0, 2, 5)
    resp = lc.initial_response(f, t, x0, spatial_dim=2, pade_order=2, return_states=True)
    again = lc.initial_response(f, t, 'random', rng=4, spatial_dim=2, pade_order=2)
    assert np.array_equal(resp.outputs, again.outputs)
    A, _ = pade_matrices(f, 2)
    n, physical = A.shape[0], 2 * f.N
    for c in range(2):
        full = np.r_[x0[physical * c:physical * (c + 1)], np.zeros(n - physical)]
        ref = exponential_samples(A, full, t)
        mine = resp.states[n * c:n * c + physical]
        assert np.allclose(mine, ref[:physical], rtol=0, atol=1e-12)
    assert resp.state_labels[n:n + 1] == ['p[0,1]']
    assert resp.state_labels[physical] == 'd0[0,0]'


# -- delays exactly: the method of steps mode by mode ----------------------------------------------
def decoupled_delay_formation(rng):
    """A small delay formation whose modes decouple (either target, with or without a lag and
    relative velocity feedback proportional to the position gains)."""
    shape = int(rng.integers(2, 6)) if rng.random() < 0.5 else \
        (int(rng.integers(2, 4)), int(rng.integers(2, 4)))
    k0 = float(rng.uniform(0.3, 1.5))
    eps = float(rng.uniform(0, 0.4 * k0)) if rng.random() < 0.5 else 0.0
    keywords = {'delay': float(rng.choice([0.1, 0.2, 0.25, 0.3])),
                'delay_on': ('relative', 'feedback')[int(rng.integers(2))]}
    if rng.random() < 0.4:
        keywords['lag'] = float(rng.uniform(0.05, 0.3))
    if rng.random() < 0.4:
        keywords.update(velocity='mixed', bv0=0.5, eps_v=eps * 0.5 / k0)
    return lc.lattice_formation(shape, k0=k0, b0=float(rng.uniform(1.0, 2.0)), eps=eps,
                                **keywords)


def test_exact_delay_responses_equal_an_independent_integrator():
    rng = np.random.default_rng(2024)
    for case in range(8):
        f = decoupled_delay_formation(rng)
        n = (3 if f.lag is not None else 2) * f.N
        # Output steps h / 2, h or 2 h / 3: the grid holds both.
        step = f.delay * (0.5, 1.0, 2 / 3)[case % 3]
        t = np.arange(0, int(3.0 / step) + 1) * step
        if case % 2:
            x0 = rng.uniform(-1, 1, n)
            resp = lc.initial_response(f, t, x0, method='structured', return_states=True)
            ref = dde_reference(f, t, x0)
        else:
            chosen = np.sort(rng.choice(f.N, int(rng.integers(1, f.N + 1)), replace=False))
            U = rng.uniform(-1, 1, (chosen.size, t.size))
            resp = lc.forced_response(f, t, U, method='structured', return_states=True,
                                      disturbance_vehicles=chosen)
            ref = dde_reference(f, t, np.zeros(n), U, chosen)
        assert resp.pade_order is None and resp.states.shape == (n, t.size)
        # DOP853 at rtol 1e-12 is the limit of the reference.
        assert np.abs(resp.states - ref).max() <= 1e-9 * np.abs(ref).max(), (case, f)


def test_exact_delay_converges_with_the_step(monkeypatch):
    # Degree 3 on each interval: the error falls as dt^4 (a factor 16 per halving) to
    # rounding; the package's degree is at rounding already on the coarsest grid.
    from lattice_control import _delaysteps
    f = lc.lattice_formation((5, 4), k0=1.0, b0=1.2, delay=0.25, lag=0.15)
    t = np.arange(0, 41) * 0.25
    x0 = lc.random_initial_state(f, rng=3)
    U = np.random.default_rng(1).uniform(-1, 1, (f.N, t.size))

    def run(scale, degree):
        monkeypatch.setattr(_delaysteps, '_STEP_SCALE', scale)
        monkeypatch.setattr(_delaysteps, '_DEGREE', degree)
        return lc.forced_response(f, t, U, x0, method='structured', return_states=True).states

    ref = run(0.5, 12)
    scale = np.abs(ref).max()
    errors = [np.abs(run(s, 3) - ref).max() / scale for s in (16.0, 8.0, 4.0, 2.0)]
    assert all(a / b > 12 for a, b in zip(errors, errors[1:])), errors
    assert np.abs(run(16.0, 12) - ref).max() <= 1e-12 * scale


def test_pade_responses_converge_to_the_exact_delay():
    # The Pade state space of order r approaches the exact delay as r grows; at r = 12 the
    # two differ by less than 1e-7 of the response.  The difference is what pade_error
    # bounds in energy for a disturbance of finite energy.
    f = lc.lattice_formation((4, 3), k0=1.0, b0=1.5, delay=0.3)
    t = np.arange(0, 201) * 0.05
    w = (np.sin(1.3 * t) * np.exp(-0.3 * t))[None, :]
    exact = lc.forced_response(f, t, w, disturbance_vehicles=[4], method='structured')
    differences = []
    for order in (2, 4, 8, 12):
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            pade = lc.forced_response(f, t, w, disturbance_vehicles=[4], pade_order=order)
        differences.append(np.abs(pade.outputs - exact.outputs).max())
        assert l2(pade.outputs - exact.outputs, t) <= \
            pade.pade_error.error * l2(w, t) * (1 + 1e-3) + 1e-12
    assert all(a > b for a, b in zip(differences, differences[1:])), differences
    assert differences[-1] <= 1e-7 * np.abs(exact.outputs).max()


def test_exact_delay_of_a_large_formation_and_its_refusals():
    # 10^4 vehicles, three chosen outputs, checked by linearity: the response to a step on
    # two vehicles is the sum of the responses to each.
    big = lc.lattice_formation((101, 100), k0=1.0, b0=2.0, delay=0.1)
    t = np.arange(0, 21) * 0.05
    both = lc.step_response(big, t, vehicles=[0, 7], output_vehicles=[0, 7, 5000],
                            method='structured')
    each = [lc.step_response(big, t, vehicles=[v], output_vehicles=[0, 7, 5000],
                             method='structured').outputs for v in (0, 7)]
    assert np.allclose(both.outputs, each[0] + each[1], rtol=0, atol=1e-13)
    f = lc.lattice_formation(4, k0=1.0, b0=1.5, delay=0.3)
    with pytest.raises(MethodNotApplicableError, match=r'ratio of integers'):
        lc.initial_response(f, np.linspace(0, 1, 8) * np.pi, 0.1, method='structured')
    with pytest.raises(ValueError, match=r'needs timepts as an array'):
        lc.initial_response(f, 5.0, 0.1, method='structured')
    with pytest.raises(ValueError, match=r'give one or the other'):
        lc.initial_response(f, [0, 0.1], 0.1, method='structured', pade_order=4)
    coupled = lc.lattice_formation(4, k0=1.0, b0=1.5, eps=0.2, velocity='mixed', bv0=0.5,
                                   delay=0.3)
    with pytest.raises(MethodNotApplicableError, match=r'modes decouple.*delay h=0.3'):
        lc.initial_response(coupled, [0, 0.1], 0.1, method='structured')


@pytest.mark.parametrize('keywords, t', [
    ({'velocity': 'relative', 'lag': 0.1, 'b0': 0.5}, np.linspace(0, 20, 201)),
    ({'delay': 0.1, 'b0': 2.0}, np.arange(0, 201) * 0.1)])
def test_memory_estimates_of_the_structured_models_bound_the_peak(monkeypatch, keywords, t):
    import tracemalloc
    f = lc.lattice_formation((51, 50), k0=1.0, **keywords)
    estimates = []
    original = timeresp._check_request

    def spy(*args, **kwargs):
        estimates.append(original(*args, **kwargs))
        return estimates[-1]

    monkeypatch.setattr(timeresp, '_check_request', spy)
    x0 = lc.random_initial_state(f, rng=1)
    tracemalloc.start()
    try:
        lc.initial_response(f, t, x0, method='structured')
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= estimates[-1]
