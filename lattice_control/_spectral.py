"""Accurate spectra of the 1-D grounded axis operators, closed-loop roots, and symmetrization.

Every 1-D operator ``L_d`` of a separable formation (:meth:`Formation.axis_operators`) is a
tridiagonal M-matrix with negative off-diagonals ``-u_a`` (``a -> a+1``) and ``-l_a``
(``a+1 -> a``), both gains, and nonnegative row sums ``g_a`` (gains to reference vehicles).
Two facts make its spectrum cheap and accurate:

* ``S L_d S^{-1} = T`` is symmetric for ``S = diag(s)``, ``s_{a+1} = s_a sqrt(u_a / l_a)``, with
  off-diagonal ``-sqrt(u_a l_a)``: the eigenvalues are real and LAPACK's symmetric tridiagonal
  solvers apply; right and left eigenvectors are ``S^{-1} q`` and ``S q``.
* The smallest eigenvalue is tiny (``~ k0 / n^2``) next to the entries (``~ k0``), so an
  algorithm accurate to ``eps * ||T||`` loses digits on it.  Gaussian elimination written in
  the row-sum parametrisation (pivot ``p_a = s_a + u_a`` with Schur row sums
  ``s_a = g_a + l_{a-1} s_{a-1} / p_{a-1}``, all terms positive) yields ``T = L D L^T`` with
  high relative accuracy, and solving with it (LAPACK ``dpttrs``) involves no cancellation
  either.  The smallest eigenvalues are the largest of ``T^{-1}``, refined by block inverse
  iteration to relative accuracy near machine precision (the observation of Demmel and Koev
  for diagonally dominant M-matrices).

The same diagonal similarity exists for a general graph Laplacian exactly when the gain ratios
``k_ij / k_ji`` multiply to 1 around every cycle: :func:`symmetrizing_potential` finds its
logarithm ``phi`` (or says there is none), which every analysis uses to prove stability or to
symmetrize.
"""

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.linalg.lapack import dpttrs
from scipy.sparse.csgraph import breadth_first_order, connected_components

__all__ = []


def symmetrize(op):
    """Return ``(diagonal, off, log_scale)``: the symmetric ``T = S L S^{-1}``, ``S = exp(log_scale)``.

    Raises ValueError for a directed axis (a zero gain in one direction of an edge): no
    diagonal similarity symmetrizes it (use :func:`split_axis` for its spectrum).
    """
    u = -np.asarray(op.upper, dtype=float)
    l = -np.asarray(op.lower, dtype=float)
    if np.any(u * l == 0):
        raise ValueError("the axis operator has a zero gain in one direction of an edge (a "
                         "directed axis): no diagonal similarity makes it symmetric; its "
                         "spectrum is that of the blocks of split_axis")
    off = -np.sqrt(u * l)
    log_scale = np.concatenate([[0.0], np.cumsum(0.5 * (np.log(u) - np.log(l)))])
    return np.asarray(op.diagonal, dtype=float), off, log_scale


def ldl_factor(op):
    """``(d, e)`` with ``T = L D L^T`` (unit lower bidiagonal ``L`` with sub-diagonal ``e``).

    Computed from the off-diagonals and row sums only, with no subtraction; requires a
    grounded operator (some ``ground > 0``) for positive pivots.
    """
    u = -np.asarray(op.upper, dtype=float)
    l = -np.asarray(op.lower, dtype=float)
    g = np.asarray(op.ground, dtype=float)
    m = g.size
    pivots = np.empty(m)
    schur = g[0]
    for a in range(m):
        if a > 0:
            schur = g[a] + l[a - 1] * schur / pivots[a - 1]
        pivots[a] = schur + (u[a] if a < m - 1 else 0.0)
    if not np.all(pivots > 0):
        raise ValueError("the axis operator is singular (no reference vehicle grounds it)")
    e = -np.sqrt(u * l) / pivots[:-1]
    return pivots, e


def axis_eigh(op, eigvecs=False):
    """All eigenvalues (ascending) of ``L_d``; with `eigvecs`, also the orthonormal ``q``.

    The eigenvalues carry absolute errors ``~ eps * ||L_d||``; use
    :func:`axis_smallest_eigenvalues` where the smallest must be relatively accurate.
    Eigenvectors are those of the symmetric ``T``: ``L_d``'s right eigenvectors are
    ``exp(-log_scale)[:, None] * q`` and left ones ``exp(log_scale)[:, None] * q``.
    """
    diagonal, off, _ = symmetrize(op)
    if diagonal.size == 1:
        return (diagonal.copy(), np.ones((1, 1))) if eigvecs else diagonal.copy()
    return la.eigh_tridiagonal(diagonal, off, eigvals_only=not eigvecs)


