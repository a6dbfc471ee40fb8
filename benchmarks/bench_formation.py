"""Benchmarks of the foundation: sparse assembly and dense StateSpace conversion.

Run with ``asv run --python=same --quick`` from ``benchmarks/`` (or ``asv dev``); each class
keeps the dense python-control/numpy baseline in its own parameter grid, so ratios read off
one run.  The timings quoted in the closing notes come from ``python -m benchmarks.report``.
"""

import numpy as np

import lattice_control as lc
from lattice_control import _resolve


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


class ResolveStateSpace:
    """Resolving what a user passes, against the cheapest analysis on it.

    ``_resolve.resolve(sys)`` (what every analysis calls first) recognises a package-built
    system by the identity of its read-only matrices; the structured margin of the same
    system is the cheapest analysis.  The acceptance ratio is resolve / margin < 1 %, read
    off one run; resolving the Formation itself and a plain ``ct.ss`` copy are beside it.
    """

    params = [[2048, 8192]]
    param_names = ['states']

    def setup(self, states):
        import control as ct
        n = int(round(np.sqrt(states / 2)))
        self.sys = lc.formation_ss((n + 1, n), k0=0.01, b0=0.5)
        self.formation = lc.formation_model(self.sys).formation
        self.foreign = ct.ss(self.sys)

    def time_resolve(self, states):
        _resolve.resolve(self.sys)

    def time_resolve_formation(self, states):
        _resolve.resolve(self.formation)

    def time_resolve_foreign(self, states):
        _resolve.resolve(self.foreign)

    def time_formation_model(self, states):
        lc.formation_model(self.sys)

    def time_exact_margin(self, states):
        lc.stability_margin(self.sys)

    def time_user_assembly_and_ct_ss(self, states):
        # Baseline for building the system: numpy assembly of A, B, C plus ct.ss with names.
        import control as ct
        f = lc.formation_model(self.sys).formation
        N = f.N
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-f.laplacian.toarray(), -0.5 * np.eye(N)]])
        B = np.vstack([np.zeros((N, N)), np.eye(N)])
        C = np.hstack([np.eye(N), np.zeros((N, N))])
        ct.ss(A, B, C, 0, inputs=[f"w[{i}]" for i in range(N)],
              outputs=[f"e[{i}]" for i in range(N)])

    def time_to_ss(self, states):
        lc.formation_model(self.sys).formation.to_ss()


def _resolve_report(repeats=200):
    """Best-of times of ResolveStateSpace in one run, as ratios to the structured margin."""
    import time
    bench = ResolveStateSpace()
    for states in ResolveStateSpace.params[0]:
        bench.setup(states)
        times = {}
        for name in ('time_resolve', 'time_resolve_formation', 'time_resolve_foreign',
                     'time_formation_model', 'time_exact_margin'):
            call = getattr(bench, name)
            best = float('inf')
            for _ in range(repeats):
                start = time.perf_counter()
                call(states)
                best = min(best, time.perf_counter() - start)
            times[name[5:]] = best
        margin = times['exact_margin']
        print(f"{states} states: " + ', '.join(
            f"{name} {seconds * 1e6:.1f} us ({seconds / margin:.2%})"
            for name, seconds in times.items()))


if __name__ == '__main__':
    # python -m benchmarks.bench_formation: the resolver's cost against the cheapest analysis.
    _resolve_report()
