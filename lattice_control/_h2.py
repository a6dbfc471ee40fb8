"""The exact H2 sums of ``G_we`` for the paper's model (:func:`lattice_control.h2norm`).

``||G_we||_2^2 = D_s sum_i 1 / (2 b lambda_i)`` for a symmetric ``L`` with uniform damping
``b`` (plus ``D_s N / (2 b)`` with velocity outputs); this module evaluates it:

* `symmetric_inverse_trace`: ``trace(L^{-1})`` of a separable ``L`` over its Kronecker
  spectrum, by one of two exact plans of sums of positive terms sized before anything runs
  (`trace_plan`, with the cost model below): all 1-D spectra and a blocked sum
  (`kronecker_inverse_sum`), or the resolvent traces of the longest axis
  (`resolvent_traces`) over the Kronecker spectrum of the others;
* `inverse_diagonal`: ``diag(L^{-1})`` of any symmetric grounded ``L`` by selected
  inversion (:mod:`lattice_control._selinv`), for disturbance or output subsets;
* `block_h2_squared`: one 1-D block of the separable case with one non-symmetric axis (a
  small Lyapunov equation), and `lyapunov_h2_squared`: the dense Gramian of any formation.

:func:`lattice_control.h2norm` chooses the method and checks its arguments; the
derivations are in its module docstring and next to each function here.
"""

import math

import numpy as np
import scipy.linalg as la

from . import _limits, _modal, _selinv, _spectral
from ._hinf import symmetric_structure

__all__ = []

#: Cost model of the structured H2 sum (seconds on one core, measured): all eigenvalues of
#: an order-n axis operator (``x n^2``), one term of the Kronecker sum, one term of the
#: resolvent-trace recurrence, and the per-step overhead of the recurrence's array calls.
SECONDS_SPECTRUM = 1.3e-8
SECONDS_SUM = 4e-9
SECONDS_RECURRENCE = 1.2e-8
SECONDS_STEP = 1.5e-5
#: The structured H2 norm refuses plans estimated above this.
H2_MAX_SECONDS = 120.0
#: Seconds per flop-unit of a dense Lyapunov solve (``SECONDS_LYAPUNOV (2N)^3``).
SECONDS_LYAPUNOV = 3e-9


