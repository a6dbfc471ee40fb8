"""Tests of the PDE model (lattice_control.pde): closed form, Galerkin, and the state space.

References used: the closed form eq. lamda-symmetric; the analytic eigenvalues of the 1-D
constant-coefficient mistuned PDE (eq. pdemodel of the Lemma's proof); a brute-force
Galerkin assembled entry by entry with scipy.integrate.quad; dense numpy eig of the
state-space matrix; and symmetrized tridiagonal eigenvalues of separable formations.
"""

import warnings

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as la
from hypothesis import assume, given, settings, strategies as st
from scipy.optimize import brentq, linear_sum_assignment

import lattice_control as lc
from lattice_control import _galerkin

K0, B0, EPS = 0.01, 0.5, 0.001      # Fig. mistuned-lseig-compare


def matched_error(a, b):
    """Largest |a_i - b_pi(i)| over the best one-to-one matching of two eigenvalue sets."""
    cost = np.abs(np.subtract.outer(a, b))
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols].max()


def margin(lam, b0):
    return b0 / 2 if b0 * b0 < 4 * lam else 2 * lam / (b0 + np.sqrt(b0 * b0 - 4 * lam))


def exact_margin(formation, b0):
    """Exact state-space margin of a separable formation from symmetrized axis operators."""
    total = 0.0
    for op in formation.axis_operators():
        if len(op.diagonal) == 1:
            total += op.diagonal[0]
            continue
        off = -np.sqrt(np.asarray(op.upper) * np.asarray(op.lower))
        total += la.eigh_tridiagonal(op.diagonal, off, eigvals_only=True, select='i',
                                     select_range=(0, 0))[0]
    return margin(total, b0)


def analytic_mistuned_pde(n1, k0, eps, b0, count=1):
    """Least stable eigenvalues of eq. pdemodel (1-D, Neumann at 0, Dirichlet at 1).

    -mu p = (2 eps/(n1-1)) p' + (k0/(n1-1)^2) p''.  With p = exp(-beta x) q,
    beta = eps (n1 - 1)/k0: q'' + omega^2 q = 0, q(1) = 0 and q'(0) = beta q(0), so
    q = sin(omega (1 - x)) with beta tan(omega) = -omega and mu = a (omega^2 + beta^2).
    """
    a = k0 / (n1 - 1) ** 2
    beta = eps * (n1 - 1) / k0
    omegas = [brentq(lambda w: beta * np.sin(w) + w * np.cos(w), (j - 0.5) * np.pi + 1e-12,
                     j * np.pi) for j in range(1, count + 1)]
    return np.array([-margin(a * (w * w + beta * beta), b0) for w in omegas])


# -- closed form and symmetric Galerkin ------------------------------------------------------
def test_closed_form_is_eq_lamda_symmetric_under_assumption_2():
    n1, n2, k0, b0 = 26, 25, 0.01, 0.05
    got = lc.pde_eigenvalues(lc.lattice_formation((n1, n2), k0=k0, b0=b0), nbasis=6)
    l1, l2 = np.meshgrid(np.arange(1, 7), np.arange(6), indexing='ij')
    lam = np.pi ** 2 * k0 * ((2 * l1 - 1) ** 2 / (4 * (n1 - 1) ** 2)
                             + l2 ** 2 / (n2 - 1) ** 2)
    root = np.sqrt((b0 ** 2 - 4 * lam).astype(complex))
    expected = np.concatenate([(-b0 + root) / 2, (-b0 - root) / 2]).ravel()
    assert matched_error(got, expected) < 1e-15
    assert got[0] == pytest.approx(-margin(np.pi ** 2 * k0 / (4 * (n1 - 1) ** 2), b0),
                                   rel=1e-14)
    # Sorted least stable first: real parts never increase.
    assert np.all(np.diff(got.real) <= 1e-15)
    # 'auto' takes the closed form only for profiles constant on the quadrature grid; a
    # profile that vanishes at x = j/6 (where a coarse probe would look) is not constant.
    wavy = lambda x1, x2: k0 * (1 + 0.5 * np.sin(6 * np.pi * x1))      # noqa: E731
    model = lc.PDEModel((n1, n2), [wavy, k0], [wavy, k0], b0)
    assert abs(lc.pde_eigenvalues(model, nbasis=6, k=1)[0] - got[0]) > 1e-3 * abs(got[0])


