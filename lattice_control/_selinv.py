"""The diagonal of the inverse of a sparse symmetric positive definite matrix.

:func:`inverse_diagonal` computes ``diag(A^{-1})`` of a sparse SPD ``A`` (a grounded,
symmetric formation Laplacian) without forming ``A^{-1}``, by selected inversion:

1. *Ordering*: nested dissection.  A node set is split by a separator (the middle
   coordinate plane of its longest extent when lattice coordinates are given, otherwise the
   middle level of a breadth-first search from a pseudo-peripheral node); any edge that still
   joins the two halves moves its endpoint into the separator, so the halves are
   disconnected whatever the graph.  Sets of at most `leaf` nodes are not split.  The
   elimination order is the postorder of this tree (each subtree's nodes consecutive, a
   separator after both of its halves).
2. *Factorisation*: multifrontal Cholesky ``A = R R^T`` with dense numpy fronts.  The front
   of tree node ``t`` holds its own variables ``I`` and its boundary ``B`` (the neighbours of
   its subtree that are eliminated later, all in ancestor separators); its rows of ``A`` and
   the update matrices of its children are assembled into it, ``R_II = chol(F_II)``,
   ``R_BI = F_BI R_II^{-T}`` and the update ``F_BB - R_BI R_BI^T`` goes to the parent.
3. *Selected inversion* (Takahashi, Fagan and Chen 1973; Erisman and Tinney 1975), from the
   root down: with ``W = R_BI R_II^{-1}`` and ``Z = A^{-1}``,

       Z_BI = -Z_BB W,     Z_II = R_II^{-T} R_II^{-1} - W^T Z_BI,

   where ``Z_BB`` is read from the parent's front (``B`` lies in the parent's front).  Only
   the entries of ``Z`` on the fronts are formed: the diagonal of ``A^{-1}`` is the diagonal
   of the ``Z_II`` blocks.

Why selected inversion rather than exact sparse solves: ``N`` solves with one sparse LU
cost ``O(N nnz(R))`` (hours at ``N = 10^6``), while the recurrences above cost about as
much as the factorisation itself: ``O(N^{3/2})`` flops for a 2-D lattice and ``O(N^2)``
for a 3-D one, in dense level-3 BLAS on the large fronts near the root.  It is exact
(no sampling or truncation), and backward stable as Cholesky is: the computed diagonal
is relatively accurate to about ``eps cond(A)``.

The loops run with one BLAS thread (:mod:`lattice_control._threads`): all but a few fronts
near the root are small (a few hundred unknowns), and a multithreaded pool makes such loops
many times slower on a shared machine (measured 35 times slower in CPU time on two loaded
cores); the largest fronts of a 10^6-unknown 2-D problem have only about 1500 unknowns.

Examples
--------
>>> import numpy as np
>>> import scipy.sparse as sp
>>> from lattice_control._selinv import inverse_diagonal
>>> A = sp.diags_array([[-1.0] * 9, [2.5] * 10, [-1.0] * 9], offsets=[-1, 0, 1],
...                    format='csr')
>>> bool(np.allclose(inverse_diagonal(A, leaf=3), np.diag(np.linalg.inv(A.toarray())),
...                  rtol=1e-13, atol=0))
True
"""

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
from scipy.linalg.blas import dsyrk, dtrsm
from scipy.linalg.lapack import dpotrf, dpotri

from ._threads import small_dense_loop

__all__ = []

#: Node sets of at most this many nodes are not split: one dense front each.  Smaller
#: leaves mean more Python-level fronts; larger ones more flops in their dense Cholesky.
LEAF = 128


class _Tree:
    """The separator tree in postorder: node ``t`` owns the variables ``lo[t]:hi[t]`` of
    the elimination order, its subtree the variables ``first[t]:hi[t]``."""

    def __init__(self):
        self.lo, self.hi, self.first, self.children = [], [], [], []

    def add(self, lo, hi, first, children):
        self.lo.append(lo)
        self.hi.append(hi)
        self.first.append(first)
        self.children.append(children)
        return len(self.lo) - 1


