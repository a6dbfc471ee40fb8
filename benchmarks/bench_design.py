"""Benchmarks of gain design: time to design, against one dense evaluation.

Each parameter ``N`` is a square ``(n + 1) x n`` lattice with Assumption 2 references
(``N = n^2`` vehicles: 100, 400, 2500) at the paper's margin gains ``k0 = 0.01``,
``b0 = 0.5`` and ``eps = 0.5 k0``, started from symmetric gains (so the optimizer has to
travel to Theorem 2's design, the exact optimum; see the module docstring of
lattice_control.design).  The baselines in the same grid are one dense eigen-decomposition of
the same formation: ``scipy.linalg.eig`` of ``L`` with left and right vectors (what one
iteration of the dense solver costs) and ``numpy.linalg.eigvals`` of the ``2N x 2N`` state
matrix (N = 100 and 400 only: at N = 2500 it takes minutes).

Run with ``asv run --python=same --quick -b Design`` from ``benchmarks/``.
"""

import numpy as np
import scipy.linalg as la
from scipy.optimize import minimize

import control as ct
import lattice_control as lc
from lattice_control.design import design_gains

K0, B0, EPS = 0.01, 0.5, 0.005
SIDES = {100: 10, 400: 20, 2500: 50}


class DesignMargin:
    """Margin designs: per-edge (dense / sparse), profile (structured), dense baselines."""

    params = [[100, 400, 2500]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        n = SIDES[N]
        self.lattice = lc.Lattice((n + 1, n))
        self.formation = lc.lattice_formation((n + 1, n), k0=K0, b0=B0, eps=EPS)

    def time_design_profile(self, N):
        design_gains(self.lattice, K0, B0, EPS, parametrization='profile', start='symmetric')

    def time_design_edge(self, N):
        # N = 2500: 9900 variables -> L-BFGS-B with the sparse solver, iterations capped.
        design_gains(self.lattice, K0, B0, EPS, start='symmetric',
                     maxiter=60 if N > 400 else 200)

    def time_dense_eig_L_baseline(self, N):
        la.eig(self.formation.laplacian.toarray(), left=True, right=True)



class DesignDenseStateBaseline:
    """``numpy.linalg.eigvals`` of the ``2N x 2N`` state matrix of the same formations.

    The grid stops at N = 400: at N = 2500 the 5000 x 5000 eig takes minutes.
    """

    params = [[100, 400]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        n = SIDES[N]
        self.A = lc.lattice_formation((n + 1, n), k0=K0, b0=B0, eps=EPS).state_matrix().toarray()

    def time_dense_eigvals_A_baseline(self, N):
        np.linalg.eigvals(self.A)


class DesignHinf:
    """H-infinity designs (lightly damped, b0 = 0.05) as N grows, beside the plain alternative.

    ``N = 25 .. 2500`` vehicles on ``(n + 1) x n`` lattices (Assumption 2), ``eps = 0.5 k0``,
    from the paper's design.  ``time_design_hinf_profile`` is the profile design (every
    evaluation is hinfnorm's structured case: no N-sized problem); ``time_design_hinf_edge``
    the per-edge design (hinfnorm's sparse search per evaluation; N = 25 here).  Baselines
    in the same grid: one python-control ``ct.norm(sys, 'inf')`` (SLICOT, dense, N <= 100), and
    at N = 25 the plain alternative to the design: scipy's L-BFGS-B over the same profile
    variables with finite-difference gradients of ``ct.norm(sys, 'inf')``.
    """

    params = [[25, 100, 625, 2500]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        n = {25: 5, 100: 10, 625: 25, 2500: 50}[N]
        self.shape = (n + 1, n)
        self.lattice = lc.Lattice(self.shape)
        self.formation = lc.lattice_formation(self.shape, k0=K0, b0=0.05, eps=EPS)
        self.sys = self.formation.to_ss() if N <= 100 else None

    def time_design_hinf_profile(self, N):
        design_gains(self.lattice, K0, 0.05, EPS, objective='hinf', parametrization='profile')

    def time_design_hinf_edge(self, N):
        if N > 25:
            # hinfnorm's sparse search per evaluation: 4 minutes at N = 64 (measured).
            raise NotImplementedError("per-edge H-infinity designs above N = 25: minutes")
        design_gains(self.lattice, K0, 0.05, EPS, objective='hinf')

    def time_slycot_linfnorm_baseline(self, N):
        if self.sys is None:
            raise NotImplementedError("dense python-control norms stop at N = 100 here")
        ct.linfnorm(self.sys)

    def time_scipy_fd_ct_norm_baseline(self, N):
        if N != 25:
            raise NotImplementedError("the finite-difference baseline runs at N = 25 only")
        n1, n2 = self.shape
        z0 = np.zeros(2 * (n1 + n2))
        paper = lc.mistuned_gains(self.lattice, K0, 0.05, EPS)
        z0[:n1] = (np.ravel(paper.forward[0]) - K0) / EPS
        z0[n1:2 * n1] = (np.ravel(paper.backward[0]) - K0) / EPS

        def norm(z):
            k = K0 + EPS * np.clip(z, -1, 1)
            gains = lc.Gains(self.lattice, [k[:n1, None], k[None, 2 * n1:2 * n1 + n2]],
                             [k[n1:2 * n1, None], k[None, 2 * n1 + n2:]], 0.05)
            return ct.norm(lc.Formation(self.lattice, gains).to_ss(), 'inf')

        minimize(norm, z0, method='L-BFGS-B', bounds=[(-1, 1)] * z0.size,
                 options={'maxiter': 200})