FACES = [f"x{d + 1}{s}" for d in range(3) for s in '-+']


@given(st.integers(1, 3), st.data())
@settings(max_examples=40)
def test_symmetric_galerkin_equals_closed_form(D, data):
    shape = tuple(data.draw(st.lists(st.integers(1, 9), min_size=D, max_size=D)))
    faces = data.draw(st.lists(st.sampled_from(FACES[:2 * D]), unique=True, max_size=2 * D))
    try:
        lattice = lc.Lattice(shape, references=faces)
    except ValueError:
        assume(False)
    gains = data.draw(st.lists(st.floats(0.01, 2.0), min_size=D, max_size=D))
    b0 = data.draw(st.floats(0.01, 2.0))
    nbasis = data.draw(st.lists(st.integers(1, 5), min_size=D, max_size=D))
    # Callables force the Galerkin path; each is constant and symmetric per axis.
    model = lc.PDEModel(lattice, [lambda *x, k=k: k + 0 * x[0] for k in gains],
                        [lambda *x, k=k: k + 0 * x[0] for k in gains], b0)
    constants = lc.PDEModel(lattice, gains, gains, b0)
    closed = lc.pde_eigenvalues(constants, nbasis=nbasis, method='closed_form')
    galerkin = lc.pde_eigenvalues(model, nbasis=nbasis, method='galerkin')
    full, _ = _galerkin.galerkin(model, [n if s > 1 else 1 for n, s in zip(nbasis, shape)],
                                   None, np.array([0.5]), structured=False)
    scale = np.abs(closed).max()
    assert matched_error(closed, galerkin) <= 1e-12 * scale
    assert matched_error(closed, full) <= 1e-12 * scale


# -- Fig. Eig_comparison ---------------------------------------------------------------------
def test_fig_eig_comparison_26x25_against_dense_state_space():
    # 26 x 25 lattice, Assumption 2, k0 = 0.01, b0 = 0.05: the PDE is exact in its own basis
    # (symmetric gains) and approximates the formation.  Per axis the PDE/SSM ratio of the
    # Laplacian eigenvalues is ((2l - 1) pi/50)^2 / (4 sin^2((2l - 1) pi/102)) along x1
    # (1.041 for l = 1: relative error 1/(n1 - 1)) and (l pi/24)^2 / (4 sin^2(l pi/50))
    # along x2 (1.086 at l = 1, 1.108 at l = 4: about 2/n2), so the low modes must be off
    # by 4 % to 11 % -- no closer (that would mean a different length unit), no farther.
    k0, b0 = 0.01, 0.05
    f = lc.lattice_formation((26, 25), k0=k0, b0=b0)
    pde = lc.pde_eigenvalues(f, nbasis=12)
    ssm = np.linalg.eigvals(f.to_ss().A)

    def laplacian_values(s):
        # lambda = s+ s- of each pair: from the overdamped s+ (Re > -b0/2) as -s (b0 + s),
        # from each complex pair (Im > 0) as |s|^2.
        overdamped = s[(np.abs(s.imag) < 1e-12) & (s.real > -b0 / 2)].real
        upper = s[s.imag > 1e-12]
        return np.sort(np.concatenate([-overdamped * (b0 + overdamped),
                                       np.abs(upper) ** 2]))

    pde_lam, ssm_lam = laplacian_values(pde)[:12], laplacian_values(ssm)[:12]
    relative = pde_lam / ssm_lam - 1
    assert np.all((relative > 0.035) & (relative < 0.11)), relative
    # The least stable (real) eigenvalue: 4.1 % off, as 1/(n1 - 1) predicts.
    least = ssm[np.argmax(ssm.real)]
    assert pde[0].imag == 0 and least.imag == 0
    assert pde[0].real / least.real - 1 == pytest.approx(1 / 25, abs=0.003)
    # Same number of overdamped pairs; every complex pair at Re = -b0/2 in both models.
    assert np.sum(pde.real > -b0 / 2 + 1e-9) == np.sum(ssm.real > -b0 / 2 + 1e-9) == 4
    assert np.allclose(pde[np.abs(pde.imag) > 0].real, -b0 / 2, atol=1e-15)
    assert np.allclose(ssm[np.abs(ssm.imag) > 1e-9].real, -b0 / 2, atol=1e-12)


