"""The model description of the follow-up literature's vehicles and controllers.

Relative velocity feedback, actuator lag and delays: the state matrices, the dynamic stiffness
``M(s)``, the modal decoupling and the spectrum extremum, each against matrices assembled here
from the gains (not from the package's assembly) and numpy's eigenvalues.
"""

import control as ct
import numpy as np
import pytest

import lattice_control as lc
from lattice_control import _dynamics, _modal
from lattice_control._resolve import resolve
from lattice_control.exceptions import MethodNotApplicableError


def _laplacian_from_gains(lattice, gains):
    """The grounded Laplacian of lattice gains, entry by entry from the gain arrays."""
    shape = lattice.shape
    vehicles = lattice.vehicle_nodes
    index = {int(node): i for i, node in enumerate(vehicles)}
    N = len(vehicles)
    L = np.zeros((N, N))
    for node in vehicles:
        i = index[int(node)]
        coords = np.unravel_index(int(node), shape)
        for d in range(len(shape)):
            for step, array in ((+1, gains.full('forward', d)), (-1, gains.full('backward', d))):
                c = list(coords)
                c[d] += step
                if not 0 <= c[d] < shape[d]:
                    continue
                k = float(array[coords])
                L[i, i] += k
                neighbour = int(np.ravel_multi_index(c, shape))
                if neighbour in index:
                    L[i, index[neighbour]] -= k
    return L


def _random_formation(rng):
    shape = tuple(int(n) for n in rng.integers(2, 5, size=rng.integers(1, 3)))
    velocity = str(rng.choice(['relative', 'mixed']))
    k0 = float(rng.uniform(0.2, 2.0))
    b0 = float(rng.uniform(0.2, 2.0))
    eps = float(rng.uniform(0, 0.8)) * k0 if rng.random() < 0.5 else 0.0
    kwargs = dict(k0=k0, b0=b0, eps=eps, velocity=velocity)
    if velocity == 'mixed':
        kwargs['bv0'] = float(rng.uniform(0.1, 1.0))
    bv = kwargs.get('bv0', b0)
    if rng.random() < 0.5:
        kwargs['eps_v'] = float(rng.uniform(0, 0.8)) * bv
    if rng.random() < 0.6:
        kwargs['lag'] = float(rng.uniform(0.01, 0.5))
    return lc.lattice_formation(shape, **kwargs)


def _assembled_A(f):
    """``A`` assembled here from L_p, L_v, b and tau (the module docstring's equations)."""
    N = f.N
    Lp = _laplacian_from_gains(f.lattice, f.gains)
    Lv = (_laplacian_from_gains(f.lattice, f.velocity_gains) if f.velocity != 'absolute'
          else np.zeros((N, N)))
    b = np.zeros(N) if f.velocity == 'relative' else np.broadcast_to(
        f.gains.full('damping'), f.lattice.shape).ravel()[f.lattice.vehicle_nodes]
    K_v = Lv + np.diag(b)
    I, Z = np.eye(N), np.zeros((N, N))
    if f.lag is None:
        return np.block([[Z, I], [-Lp, -K_v]])
    T = np.diag(1.0 / f.lag_times)
    return np.block([[Z, I, Z], [Z, Z, I], [-T @ Lp, -T @ K_v, -T]])


def test_state_matrix_against_assembly():
    rng = np.random.default_rng(7)
    for _ in range(60):
        f = _random_formation(rng)
        np.testing.assert_allclose(f.state_matrix().toarray(), _assembled_A(f), rtol=1e-15,
                                   atol=1e-15)


def test_stiffness_is_the_transfer_of_the_state_matrix():
    rng = np.random.default_rng(8)
    for _ in range(40):
        f = _random_formation(rng)
        A = _assembled_A(f)
        N, n = f.N, A.shape[0]
        B = np.zeros((n, N))
        B[N:2 * N] = np.eye(N)
        C = np.zeros((N, n))
        C[:, :N] = np.eye(N)
        s = complex(rng.uniform(-0.5, 0.5), rng.uniform(0.1, 3.0))
        G = C @ np.linalg.solve(s * np.eye(n) - A, B)
        M = _dynamics.stiffness(f, s).toarray()
        np.testing.assert_allclose(M @ G, np.diag(_dynamics.numerator(f, s)), atol=1e-11)