def kronecker_inverse_sum(spectra, chunk=1 << 22):
    """``sum 1 / (lam_1[i_1] + ... + lam_D[i_D])`` over the Kronecker sum, in O(chunk) memory.

    The last two axes are summed block by block and the others looped over, so a 10^9-term
    sum costs seconds and no N-sized array.
    """
    spectra = [np.asarray(s, dtype=float) for s in spectra]
    if len(spectra) == 1:
        return float(np.sum(1.0 / spectra[0]))
    *head, second, last = spectra
    rows = max(chunk // last.size, 1)
    buffer = np.empty((min(rows, second.size), last.size))
    total = 0.0
    for index in np.ndindex(*[len(v) for v in head]):
        shift = sum(float(v[i]) for v, i in zip(head, index))
        for start in range(0, second.size, rows):
            block = second[start:start + rows] + shift
            out = buffer[:block.size]
            np.add(block[:, None], last[None, :], out=out)
            np.divide(1.0, out, out=out)
            total += float(np.sum(out))
    return total


def resolvent_traces(op, shifts, chunk=1 << 14):
    """``trace((x I + L_d)^{-1})`` for each shift ``x >= 0``, without the spectrum of ``L_d``.

    ``trace((x I + M)^{-1}) = d/dx log det(x I + M) = sum_a p_a' / p_a`` over the pivots
    ``p_a`` of Gaussian elimination on ``x I + M``.  In the row-sum parametrisation of
    :func:`lattice_control._spectral.ldl_factor` (``s_a = g_a + x + l_(a-1) s_(a-1) /
    p_(a-1)``, ``p_a = s_a + u_a``) the derivative obeys ``s_a' = 1 + l_(a-1) u_(a-1)
    s_(a-1)' / p_(a-1)^2`` (``p' = s'``): every term is positive, so each trace is
    relatively accurate (errors ``O(n eps)``) for any grounded operator, however small its
    least eigenvalue.  ``O(n)`` per shift, vectorised over the shifts.
    """
    u = (-np.asarray(op.upper, dtype=float)).tolist() + [0.0]
    l = (-np.asarray(op.lower, dtype=float)).tolist()
    g = np.asarray(op.ground, dtype=float).tolist()
    n = len(g)
    product = [a * b for a, b in zip(l, u)]
    shifts = np.asarray(shifts, dtype=float)
    if shifts.size == 1:
        # One shift (a 1-D formation): Python floats beat numpy calls on length-1 arrays.
        x = float(shifts[0])
        s = g[0] + x
        p = s + u[0]
        y = 1.0 / p
        values = [y]
        for a in range(1, n):
            derivative = 1.0 + product[a - 1] * y / p
            s = g[a] + x + l[a - 1] * (s / p)
            p = s + u[a]
            y = derivative / p
            values.append(y)
        return np.array([math.fsum(values)])
    result = np.empty(shifts.size)
    for start in range(0, shifts.size, chunk):
        x = shifts[start:start + chunk]
        s = x + g[0]
        p = s + u[0]
        y = 1.0 / p
        total = y.copy()
        derivative, scratch = np.empty_like(x), np.empty_like(x)
        for a in range(1, n):
            np.divide(y, p, out=derivative)
            derivative *= product[a - 1]
            derivative += 1.0
            np.divide(s, p, out=scratch)
            scratch *= l[a - 1]
            scratch += x
            scratch += g[a]
            s, scratch = scratch, s
            np.add(s, u[a], out=p)
            np.divide(derivative, p, out=y)
            total += y
        result[start:start + chunk] = total
    return result


def uniform_axis_spectrum(op):
    """The closed-form spectrum of an axis with one symmetric gain everywhere, or None.

    :func:`lattice_control.symmetric_axis_eigenvalues` (computed by
    :func:`lattice_control._spectral.uniform_axis_eigenvalues`), relatively accurate in every
    eigenvalue, for the Neumann/Dirichlet ends that ``ground`` shows.
    """
    uniform = uniform_axis(op)
    if uniform is None:
        return None
    nodes, k, faces = uniform
    return np.asarray(_spectral.uniform_axis_eigenvalues(nodes - sum(faces), k, *faces),
                      dtype=float)


def uniform_axis(op):
    """``(nodes, k, faces)`` of an axis with one symmetric gain ``k`` everywhere, or None."""
    upper, lower = -np.asarray(op.upper, dtype=float), -np.asarray(op.lower, dtype=float)
    if upper.size == 0:
        return None
    k = float(upper[0])
    if not (np.all(upper == k) and np.all(lower == k)):
        return None
    ground = np.asarray(op.ground, dtype=float)
    faces = (bool(ground[0] > 0), bool(ground[-1] > 0))
    expected = np.zeros(ground.size)
    expected[0] += k if faces[0] else 0.0
    expected[-1] += k if faces[1] else 0.0
    diagonal = np.full(ground.size, 2.0 * k)
    diagonal[0] -= 0.0 if faces[0] else k
    diagonal[-1] -= 0.0 if faces[1] else k
    if not (np.array_equal(ground, expected)
            and np.array_equal(np.asarray(op.diagonal, dtype=float), diagonal)):
        return None
    return ground.size + sum(faces), k, faces


def symmetric_inverse_trace(operators):
    """``trace(L^{-1})`` of a symmetric separable ``L``: the sum over its Kronecker spectrum.

    Two plans, sized before anything runs (see `trace_plan`): the sum of ``1/(lam_1 + ... +
    lam_D)`` over all 1-D eigenvalues (:func:`kronecker_inverse_sum`), or, to avoid the
    ``O(n^2)`` spectrum of a long axis ``r``, ``sum_mu trace((mu I + L_r)^{-1})`` over the
    Kronecker spectrum ``mu`` of the other axes (:func:`resolvent_traces`).  Both are
    exact sums of positive terms.
    """
    plan, axis, spectra = trace_plan(operators)
    if plan == 'sum':
        return kronecker_inverse_sum(spectra)
    mus = np.zeros(1)
    for d, values in enumerate(spectra):
        if d != axis:
            mus = (mus[:, None] + values[None, :]).ravel()
    return math.fsum(resolvent_traces(operators[axis], mus).tolist())


def trace_plan(operators):
    """('sum' or 'trace', axis, spectra): the cheaper plan, or ValueError with the estimate."""
    sizes = [int(op.size) for op in operators]
    N = math.prod(sizes)
    closed = [n > _limits.H2_CLOSED_FORM_AXIS and uniform_axis(op) is not None for op, n in
              zip(operators, sizes)]
    costs = [0.0 if c else SECONDS_SPECTRUM * n * n for c, n in zip(closed, sizes)]
    sum_cost = sum(costs) + SECONDS_SUM * N
    if max(sizes) > _limits.H2_SPECTRUM_MAX_LENGTH:
        sum_cost = np.inf     # the spectrum alone would not fit in memory
    axis = int(max(range(len(sizes)), key=lambda d: (costs[d], sizes[d])))
    other = N // sizes[axis]
    trace_cost = (sum(costs) - costs[axis] + SECONDS_RECURRENCE * N
                  + SECONDS_STEP * sizes[axis] * math.ceil(other / (1 << 14)))
    long_axes = [n for c, n in zip(closed, sizes) if not c and n > _limits.H2_CLOSED_FORM_AXIS]
    plan = 'sum' if not long_axes or sum_cost <= trace_cost else 'trace'
    cost = sum_cost if plan == 'sum' else trace_cost
    if cost > H2_MAX_SECONDS:
        raise ValueError(
            f"method='structured' for h2norm would take about {cost:.3g} s on this formation "
            f"(axis lengths {tuple(sizes)}, N = {N}): an exact sum of N terms over the "
            "Kronecker spectrum, each axis' eigenvalues costing O(n^2) unless its gains are "
            f"uniform; more than H2_MAX_SECONDS = {H2_MAX_SECONDS} s.  h2norm(f)**2 / N, "
            "the per-vehicle variance, can be computed on a smaller formation")
    spectra = [None if plan == 'trace' and d == axis else
               uniform_axis_spectrum(op) if c else _modal.axis_spectrum(op)
               for d, (c, op) in enumerate(zip(closed, operators))]
    return plan, axis, spectra


def block_h2_squared(op, mu, b, velocity):
    """``||(s^2 + b s + mu + L_a)^{-1}||_2^2`` and, with `velocity`, ``||s (...)^{-1}||_2^2``."""
    La = op.toarray() + mu * np.eye(len(op.diagonal))
    n = La.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-La, -b * np.eye(n)]])
    B = np.vstack([np.zeros((n, n)), np.eye(n)])
    P = la.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.trace(P[:n, :n])), float(np.trace(P[n:, n:])) if velocity else 0.0