def test_least_stable_mode_shape_matches_the_state_space_eigenvector():
    f = lc.lattice_formation((26, 25), k0=0.01, b0=0.05)
    values, modes = lc.pde_eigenvalues(f, nbasis=4, k=1, return_modes=True)
    assert modes.shape == (1, 26, 25)
    mode = modes[0].real
    assert np.max(np.abs(mode)) == pytest.approx(1.0)
    assert np.allclose(mode[-1], 0, atol=1e-15)          # Dirichlet at the reference face
    vector = np.linalg.eigh(f.laplacian.toarray())[1][:, 0]
    on_vehicles = mode.reshape(-1)[f.lattice.vehicle_nodes]
    cosine = abs(on_vehicles @ vector) / np.linalg.norm(on_vehicles)
    assert cosine > 0.9999


# -- Galerkin convergence --------------------------------------------------------------------
@pytest.mark.filterwarnings('ignore:nbasis=')   # small bases on purpose
def test_galerkin_converges_to_the_analytic_mistuned_pde_like_nbasis_cubed():
    n1 = 21
    f = lc.lattice_formation(n1, k0=K0, b0=B0, eps=EPS)
    exact = analytic_mistuned_pde(n1, K0, EPS, B0, count=3)
    nbasis = np.array([8, 16, 32, 64])
    errors = np.array([abs(lc.pde_eigenvalues(f, nbasis=nb, k=1)[0] - exact[0]) / abs(exact[0])
                       for nb in nbasis])
    assert np.all(np.diff(errors) < 0)
    # Measured: relative error 3.3e-4, 4.4e-5, 5.6e-6, 7.0e-7 (slope -3).
    assert np.polyfit(np.log(nbasis), np.log(errors), 1)[0] == pytest.approx(-3, abs=0.15)
    assert errors[-1] < 1e-6
    # The next modes converge too, and they are real (the operator is similar to a
    # self-adjoint one).
    top = lc.pde_eigenvalues(f, nbasis=128, k=3)
    assert np.allclose(top, exact, rtol=1e-6, atol=0)


@pytest.mark.filterwarnings('ignore:nbasis=')   # small bases on purpose
def test_galerkin_convergence_for_a_non_separable_profile():
    # k_1^{f,b} = k0 +- eps (1 + x2)/2 depends on x2: the full tensor Galerkin path.
    n1, n2 = 21, 8
    model = lc.PDEModel((n1, n2), [lambda x1, x2: K0 + EPS * (1 + x2) / 2, K0],
                        [lambda x1, x2: K0 - EPS * (1 + x2) / 2, K0], B0)
    nbasis = [4, 8, 16, 32]
    values = [lc.pde_eigenvalues(model, nbasis=(nb, 4), k=1)[0] for nb in nbasis]
    differences = np.abs(np.diff(values))
    assert np.all(np.diff(differences) < 0)
    assert np.polyfit(np.log(nbasis[1:]), np.log(differences), 1)[0] < -2.5
    # The x2 basis: symmetric along x2 and a slow x2-variation -- 4 functions suffice.
    assert lc.pde_eigenvalues(model, nbasis=(16, 8), k=1)[0] == pytest.approx(
        values[2], rel=1e-7)