def axis_smallest_eigenvalues(op, k=1, iterations=3):
    """The `k` smallest eigenvalues of a grounded ``L_d``, ascending, to high relative accuracy.

    LAPACK's bisection gives eigenvectors of ``T`` good to ``eps ||T|| / gap``; a few steps of
    block inverse iteration with the accurate ``L D L^T`` factors and a Rayleigh-Ritz step on
    ``T^{-1}`` then fix the eigenvalues to a few ulps relative, however small they are.
    """
    m = len(op.diagonal)
    k = min(k, m)
    d, e = ldl_factor(op)
    if m == 1:
        return d.copy()
    diagonal, off, _ = symmetrize(op)
    _, vectors = la.eigh_tridiagonal(diagonal, off, select='i', select_range=(0, k - 1))
    for _ in range(iterations):
        vectors, _ = np.linalg.qr(dpttrs(d, e, vectors)[0])
    projected = vectors.T @ dpttrs(d, e, vectors)[0]
    mu = la.eigvalsh(0.5 * (projected + projected.T))
    return np.sort(1.0 / mu)


def uniform_axis_eigenvalues(m, k0, low, high):
    """Eigenvalues ``4 k0 sin^2(theta_j / 2)`` of an axis of `m` vehicles with one symmetric
    gain, ascending; `low`, `high`: references beyond its ends (see
    :func:`lattice_control.symmetric_axis_eigenvalues`, which checks the arguments)."""
    if low and high:
        theta = np.arange(1, m + 1) * np.pi / (m + 1)
    elif low or high:
        theta = (2 * np.arange(1, m + 1) - 1) * np.pi / (2 * m + 1)
    else:
        theta = np.arange(m) * np.pi / m
    return 4.0 * k0 * np.sin(theta / 2.0) ** 2


def closed_loop_roots(lam, b):
    """Roots ``(s_plus, s_minus)`` of ``s^2 + b s + lam = 0``, elementwise, as complex arrays.

    ``s_plus`` is the less stable root.  For real roots it is formed as ``lam / s_minus``
    (the product of the roots is ``lam``), avoiding the cancellation of
    ``(-b + sqrt(b^2 - 4 lam)) / 2`` when ``lam << b^2``.  Complex `lam` (eigenvalues of a
    non-symmetrisable ``L``) take the principal square root, ``Re sqrt >= 0``, so
    ``s_minus = -(b + sqrt(b^2 - 4 lam)) / 2`` is the root further left and
    ``s_plus = lam / s_minus`` again avoids the cancellation.
    """
    if np.iscomplexobj(lam):
        lam = np.asarray(lam, dtype=complex)
        root = np.sqrt(np.asarray(b, dtype=float) ** 2 - 4.0 * lam)
        s_minus = -(b + root) / 2.0
        return lam / s_minus, s_minus
    lam = np.asarray(lam, dtype=float)
    b = np.asarray(b, dtype=float)
    lam, b = np.broadcast_arrays(lam, b)
    discriminant = b * b - 4.0 * lam
    real = discriminant >= 0
    root = np.sqrt(np.abs(discriminant))
    s_minus_real = -(b + root) / 2.0
    with np.errstate(divide='ignore', invalid='ignore'):
        s_plus_real = np.where(s_minus_real != 0, lam / s_minus_real, 0.0)
    s_plus = np.where(real, s_plus_real + 0j, -b / 2.0 + 0.5j * root)
    s_minus = np.where(real, s_minus_real + 0j, -b / 2.0 - 0.5j * root)
    return s_plus, s_minus


def margin_from_eigenvalue(lam, b):
    """Stability margin ``-Re(s_plus)`` of the pair ``s^2 + b s + lam = 0`` (``lam >= 0``)."""
    return -closed_loop_roots(lam, b)[0].real


