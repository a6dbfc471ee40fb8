"""The H-infinity drivers of the paper's model (:func:`lattice_control.hinfnorm`).

On top of the frequency-peak search of :mod:`lattice_control._peaksearch`, for
``G_we(s) = C_o (s^2 I + s diag(b) + L)^{-1} B_d``:

* `structured_case` says which structured case applies: (a) symmetric ``L`` with uniform
  damping, the closed form `symmetric_peak` at ``lambda_min`` (`least_eigenvalue`); (b) a
  separable ``L`` with one non-symmetric axis, the 1-D search of `structured_hinf` on that
  axis' block at the least eigenvalue of the others;
* `sparse_hinf`: any formation and subsets, one factorisation of ``M(w)`` per frequency,
  with modal candidates (`directed_low_eigenvalues` for one-directional lattices);
* `gain_scale` and `scaled_formation`: the exact rescaling of extreme gains.

:func:`lattice_control.hinfnorm` chooses the method, checks its arguments and warns; its
module docstring has the derivations and the accuracy.
"""

import copy
import math

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import _directed, _limits, _peaksearch, _separable, _spectral

__all__ = []

#: Gains (and squared dampings) outside ``[1/EXTREME_GAIN, EXTREME_GAIN]`` are rescaled
#: to O(1) before a norm is computed (see `gain_scale`).
EXTREME_GAIN = 1e100


def gain_scale(formation):
    """``c = 16^k`` bringing the gains to O(1), or 1 when they are moderate.

    With every ``k`` divided by ``c`` and every ``b`` by ``sqrt(c) = 4^k`` (exact in binary),
    ``G_we(s) = G_1(s / sqrt(c)) / c`` for the scaled formation's ``G_1`` (substitute
    ``s = sqrt(c) sigma`` in ``(s^2 I + s B + L)^{-1}``), so ``||G_we||_inf = ||G_1||_inf / c``
    at ``sqrt(c)`` times the frequency, and ``||G_we||_2 = c^(-3/4) ||G_1||_2 = 8^(-k)
    ||G_1||_2`` (the velocity outputs' part scales as ``c^(-1/4)``).  Products such as
    ``sqrt(u l)`` of gains near 1e-300 or 1e200 would under- or overflow otherwise.
    """
    gains = formation.gains
    if formation.is_lattice:
        values = np.concatenate([np.ravel(a) for a in gains.forward + gains.backward])
    else:
        values = np.asarray(gains.values)
    values = values[np.isfinite(values) & (values > 0)]
    damping = np.asarray(gains.damping, dtype=float)
    damping = damping[np.isfinite(damping) & (damping > 0)]
    if values.size == 0:
        return 1.0
    low, high = float(values.min()), float(values.max())
    squares = (damping.min() ** 2, damping.max() ** 2) if damping.size else (1.0, 1.0)
    if all(EXTREME_GAIN ** -1 <= v <= EXTREME_GAIN for v in (low, high) + squares):
        return 1.0
    # Centre the gains (logarithmically) at 1.
    k = round((math.log(low) + math.log(high)) / (2 * math.log(16.0)))
    return 16.0 ** k


def scaled_formation(formation, c):
    """The formation with every gain divided by `c` and every damping by ``sqrt(c)``."""
    gains = copy.copy(formation.gains)
    root = math.sqrt(c)
    if formation.is_lattice:
        gains.forward = tuple(a / c for a in formation.gains.forward)
        gains.backward = tuple(a / c for a in formation.gains.backward)
    else:
        gains.values = formation.gains.values / c
    gains.damping = formation.gains.damping / root
    # The formation's own class: this core imports no public module.
    return type(formation)(formation.lattice, gains)


def least_eigenvalue(formation):
    """``lambda_min`` of a symmetric grounded ``L`` (separable: no N-sized arrays)."""
    if formation.is_separable:
        return _separable.least_eigenvalue(formation.axis_operators())
    L = formation.laplacian
    if formation.N <= _limits.NORM_DENSE_VEHICLES:
        return float(la.eigvalsh(L.toarray())[0])
    value = spla.eigsh(L.tocsc(), k=1, sigma=0.0, which='LM', return_eigenvectors=False)
    return float(value[0])