@pytest.mark.filterwarnings('ignore:nbasis=')   # small bases on purpose
@given(st.integers(2, 3), st.integers(0, 2 ** 31))
@settings(max_examples=15)
def test_structured_galerkin_equals_full_tensor_galerkin(D, seed):
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(3, 9, size=D))
    coefficients = rng.uniform(-0.5, 0.5, size=(D, 2, 3))

    def profile(d, c):
        return lambda *x: 1.0 + c[0] * x[d] + c[1] * np.sin(3 * x[d]) + c[2] * x[d] ** 2

    model = lc.PDEModel(shape, [profile(d, coefficients[d, 0]) for d in range(D)],
                        [profile(d, coefficients[d, 1]) for d in range(D)], 0.7,
                        references=['x1+', 'x2-'])
    sizes = [4] * D
    fast, fast_vectors = _galerkin.galerkin(model, sizes, None, np.array([0.5]))
    full, _ = _galerkin.galerkin(model, sizes, None, np.array([0.5]), structured=False)
    assert matched_error(fast, full) <= 1e-11 * np.abs(full).max()
    # The Kronecker-product eigenvectors are those of the full K (the least stable
    # eigenvalue is simple; both mode shapes are normalised to peak 1).
    values, modes = lc.pde_eigenvalues(model, nbasis=sizes, k=3, return_modes=True)
    assert modes.shape == (3,) + shape
    full, full_vectors = _galerkin.galerkin(model, sizes, None, np.array([0.5]),
                                              structured=False)
    # The least stable eigenvalue: of the rightmost cluster, the lowest frequency, upper member.
    rightmost = np.flatnonzero(full.real >= full.real.max() - 1e-12 * np.abs(full).max())
    imag = full[rightmost].imag
    lowest = np.abs(imag) <= np.abs(imag).min() + 1e-12 * np.abs(full).max()
    first = [int(rightmost[lowest][np.argmax(imag[lowest])])]
    assert full[first[0]] == pytest.approx(values[0], rel=1e-11)
    reference = _galerkin.modes(model, sizes, full_vectors(first))[0]
    assert np.allclose(modes[0], reference, atol=1e-9)


@pytest.mark.filterwarnings('ignore:nbasis=')   # both Galerkins use 5 functions
def test_non_uniform_damping_against_a_brute_force_galerkin():
    # 1-D, Neumann at 0 and Dirichlet at 1; every matrix entry by adaptive quadrature and
    # the quadratic eigenvalue problem solved as a generalized one with the mass matrix.
    n1, nb = 11, 5
    kf = lambda x: 0.011 + 0.002 * x                            # noqa: E731
    kb = lambda x: 0.009 + 0.001 * np.cos(x)                    # noqa: E731
    b = lambda x: 0.05 * (1 + x ** 2)                           # noqa: E731
    omega = (2 * np.arange(1, nb + 1) - 1) * np.pi / 2
    psi = [lambda x, w=w: np.sqrt(2) * np.cos(w * x) for w in omega]
    dpsi = [lambda x, w=w: -np.sqrt(2) * w * np.sin(w * x) for w in omega]
    d2psi = [lambda x, w=w: -np.sqrt(2) * w * w * np.cos(w * x) for w in omega]

    def integral(f):
        return si.quad(f, 0, 1, epsabs=1e-13, epsrel=1e-13, limit=200)[0]

    M = np.array([[integral(lambda x: psi[i](x) * psi[j](x)) for j in range(nb)]
                  for i in range(nb)])
    C = np.array([[integral(lambda x: b(x) * psi[i](x) * psi[j](x)) for j in range(nb)]
                  for i in range(nb)])
    K = -np.array([[integral(lambda x: psi[i](x) * ((kf(x) - kb(x)) / (n1 - 1) * dpsi[j](x)
                                                   + (kf(x) + kb(x)) / (2 * (n1 - 1) ** 2)
                                                   * d2psi[j](x)))
                    for j in range(nb)] for i in range(nb)])
    Z, eye = np.zeros((nb, nb)), np.eye(nb)
    reference = la.eig(np.block([[Z, eye], [-K, -C]]), np.block([[eye, Z], [Z, M]]),
                       right=False)
    got, modes = lc.pde_eigenvalues(lc.PDEModel(n1, kf, kb, b), nbasis=nb,
                                    return_modes=True)
    assert matched_error(got, reference) <= 1e-11 * np.abs(reference).max()
    # Each mode, read back as basis coefficients (11 nodes, 5 functions), solves the
    # quadratic eigenvalue problem (s^2 M + s C + K) c = 0.
    nodes = np.linspace(0, 1, n1)
    basis_at_nodes = np.stack([p(nodes) for p in psi], axis=1)
    for s, mode in zip(got[:6], modes[:6]):
        c = np.linalg.lstsq(basis_at_nodes, mode, rcond=None)[0]
        residual = (s * s * M + s * C + K) @ c
        assert np.linalg.norm(residual) <= 1e-10 * np.linalg.norm(c) * max(abs(s), 1) ** 2
    # With a non-constant b(x) the pairs no longer share the real part -b0/2.
    assert np.ptp(got[np.abs(got.imag) > 0].real) > 3e-4


