"""Benchmarks of the follow-up models: margins (relative velocity with lag, delay) and the
delay margin, structured up to N = 10^9, beside a dense baseline in the same grid.

Run with ``asv run --python=same --quick -b Models`` from ``benchmarks/``.  Square 2-D
lattices ``(m + 1) x m`` (``N = m^2``), symmetric gains ``k0 = 0.01``, ``b0 = 0.5``.  The
dense baselines: numpy ``eigvals`` of the state matrix ``A`` (relative velocity feedback and
lag, ``3 N`` states) and the dense delay-margin path (``eigvals`` of ``L_p`` and the per-mode
closed form), up to ``N = 400``; the delayed margin's dense path collocates the N-vehicle
delay equation, up to 16 vehicles.  Measured on the project machine (2 shared cores, under
load), structured: the lagged margin 0.02 s at ``N = 10^6`` and 0.14 s at ``10^9``; the
delayed margin 0.55 s at ``10^6`` and 0.67 s at ``10^9``; the delay margin 0.02 s at ``10^6``
and 0.17 s at ``10^9`` (target 1 s).  Dense in the same run: ``eigvals`` of ``A`` at
``N = 400`` (1200 states) 15 s, the dense delayed margin at ``N = 16`` 5.5 s (structured
0.03 s), the dense delay margin at ``N = 400`` 5.6 s (structured 0.002 s).
"""

import math

import numpy as np

import lattice_control as lc

K0, B0, TAU, H = 0.01, 0.5, 0.1, 0.2


def _square(N, **options):
    m = math.isqrt(N)
    return lc.lattice_formation((m + 1, m), k0=K0, b0=B0, **options)


class ModelsMargin:
    """Margins of relative velocity feedback with lag, and with a delay."""

    params = [[16, 400, 10**4, 10**6, 10**9], ['lag', 'delay']]
    param_names = ['N', 'model']
    timeout = 600

    def setup(self, N, model):
        options = ({'velocity': 'relative', 'lag': TAU} if model == 'lag'
                   else {'velocity': 'mixed', 'bv0': 0.2, 'delay': H})
        self.formation = _square(N, **options)
        dense_max = 400 if model == 'lag' else 16
        self.A = (self.formation.state_matrix().toarray()
                  if model == 'lag' and N <= dense_max else None)
        self.dense = N <= dense_max

    def time_structured(self, N, model):
        lc.stability_margin(self.formation, 'structured')

    def time_dense(self, N, model):
        if not self.dense:
            raise NotImplementedError("dense only up to 400 vehicles (16 with a delay)")
        lc.stability_margin(self.formation, 'dense')

    def time_numpy_eigvals(self, N, model):
        if self.A is None:
            raise NotImplementedError("the baseline eig of A: no delay, N <= 400")
        np.linalg.eigvals(self.A)


class ModelsDelayMargin:
    """Delay margin, absolute and relative velocity feedback, with the dense baseline."""

    params = [[100, 400, 10**4, 10**6, 10**9], ['absolute', 'relative']]
    param_names = ['N', 'velocity']
    timeout = 600

    def setup(self, N, velocity):
        self.formation = _square(N, velocity=velocity)

    def time_structured(self, N, velocity):
        lc.delay_margin(self.formation, 'structured')

    def time_dense(self, N, velocity):
        if N > 400:
            raise NotImplementedError("dense eigenvalues of L_p only up to N = 400")
        lc.delay_margin(self.formation, 'dense')
