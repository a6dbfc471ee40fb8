"""Benchmarks of the PDE model: Galerkin eigenvalues against dense state-space eig.

Each parameter ``n`` pairs a Galerkin problem with ``B = n x n`` basis functions with the
``(n + 1) x n`` formation (``N = n^2`` vehicles, Fig. mistuned-lseig-compare's gains), so
the Galerkin and the dense baseline (``numpy.linalg.eigvals`` of the ``2N x 2N`` state
matrix) solve for the same number of unknowns and their ratio reads off one run.

Run with ``asv run --python=same --quick -b GalerkinEigenvalues`` from ``benchmarks/``.
"""

import numpy as np

import lattice_control as lc

K0, B0, EPS = 0.01, 0.5, 0.001


class GalerkinEigenvalues:
    """PDE eigenvalues (three Galerkin paths) versus dense eig of the state matrix."""

    params = [[8, 16, 24, 32]]
    param_names = ['n']
    timeout = 300

    def setup(self, n):
        shape = (n + 1, n)
        # Theorem 2's gains: separable, uniform damping -> Kronecker-sum Galerkin.
        self.separable = lc.lattice_formation(shape, k0=K0, b0=B0, eps=EPS)
        # x1-gains varying with x2: the full B x B tensor Galerkin.
        self.general = lc.PDEModel(
            shape, [lambda x1, x2: K0 + EPS * (1 + x2) / 2, K0],
            [lambda x1, x2: K0 - EPS * (1 + x2) / 2, K0], B0)
        # Non-uniform damping as well: the 2B x 2B companion problem.
        self.damped = lc.PDEModel(
            shape, [lambda x1, x2: K0 + EPS * (1 + x2) / 2, K0],
            [lambda x1, x2: K0 - EPS * (1 + x2) / 2, K0],
            lambda x1, x2: B0 * (1 + 0.2 * x1 * x2))
        # Symmetric gains: the closed form (eq. lamda-symmetric) over the same index set.
        self.symmetric = lc.lattice_formation(shape, k0=K0, b0=B0)
        self.A = self.separable.state_matrix().toarray()

    def time_galerkin_separable(self, n):
        lc.pde_eigenvalues(self.separable, nbasis=n, method='galerkin')

    def time_galerkin_general(self, n):
        lc.pde_eigenvalues(self.general, nbasis=n)

    def time_galerkin_nonuniform_damping(self, n):
        lc.pde_eigenvalues(self.damped, nbasis=n)

    def time_closed_form_symmetric(self, n):
        lc.pde_eigenvalues(self.symmetric, nbasis=n)

    def time_dense_state_space_baseline(self, n):
        np.linalg.eigvals(self.A)

    def peakmem_galerkin_general(self, n):
        lc.pde_eigenvalues(self.general, nbasis=n)