# -- mistuned PDE against the state space (Fig. mistuned-lseig-compare) -----------------------
def test_mistuned_pde_margin_vs_state_space_on_square_lattices():
    # k0 = 0.01, b0 = 0.5, eps = 0.001, (n + 1) x n lattices.  The Lemma: the margins differ
    # by O(1/n1^2) + O(eps^2); its expansions give the leading terms
    # lead = (pi^2 k0 / (4 n^3) + eps / n^2) / b0.  Beyond eps n / k0 ~ 4 the eps part takes
    # over and tends to -eps^4 / (4 k0^3 b0) (the discrete level-off 2 k0 - 2 sqrt(k0^2 -
    # eps^2) against the PDE's eps^2 / k0), inside the Lemma's O(eps^2).
    sizes = np.array([5, 10, 20, 40, 80, 160])
    ssm, pde = [], []
    for n in sizes:
        f = lc.lattice_formation((n + 1, n), k0=K0, b0=B0, eps=EPS)
        ssm.append(exact_margin(f, B0))
        pde.append(-lc.pde_eigenvalues(f, nbasis=(256, 2), k=1)[0].real)
        if n <= 10:
            dense = -np.linalg.eigvals(f.state_matrix().toarray()).real.max()
            assert dense == pytest.approx(ssm[-1], rel=1e-10)
    ssm, pde = np.array(ssm), np.array(pde)
    error = pde - ssm
    lead = (np.pi ** 2 * K0 / (4 * sizes ** 3) + EPS / sizes ** 2) / B0
    floor = EPS ** 4 / (4 * K0 ** 3 * B0)
    assert np.all(np.abs(error[:3] / lead[:3] - 1) < 0.1)      # measured 0.96, 1.02, 1.01
    assert np.all(np.abs(error) <= 1.1 * lead + floor)
    assert error[-1] / floor == pytest.approx(-0.86, abs=0.05)
    # The PDE itself levels off at eps^2 / (k0 b0) (1108.1844), like the formation.
    assert pde[-1] == pytest.approx(EPS ** 2 / (K0 * B0), rel=0.04)
    assert np.abs(pde[-1] - ssm[-1]) / ssm[-1] < 3e-3


def test_mistuned_derivative_pde_vs_state_space_second_order():
    # The eps-coefficient of the margins (as central differences) differs by O(1/n1^2).
    m = np.array([10, 20, 40, 80])
    eps = 1e-5

    def model(n, e):
        return lc.PDEModel((n + 1, 4), [K0 + e, K0], [K0 - e, K0], B0)

    def formation(n, e):
        lat = lc.Lattice((n + 1, 4))
        return lc.Formation(lat, lc.Gains(lat, [K0 + e, K0], [K0 - e, K0], B0))

    pde = np.array([(lc.pde_eigenvalues(model(n, eps), nbasis=(64, 1), k=1)[0].real
                     - lc.pde_eigenvalues(model(n, -eps), nbasis=(64, 1), k=1)[0].real)
                    / (2 * eps) for n in m])
    ssm = np.array([(-exact_margin(formation(n, eps), B0) + exact_margin(formation(n, -eps),
                                                                          B0)) / (2 * eps)
                    for n in m])
    difference = pde - ssm
    # Leading term from eq. least_eigenvalue_discrete: d lambda/d eps differ by 1/n^2.
    assert np.polyfit(np.log(m), np.log(np.abs(difference)), 1)[0] == pytest.approx(
        -2, abs=0.1)
    assert difference[-1] * m[-1] ** 2 * B0 == pytest.approx(-1, abs=0.05)


