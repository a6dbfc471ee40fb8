import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import lattice_control as lc
from lattice_control import _spectral


def _operator(n1, eps, references, k0=0.01):
    f = lc.lattice_formation((n1,), k0=k0, b0=0.5, eps=eps, references=references)
    return f.axis_operators()[0]


@pytest.mark.parametrize('m', [3, 40, 399, 401, 5000, 60000])
def test_smallest_eigenvalues_are_relatively_accurate(m):
    # Dirichlet at both ends, mistuned: T is Toeplitz with diagonal 2 k0 and off-diagonal
    # -c, c = sqrt(k0^2 - eps^2), so lambda_j = 2 k0 - 2 c cos(j pi/(m+1)), written without
    # cancellation as 2 eps^2/(k0 + c) + 4 c sin^2(j pi/(2(m+1))).
    k0, eps = 0.01, 0.001
    op = _operator(m + 2, eps, 'all', k0)
    c = np.sqrt(k0**2 - eps**2)
    j = np.arange(1, 4)
    exact = 2 * eps**2 / (k0 + c) + 4 * c * np.sin(j * np.pi / (2 * (m + 1)))**2
    got = _spectral.axis_smallest_eigenvalues(op, 3)
    assert np.allclose(got, exact[:len(got)], rtol=1e-13, atol=0)


@pytest.mark.parametrize('m', [10, 1000, 100000])
def test_symmetric_dirichlet_neumann_least_eigenvalue_to_machine_precision(m):
    # The Lemma's 4 k0 sin^2(pi/(2(2 n1 - 1))) with n1 = m + 1 nodes.
    k0 = 0.01
    got = _spectral.axis_smallest_eigenvalues(_operator(m + 1, 0.0, 'x1+', k0), 1)[0]
    assert got == pytest.approx(4 * k0 * np.sin(np.pi / (2 * (2 * m + 1)))**2, rel=1e-13)


@given(st.integers(1, 30), st.sampled_from(['x1+', 'x1-', 'all']), st.integers(0, 2**31))
def test_symmetrization_and_eigenvectors_match_dense(m, references, seed):
    rng = np.random.default_rng(seed)
    n = m + (2 if references == 'all' else 1)
    lat = lc.Lattice((n,), references=references)
    gains = lc.Gains(lat, [rng.uniform(0.2, 2, n)], [rng.uniform(0.2, 2, n)], 1.0)
    op = lc.Formation(lat, gains).axis_operators()[0]
    L = op.toarray()
    dense = np.sort(np.linalg.eigvals(L).real)
    assert np.allclose(_spectral.axis_eigh(op), dense, rtol=1e-10, atol=1e-12)
    assert np.allclose(_spectral.axis_smallest_eigenvalues(op, 2), dense[:2], rtol=1e-10)
    values, q = _spectral.axis_eigh(op, eigvecs=True)
    _, _, log_scale = _spectral.symmetrize(op)
    right = np.exp(-log_scale)[:, None] * q
    left = np.exp(log_scale)[:, None] * q
    assert np.allclose(L @ right, right * values, atol=1e-10 * np.abs(right).max())
    assert np.allclose(left.T @ L, values[:, None] * left.T, atol=1e-10 * np.abs(left).max())
    assert np.allclose(left.T @ right, np.eye(m), atol=1e-10)
    # The LDL^T factors reproduce the symmetrised matrix.
    d, e = _spectral.ldl_factor(op)
    unit = np.eye(m) + np.diag(e, -1)
    diagonal, off, _ = _spectral.symmetrize(op)
    T = np.diag(diagonal) + np.diag(off, 1) + np.diag(off, -1)
    assert np.allclose(unit @ np.diag(d) @ unit.T, T, atol=1e-13)


@given(st.floats(0, 10), st.floats(0.01, 10))
def test_closed_loop_roots_solve_the_quadratic(lam, b):
    s_plus, s_minus = _spectral.closed_loop_roots(lam, b)
    reference = np.roots([1.0, b, lam])
    assert np.allclose(sorted([s_plus, s_minus], key=lambda z: (z.real, z.imag)),
                       sorted(reference, key=lambda z: (z.real, z.imag)), atol=1e-9)
    assert s_plus.real >= s_minus.real


def test_closed_loop_root_has_no_cancellation():
    # s+ = -lam/b - lam^2/b^3 + ... for lam << b^2; the naive formula returns 0 here.
    lam, b = 1e-20, 0.5
    s_plus, _ = _spectral.closed_loop_roots(lam, b)
    assert s_plus.real == pytest.approx(-lam / b * (1 + lam / b**2), rel=1e-15)
    assert _spectral.margin_from_eigenvalue(lam, b) == pytest.approx(2e-20, rel=1e-15)


def test_ungrounded_operator_is_refused():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        op = lc.lattice_formation((5,), k0=1.0, b0=1.0, references=[]).axis_operators()[0]
    with pytest.raises(ValueError, match='singular'):
        _spectral.ldl_factor(op)


@given(st.floats(1e-12, 10), st.floats(-5, 5), st.floats(1e-6, 1e7))
def test_closed_loop_roots_of_complex_eigenvalues_solve_the_quadratic(re, im, b):
    lam = complex(re, im)
    s_plus, s_minus = _spectral.closed_loop_roots_complex(lam, b)
    # Vieta: the roots multiply to lam and add to -b (each to its own rounding).
    assert abs(s_plus * s_minus - lam) <= 1e-12 * abs(lam)
    assert abs(s_plus + s_minus + b) <= 1e-12 * (b + abs(np.sqrt(complex(b * b - 4 * lam))))
    real_plus, real_minus = _spectral.closed_loop_roots(re, b)
    assert _spectral.closed_loop_roots_complex(re, b) == (real_plus, real_minus)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 9), seed=st.integers(0, 2**32 - 1),
       ground=st.sampled_from([1e-14, 1e-10, 1e-6, 1.0]))
def test_mmatrix_solve_is_componentwise_accurate(n, seed, ground):
    """Against 50-digit mpmath on Laplacians with one tiny ground gain (cond up to ~1e15)."""
    import mpmath as mp
    rng = np.random.default_rng(seed)
    W = rng.uniform(0.5, 2, (n, n)) * (rng.random((n, n)) < 0.6)
    W = np.maximum(W, np.diag(np.ones(n - 1), 1) * 0.7)      # a path keeps it irreducible
    W = np.maximum(W, np.diag(np.ones(n - 1), -1) * 0.3)
    np.fill_diagonal(W, 0.0)
    g = np.zeros(n)
    g[rng.integers(n)] = ground
    B = np.eye(n)[:, rng.permutation(n)[:max(1, n // 2)]]
    X = _spectral.mmatrix_solve(W, g, B)
    with mp.workdps(50):
        L = mp.matrix(n, n)
        for i in range(n):
            for j in range(n):
                L[i, j] = mp.fsum([mp.mpf(g[i])] + [mp.mpf(x) for x in W[i]]) if i == j \
                    else -mp.mpf(W[i, j])
        reference = np.column_stack([
            np.array(mp.lu_solve(L, mp.matrix(B[:, c].tolist())).tolist(), dtype=float).ravel()
            for c in range(B.shape[1])])
    assert np.all(X > 0)
    np.testing.assert_allclose(X, reference, rtol=1e-13 * n, atol=0)