def _neighbours(indptr, indices, rows):
    """Column indices of the given CSR rows, concatenated, and the row of each."""
    starts, stops = indptr[rows], indptr[rows + 1]
    counts = stops - starts
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=indices.dtype), np.zeros(0, dtype=np.int64)
    owner = np.repeat(np.arange(rows.size), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return indices[starts[owner] + offsets], owner


def _bfs_levels(pattern, nodes):
    """A breadth-first level of each of `nodes` (from a pseudo-peripheral node), as floats."""
    sub = pattern[nodes][:, nodes]
    levels = np.full(nodes.size, -1.0)
    # Components one at a time, numbered on past each other so that no level set of one
    # component shares a value with another.
    offset = 0.0
    while np.any(levels < 0):
        start = int(np.flatnonzero(levels < 0)[0])
        for _ in range(2):     # the farthest node of a BFS is a pseudo-peripheral start
            distance = csgraph.shortest_path(sub, unweighted=True, indices=start,
                                             directed=False)
            reached = np.isfinite(distance)
            start = int(np.flatnonzero(reached)[np.argmax(distance[reached])])
        levels[reached] = distance[reached] + offset
        offset = float(levels.max()) + 2.0
    return levels[:, None]


def _split(nodes, coordinates, pattern, indptr, indices, side):
    """``(left, right, separator)`` of `nodes`, or None when they cannot be split."""
    points = coordinates[nodes] if coordinates is not None else _bfs_levels(pattern, nodes)
    extent = points.max(axis=0) - points.min(axis=0)
    axis = int(np.argmax(extent))
    if extent[axis] <= 0:
        return None
    values = points[:, axis]
    middle = np.sort(values)[values.size // 2]
    if middle == values.min():
        # Too few distinct values below the median: cut just above the smallest one.
        middle = np.min(values[values > middle])
    left, right = nodes[values < middle], nodes[values > middle]
    separator = nodes[values == middle]
    # Edges that jump the plane (any graph, or level sets of a BFS with cross edges) put
    # their left endpoint into the separator.
    side[right] = 2
    columns, owner = _neighbours(indptr, indices, left)
    crossing = np.zeros(left.size, dtype=bool)
    crossing[owner[side[columns] == 2]] = True
    side[right] = 0
    if np.any(crossing):
        separator = np.sort(np.concatenate([separator, left[crossing]]))
        left = left[~crossing]
    if left.size == 0 or right.size == 0:
        return None
    return left, right, separator


def _dissect(A, coordinates, leaf):
    """Elimination order and separator tree of nested dissection (module docstring)."""
    n = A.shape[0]
    pattern = sp.csr_matrix((np.ones(A.nnz), A.indices, A.indptr), shape=A.shape)
    indptr, indices = A.indptr, A.indices
    side = np.zeros(n, dtype=np.int8)
    order = np.empty(n, dtype=np.int64)
    tree = _Tree()
    position = 0

    def build(nodes):
        nonlocal position
        first = position
        parts = _split(nodes, coordinates, pattern, indptr, indices, side) \
            if nodes.size > leaf else None
        children = []
        if parts is not None:
            left, right, own = parts
            children = [build(left), build(right)]
        else:
            own = nodes
        lo = position
        order[lo:lo + own.size] = own
        position += own.size
        return tree.add(lo, position, first, children)

    build(np.arange(n))
    return order, tree


def _symbolic(P, tree):
    """Boundary (sorted indices in elimination order) of every tree node, bottom-up."""
    boundary = []
    for t in range(len(tree.lo)):
        lo, hi = tree.lo[t], tree.hi[t]
        pieces = [P.indices[P.indptr[lo]:P.indptr[hi]]]
        pieces += [boundary[c] for c in tree.children[t]]
        merged = np.unique(np.concatenate(pieces)) if pieces else np.zeros(0, np.int64)
        boundary.append(merged[merged >= hi])
    return boundary


def _front_index(lo, hi, boundary, wanted):
    """Positions of the variables `wanted` in the front ``[lo:hi] + boundary``."""
    inside = wanted < hi
    return np.where(inside, wanted - lo, (hi - lo) + np.searchsorted(boundary, wanted))


@small_dense_loop
def inverse_diagonal(A, coordinates=None, *, leaf=LEAF):
    """``diag(A^{-1})`` of a sparse symmetric positive definite `A` by selected inversion.

    Parameters
    ----------
    A : scipy.sparse matrix or array, shape (n, n)
        Symmetric positive definite (only its pattern and values are read; symmetry is the
        caller's to check).
    coordinates : array_like, shape (n, k), optional
        Geometric coordinates of the unknowns (integer lattice coordinates): nested
        dissection cuts along planes of them.  None: breadth-first level sets of the graph.
    leaf : int, optional
        Node sets of at most this size are one dense front.

    Returns
    -------
    numpy.ndarray, shape (n,)
        The diagonal of ``A^{-1}``.

    Raises
    ------
    numpy.linalg.LinAlgError
        When a front is not positive definite (`A` is not SPD).
    """
    A = sp.csr_matrix(A, dtype=float)
    n = A.shape[0]
    if n == 0:
        return np.zeros(0)
    if coordinates is not None:
        coordinates = np.asarray(coordinates, dtype=float).reshape(n, -1)
    order, tree = _dissect(A, coordinates, leaf)
    P = A[order][:, order].tocsr()
    P.sort_indices()
    boundary = _symbolic(P, tree)
    count = len(tree.lo)

    # Multifrontal Cholesky, children before parents (the tree is in postorder).  Only the
    # lower triangles of the fronts and update matrices are kept up to date: the index maps
    # of the extend-add are increasing, so lower triangles map onto lower triangles.
    factors = [None] * count
    updates = [None] * count
    for t in range(count):
        lo, hi, bound = tree.lo[t], tree.hi[t], boundary[t]
        own, size = hi - lo, hi - lo + bound.size
        front = np.zeros((size, size), order='F')
        start, stop = P.indptr[lo], P.indptr[hi]
        columns, values = P.indices[start:stop], P.data[start:stop]
        rows = np.repeat(np.arange(own), np.diff(P.indptr[lo:hi + 1]))
        later = columns >= lo
        rows, columns, values = rows[later], columns[later], values[later]
        local = _front_index(lo, hi, bound, columns)
        front[local, rows] = values
        for c in tree.children[t]:
            index = _front_index(lo, hi, bound, boundary[c])
            front[np.ix_(index, index)] += updates[c]
            updates[c] = None
        if own == 0:
            updates[t] = front
            continue
        pivot, info = dpotrf(front[:own, :own], lower=1, clean=1, overwrite_a=1)
        if info != 0:
            raise np.linalg.LinAlgError(
                f"A must be symmetric positive definite; the Cholesky factorisation of a "
                f"front failed (LAPACK dpotrf info={info})")
        if bound.size:
            # R_BI = F_BI R_II^{-T}, then the lower triangle of F_BB - R_BI R_BI^T.
            coupling = dtrsm(1.0, pivot, front[own:, :own], side=1, lower=1, trans_a=1)
            updates[t] = dsyrk(-1.0, coupling, beta=1.0, c=front[own:, own:], lower=1,
                               overwrite_c=1)
        else:
            coupling = np.zeros((0, own))
        factors[t] = (pivot, coupling)

    # Selected inversion from the root down: Z_BB from the parent's front.
    parent = np.full(count, -1)
    for t in range(count):
        for c in tree.children[t]:
            parent[c] = t
    diagonal = np.empty(n)
    inverse = [None] * count
    remaining = [len(c) for c in tree.children]
    for t in range(count - 1, -1, -1):
        lo, hi, bound = tree.lo[t], tree.hi[t], boundary[t]
        own = hi - lo
        p = parent[t]
        if p >= 0:
            index = _front_index(tree.lo[p], tree.hi[p], boundary[p], bound)
            zbb = inverse[p][np.ix_(index, index)]
            remaining[p] -= 1
            if remaining[p] == 0:
                inverse[p] = None
        else:
            zbb = np.zeros((0, 0))
        if own == 0:
            inverse[t] = zbb
            continue
        pivot, coupling = factors[t]
        factors[t] = None
        # W = R_BI R_II^{-1}; Z_BI = -Z_BB W; Z_II = (R_II R_II^T)^{-1} + W^T Z_BB W.
        w = dtrsm(1.0, pivot, coupling, side=1, lower=1) if bound.size else None
        zii, _ = dpotri(pivot, lower=1, overwrite_c=1)
        zii = np.tril(zii)
        zii += np.tril(zii, -1).T
        if bound.size:
            zbi = zbb @ w
            zii += w.T @ zbi
            zbi = -zbi
            if tree.children[t]:
                z = np.empty((own + bound.size,) * 2)
                z[:own, :own] = zii
                z[own:, :own] = zbi
                z[:own, own:] = zbi.T
                z[own:, own:] = zbb
                inverse[t] = z
        elif tree.children[t]:
            inverse[t] = zii
        diagonal[order[lo:hi]] = np.diagonal(zii)
    return diagonal
