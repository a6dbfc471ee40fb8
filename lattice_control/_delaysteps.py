"""Exact time responses of decoupled delay formations: the method of steps, mode by mode.

Where the modes of a delay formation decouple (:func:`lattice_control._dynamics.modal_model`
with ``h > 0``), each eigenvalue ``lambda`` of ``L_p`` gives a linear delay equation for the
mode's states ``x = (p, v)`` (``(p, v, a)`` with an actuator lag):

    x'(t) = A0 x(t) + g e_r y(t - h) + e_v f(t),    y = lambda p + d v,

where ``y`` is the mode's delayed measurement (``d = beta lambda + c``, plus ``b`` when the
delay acts on the whole feedback), entering the control row ``r`` (``v'`` with ``g = -1``, or
``a'`` with ``g = -1/tau``), ``A0`` is the undelayed part (the absolute damping ``b`` when the
delay is on the relative measurements, and the lag) and ``f`` the modal disturbance.  ``A0``,
``g`` and ``e_r`` are the same for every mode: only ``y`` depends on ``lambda``.

History
-------
The delayed measurement is zero before ``t = 0`` (``y(s) = 0`` for ``s < 0``) and the state
starts at ``x(0) = x0``: the controllers have received nothing before the start.  This is what
the Pade ``StateSpace`` means by its Pade states starting at zero (an empty delay line), so
the two responses approximate the same solution; forced and step responses start from rest.

Integrator
----------
On a grid of step ``dt`` with ``h = m dt`` and the output step ``= p dt`` (``m, p`` integers:
the output times and the delay must be commensurate), every breakpoint of the solution lies on
the grid: the multiples of ``h`` (the zero history makes ``y`` jump at 0, and the ``j``-th
derivative then jumps at ``j h``) and the output times (where python-control's first-order
hold of ``f`` bends).  Inside each grid interval the solution is analytic, and the method
keeps the delayed measurement there as its values at the ``q + 1`` Chebyshev-Lobatto points of
the interval (``q =`` :data:`_DEGREE`): Chebyshev collocation per step.  The step from
``t_k`` to ``t_k + dt`` is exact for the undelayed part and for the hold of ``f``,

    x(t_k + s_l) = E_l x_k + D_l Y_{k-m} + F0_l f_k + F1_l (f_{k+1} - f_k),

at each point ``s_l`` (``E_l = exp(A0 s_l)``, and ``D_l``, ``F0_l``, ``F1_l`` the integrals of
``exp(A0 (s_l - s))`` against the Lagrange basis of the delayed interval's points ``Y_{k-m}``
(the method of steps: computed ``m`` steps before) and against ``1`` and ``s / dt``, by
40-point Gauss-Legendre quadrature, exact for these polynomial-times-exponential integrands
to rounding), then ``y = lambda p + d v`` at the points.  Every matrix is mode independent;
one step is one matrix product over all modes.  The only approximation is the polynomial
interpolation of the analytic ``y`` on each interval: error about ``(omega dt / 4)^(q+1) /
(q+1)!`` relative, with ``omega`` a bound on the rate of the modes (``||A0||_inf + |g|
(|lambda| + |d|)``) and ``omega dt <=`` :data:`_STEP_SCALE`; the test suite measures the
convergence against the step and the agreement with an independent integrator.
"""

import fractions
import math

import numpy as np
import scipy.linalg as sla

from ._axisproducts import _Gather, _Scatter, _ttm
from ._threads import blas_threads_for, small_dense_loop
from .exceptions import MethodNotApplicableError

__all__ = []

#: Degree q of the polynomial that represents the delayed measurement on each grid interval
#: (q + 1 Chebyshev-Lobatto points).
_DEGREE = 12
#: Largest ``omega dt`` (``omega`` bounds the rate of the fastest mode): the interpolation
#: error ``(omega dt / 4)^13 / 13!`` is 2e-14 (measured: 4e-14 at 16).
_STEP_SCALE = 2.0
#: Largest denominator of ``h / (output step)`` accepted as a ratio of integers.
_MAX_DENOMINATOR = 1000
# Gauss-Legendre points of the integrals of the one-step maps.
_QUADRATURE_POINTS = 40


def _lobatto(q):
    """The q + 1 Chebyshev-Lobatto points of [0, 1], increasing."""
    return (1.0 - np.cos(np.pi * np.arange(q + 1) / q)) / 2.0


def _lagrange(nodes, u):
    """``l_k(u_j)``: the Lagrange basis of `nodes` at the points `u`, shape (len(nodes), len(u))."""
    out = np.ones((nodes.size, u.size))
    for k, node in enumerate(nodes):
        for j, other in enumerate(nodes):
            if j != k:
                out[k] *= (u - other) / (node - other)
    return out


