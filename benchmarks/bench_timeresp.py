"""Benchmarks of the time responses against python-control's ``initial_response``.

The horizon is that of the paper's Figs. simulation-symmetric / simulation-mistuned: the
random initial condition (uniform on [-0.01, 0.01]) with ``k0 = 0.01``, ``b0 = 0.05`` decays
over a few thousand seconds (slowest closed-loop root ``~ -lambda_min / b0``, ``1/e`` time
~1300 s at N = 625), so every benchmark simulates ``t in [0, 2000]`` at 2001 times (step 1 s).
Formations are the paper's square 2-D lattices with one reference row: ``(n + 1) x n`` nodes,
N = n^2 vehicles.  Run with ``asv run --python=same --quick -b InitialResponse``.
"""

import numpy as np

import control as ct
import lattice_control as lc

TIMES = np.linspace(0.0, 2000.0, 2001)


def _formation(n, case):
    eps = {'symmetric': 0.0, 'mistuned': 0.001}[case]
    return lc.lattice_formation((n + 1, n), k0=0.01, b0=0.05, eps=eps)


class InitialResponseN625:
    """N = 625 (26 x 25 lattice), every output and state: lattice_control vs python-control."""

    params = [['symmetric', 'mistuned'], ['lattice_control', 'python-control']]
    param_names = ['gains', 'implementation']
    timeout = 300

    def setup(self, case, implementation):
        self.formation = _formation(25, case)
        self.x0 = lc.random_initial_state(self.formation, rng=1234)
        self.sys = self.formation.to_ss()

    def _run(self, implementation):
        if implementation == 'python-control':
            return ct.initial_response(self.sys, TIMES, self.x0)
        return lc.initial_response(self.formation, TIMES, self.x0)

    def time_initial_response(self, case, implementation):
        self._run(implementation)

    def peakmem_initial_response(self, case, implementation):
        self._run(implementation)


class InitialResponseN10k:
    """N = 10^4 (101 x 100 lattice), every output (10^4 x 2001 values)."""

    params = [['modal', 'sparse']]
    param_names = ['method']
    timeout = 300

    def setup(self, method):
        self.formation = _formation(100, 'symmetric')
        self.x0 = lc.random_initial_state(self.formation, rng=1234)

    def time_initial_response(self, method):
        lc.initial_response(self.formation, TIMES, self.x0, method=method)

    def peakmem_initial_response(self, method):
        lc.initial_response(self.formation, TIMES, self.x0, method=method)


class InitialResponseN1e6:
    """N = 10^6 (1001 x 1000 lattice), 100 chosen outputs, modal method.

    ``first100`` are vehicles 0..99 (one lattice row, as the paper plots "the first 10
    vehicles"); ``random100`` are 100 random vehicles, the costly case (the contraction runs
    over ~100 distinct rows of the lattice).  The python-control baseline cannot be built
    here: its dense A alone would take 32 TB.
    """

    params = [['first100', 'random100']]
    param_names = ['outputs']
    timeout = 900

    def setup(self, outputs):
        self.formation = _formation(1000, 'symmetric')
        self.x0 = lc.random_initial_state(self.formation, rng=1234)
        if outputs == 'first100':
            self.vehicles = np.arange(100)
        else:
            self.vehicles = np.random.default_rng(1234).choice(self.formation.N, 100,
                                                               replace=False)

    def time_initial_response(self, outputs):
        lc.initial_response(self.formation, TIMES, self.x0, output_vehicles=self.vehicles)

    def peakmem_initial_response(self, outputs):
        lc.initial_response(self.formation, TIMES, self.x0, output_vehicles=self.vehicles)


class InitialResponseAllOutputsN1e6:
    """N = 10^6 (1001 x 1000 lattice), every output at 10 times: the modal peak memory.

    The result is 10^6 x 10 values (80 MB); the modal method's work arrays are a few chunks
    of the modal state, with no per-vehicle basis rows (10^6 x 1000 values before).
    """

    params = [['modal']]
    param_names = ['method']
    timeout = 900

    def setup(self, method):
        self.formation = _formation(1000, 'symmetric')
        self.x0 = lc.random_initial_state(self.formation, rng=1234)
        self.times = np.linspace(0.0, 2000.0, 10)

    def peakmem_initial_response(self, method):
        lc.initial_response(self.formation, self.times, self.x0, method=method)


class MistunedPlatoon:
    """A strongly mistuned platoon (eps = 0.999 k0, cond(S) ~ 1e41) with 101 times.

    ``'auto'`` takes the sparse Taylor steps here (python-control's dense stepping returns
    values near 1e286 for it); the python-control row is the cost of that wrong answer.
    """

    params = [['lattice_control', 'python-control'], ['initial', 'step']]
    param_names = ['implementation', 'response']
    timeout = 300

    def setup(self, implementation, response):
        self.formation = lc.lattice_formation(26, k0=6.3, b0=0.2, eps=0.999 * 6.3)
        self.x0 = lc.random_initial_state(self.formation, rng=1)
        self.times = np.linspace(0.0, 2000.0, 101)
        self.sys = self.formation.to_ss(disturbance_vehicles=[12])

    def time_response(self, implementation, response):
        if implementation == 'python-control':
            if response == 'initial':
                ct.initial_response(self.sys, self.times, self.x0)
            else:
                ct.step_response(self.sys, self.times)
        elif response == 'initial':
            lc.initial_response(self.formation, self.times, self.x0)
        else:
            lc.step_response(self.formation, self.times, input_indices=12)
