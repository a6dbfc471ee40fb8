"""Benchmarks of the time responses of the follow-up models against python-control.

Relative velocity feedback with an actuator lag, and a delay on the relative measurements
(Pade order 6), on square 2-D lattices with one reference row (``(n + 1) x n`` nodes, N =
n^2 vehicles), ``k0 = 1``, ``b0 = 0.5`` (lag, ``tau = 0.1``) or ``b0 = 2`` (delay, ``h = 0.1``:
stable, unlike ``b0 = 0.5``), from the random initial
condition over ``t in [0, 50]`` at 501 times.  The ``python-control`` row is
``ct.initial_response`` on ``formation_to_ss`` of the same formation (the dense baseline),
so a ratio can be read off one run.  ``'structured'`` is the modal solution (the lag: each
mode's exact 3 x 3 exponential; ``'auto'`` takes it too) and, for the delay, the exact delay
equation by the method of steps (``'auto'`` and python-control simulate the Pade state
space); ``'sparse'`` is the general solver (Taylor steps of the sparse ``A``).
``LargeModelResponse`` continues the structured rows to 10^5 vehicles (two outputs) beside
the sparse general solver at the first size.  ``pade_error`` is the cost of reporting the Pade error
of a delay response.  Run with ``asv run --python=same --quick -b ModelResponse``.
"""

import numpy as np

import control as ct
import lattice_control as lc

TIMES = np.linspace(0.0, 50.0, 501)


def _formation(n, model):
    keywords = {'lag': {'b0': 0.5, 'velocity': 'relative', 'lag': 0.1},
                'delay': {'b0': 2.0, 'delay': 0.1}}[model]
    return lc.lattice_formation((n + 1, n), k0=1.0, **keywords)


class ModelResponse:
    """Initial responses, every output: lattice_control ('structured', 'auto', 'sparse') vs
    python-control."""

    params = [['lag', 'delay'], [8, 16], ['structured', 'auto', 'sparse', 'python-control']]
    param_names = ['model', 'n', 'implementation']
    timeout = 300

    def setup(self, model, n, implementation):
        self.formation = _formation(n, model)
        self.x0 = lc.random_initial_state(self.formation, rng=1234)
        order = 6 if self.formation.delay is not None else None
        self.sys = lc.formation_to_ss(self.formation, pade_order=order)
        self.full = np.zeros(self.sys.nstates)
        self.full[:self.x0.size] = self.x0

    def _run(self, implementation):
        if implementation == 'python-control':
            return ct.initial_response(self.sys, TIMES, self.full)
        return lc.initial_response(self.formation, TIMES, self.x0, method=implementation)

    def time_initial_response(self, model, n, implementation):
        self._run(implementation)

    def peakmem_initial_response(self, model, n, implementation):
        self._run(implementation)


class LargeModelResponse:
    """Two outputs of large formations: 'structured' against the general 'sparse' solver."""

    params = [['lag', 'delay'], [100, 316], ['structured', 'sparse']]
    param_names = ['model', 'n', 'implementation']
    timeout = 600

    def setup(self, model, n, implementation):
        if implementation == 'sparse' and n > 100:
            raise NotImplementedError("the general solver's row stops at the first size")
        self.formation = _formation(n, model)
        self.x0 = lc.random_initial_state(self.formation, rng=1234)
        self.outputs = [0, self.formation.N - 1]

    def time_initial_response(self, model, n, implementation):
        lc.initial_response(self.formation, TIMES, self.x0, method=implementation,
                            output_vehicles=self.outputs)


class PadeError:
    """The reported Pade error alone: per mode (symmetric) and dense (mistuned, N <= 48)."""

    params = [['modes', 'dense']]
    param_names = ['how']

    def setup(self, how):
        eps = 0.0 if how == 'modes' else 0.2
        self.formation = lc.lattice_formation((7, 6), k0=1.0, b0=2.0, eps=eps, delay=0.1)

    def time_pade_error(self, how):
        lc.pade_error(self.formation, 6)