@pytest.mark.parametrize('delay_on', ['relative', 'feedback'])
@pytest.mark.parametrize('order', [1, 3, 6])
def test_pade_state_space_has_the_pade_transfer(delay_on, order):
    rng = np.random.default_rng(order)
    for _ in range(10):
        shape = (int(rng.integers(2, 5)), int(rng.integers(1, 4)))
        f = lc.lattice_formation(shape, k0=float(rng.uniform(0.2, 2)),
                                 b0=float(rng.uniform(0.2, 2)), velocity='mixed',
                                 bv0=float(rng.uniform(0.1, 1)),
                                 lag=0.1 if rng.random() < 0.5 else None,
                                 delay=float(rng.uniform(0.05, 0.5)), delay_on=delay_on)
        sys = lc.formation_to_ss(f, pade_order=order)
        num, den = ct.pade(f.delay, order)
        s = complex(rng.uniform(-0.2, 0.2), rng.uniform(0.1, 2.0))
        pade = np.polyval(num, s) / np.polyval(den, s)
        # M(s) with the Pade rational in place of e^{-s h}, assembled here.
        N = f.N
        Lp = _laplacian_from_gains(f.lattice, f.gains)
        Lv = _laplacian_from_gains(f.lattice, f.velocity_gains)
        b = float(f.gains.uniform_damping)
        tau = 0.0 if f.lag is None else float(f.uniform_lag)
        inertia = (tau * s ** 3 + s * s) * np.eye(N)
        if delay_on == 'relative':
            M = inertia + s * b * np.eye(N) + pade * (Lp + s * Lv)
        else:
            M = inertia + pade * (s * b * np.eye(N) + Lp + s * Lv)
        expected = np.linalg.solve(M, (1 + tau * s) * np.eye(N))
        n = sys.nstates
        G = sys.C @ np.linalg.solve(s * np.eye(n) - sys.A, sys.B)
        np.testing.assert_allclose(G, expected, rtol=1e-9, atol=1e-12)
        kinds = ['p', 'v'] + (['a'] if f.lag is not None else []) + \
            [f"d{k}" for k in range(order)]
        assert n == len(kinds) * N
        assert [label.split('[')[0] for label in sys.state_labels[::N]] == kinds


def test_modal_roots_are_the_eigenvalues():
    rng = np.random.default_rng(9)
    checked = 0
    while checked < 40:
        f = _random_formation(rng)
        model = _dynamics.modal_model(f)
        if model is None:
            continue
        checked += 1
        lam = np.linalg.eigvals(_laplacian_from_gains(f.lattice, f.gains))
        roots = model.roots(lam).ravel()
        eigenvalues = np.linalg.eigvals(_assembled_A(f))
        scale = np.abs(eigenvalues).max()
        distance = np.abs(eigenvalues[:, None] - roots[None, :])
        assert distance.min(axis=1).max() < 1e-9 * scale
        assert distance.min(axis=0).max() < 1e-9 * scale


def test_which_models_decouple():
    lat = (5, 4)
    assert _dynamics.modal_model(lc.lattice_formation(lat, k0=1, b0=0.5,
                                                      velocity='relative')).beta == 0.5
    # Velocity gains mistuned in proportion to the position gains still decouple...
    f = lc.lattice_formation(lat, k0=1, b0=0.5, eps=0.2, velocity='relative', eps_v=0.1)
    assert _dynamics.modal_model(f).beta == pytest.approx(0.5, rel=1e-14)
    # ...differently mistuned ones do not (L_v and L_p do not commute).
    f = lc.lattice_formation(lat, k0=1, b0=0.5, eps=0.2, velocity='relative')
    assert _dynamics.modal_model(f) is None
    Lp, Lv = f.laplacian.toarray(), f.velocity_laplacian.toarray()
    assert np.abs(Lp @ Lv - Lv @ Lp).max() > 1e-3
    lattice = lc.Lattice(lat)
    tau = np.linspace(0.1, 0.2, 20).reshape(lat)
    f = lc.Formation(lattice, lc.symmetric_gains(lattice, 1, 0.5), lag=tau)
    assert f.uniform_lag is None and _dynamics.modal_model(f) is None


