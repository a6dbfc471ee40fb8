"""Benchmarks of the stability margin: exact (Kronecker sum), sparse (ARPACK) and dense eig.

Run with ``asv run --python=same --quick -b <ClassName>`` from ``benchmarks/``.  Each class
holds the dense numpy baseline where it fits in the same parameter grid, so the ratios read
off one run.  Formations are the paper's 2-D square lattices, ``(m + 1) x m`` nodes with
Assumption 2 (``N = m^2``), ``k0 = 0.01``, ``b0 = 0.5``; the sparse cases are mistuned
(``eps = 0.001``) or have random damping, so the exact method does not apply to them.
"""

import math

import numpy as np

import lattice_control as lc

K0, B0 = 0.01, 0.5


def _square(N, **options):
    m = math.isqrt(N)
    return lc.lattice_formation((m + 1, m), k0=K0, b0=B0, **options)


def _random_damping(N):
    m = math.isqrt(N)
    lattice = lc.Lattice((m + 1, m))
    rng = np.random.default_rng(1234)
    gains = lc.mistuned_gains(lattice, K0, B0, 0.001)
    return lc.Formation(lattice, lc.Gains(lattice, gains.forward, gains.backward,
                                          rng.uniform(0.4, 0.6, lattice.shape)))


class ExactMargin:
    """Exact (structured) margin of square 2-D formations, up to a billion vehicles."""

    params = [[10**4, 10**6, 10**8, 10**9]]
    param_names = ['N']

    def setup(self, N):
        self.formation = _square(N, eps=0.001)

    def time_exact(self, N):
        lc.stability_margin(self.formation, 'structured')

    def time_exact_10_rightmost(self, N):
        lc.least_stable_eigenvalues(self.formation, 10, 'structured')

    def peakmem_exact(self, N):
        lc.stability_margin(self.formation, 'structured')


class SparseMargin:
    """Sparse (ARPACK) margin: Lanczos on the symmetrised L (uniform damping) and the
    quadratic eigenvalue problem through A (random damping in [0.4, 0.6])."""

    params = [[10**4, 10**5, 10**6]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        # Assembly of L (0.3 s at N = 10^6) is benchmarked in bench_formation.
        self.uniform = _square(N, eps=0.001)
        self.uniform.laplacian
        self.random = _random_damping(N)
        self.random.laplacian

    def time_sparse_uniform_damping(self, N):
        lc.stability_margin(self.uniform, 'sparse')

    def time_sparse_random_damping(self, N):
        lc.stability_margin(self.random, 'sparse')

    def time_exact_same_formation(self, N):
        lc.stability_margin(self.uniform, 'structured')


class DenseBaseline:
    """numpy.linalg.eigvals(A) against the package's methods on the same formations.

    At N = 625 (the paper's 26 x 25 lattice) ``time_auto`` must be at least 100x faster
    than ``time_numpy_eigvals``.  The largest N is where one dense call takes about two
    minutes on the project machine (2 cores).
    """

    params = [[625, 1225, 2500]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        self.formation = _square(N)
        self.formation.laplacian
        self.A = self.formation.state_matrix().toarray()
        self.random = _random_damping(N)
        self.random.laplacian

    def time_numpy_eigvals(self, N):
        np.linalg.eigvals(self.A)

    def time_auto(self, N):
        lc.stability_margin(self.formation)

    def time_sparse(self, N):
        lc.stability_margin(self.formation, 'sparse')

    def time_sparse_random_damping(self, N):
        lc.stability_margin(self.random, 'sparse')


def _direction_dependent(N, tiny=1e-8):
    """Random direction-dependent gains (not symmetrisable) on a square lattice with one
    reference corner, the edges into it carrying `tiny`, damping 0.3."""
    m = math.isqrt(N)
    shape = (m + 1, m)
    lattice = lc.Lattice(shape, references=[shape[0] * shape[1] - 1])
    rng = np.random.default_rng(1234)
    forward = [rng.uniform(.5, 2, shape) for _ in range(2)]
    backward = [rng.uniform(.5, 2, shape) for _ in range(2)]
    mask = lattice.reference_mask
    forward[0][:-1][mask[1:]] = tiny
    forward[1][:, :-1][mask[:, 1:]] = tiny
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, 0.3))


class CertifiedRightmost:
    """The 8 rightmost eigenvalues of non-symmetrisable formations by the sparse quadratic
    path (shifts, Rayleigh-quotient refinement, the count that certifies them), against
    dense ``eig`` of A at the sizes where it fits."""

    params = [[100, 400]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        self.formation = _direction_dependent(N)
        self.formation.laplacian
        self.A = self.formation.state_matrix().toarray()

    def time_sparse_8_rightmost(self, N):
        lc.least_stable_eigenvalues(self.formation, 8, 'sparse')

    def time_numpy_eigvals(self, N):
        np.linalg.eigvals(self.A)


def _random_directed(N, spread=0.2, b=0.05):
    """Gains drawn independently uniform in 0.01 (1 +- spread) per directed edge of a
    square 2-D lattice, uniform damping `b` (not symmetrisable: the quadratic path)."""
    m = math.isqrt(N)
    lattice = lc.Lattice((m + 1, m))
    rng = np.random.default_rng(0)
    low, high = 0.01 * (1 - spread), 0.01 * (1 + spread)
    forward = [rng.uniform(low, high, lattice.shape) for _ in range(2)]
    backward = [rng.uniform(low, high, lattice.shape) for _ in range(2)]
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, b))


class HeterogeneousMargin:
    """Margin of formations with random per-edge gains (field-of-values certificate) and
    with random damping, beside plain ``scipy.sparse.linalg.eigs(A, k=6, sigma=0)`` on the
    same A (no certificate), so that the ratio reads off one run.  The target is
    ``time_random_directed / time_scipy_eigs <= 3`` at N = 10^4 and <= 60 s at N = 10^6."""

    params = [[10**4, 10**5, 10**6]]
    param_names = ['N']
    timeout = 1200

    def setup(self, N):
        import scipy.sparse as sp
        self.directed = _random_directed(N)
        self.directed.laplacian
        self.A = sp.csc_array(self.directed.state_matrix())
        self.random = _random_damping(N)
        self.random.laplacian

    def time_random_directed(self, N):
        lc.stability_margin(self.directed, 'sparse')

    def time_scipy_eigs(self, N):
        import scipy.sparse.linalg as spla
        spla.eigs(self.A, k=6, sigma=0, return_eigenvectors=False)

    def time_random_damping(self, N):
        lc.stability_margin(self.random, 'sparse')