class _DelayPlan:
    """The grid of one response (``m`` steps per delay, ``p`` per output step) and the one-step
    matrix, which is the same for every mode (module docstring)."""

    @small_dense_loop         # a few hundred exponentials of 2 x 2 or 3 x 3 matrices
    def __init__(self, A0, row, g, delay, step, omega):
        ratio = delay / step
        fraction = fractions.Fraction(ratio).limit_denominator(_MAX_DENOMINATOR)
        if fraction == 0 or abs(float(fraction) - ratio) > 1e-9 * ratio:
            raise MethodNotApplicableError(
                f"method='structured' solves a delay by steps on a grid that contains the "
                f"output times and the delay: h / (time step) must be a ratio of integers "
                f"with a denominator up to {_MAX_DENOMINATOR}, got h={delay:.12g} and a time "
                f"step of {step:.12g} (ratio {ratio:.12g}); choose timepts with a step "
                "h / m (m an integer), or use the Pade state space (method='auto')")
        m0, p0 = fraction.numerator, fraction.denominator
        scale = max(math.ceil(delay * omega / (_STEP_SCALE * m0)) if omega > 0 else 1, 1)
        self.m, self.p = m0 * scale, p0 * scale
        self.dt = dt = step / self.p
        n, q = A0.shape[0], _DEGREE
        nodes = _lobatto(q)
        x, w = np.polynomial.legendre.leggauss(_QUADRATURE_POINTS)
        delayed = np.zeros(n)
        delayed[row] = g
        forced = np.zeros(n)
        forced[1] = 1.0                      # the disturbance enters v'
        # One step: [x_k; Y (q + 1); f_k; f_{k+1} - f_k] -> the end state (n rows), then p
        # and v at the interior points 1 .. q-1 (2 rows each).
        columns = n + q + 3
        self.matrix = np.zeros((n + 2 * (q - 1), columns))
        for l in range(1, q + 1):
            sigma = dt * nodes[l]
            s = sigma * (x + 1.0) / 2.0          # quadrature points in [0, sigma]
            weights = w * sigma / 2.0
            kernels = sla.expm(A0[None] * (sigma - s)[:, None, None])     # (points, n, n)
            basis = _lagrange(nodes, s / dt)                              # (q + 1, points)
            block = np.zeros((n, columns))
            block[:, :n] = sla.expm(A0 * sigma)
            pulled = kernels @ delayed                                      # (points, n)
            block[:, n:n + q + 1] = np.einsum('p,pi,kp->ik', weights, pulled, basis)
            pushed = kernels @ forced
            block[:, n + q + 1] = np.einsum('p,pi->i', weights, pushed)
            block[:, n + q + 2] = np.einsum('p,pi->i', weights * s / dt, pushed)
            if l == q:
                self.matrix[:n] = block
            else:
                self.matrix[n + 2 * (l - 1):n + 2 * l] = block[:2]

    def steps(self, count):
        """Internal steps for `count` output times."""
        return max(count - 1, 0) * self.p


