"""Benchmarks of the H-infinity norm of G_we against python-control.

Run with ``asv run --python=same --quick -b Hinf`` from ``benchmarks/``.  Each class keeps
``ct.norm(sys, 'inf')`` (slycot AB13DD on the dense model) in its own parameter grid where
it can run at all (it needs minutes at N = 400 and a dense 2N x 2N model), so ratios read
off one run.
"""

import control as ct
import numpy as np

import lattice_control as lc


def _random_edge_formation(n, k0=0.01, b0=0.05):
    """(n+1) x n lattice, x1+ references, independent random forward/backward gains."""
    rng = np.random.default_rng(1234)
    shape = (n + 1, n)
    lattice = lc.Lattice(shape)
    forward = [rng.uniform(0.5, 1.5, shape) * k0 for _ in range(2)]
    backward = [rng.uniform(0.5, 1.5, shape) * k0 for _ in range(2)]
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, b0))


class HinfMistunedSquare:
    """2-D square mistuned formation, k0 = 0.01, b0 = 0.05, eps = 0.001, N = 400."""

    params = [['structured', 'sparse', 'ct.norm']]
    param_names = ['method']
    timeout = 900

    def setup(self, method):
        self.formation = lc.lattice_formation((21, 20), k0=0.01, b0=0.05, eps=0.001)
        self.sys = self.formation.to_ss()

    def _run(self, method):
        if method == 'ct.norm':
            return ct.norm(self.sys, 'inf')
        return lc.hinfnorm(self.sys, method=method)

    def time_hinfnorm(self, method):
        self._run(method)

    def peakmem_hinfnorm(self, method):
        self._run(method)


class HinfStructured:
    """Structured case (b) on the mistuned (n+1) x n formation (N = n^2 up to 10^6)."""

    params = [[100, 316, 1000]]
    param_names = ['n']
    timeout = 300

    def setup(self, n):
        self.formation = lc.lattice_formation((n + 1, n), k0=0.01, b0=0.05, eps=0.001)

    def time_hinfnorm(self, n):
        lc.hinfnorm(self.formation, method='structured')

    def peakmem_hinfnorm(self, n):
        lc.hinfnorm(self.formation, method='structured')


class HinfSparseRandomGains:
    """Sparse method, random per-edge gains on the (n+1) x n lattice (N = n^2).

    The python-control baseline runs at N = 400 only: at N = 10^4 its dense model alone
    would need 3.2 GB and AB13DD hours.
    """

    params = [[20, 100, 316], ['sparse', 'ct.norm']]
    param_names = ['n', 'method']
    timeout = 900

    def setup(self, n, method):
        if method == 'ct.norm' and n > 20:
            raise NotImplementedError("dense slycot baseline only at N = 400")
        self.formation = _random_edge_formation(n)
        self.formation.laplacian   # assembly is benchmarked in bench_formation
        if method == 'ct.norm':
            self.sys = self.formation.to_ss()

    def _run(self, n, method):
        if method == 'ct.norm':
            return ct.norm(self.sys, 'inf')
        return lc.hinfnorm(self.formation, method='sparse')

    def time_hinfnorm(self, n, method):
        self._run(n, method)

    def peakmem_hinfnorm(self, n, method):
        self._run(n, method)


def _profile_square(n, k0=0.01, b0=0.05):
    """(n+1) x n lattice, x1+ references, symmetric gains that vary along x1 (seeded)."""
    rng = np.random.default_rng(1234)
    lattice = lc.Lattice((n + 1, n))
    forward = rng.uniform(0.5, 1.5, (n + 1, 1)) * k0
    backward = np.roll(forward, 1, axis=0)
    return lc.Formation(lattice, lc.Gains(lattice, [forward, k0], [backward, k0], b0))


class H2Structured:
    """Structured H2 (exact sums over the Kronecker spectrum) of (n+1) x n formations.

    ``symmetric``: uniform gains (closed-form axis spectra, blocked sum of N terms);
    ``profile``: gains varying along x1 (above 2048 vehicles per axis the resolvent-trace
    recurrence replaces that axis' O(n^2) spectrum).  The dense baselines (python-control's
    Gramian-based ``ct.norm(sys, 2)`` and scipy's Lyapunov solver) run at N = 400 only: at
    N = 10^4 the dense model alone needs 3.2 GB.  N = n^2 from 400 to about 10^9.
    """

    params = [[20, 100, 1000, 10000, 31623],
              ['symmetric', 'profile', 'ct.norm', 'lyapunov']]
    param_names = ['n', 'method']
    timeout = 900

    def setup(self, n, method):
        if method in ('ct.norm', 'lyapunov') and n > 20:
            raise NotImplementedError("dense baselines only at N = 400")
        if method == 'profile' and n > 10000:
            raise NotImplementedError("profile gains up to N = 10^8")
        if method == 'symmetric':
            self.formation = lc.lattice_formation((n + 1, n), k0=0.01, b0=0.05)
        else:
            self.formation = _profile_square(n)
        if method == 'ct.norm':
            self.sys = self.formation.to_ss()

    def _run(self, n, method):
        if method == 'ct.norm':
            return ct.norm(self.sys, 2)
        return lc.h2norm(self.formation,
                         method='lyapunov' if method == 'lyapunov' else 'structured')

    def time_h2norm(self, n, method):
        self._run(n, method)

    def peakmem_h2norm(self, n, method):
        self._run(n, method)


