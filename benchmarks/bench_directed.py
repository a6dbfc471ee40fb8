"""Benchmarks of directed (predecessor-following) formations: margin and H-infinity norm.

Run with ``asv run --python=same --quick -b Directed`` from ``benchmarks/``.  The formations
are predecessor-following lattices (:func:`lattice_control.predecessor_gains`, references
``'x1+'``): square 2-D ones, ``(m + 1) x m`` nodes (``N = m^2``), for the margin, whose axis
operator along ``x1`` is one Jordan block (its spectrum is its diagonal, exactly), and 1-D
platoons for the norm, below the resonance threshold ``k0 <= b0^2 / 2`` where the norm grows
linearly (:func:`lattice_control.predecessor_hinfnorm`) and stays finite at any N; above it
the norm grows geometrically and exceeds the floating-point range near ``N = 2.9e4`` at
``k0 = 1``, ``b0 = 1.3``.  Each class carries the dense baseline (numpy ``eigvals`` of ``A``,
python-control's ``linfnorm``) in the same parameter grid where it fits, so the ratios read
off one run.  Measured on the project machine (2 shared cores): the structured margin takes
2 ms at ``N = 10^9`` (target 1 s); dense ``eigvals`` of ``A`` takes 7.8 s at ``N = 400`` and
scatters the eigenvalue.  The structured norm takes 0.13 s at ``N = 40`` (``linfnorm``:
3.2 s), 0.2 s at ``10^4``, 2.5 s at ``10^5`` (sparse: 58 s, not re-measured) and 20-24 s at
``10^6`` (target 60 s; 45-59 s for the previous scan, alternating with it in one run): the
peak at ``w = 0`` is decided by the curvature there, the scan skips the points whose bracket
the comparison-matrix bound of the bidiagonal block puts below the best sample (29 of 51
sampled at ``10^6``), and each scan point's Lanczos steps stop at a certified residual
(about 5 of 8).  Every size agrees with the closed form to ``4.4e-14`` or better.
"""

import math

import control as ct
import numpy as np

import lattice_control as lc

K0, B0 = 0.01, 0.5               # margin: lambda = k0 < b0^2/4, an overdamped platoon
K0_NORM, B0_NORM = 0.5, 1.0      # norm: k0 = b0^2/2, the threshold (linear growth)


def _square(N):
    m = math.isqrt(N)
    lattice = lc.Lattice((m + 1, m))
    return lc.Formation(lattice, lc.predecessor_gains(lattice, K0, B0))


def _platoon(N, k0=K0_NORM, b0=B0_NORM):
    lattice = lc.Lattice(N + 1)
    return lc.Formation(lattice, lc.predecessor_gains(lattice, k0, b0))


class DirectedMargin:
    """Exact margin of predecessor-following square lattices, with the dense baseline."""

    params = [[100, 400, 10**4, 10**6, 10**9]]
    param_names = ['N']
    timeout = 600

    def setup(self, N):
        self.formation = _square(N)
        self.A = self.formation.state_matrix().toarray() if N <= 400 else None

    def time_structured(self, N):
        lc.stability_margin(self.formation, 'structured')

    def time_sparse(self, N):
        if N > 10**6:
            raise NotImplementedError("the sparse path assembles L: N <= 10^6")
        lc.stability_margin(self.formation, 'sparse')

    def time_numpy_eigvals(self, N):
        # The baseline scatters the N-fold eigenvalue by about eps^(1/sqrt(N)).
        if self.A is None:
            raise NotImplementedError("dense eig only up to 800 states")
        np.linalg.eigvals(self.A)

    def peakmem_structured(self, N):
        lc.stability_margin(self.formation, 'structured')


class DirectedHinf:
    """H-infinity norm of predecessor-following platoons (structured case (b), sparse), with
    python-control's ``linfnorm`` on the dense model as the baseline where it fits."""

    params = [[40, 1000, 10**4, 10**5, 10**6]]
    param_names = ['N']
    timeout = 900

    def setup(self, N):
        self.formation = _platoon(N)
        self.sys = self.formation.to_ss() if N <= 40 else None

    def time_structured(self, N):
        lc.hinfnorm(self.formation, 'structured')

    def time_sparse(self, N):
        if N > 10**5:
            raise NotImplementedError("the sparse scan factors L - w^2 I + j w B per point")
        lc.hinfnorm(self.formation, 'sparse')

    def time_slycot_baseline(self, N):
        if self.sys is None:
            raise NotImplementedError("AB13DD on the dense model only up to 80 states")
        ct.linfnorm(self.sys)

    def track_relative_error(self, N):
        # Against the closed form 1 / (2 k0 sin(pi / (2 (2N + 1)))), exact at the threshold.
        exact = 1.0 / (2 * K0_NORM * math.sin(math.pi / (2 * (2 * N + 1))))
        return abs(lc.hinfnorm(self.formation, 'structured').gain - exact) / exact
