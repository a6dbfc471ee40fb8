"""Benchmarks of the foundation: sparse assembly and dense StateSpace conversion.

Run with ``asv run --python=same --quick`` from ``benchmarks/`` (or ``asv dev``); each class
keeps the dense python-control/numpy baseline in its own parameter grid, so ratios read off
one run.  The timings quoted in the closing notes come from ``python -m benchmarks.report``.
"""

import numpy as np

import lattice_control as lc


class AssembleLaplacian:
    """Sparse grounded Laplacian of a square 2-D mistuned formation (N = n^2)."""

    params = [[100, 316, 1000]]
    param_names = ['n']
    timeout = 120

    def setup(self, n):
        self.shape = (n + 1, n)
        rng = np.random.default_rng(1234)
        # References as explicit node numbers force the general (edge-list) assembly.
        self.lattice = lc.Lattice(self.shape, references=np.arange(n * n, n * (n + 1)))
        self.gains = lc.Gains(self.lattice, [rng.uniform(0.5, 1.5, self.shape)] * 2,
                              rng.uniform(0.5, 1.5, self.shape), 0.5)

    def time_laplacian(self, n):
        lc.lattice_formation(self.shape, k0=0.01, b0=0.5, eps=0.001).laplacian

    def peakmem_laplacian(self, n):
        lc.lattice_formation(self.shape, k0=0.01, b0=0.5, eps=0.001).laplacian

    def time_laplacian_random_gains(self, n):
        # General (non-separable) assembly path: explicit per-node gains.
        lc.Formation(self.lattice, self.gains).laplacian


class ToStateSpace:
    """Dense python-control StateSpace of an n x n formation versus numpy's dense A alone."""

    params = [[10, 25, 50]]
    param_names = ['n']

    def setup(self, n):
        self.formation = lc.lattice_formation((n + 1, n), k0=0.01, b0=0.05)
        self.formation.laplacian   # assembly is benchmarked above

    def time_to_ss(self, n):
        self.formation.to_ss()

    def time_dense_baseline(self, n):
        # Baseline: the bare numpy block matrix that any dense model needs.
        N = self.formation.N
        L = self.formation.laplacian.toarray()
        np.block([[np.zeros((N, N)), np.eye(N)], [-L, -0.05 * np.eye(N)]])

    def peakmem_to_ss(self, n):
        self.formation.to_ss()