class H2Platoon:
    """Structured H2 of 1-D platoons with profile gains: O(n) resolvent trace above 2048
    vehicles, against LAPACK's spectrum below (and the dense baseline at n = 200)."""

    params = [[200, 2000, 20000, 10**6], ['structured', 'ct.norm']]
    param_names = ['n', 'method']
    timeout = 900

    def setup(self, n, method):
        if method == 'ct.norm' and n > 200:
            raise NotImplementedError("dense baseline only at n = 200")
        rng = np.random.default_rng(1234)
        lattice = lc.Lattice(n + 1)
        forward = rng.uniform(0.5, 1.5, n + 1) * 0.01
        self.formation = lc.Formation(lattice, lc.Gains(lattice, forward,
                                                        np.roll(forward, 1), 0.05))
        if method == 'ct.norm':
            self.sys = self.formation.to_ss()

    def time_h2norm(self, n, method):
        if method == 'ct.norm':
            ct.norm(self.sys, 2)
        else:
            lc.h2norm(self.formation)


def _heterogeneous(n, symmetric):
    """(n+1) x n lattice, x1+ references, gains uniform in [0.008, 0.012] drawn per directed
    edge (``symmetric``: one per undirected edge), b = 0.05, seed 0: not separable."""
    lattice = lc.Lattice((n + 1, n))
    rng = np.random.default_rng(0)
    forward = [rng.uniform(0.008, 0.012, lattice.shape) for _ in range(2)]
    if symmetric:
        backward = [np.roll(forward[d], 1, axis=d) for d in range(2)]
    else:
        backward = [rng.uniform(0.008, 0.012, lattice.shape) for _ in range(2)]
    return lc.Formation(lattice, lc.Gains(lattice, forward, backward, 0.05))


class HinfHeterogeneous:
    """H-infinity of the heterogeneous formations, N = n (n+1) - n = n^2: 625, 10^4, 10^5.

    ``directed``: the sparse frequency search (one BLAS thread for its loop; stability by
    the dense eigenvalues of L up to 1024 vehicles, else the sparse margin); ``symmetric``:
    structured, ``1/lambda_min`` or the resonance of ``lambda_min``.  The baseline
    ``ct.norm(sys, 'inf')`` (slycot AB13DD on the dense model) runs at N = 625 only.
    """

    params = [[25, 100, 316], ['directed', 'symmetric'], ['lattice_control', 'ct.norm']]
    param_names = ['n', 'gains', 'method']
    timeout = 1200

    def setup(self, n, gains, method):
        if method == 'ct.norm' and n > 25:
            raise NotImplementedError("dense slycot baseline only at N = 625")
        self.formation = _heterogeneous(n, gains == 'symmetric')
        self.formation.laplacian   # assembly is benchmarked in bench_formation
        if method == 'ct.norm':
            self.sys = self.formation.to_ss()

    def _run(self, n, gains, method):
        if method == 'ct.norm':
            return ct.norm(self.sys, 'inf')
        return lc.hinfnorm(self.formation)

    def time_hinfnorm(self, n, gains, method):
        self._run(n, gains, method)


class H2Heterogeneous:
    """H2 of the symmetric heterogeneous formation: ``trace(L^-1) / (2 b)`` by selected
    inversion, N = n^2 from 625 to 10^6.

    Baselines in the same grid: ``ct.norm(sys, 2)`` (dense Gramian) at N = 625, and the
    trace from exact sparse solves (one ``splu`` of L, then ``L^-1 e_i`` in blocks of 256
    columns) up to N = 10^4.
    """

    params = [[25, 100, 316, 1000], ['lattice_control', 'sparse solves', 'ct.norm']]
    param_names = ['n', 'method']
    timeout = 1200

    def setup(self, n, method):
        if method == 'ct.norm' and n > 25:
            raise NotImplementedError("dense baseline only at N = 625")
        if method == 'sparse solves' and n > 100:
            raise NotImplementedError("N sparse solves only up to N = 10^4")
        self.formation = _heterogeneous(n, True)
        self.formation.laplacian
        if method == 'ct.norm':
            self.sys = self.formation.to_ss()

    def _run(self, n, method):
        if method == 'ct.norm':
            return ct.norm(self.sys, 2)
        if method == 'sparse solves':
            return np.sqrt(_sparse_solve_trace(self.formation.laplacian) / (2 * 0.05))
        return lc.h2norm(self.formation)

    def time_h2norm(self, n, method):
        self._run(n, method)

    def peakmem_h2norm(self, n, method):
        self._run(n, method)


def _sparse_solve_trace(L, block=256):
    """trace(L^-1) from one sparse LU and N unit-vector solves, as a user writes it."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla
    N = L.shape[0]
    lu = spla.splu(sp.csc_matrix(L))
    total = 0.0
    for start in range(0, N, block):
        stop = min(start + block, N)
        rhs = np.zeros((N, stop - start))
        rhs[np.arange(start, stop), np.arange(stop - start)] = 1.0
        total += float(np.trace(lu.solve(rhs)[start:stop]))
    return total