class _DelayModalSolver:
    """Exact responses of a delay formation whose modes decouple (module docstring).

    `modal_solver` is a :class:`lattice_control._propagate._ModalSolver` of the formation:
    its per-axis bases, eigenvalues and gathers give the modal coordinates and outputs.
    """

    name = 'structured'

    def __init__(self, modal_solver, modal):
        self.base = modal_solver
        self.N = modal_solver.N
        lam = modal_solver.eigenvalues
        relative = modal.delay_on == 'relative'
        b, tau = modal.b, modal.tau
        self.delay = modal.delay
        self.order = 3 if tau > 0 else 2
        undelayed = b if relative else 0.0
        delayed_v = modal.beta * lam + modal.c + (0.0 if relative else b)
        self.coefficients = (lam, delayed_v)        # y = lam p + d v
        if tau > 0:
            self.A0 = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                                [0.0, -undelayed / tau, -1.0 / tau]])
            self.row, self.g = 2, -1.0 / tau
        else:
            self.A0 = np.array([[0.0, 1.0], [0.0, -undelayed]])
            self.row, self.g = 1, -1.0
        rate = np.abs(lam) + np.abs(delayed_v)
        self.rate = float(np.abs(self.A0).sum(axis=1).max()
                          + abs(self.g) * (float(rate.max()) if rate.size else 0.0))
        self._plans = {}

    def plan(self, step):
        if step not in self._plans:
            self._plans = {step: _DelayPlan(self.A0, self.row, self.g, self.delay, step,
                                            self.rate)}
        return self._plans[step]

    def work_bytes(self, n, rows, forced):
        N, q = self.N, _DEGREE
        chunk = self.base.chunk_rows(n)
        # The stored delayed measurements (q + 1 per mode and grid interval of one delay; m
        # from the rate alone: an estimate), one step's input and output rows, the chunk.
        m = max(1, math.ceil(self.delay * self.rate / _STEP_SCALE))
        stored = (q + 1) * m * N
        step = (2 * self.order + 3 * q + 8) * N
        return 8 * (stored + step + (self.order + 3) * chunk * N) \
            + self.base.work_bytes(n, rows, forced)

    def operations(self, n, h, rows, forced):
        steps = self.plan(h).steps(n) if n > 1 else 0
        q, order = _DEGREE, self.order
        per_step = self.N * ((order + 2 * (q - 1)) * (order + q + 3) + 4 * (q + 1))
        return steps * per_step + n * max(rows, 1) * sum(self.base.shape)

    def solve(self, T, x0, U, disturbance, pos_vehicles, vel_vehicles, keep_states,
              tick=None):
        base = self.base
        N, n, order, shape = self.N, T.size, self.order, base.shape
        leftT = [w.T for w in base.left]
        z = np.stack([_ttm(x0[k * N:(k + 1) * N].reshape(shape), leftT, 0).reshape(-1)
                      for k in range(order)])
        gather_p = _Gather(base.right, base._coords(pos_vehicles), shape)
        gather_v = _Gather(base.right, base._coords(vel_vehicles), shape)
        Yp = np.empty((pos_vehicles.size, n))
        Yv = np.empty((vel_vehicles.size, n))
        X = np.empty((order * N, n)) if keep_states else None
        chunk = base.chunk_rows(n)
        Z = np.empty((chunk, order, N))
        plan = self.plan(float(T[1] - T[0])) if n > 1 else None
        if U is not None:
            scatter = _Scatter(base.left, base._coords(disturbance), shape)
        with blas_threads_for(0 if plan is None else plan.matrix.size * N):   # a product a step
            return self._march(T, x0, U, z, Z, Yp, Yv, X, chunk, gather_p, gather_v,
                               pos_vehicles, vel_vehicles, scatter if U is not None else None,
                               plan if n > 1 else None, tick)

    def _march(self, T, x0, U, z, Z, Yp, Yv, X, chunk, gather_p, gather_v, pos_vehicles,
               vel_vehicles, scatter, plan, tick):
        """The steps of :meth:`solve`, chunk by chunk of output times."""
        base, N, n, order, q = self.base, self.N, T.size, self.order, _DEGREE
        lam, dv = self.coefficients
        if plan is not None:
            m, p = plan.m, plan.p
            history = np.zeros((m, q + 1, N))     # y at the points of the last m intervals
            step_in = np.zeros((order + q + 3, N))
            matrix = plan.matrix
        for start in range(0, n, chunk):
            stop = min(start + chunk, n)
            rows = stop - start
            if U is not None:
                first = max(start - 1, 0)
                F = scatter(U[:, first:stop]).reshape(N, -1).T
                offset = start - first
            for k in range(start, stop):
                if k > 0:
                    if U is not None:
                        f0, f1 = F[k - 1 - start + offset], F[k - start + offset]
                        delta = (f1 - f0) / p
                    for sub in range(p):
                        K = (k - 1) * p + sub               # the interval [K, K + 1]
                        step_in[:order] = z
                        if K >= m:
                            step_in[order:order + q + 1] = history[K % m]
                        else:
                            step_in[order:order + q + 1] = 0.0    # the zero history
                        if U is not None:
                            step_in[order + q + 1] = f0 + sub * delta
                            step_in[order + q + 2] = delta
                        out = matrix @ step_in
                        points = history[K % m]
                        points[0] = lam * z[0] + dv * z[1]
                        interior = out[order:].reshape(q - 1, 2, N)
                        points[1:q] = lam * interior[:, 0] + dv * interior[:, 1]
                        z = out[:order]
                        points[q] = lam * z[0] + dv * z[1]
                Z[k - start] = z
            base.record_components(Z, rows, start, stop, order, Yp, Yv, X, gather_p,
                                   gather_v, pos_vehicles, vel_vehicles)
            if tick is not None:
                tick(rows)
        Yp[:, 0], Yv[:, 0] = x0[pos_vehicles], x0[N + vel_vehicles]
        if X is not None:
            X[:, 0] = x0
        return Yp, Yv, X
