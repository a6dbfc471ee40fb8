"""Closed-loop spectra of directed formations, block by strongly connected block.

A formation with zero edge gains (:attr:`Formation.is_directed`: predecessor following,
``eps = k0``, one-directional graphs) has a reducible ``L``: ordered by the strongly connected
components of the graph "``i`` looks at ``j``" (an edge of positive gain), ``L`` is block
triangular, and so is ``A = [[0, I], [-L, -diag(b)]]`` after the same permutation of the
positions and of the velocities.  The spectrum of ``A`` is therefore the union of the spectra
of the blocks ``A_c = [[0, I], [-L_cc, -diag(b_c)]]``, one per component ``c``, and nothing
in between is ill-conditioned: a predecessor-following platoon, whose ``L`` is one Jordan
block, is ``N`` components of one vehicle each, and its eigenvalues are the exact roots of
``s^2 + b_i s + L_ii = 0``.  Dense ``eig`` of the whole ``A`` instead scatters such a defective
eigenvalue on a circle of radius about ``eps^(1/n)`` (``n`` the size of the Jordan block), which
no condition-number estimate of first order describes; it is never used on them.

``L_cc`` is the principal submatrix of one component: an irreducible M-matrix whose row sums
(the gains to reference vehicles and to vehicles outside the component) are nonnegative, so
the package's solvers for grounded formations apply to it unchanged.  Components with the
same ``L_cc`` and damping (the lines of a separable lattice) are solved once.
"""

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import _limits, _separable, _spectral
from ._eigensearch import _SparseSolver
from ._threads import single_threaded_blas
from .exceptions import MethodNotApplicableError

__all__ = []

# Relative error (first-order estimate) above which a dense block is refused.
_BLOCK_DENSE_RTOL = 1e-6


class _Block:
    """The attributes of a formation the sparse eigen-search reads, for one component."""

    def __init__(self, laplacian, damping):
        self.laplacian = sp.csr_array(laplacian)
        self.damping = np.asarray(damping, dtype=float)
        self.N = self.damping.size
        self.uniform_damping = float(self.damping[0]) if np.all(
            self.damping == self.damping[0]) else None
        self.is_grounded = True


def components(L):
    """Labels of the strongly connected components of "``i`` looks at ``j``" (``L[i, j] < 0``)."""
    coo = sp.coo_array(L)
    edge = (coo.row != coo.col) & (coo.data < 0)
    graph = sp.csr_array((np.ones(int(edge.sum())), (coo.row[edge], coo.col[edge])),
                         shape=L.shape)
    return connected_components(graph, directed=True, connection='strong')[1]


def rightmost(formation, k, method, rng=None, tol=1e-10):
    """``(values, certified)``: the `k` rightmost closed-loop eigenvalues of a directed formation.

    `method` is ``'dense'`` (dense ``eig`` of each component's ``A_c``, refused where its
    estimated relative error exceeds ``1e-6``) or ``'sparse'`` (dense ``eig`` for components of
    up to ``MARGIN_AUTO_DENSE_STATES / 2`` vehicles when it is accurate to `tol`, else the
    sparse eigen-search on ``L_cc``).  One-vehicle components take the closed-form roots.
    """
    L = sp.csr_array(formation.laplacian)
    b = np.asarray(formation.damping, dtype=float)
    labels = components(L)
    count = np.bincount(labels)
    single = count[labels] == 1
    diagonal = L.diagonal()
    s_plus, s_minus = _spectral.closed_loop_roots(diagonal[single], b[single])
    found = [_separable.sort_rightmost(np.concatenate([s_plus, s_minus]))[:k]]
    certified = True
    seen = {}
    order = np.argsort(labels, kind='stable')
    starts = np.concatenate([[0], np.cumsum(count)])
    with single_threaded_blas():
        for label in np.flatnonzero(count > 1):
            members = order[starts[label]:starts[label + 1]]
            block = L[members][:, members]
            block.sort_indices()
            key = (block.indptr.tobytes(), block.indices.tobytes(), block.data.tobytes(),
                   b[members].tobytes())
            if key not in seen:
                values, ok = _block_rightmost(block, b[members], k, method, rng, tol)
                seen[key] = values
                certified = certified and ok
            found.append(seen[key])     # every copy: eigenvalues count with multiplicity
    values = _separable.sort_rightmost(np.concatenate(found))
    return values[:k], certified


def _block_rightmost(block, damping, k, method, rng, tol):
    m = damping.size
    dense_limit = (_limits.DENSE_MAX_STATES if method == 'dense'
                   else _limits.MARGIN_AUTO_DENSE_STATES)
    if 2 * m <= dense_limit:
        A = np.block([[np.zeros((m, m)), np.eye(m)],
                      [-block.toarray(), -np.diag(damping)]])
        values, left, right = la.eig(A, left=True, right=True)
        order = _separable.rightmost_order(values)
        values, left, right = values[order], left[:, order], right[:, order]
        overlap = np.abs(np.sum(np.conj(left) * right, axis=0))
        with np.errstate(divide='ignore'):
            condition = np.where(overlap > 0, 1.0 / overlap, np.inf)
        backward = np.finfo(float).eps * float(np.linalg.norm(A))
        lead = min(k, values.size)
        with np.errstate(divide='ignore', invalid='ignore'):
            error = backward * condition[:lead] / np.abs(values[:lead].real)
        worst = float(np.max(np.where(np.isnan(error), np.inf, error)))
        if worst <= (_BLOCK_DENSE_RTOL if method == 'dense' else tol):
            return values[:lead], True
        if method == 'dense':
            raise MethodNotApplicableError(
                f"method='dense': a strongly connected group of {m} vehicles of this directed "
                f"formation has closed-loop eigenvalues that dense eig gives only to about "
                f"{worst:.2g} of |Re s|; use method='sparse' (or 'structured' for a separable "
                "formation with uniform damping)")
    solver = _SparseSolver(_Block(block, damping), rng, tol=tol, max_shifts=128,
                          rescue_dense_states=_limits.MARGIN_RESCUE_DENSE_STATES)
    values, _ = solver.solve(min(k, 2 * m), False)
    return np.asarray(values), solver.uncertified is None


def refuse_mode_shape(formation):
    """Raise for ``mode_shape=True`` on a directed formation (no eigenvector basis)."""
    raise MethodNotApplicableError(
        "mode_shape=True on a directed formation (a zero gain in one direction of some "
        "edge): its least stable eigenvalue is typically defective (a predecessor-following "
        "axis is one Jordan block), so no eigenvector describes the slow dynamics; ask for "
        "the margin alone (mode_shape=False) and use the time responses "
        "(lattice_control.initial_response) for the transient")
