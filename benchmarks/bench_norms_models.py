"""Benchmarks of the H-infinity and H2 norms of the follow-up models (relative velocity
feedback, actuator lag, delays) against python-control.

Run with ``asv run --python=same --quick -b NormsModels`` from ``benchmarks/``.  The
``ct.norm`` rows (slycot AB13DD / Lyapunov on the dense ``StateSpace``) sit in the same
parameter grids where a dense model exists, so ratios read off one run.
"""

import control as ct

import lattice_control as lc

MODEL = dict(k0=1.0, b0=0.5, velocity='mixed', bv0=0.3, lag=0.2)


class NormsModelsStructured:
    """Structured mixed velocity feedback with lag on an (n+1) x n lattice: N = 10^6 (all
    modes enumerated), and 10^9 on a cube (sampled spectrum)."""

    params = [['hinf 1e6', 'hinf 1e9', 'hinf 1e6 delay', 'h2 1e6']]
    param_names = ['case']
    timeout = 300

    def setup(self, case):
        delay = {'delay': 0.1} if 'delay' in case else {}
        model = dict(MODEL, **delay)
        if 'delay' in case:
            model.pop('lag')
        shape = (1000, 1000, 1000) if '1e9' in case else (1001, 1000)
        self.formation = lc.lattice_formation(shape, **model)

    def time_norm(self, case):
        if case.startswith('h2'):
            lc.h2norm(self.formation)
        else:
            lc.hinfnorm(self.formation)


class NormsModelsGeneral:
    """Velocity gains mistuned apart from the position gains (no modal decoupling): the
    frequency search on M(jw), and slycot on the dense StateSpace (delay-free).  N = 870
    (30 x 30) is the largest general delay-free size within a minute (33 s on a loaded
    2-core machine, against 217 s at N = 1980, dominated by the dense eigenvalues that
    establish stability)."""

    params = [[(8, 8), (20, 20), (30, 30)], ['sparse', 'slycot', 'sparse delay']]
    param_names = ['shape', 'method']
    timeout = 600

    def setup(self, shape, method):
        delay = {'delay': 0.1} if 'delay' in method else {}
        self.formation = lc.lattice_formation(shape, k0=1.0, b0=0.5, velocity='mixed',
                                              bv0=0.3, eps_v=0.1, **delay)
        if 'delay' in method and self.formation.N > 400:
            raise NotImplementedError("NormsModelsGeneralDelay times the delayed general "
                                      "search beyond 64 vehicles")
        if method == 'slycot':
            if self.formation.N > 400:
                raise NotImplementedError("the dense AB13DD baseline is run up to 400 vehicles")
            self.sys = lc.formation_to_ss(self.formation)

    def time_hinfnorm(self, shape, method):
        if method == 'slycot':
            ct.linfnorm(self.sys, 1e-10)
        else:
            lc.hinfnorm(self.formation, method='sparse')


class NormsModelsGeneralDelay:
    """A delay formation whose modes do not decouple (velocity gains mistuned apart from the
    position gains), beyond the 64 vehicles of the dense ``det M(jw)`` verdict: stability
    from the sparse delay margin, the search on the sparse ``M(jw)`` with the exact
    ``e^{-jwh}``; beside it slycot AB13DD on the dense order-4 Pade ``StateSpace`` (run up
    to 100 vehicles, 600 states).  Measured on a loaded 2-core machine: N = 90 (10 x 10)
    3.0 s against slycot's 2.9 s on 540 Pade states; N = 380 (20 x 20) 35 s; N = 552
    (24 x 24) 52 s, the largest size within a minute (the sparse delay margin's contour
    dominates)."""

    params = [[(8, 8), (10, 10), (24, 24)], ['sparse', 'slycot pade4']]
    param_names = ['shape', 'method']
    timeout = 600

    def setup(self, shape, method):
        self.formation = lc.lattice_formation(shape, k0=1.0, b0=0.5, velocity='mixed',
                                              bv0=0.3, eps_v=0.1, delay=0.1)
        if method == 'slycot pade4':
            if self.formation.N > 100:
                raise NotImplementedError("the dense Pade baseline is run up to 100 vehicles")
            self.sys = lc.formation_to_ss(self.formation, pade_order=4)

    def time_hinfnorm(self, shape, method):
        if method == 'sparse':
            lc.hinfnorm(self.formation, method='sparse')
        else:
            ct.linfnorm(self.sys, 1e-10)