def closed_loop_roots_complex(lam, b):
    """:func:`closed_loop_roots` for complex ``lam`` too (eigenvalues of a non-symmetric ``L``).

    Real ``lam`` get exactly :func:`closed_loop_roots`' values.  Otherwise ``s_minus =
    -(b + sqrt(b^2 - 4 lam)) / 2`` (the principal root: no cancellation for ``b > 0``) and
    ``s_plus = lam / s_minus``.
    """
    lam = np.asarray(lam, dtype=complex)
    b = np.asarray(b, dtype=float)
    lam, b = np.broadcast_arrays(lam, b)
    real = lam.imag == 0
    s_plus, s_minus = closed_loop_roots(np.where(real, lam.real, 0.0), b)
    with np.errstate(divide='ignore', invalid='ignore'):
        q = -(b + np.sqrt(b * b - 4.0 * lam)) / 2.0
        p = np.where(q != 0, lam / np.where(q != 0, q, 1.0), 0.0)
    return np.where(real, s_plus, p), np.where(real, s_minus, q)


def symmetrizing_potential(L):
    """``phi`` with ``exp(phi) L exp(-phi)`` symmetric, or None when no diagonal scaling works.

    ``(s_i / s_j)^2 = L_ji / L_ij`` must hold on every edge; ``phi = log s`` is propagated
    along a breadth-first spanning forest and then checked on every edge (the cycle
    condition).
    """
    N = L.shape[0]
    coo = sp.coo_array(L)
    off = coo.row != coo.col
    rows, cols, vals = coo.row[off], coo.col[off], -coo.data[off]
    if rows.size == 0:
        return np.zeros(N)
    if np.any(vals <= 0):
        return None
    W = sp.csr_array((vals, (rows, cols)), shape=(N, N))
    W.sum_duplicates()
    W.sort_indices()
    Wt = sp.csr_array(W.T)
    Wt.sort_indices()
    if W.nnz != Wt.nnz or not (np.array_equal(W.indptr, Wt.indptr)
                               and np.array_equal(W.indices, Wt.indices)):
        return None
    half_log = 0.5 * (np.log(Wt.data) - np.log(W.data))      # at (i, j): phi_i - phi_j
    R = sp.csr_array((half_log, W.indices, W.indptr), shape=(N, N))
    _, labels = connected_components(W, directed=False)
    roots = np.unique(labels, return_index=True)[1]
    # A virtual node N joined to one vehicle of each group makes one spanning tree.
    coo_w = sp.coo_array(W)
    forest = sp.csr_array((np.ones(coo_w.nnz + roots.size),
                           (np.concatenate([coo_w.row, np.full(roots.size, N)]),
                            np.concatenate([coo_w.col, roots]))), shape=(N + 1, N + 1))
    _, predecessors = breadth_first_order(forest, N, directed=False,
                                          return_predecessors=True)
    parent = predecessors[:N].astype(np.int64)
    increment = np.zeros(N + 1)
    attached = parent != N
    increment[:N][attached] = R[np.flatnonzero(attached), parent[attached]]
    ancestor = np.concatenate([parent, [N]])
    phi = increment.copy()
    # Pointer jumping: phi becomes the sum of increments up to the root in log2(depth) steps.
    while np.any(ancestor[:N] != N):
        phi = phi + phi[ancestor]
        ancestor = ancestor[ancestor]
    phi = phi[:N]
    row_of_entry = np.repeat(np.arange(N), np.diff(W.indptr))
    mismatch = np.abs(phi[row_of_entry] - phi[W.indices] - half_log)
    scale = 1.0 + float(np.max(np.abs(phi))) + float(np.max(np.abs(half_log)))
    if mismatch.size and float(mismatch.max()) > 1e-10 * scale:
        return None
    return phi


def grounded_vehicles(L, ground):
    """Boolean mask of the vehicles from which a directed path of positive gains reaches a reference.

    `L` is a grounded Laplacian (sparse, off-diagonal ``-k_ij <= 0``) and `ground` its row sums
    (the gains to reference neighbours).  Vehicle ``i`` looks at ``j`` when ``L[i, j] < 0``; a
    breadth-first search from a virtual reference node over the reversed edges finds every
    vehicle whose information reaches a reference.  Only those are asymptotically stable
    together: ``L`` is nonsingular exactly when every vehicle is grounded (``L`` is an
    M-matrix; a set of vehicles that looks only at itself has zero row sums on its block).
    """
    N = L.shape[0]
    coo = sp.coo_array(L)
    edge = (coo.row != coo.col) & (coo.data < 0)
    rooted = np.flatnonzero(np.asarray(ground) > 0)
    # Edges reversed (j -> i when i looks at j), and the virtual node N -> every grounded i.
    rows = np.concatenate([coo.col[edge], np.full(rooted.size, N)])
    cols = np.concatenate([coo.row[edge], rooted])
    graph = sp.csr_array((np.ones(rows.size), (rows, cols)), shape=(N + 1, N + 1))
    reached = breadth_first_order(graph, N, directed=True, return_predecessors=False)
    mask = np.zeros(N + 1, dtype=bool)
    mask[reached] = True
    return mask[:N]


