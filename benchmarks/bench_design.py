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
    """H-infinity designs (lightly damped, b0 = 0.05) against one slycot H-inf evaluation."""

    params = [[25, 100]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        n = {25: 5, 100: 10}[N]
        self.lattice = lc.Lattice((n + 1, n))
        self.formation = lc.lattice_formation((n + 1, n), k0=K0, b0=0.05, eps=EPS)
        self.sys = self.formation.to_ss()

    def time_design_hinf_profile(self, N):
        design_gains(self.lattice, K0, 0.05, EPS, objective='hinf', parametrization='profile')

    def time_design_hinf_edge(self, N):
        design_gains(self.lattice, K0, 0.05, EPS, objective='hinf')

    def time_slycot_linfnorm_baseline(self, N):
        ct.linfnorm(self.sys)