def test_spectrum_maximum_sampled_equals_enumerated():
    rng = np.random.default_rng(10)
    for _ in range(30):
        shape = (int(rng.integers(20, 60)), int(rng.integers(1, 8)))
        tau = float(rng.uniform(0.05, 4.0))
        f = lc.lattice_formation(shape, k0=float(rng.uniform(0.2, 2)),
                                 b0=float(rng.uniform(0.1, 2)), eps=0.0,
                                 velocity=str(rng.choice(['relative', 'absolute'])), lag=tau)
        model = _dynamics.modal_model(f)

        def rightmost(lam):
            return model.roots(lam).real.max(axis=-1)

        ops = f.axis_operators()
        exact, lam = _modal.spectrum_maximum(ops, rightmost)
        sampled, _ = _modal.spectrum_maximum(ops, rightmost, enumerate_max=1)
        assert sampled == pytest.approx(exact, rel=1e-12, abs=1e-14)
        if f.N <= 120:
            dense = np.linalg.eigvals(_assembled_A(f)).real.max()
            assert exact == pytest.approx(dense, rel=1e-8, abs=1e-12)


def test_nearest_sums():
    rng = np.random.default_rng(11)
    for _ in range(50):
        axes = [np.sort(rng.uniform(0, 4, size=rng.integers(1, 9))) for _ in range(3)]
        sums = _modal.all_sums(axes)
        target = float(rng.uniform(-1, 13))
        below, above = _modal.nearest_sums(axes, target)
        expected_below = sums[sums <= target].max() if (sums <= target).any() else -np.inf
        expected_above = sums[sums >= target].min() if (sums >= target).any() else np.inf
        # The same sums, added in another order: equal to rounding.
        assert below == pytest.approx(expected_below, rel=1e-15, abs=1e-15)
        assert above == pytest.approx(expected_above, rel=1e-15, abs=1e-15)


def test_options_are_checked():
    with pytest.raises(ValueError, match="velocity must be 'absolute'"):
        lc.lattice_formation(4, k0=1, b0=1, velocity='relatve')
    with pytest.raises(ValueError, match="needs bv0"):
        lc.lattice_formation(4, k0=1, b0=1, velocity='mixed')
    with pytest.raises(ValueError, match="bv0 applies to velocity='mixed' only"):
        lc.lattice_formation(4, k0=1, b0=1, bv0=0.3)
    with pytest.raises(ValueError, match="eps_v mistunes"):
        lc.lattice_formation(4, k0=1, b0=1, eps_v=0.3)
    with pytest.raises(ValueError, match="lag must be positive"):
        lc.lattice_formation(4, k0=1, b0=1, lag=-1.0)
    with pytest.raises(ValueError, match="delay must be finite and >= 0"):
        lc.lattice_formation(4, k0=1, b0=1, delay=-0.1)
    lattice = lc.Lattice(4)
    with pytest.raises(ValueError, match="needs velocity_gains"):
        lc.Formation(lattice, lc.symmetric_gains(lattice, 1, 1), velocity='relative')
    with pytest.raises(ValueError, match="velocity_gains are relative velocity gains"):
        lc.Formation(lattice, lc.symmetric_gains(lattice, 1, 1), velocity_gains=0.5)
    f = lc.Formation(lattice, lc.symmetric_gains(lattice, 1, 1), velocity='mixed',
                     velocity_gains=0.5)
    assert np.allclose(f.velocity_laplacian.toarray(),
                       0.5 * f.laplacian.toarray())
    assert lc.lattice_formation(4, k0=1, b0=1, delay=0).is_classic


def test_delay_state_space_needs_a_pade_order():
    f = lc.lattice_formation(4, k0=1, b0=1, delay=0.2)
    with pytest.raises(ValueError, match="give pade_order"):
        f.to_ss()
    with pytest.raises(ValueError, match="pade_order must be an integer >= 1"):
        f.to_ss(pade_order=0)
    with pytest.raises(ValueError, match="pade_order applies to a formation with a delay"):
        lc.lattice_formation(4, k0=1, b0=1).to_ss(pade_order=3)
    sys = f.to_ss(pade_order=2)
    # The approximation is analysed as the system it is: through its matrices.
    assert resolve(sys).foreign


def test_lag_labels_and_analysis_gate():
    f = lc.lattice_formation(3, k0=1, b0=1, lag=0.2)
    sys = f.to_ss(velocity_outputs=True)
    assert sys.state_labels == ['p[0]', 'p[1]', 'v[0]', 'v[1]', 'a[0]', 'a[1]']
    model = resolve(sys, models=lambda formation: True)
    assert model.nstates == 6 and model.state_labels == sys.state_labels
    with pytest.raises(MethodNotApplicableError, match="does not handle this formation's model"
                                                       r" \(lag tau=0.2\)"):
        resolve(f, analysis='the test analysis')