def symmetric_structure(formation):
    """'symmetric', ('one-axis', axis) or None: which structured case applies to ``L``."""
    if formation.is_separable:
        flags = [_separable.is_symmetric_axis(op) for op in formation.axis_operators()]
        if all(flags):
            return 'symmetric'
        if flags.count(False) == 1:
            return ('one-axis', flags.index(False))
        return None
    L = formation.laplacian
    return 'symmetric' if (L != L.T).nnz == 0 else None


def structured_case(m):
    """('a', None) / ('b', axis) for the structured H-infinity method, or a reason string."""
    f = m.formation
    if f.uniform_damping is None:
        return "the damping is not uniform"
    if not (m.full_inputs and m.full_outputs):
        return "disturbance or output subsets break the structure"
    case = symmetric_structure(f)
    if case == 'symmetric':
        return ('a', None)
    if case is None:
        return ("L is neither symmetric nor separable with a single non-symmetric axis")
    if m.velocity:
        return "velocity outputs with a non-symmetric axis are not covered"
    return ('b', case[1])


def symmetric_peak(lam, b, velocity):
    """Peak gain and frequency of ``[1; s]^v / (s^2 + b s + lam)``.

    The two regimes (peak at ``w = 0`` for ``lam <= b^2/2``, else a resonance) and the
    velocity outputs' maximiser are derived in :mod:`lattice_control.sysnorm`.
    """
    if not velocity:
        if lam <= b * b / 2:
            return 1.0 / lam, 0.0
        return 1.0 / (b * np.sqrt(lam - b * b / 4)), float(np.sqrt(lam - b * b / 2))
    numerator = lam * (lam + 2.0) - b * b
    x = numerator / (1.0 + np.sqrt((1.0 + lam) ** 2 - b * b)) if numerator > 0 else 0.0
    gain = np.sqrt((1.0 + x) / ((lam - x) ** 2 + b * b * x))
    return float(gain), float(np.sqrt(x))


def sparse_hinf(m, tol, scan_points):
    """``(gain, frequency, certified)`` of the resolved model `m` by the frequency search.

    Dense inverse and SVD up to ``NORM_DENSE_VEHICLES``, one sparse LU per frequency above;
    every mode a candidate for small systems, the lowest few (shift-invert) otherwise; the
    level-set certificate up to ``NORM_CERTIFY_MAX_STATES`` states.
    """
    f = m.formation
    L = f.laplacian
    damping = np.asarray(f.damping, dtype=float)
    mean_damping = float(np.mean(damping))
    N = f.N
    dense = N <= _limits.NORM_DENSE_VEHICLES
    if dense:
        response = _peaksearch.DenseResponse(L.toarray(), damping, m.inputs, m.outputs,
                                             m.velocity, ground=f.ground_weights)
    else:
        response = _peaksearch.SparseResponse(L, damping, m.inputs, m.outputs, m.velocity,
                                              rng=m.rng,
                                              explicit_max=_limits.NORM_EXPLICIT_MAX_SIGNALS)
    if N <= max(_limits.NORM_DENSE_VEHICLES, 8):
        # Every mode of a small system is a candidate (and below 9 vehicles ARPACK's
        # shift-invert for the 6 lowest modes, k < N - 1, cannot run).
        dense_L = L.toarray()
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-dense_L, -np.diag(damping)]])
        lam = np.linalg.eigvals(dense_L)
        candidates = np.concatenate([np.abs(np.linalg.eigvals(A).imag),
                                     _peaksearch.modal_frequencies(lam, mean_damping)])
    else:
        # The lowest modes: a few eigenvalues of L nearest 0, by shift-invert.
        Lc = sp.csc_matrix(L)
        lu = spla.splu(Lc, permc_spec='MMD_AT_PLUS_A')
        inverse = spla.LinearOperator((N, N), matvec=lu.solve, dtype=float)
        if f.is_directed:
            lam = directed_low_eigenvalues(L)
        elif (L != L.T).nnz == 0:
            lam = spla.eigsh(Lc, k=6, sigma=0.0, which='LM', OPinv=inverse,
                             return_eigenvectors=False)
        else:
            lam = spla.eigs(Lc, k=6, sigma=0.0, which='LM', OPinv=inverse,
                            return_eigenvectors=False)
        candidates = _peaksearch.modal_frequencies(lam, mean_damping)
    lam_low = float(np.min(np.abs(lam)))
    if scan_points is None:
        scan_points = _peaksearch.default_scan(N, dense)
    w_low, w_high = _peaksearch.frequency_range(_peaksearch.gershgorin(L), m.velocity,
                                                lam_low)
    level_set = None
    if 2 * N <= _limits.NORM_CERTIFY_MAX_STATES:
        level_set = _peaksearch.LevelSet(L.toarray(), damping, m.inputs, m.outputs,
                                         m.velocity, _peaksearch.CERTIFY_ITERATIONS)
    return _peaksearch.maximize(response, candidates, w_low, w_high, scan_points, tol,
                                level_set)