def split_axis(op):
    """The diagonal blocks of a tridiagonal axis operator cut at its one-directional edges.

    Where ``upper[a] * lower[a] == 0`` (a zero gain in at least one direction of the edge
    ``a -- a+1``) the operator is block triangular across that edge, so its spectrum is the
    union of the spectra of the blocks between such edges.  Each block is again an
    :class:`AxisOperator` whose off-diagonals are all nonzero (symmetrizable, hence
    diagonalizable with real eigenvalues) and whose ``ground`` is its row sums: the gains to
    reference neighbours plus those to vehicles outside the block.  A predecessor-following
    axis splits into 1 x 1 blocks, its diagonal: the exact spectrum of a triangular matrix.

    Returns
    -------
    singles : ndarray
        The diagonal entries of the 1 x 1 blocks (each is an eigenvalue), in axis order.
    blocks : list of (int, AxisOperator)
        The larger blocks with their first position; without one-directional edges,
        ``[(0, op)]``.
    """
    upper = np.asarray(op.upper, dtype=float)
    lower = np.asarray(op.lower, dtype=float)
    diagonal = np.asarray(op.diagonal, dtype=float)
    cuts = np.flatnonzero(upper * lower == 0)
    if cuts.size == 0:
        return np.zeros(0), [(0, op)]
    ground = np.asarray(op.ground, dtype=float)
    bounds = np.concatenate([[0], cuts + 1, [diagonal.size]])
    sizes = np.diff(bounds)
    singles = diagonal[bounds[:-1][sizes == 1]]
    blocks = []
    for first, stop in zip(bounds[:-1][sizes > 1], bounds[1:][sizes > 1]):
        g = ground[first:stop].copy()
        if first > 0:
            g[0] += -lower[first - 1]        # the block's first vehicle toward the one before
        if stop < diagonal.size:
            g[-1] += -upper[stop - 1]        # the block's last vehicle toward the one after
        blocks.append((int(first), type(op)(lower[first:stop - 1], diagonal[first:stop],
                                            upper[first:stop - 1], g)))
    return singles, blocks


def is_directed_axis(op):
    """Whether an axis operator has an edge with a zero gain in at least one direction."""
    return bool(np.any(np.asarray(op.upper) * np.asarray(op.lower) == 0))


def mmatrix_solve(weights, row_sums, rhs):
    """``X = L^{-1} rhs`` for a nonsingular M-matrix ``L``, componentwise accurate for ``rhs >= 0``.

    ``L = diag(row_sums + weights.sum(axis=1)) - weights`` (dense; `weights` nonnegative with a
    zero diagonal, `row_sums` nonnegative: a grounded Laplacian with its ground weights).
    Gaussian elimination written on the off-diagonals and the row sums (the Schur complements
    keep both nonnegative, ``w_ij += w_ik w_kj / p_k`` and ``g_i += w_ik g_k / p_k`` with pivot
    ``p_k = g_k + sum_(j>k) w_kj``) subtracts nothing, and neither do the triangular solves
    with a nonnegative right-hand side: every entry of ``X`` keeps its relative accuracy
    however small ``lambda_min(L)`` is (the algorithm of Alfa, Xue and Ye for M-matrices with
    known row sums).  Where plain LU loses ``log10 cond(L)`` digits, this loses none.
    """
    W = np.array(weights, dtype=float)
    g = np.array(row_sums, dtype=float)
    X = np.array(rhs, dtype=float)
    n = W.shape[0]
    np.fill_diagonal(W, 0.0)
    pivots = np.empty(n)
    for k in range(n):
        pivots[k] = g[k] + W[k, k + 1:].sum()
        factor = W[k + 1:, k] / pivots[k]                     # -L_ik / p_k >= 0
        W[k + 1:, k + 1:] += np.outer(factor, W[k, k + 1:])
        g[k + 1:] += factor * g[k]
        X[k + 1:] += np.outer(factor, X[k]) if X.ndim > 1 else factor * X[k]
    np.fill_diagonal(W, 0.0)    # the updates never meant to touch the (implicit) diagonal
    for k in range(n - 1, -1, -1):
        X[k] = (X[k] + W[k, k + 1:] @ X[k + 1:]) / pivots[k]
    return X