# -- models from formations ------------------------------------------------------------------
def _node_values(profile, lattice):
    values = profile(*lattice.grid()) if callable(profile) else profile
    return np.broadcast_to(values, lattice.shape)


@pytest.mark.parametrize('make', [
    lambda lat: lc.symmetric_gains(lat, 0.3, 0.2),
    lambda lat: lc.mistuned_gains(lat, 0.3, 0.2, 0.05, axis=1),
    lambda lat: lc.dirichlet_mistuned_gains(lat, 0.3, 0.2, 0.05),
    lambda lat: lc.profile_gains(lat, [lambda x1, x2: 1 + x1 * x2, 2.0],
                                 lambda x1, x2: 1 + x2 ** 2, lambda x1, x2: 0.5 + x1),
    lambda lat: lc.Gains(lat, [np.random.default_rng(1234).uniform(1, 2, lat.shape),
                               np.linspace(1, 2, lat.shape[1])[None, :]],
                         1.5, np.random.default_rng(5).uniform(1, 2, lat.shape)),
])
def test_model_from_formation_reproduces_the_node_gains(make):
    lat = lc.Lattice((7, 6), references='all')
    gains = make(lat)
    model = lc.PDEModel.from_formation(lc.Formation(lat, gains))
    assert model.boundary == (('dirichlet', 'dirichlet'),) * 2
    for d in range(2):
        assert np.allclose(_node_values(model.forward[d], lat), gains.full('forward', d),
                           rtol=1e-14)
        assert np.allclose(_node_values(model.backward[d], lat), gains.full('backward', d),
                           rtol=1e-14)
    assert np.allclose(_node_values(model.damping, lat), gains.full('damping'), rtol=1e-14)
    assert 'PDEModel 7 x 6' in repr(model)


def test_statespace_input_and_separable_interpolated_gains():
    f = lc.lattice_formation((6, 5), k0=0.01, b0=0.5, eps=0.001, references=['x1+', 'x2-'])
    direct = lc.pde_eigenvalues(f, nbasis=(8, 4))
    assert np.array_equal(lc.pde_eigenvalues(f.to_ss(), nbasis=(8, 4)), direct)
    model = lc.PDEModel.from_formation(f)
    assert model.boundary == (('neumann', 'dirichlet'), ('dirichlet', 'neumann'))
    # The same gains given as node arrays: linear interpolation of constants is exact.
    lat = f.lattice
    arrays = lc.Gains(lat, [np.full(lat.shape, 0.011), np.full(lat.shape, 0.01)],
                      [np.full(lat.shape, 0.009), np.full(lat.shape, 0.01)], 0.5)
    again = lc.pde_eigenvalues(lc.Formation(lat, arrays), nbasis=(8, 4))
    assert matched_error(direct, again) <= 1e-13


def test_default_basis_and_length_one_axes():
    f = lc.lattice_formation((9, 1, 4), k0=0.01, b0=0.5)
    values = lc.pde_eigenvalues(f)
    # About 256 basis functions over the two axes with n_d > 1: 16 x 1 x 16.
    assert values.size == 2 * 16 * 16
    assert values[0] == pytest.approx(-margin(np.pi ** 2 * 0.01 / (4 * 64), 0.5), rel=1e-13)
    assert lc.pde_eigenvalues(lc.lattice_formation(9, k0=0.01, b0=0.5)).size == 2 * 256