def inverse_diagonal(formation):
    """``diag(L^{-1})`` of a symmetric grounded formation by selected inversion.

    Nested dissection cuts along the lattice's coordinate planes (graph levels for an
    :class:`lattice_control.InformationGraph`); see :mod:`lattice_control._selinv`.
    """
    coordinates = None
    if formation.is_lattice:
        coordinates = formation.lattice.coordinates(formation.lattice.vehicle_nodes)
    return _selinv.inverse_diagonal(formation.laplacian, coordinates)


def structured_h2_squared(m, c=1.0):
    """``(position part, velocity part)`` of ``||G_we||_2^2`` by the modal sums.

    The caller (:func:`lattice_control.h2norm`) has checked that the method applies.  With
    rescaled gains (`c` of :func:`lattice_control._hinf.gain_scale`) the position part is
    that of the original formation times ``c^(3/2)`` (the caller rescales it); the velocity
    part is computed from the original damping.

    Symmetric ``L``, uniform ``b``: with ``L = Q Lambda Q^T`` the transfer
    ``G(s) = Q diag(1 / (s^2 + b s + lambda_i)) Q^T`` gives the Gramian blocks
    ``X = int G G^H dw / 2 pi = Q diag(1 / (2 b lambda_i)) Q^T = L^{-1} / (2 b)`` (positions)
    and ``Z = I / (2 b)`` (velocities): the Lyapunov equation ``A P + P A^T + B B^T = 0``
    with ``P = [[X, Y], [Y^T, Z]]`` reads ``Y + Y^T = 0``, ``Z = X L + b Y`` and
    ``2 b Z = I - L Y + Y L``, which ``Y = 0`` solves (``L X = X L``).  An output subset
    ``C_o`` takes ``trace(C_o X C_o^T)``, the observed entries of ``diag(L^{-1}) / (2 b)``;
    a disturbance subset gives the same with the disturbed entries (``G`` is symmetric, so
    ``||C G B||_2 = ||B^T G C^T||_2``).  With both subsets, or a non-symmetric ``L`` (even
    one diagonally similar to a symmetric matrix, ``G = S^{-1} G_T S``, whose Frobenius
    norms differ), ``Y != 0`` couples the modes and no such identity holds.
    """
    f = m.formation
    b = f.uniform_damping
    case = symmetric_structure(f)
    if case == 'symmetric':
        if f.is_separable and m.full_inputs and m.full_outputs:
            total, count = symmetric_inverse_trace(f.axis_operators()), f.N
        else:
            inputs, outputs = m.vehicles()
            chosen = outputs if m.full_inputs else inputs
            diagonal = inverse_diagonal(f)
            total, count = math.fsum(diagonal[chosen].tolist()), len(chosen)
        velocity_term = count / (2.0 * b * math.sqrt(c)) if m.velocity else 0.0
        return total / (2.0 * b) * m.spatial_dim, velocity_term * m.spatial_dim
    axis = case[1]
    operators = f.axis_operators()
    op = operators[axis]
    others = [_modal.axis_spectrum(o) for d, o in enumerate(operators) if d != axis]
    mus = np.zeros(1)
    for values in others:
        mus = (mus[:, None] + values[None, :]).ravel()
    parts = [block_h2_squared(op, float(mu), b, m.velocity) for mu in mus]
    return (sum(p for p, _ in parts) * m.spatial_dim,
            sum(v for _, v in parts) * m.spatial_dim)


def lyapunov_seconds(N):
    return SECONDS_LYAPUNOV * (2.0 * N) ** 3


def lyapunov_h2_squared(m):
    """``(position part, velocity part)`` of ``||G_we||_2^2`` from the dense Gramian."""
    f = m.formation
    N = f.N
    L = f.laplacian.toarray()
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(f.damping)]])
    inputs, outputs = m.vehicles()
    B = np.zeros((2 * N, len(inputs)))
    B[N + inputs, np.arange(len(inputs))] = 1.0
    P = la.solve_continuous_lyapunov(A, -B @ B.T)
    position = float(np.sum(np.diag(P)[outputs]))
    velocity = float(np.sum(np.diag(P)[N + outputs])) if m.velocity else 0.0
    return position * m.spatial_dim, velocity * m.spatial_dim
