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

The sparse certified margin of models whose modes do not decouple (per-vehicle damping,
mixed velocity feedback; :class:`ModelsSparseMargin`), one run on the project machine
under load: at ``N = 400`` 0.04 s (lag 0.10 s) against numpy ``eigvals`` of ``A`` 12 s (10 s),
ratio 300 (100); at ``N = 1600`` 0.10 s against 100 s (lag: 250 s), ratio 1000 (2400); at
``N = 10^5`` (2 10^5 and 3 10^5 states) about 15 s and 18 s, certified.  The k = 6 rightmost
roots over every mode of a delayed formation (:class:`ModelsDelayRightmost`) 0.9 s at
``N = 10^4`` and ``10^6``; the delay margin of formations that do not decouple
(:class:`ModelsGeneralDelayMargin`) 1.5 s at ``N = 12``, 22 s at ``N = 42``.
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


def _per_vehicle_damping(N, lag=None, seed=1234):
    """Per-vehicle damping and symmetric relative velocity gains: the modes do not decouple,
    and the rightmost eigenvalue is real (overdamped), where the sparse path certifies."""
    m = math.isqrt(N)
    lattice = lc.Lattice((m + 1, m))
    damping = np.random.default_rng(seed).uniform(0.8 * B0, 1.2 * B0, lattice.shape)
    return lc.Formation(lattice, lc.Gains(lattice, K0, K0, damping), velocity='mixed',
                        velocity_gains=lc.symmetric_gains(lattice, 0.05, 0.05), lag=lag)


class ModelsSparseMargin:
    """The certified sparse margin of the follow-up models whose modes do not decouple
    (per-vehicle damping, mixed velocity feedback, with and without lag), beside numpy
    ``eigvals`` of the dense state matrix in the same grid (up to N = 1600)."""

    params = [[400, 1600, 10**4, 10**5], ['mixed', 'lag']]
    param_names = ['N', 'model']
    timeout = 900

    def setup(self, N, model):
        self.formation = _per_vehicle_damping(N, lag=TAU if model == 'lag' else None)
        self.A = self.formation.state_matrix().toarray() if N <= 1600 else None

    def time_sparse(self, N, model):
        lc.stability_margin(self.formation, 'sparse')

    def time_numpy_eigvals(self, N, model):
        if self.A is None:
            raise NotImplementedError("the baseline eig of A: N <= 1600")
        np.linalg.eigvals(self.A)


class ModelsDelayRightmost:
    """The k = 6 rightmost roots over every mode of a delayed formation (the whole-spectrum
    contour), beside the dense N-vehicle collocation (16 vehicles)."""

    params = [[16, 10**4, 10**6], [1, 6]]
    param_names = ['N', 'k']
    timeout = 600

    def setup(self, N, k):
        self.formation = _square(N, velocity='mixed', bv0=0.2, delay=H)

    def time_structured(self, N, k):
        lc.least_stable_eigenvalues(self.formation, k, 'structured')

    def time_dense(self, N, k):
        if N > 16 or k > 1:
            raise NotImplementedError("the dense delay path: 16 vehicles, its rightmost "
                                      "cluster")
        lc.stability_margin(self.formation, 'dense')


class ModelsGeneralDelayMargin:
    """The delay margin of formations whose modes do not decouple (the pencil scan)."""

    params = [[12, 42]]
    param_names = ['N']
    timeout = 600

    def setup(self, N):
        m = math.isqrt(N)
        self.formation = lc.lattice_formation((m + 1, N // m), k0=1.0, b0=0.5,
                                              velocity='mixed', bv0=0.3, eps_v=0.2)

    def time_dense(self, N):
        lc.delay_margin(self.formation, 'dense')