def directed_low_eigenvalues(L, count=6):
    """The eigenvalues of a directed ``L`` nearest 0, one strongly connected block at a time.

    A one-directional axis makes ``L`` defective (a Jordan block per line), and shift-invert
    Arnoldi on the whole ``L`` scatters such an eigenvalue on a circle of radius about
    ``eps^(1/n)``: the modal candidates of the peak search would miss a narrow resonance.
    The blocks of :mod:`lattice_control._directed` have the exact spectrum instead.
    """
    labels = _directed.components(L)
    order = np.argsort(labels, kind='stable')
    starts = np.concatenate([[0], np.cumsum(np.bincount(labels))])
    L = sp.csr_array(L)
    found, seen = [], set()
    for label in range(starts.size - 1):
        members = order[starts[label]:starts[label + 1]]
        block = L[members][:, members]
        block.sort_indices()
        key = (block.indptr.tobytes(), block.indices.tobytes(), block.data.tobytes())
        if key in seen:
            continue
        seen.add(key)
        if members.size <= _limits.NORM_DENSE_VEHICLES:
            found.append(la.eigvals(block.toarray()))
        else:
            found.append(spla.eigs(sp.csc_matrix(block), k=min(count, members.size - 2),
                                   sigma=0.0, which='LM', return_eigenvectors=False))
    lam = np.concatenate(found)
    return lam[np.argsort(np.abs(lam))[:count]]


def structured_hinf(m, case, tol, scan_points):
    """``(gain, frequency, certified)`` of structured case (a) (closed form) or (b) (the 1-D
    search on the block of the non-symmetric axis at the least eigenvalue of the others)."""
    f = m.formation
    b = f.uniform_damping
    if case[0] == 'a':
        return symmetric_peak(least_eigenvalue(f), b, m.velocity) + (True,)
    axis = case[1]
    operators = f.axis_operators()
    mu = _separable.least_eigenvalue(op for d, op in enumerate(operators) if d != axis)
    op = operators[axis]
    n = len(op.diagonal)
    response = _peaksearch.TridiagonalResponse(op, mu, b,
                                               _limits.NORM_TRIDIAGONAL_LAPACK_NODES)
    all_modes = n <= _limits.NORM_BLOCK_ALL_MODES_NODES
    if _separable.is_directed_axis(op):
        # One-directional axis: its spectrum (real, >= 0) is exact from its blocks.
        lam = _separable.axis_smallest(op, n if all_modes else 8) + mu
    elif n == 1:
        lam = np.asarray(op.diagonal, dtype=float) + mu
    else:
        diagonal, off, _ = _spectral.symmetrize(op)
        # Every mode of a short block is a candidate; the lowest 8 of a long one.
        count = n if all_modes else 8
        lam = la.eigh_tridiagonal(diagonal, off, eigvals_only=True, select='i',
                                  select_range=(0, count - 1)) + mu
    rows = np.abs(np.asarray(op.diagonal, dtype=float) + mu)
    rows[:-1] += np.abs(op.upper)
    rows[1:] += np.abs(op.lower)
    bound = float(rows.max())
    lam_low = float(max(lam[0], 0.0))
    w_low, w_high = _peaksearch.frequency_range(bound, False, lam_low)
    if scan_points is None:
        scan_points = 64 if all_modes else int(np.clip(4e5 / n, 48, 400))
    level_set = None
    if 2 * n <= _limits.NORM_CERTIFY_MAX_STATES:
        # The block (s^2 + b s + mu + L_a)^{-1}, every vehicle of the axis in and out.
        level_set = _peaksearch.LevelSet(op.toarray() + mu * np.eye(n), np.full(n, b), None,
                                         None, False, _peaksearch.CERTIFY_ITERATIONS)
    return _peaksearch.maximize(response, _peaksearch.modal_frequencies(lam, b), w_low,
                                w_high, scan_points, tol, level_set)