# -- warnings and bad input ------------------------------------------------------------------
def test_warnings_for_unresolved_and_non_normal_transport():
    f = lc.lattice_formation(161, k0=K0, b0=B0, eps=EPS)      # modes like exp(-16 x1)
    with pytest.warns(UserWarning, match="under-resolves the transport term"):
        lc.pde_eigenvalues(f, nbasis=64)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        lc.pde_eigenvalues(f, nbasis=128, k=1)
    with pytest.warns(UserWarning, match="strongly non-normal"):
        lc.pde_eigenvalues(lc.lattice_formation(321, k0=K0, b0=B0, eps=EPS), nbasis=256)


def test_bad_input_errors():
    f = lc.lattice_formation((5, 4), k0=K0, b0=B0, eps=EPS)
    with pytest.raises(TypeError, match="system must be a PDEModel"):
        lc.pde_eigenvalues(np.eye(3))
    with pytest.raises(TypeError, match="not built by lattice_control"):
        import control as ct
        lc.pde_eigenvalues(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))
    with pytest.raises(ValueError, match="Unknown value 'fem' for method"):
        lc.pde_eigenvalues(f, method='fem')
    with pytest.raises(ValueError, match="needs symmetric constant gains"):
        lc.pde_eigenvalues(f, method='closed_form')
    with pytest.raises(ValueError, match="nbasis must be a positive integer"):
        lc.pde_eigenvalues(f, nbasis=0)
    with pytest.raises(ValueError, match="one entry for each of the 2 axes"):
        lc.pde_eigenvalues(f, nbasis=(4, 4, 4))
    with pytest.raises(ValueError, match=r"k must be an integer in 1\.\.32"):
        lc.pde_eigenvalues(f, nbasis=4, k=33)
    with pytest.raises(ValueError, match="breakpoints must be increasing"):
        lc.pde_eigenvalues(f, breakpoints=(0.5, 1.0))
    with pytest.raises(TypeError, match="breakpoints must be a sequence of numbers"):
        lc.pde_eigenvalues(f, breakpoints=0.5)
    with pytest.raises(ValueError, match="quadrature must be a positive integer"):
        lc.pde_eigenvalues(f, quadrature=0)
    with pytest.raises(TypeError, match="unrecognized keyword"):
        lc.pde_eigenvalues(f, basis=4)
    with pytest.raises(ValueError, match="explicit set of nodes"):
        lc.PDEModel(lc.Lattice((3, 3), references=[1, 2]), 1.0, 1.0, 1.0)
    with pytest.raises(TypeError, match="references must not be given with a Lattice"):
        lc.PDEModel(lc.Lattice((3, 3)), 1.0, 1.0, 1.0, references='x1-')
    with pytest.raises(ValueError, match="forward\\[0\\] must be positive"):
        lc.PDEModel((3, 3), -1.0, 1.0, 1.0)
    with pytest.raises(TypeError, match="damping must be a callable"):
        lc.PDEModel((3, 3), 1.0, 1.0, 'heavy')
    with pytest.raises(ValueError, match="one entry for each of the 2 axes"):
        lc.PDEModel((3, 3), [1.0, 1.0, 1.0], 1.0, 1.0)
    bad = lc.PDEModel((5, 4), lambda x1: 1.0 + x1, 1.0, 1.0)
    with pytest.raises(TypeError, match="forward\\[0\\] profile must accept the 2 coordinates"):
        lc.pde_eigenvalues(bad, nbasis=4)
    negative = lc.PDEModel(5, lambda x: 1.0 - 2 * x, 1.0, 1.0)
    with pytest.raises(ValueError, match="forward\\[0\\] profile must be positive"):
        lc.pde_eigenvalues(negative, nbasis=4)
    with pytest.raises(TypeError, match="formation must be a lattice_control.Formation"):
        lc.PDEModel.from_formation(lc.Lattice(3))
    with pytest.raises(ValueError, match="explicit set of nodes"):
        lat = lc.Lattice((3, 3), references=[0])
        lc.PDEModel.from_formation(lc.Formation(lat, lc.symmetric_gains(lat, 1.0, 1.0)))
