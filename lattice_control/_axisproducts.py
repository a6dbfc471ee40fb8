"""Per-axis products on the lattice-shaped array: the modal transforms of separable formations.

A separable formation's eigenvector matrices are Kronecker products ``kron_d M_d`` of one
matrix per lattice axis (:mod:`lattice_control._spectral`).  :func:`_ttm` applies such a
product to an array shaped like the lattice (a trailing time axis allowed) one axis at a time;
:class:`_Gather` forms only chosen rows of it (the outputs of chosen vehicles) and
:class:`_Scatter` its transpose on chosen inputs, without the N x N matrix.
"""

import math

import numpy as np

from ._threads import blas_threads_for

__all__ = []

# Largest per-prefix rows of an output contraction (bytes; beyond, full products).
_HEAD_BYTES = 2 ** 28


def _ttm(array, matrices, first_axis):
    """Apply ``matrices[d]`` to axis ``first_axis + d`` of `array` (tensor-times-matrix).

    Each product is one (batched) matrix multiplication on a reshaped view.  Where the axes
    after ``axis`` hold few values (the time axis of a chunk), the ``lead`` products
    ``(m x n) (n x trail)`` of a batch would each read the whole matrix for a few columns:
    the axis is then moved to the front (one copy) for a single large product (measured 7
    times faster for ``m = n = 1000``, ``trail = 2``).  Large products keep every BLAS
    thread, small ones run on one (:func:`lattice_control._threads.blas_threads_for`).
    """
    shape = array.shape
    for d, matrix in enumerate(matrices):
        axis = first_axis + d
        lead, trail = math.prod(shape[:axis]), math.prod(shape[axis + 1:])
        m, n = matrix.shape
        if trail == 1 or lead == 1 or 2 * trail < m:
            with blas_threads_for(lead * trail * m * n):       # one product
                if trail == 1:
                    array = array.reshape(lead, n) @ matrix.T
                elif lead == 1:
                    array = matrix @ array.reshape(n, trail)
                else:
                    moved = np.ascontiguousarray(
                        np.swapaxes(array.reshape(lead, n, trail), 0, 1))
                    array = np.swapaxes((matrix @ moved.reshape(n, lead * trail)).reshape(
                        m, lead, trail), 0, 1)
        else:
            with blas_threads_for(trail * m * n):              # `lead` products of this size
                array = np.matmul(matrix, array.reshape(lead, n, trail))
        shape = shape[:axis] + (m,) + shape[axis + 1:]
        array = array.reshape(shape)
    return array


def _levels(coords):
    """Per axis d, the distinct prefixes ``coords[:, :d+1]``: (first index, inverse, parent).

    ``parent[s]`` numbers prefix ``s`` without its last entry among the level ``d - 1``
    prefixes; prefixes are sorted, so parents are nondecreasing.
    """
    levels = []
    for d in range(coords.shape[1]):
        _, first, inverse = np.unique(coords[:, :d + 1], axis=0, return_index=True,
                                      return_inverse=True)
        inverse = inverse.reshape(-1)
        parent = None if d == 0 else levels[d - 1][1][first]
        levels.append((first, inverse, parent))
    return levels


def _plan_cost(levels, shape):
    """Multiply-adds per time of the axis-by-axis contraction (versus ``N * sum(shape)``)."""
    return sum(levels[d][0].size * math.prod(shape[d:]) for d in range(len(shape)))


def _full_products(levels, shape):
    """Whether full per-axis products beat the contraction on distinct prefixes.

    They do when they cost fewer multiply-adds, or when the contraction's per-prefix rows
    (``sum_d #prefixes_d * n_d`` values) would exceed ``_HEAD_BYTES``.
    """
    heads = sum(level[0].size * n for level, n in zip(levels, shape))
    return (math.prod(shape) * sum(shape) <= _plan_cost(levels, shape)
            or 8 * heads > _HEAD_BYTES)


class _Gather:
    """Rows ``(kron_d M_d) z`` at chosen multi-indices, for a chunk of vectors ``z``.

    `z` is time-last, shaped ``(*shape, chunk)``.  With few rows, axis 0 is contracted against
    the distinct first coordinates (one matrix product), then each later axis against the
    distinct prefixes (cost ``~ N * #distinct first coordinates`` per time); with many rows,
    full per-axis products and a gather (``N * sum_d m_d``).
    """

    def __init__(self, matrices, coords, shape):
        self.matrices = matrices
        self.shape = shape
        self.count = coords.shape[0]
        if self.count == 0:
            return
        self.flat = np.ravel_multi_index(tuple(coords.T), shape)
        self.levels = _levels(coords)
        self.dense = _full_products(self.levels, shape)
        # The per-prefix rows (len(coords) x n_D on the last axis) serve only the contraction;
        # the full products never read them.
        self.heads = None if self.dense else [
            matrices[d][coords[level[0], d]] for d, level in enumerate(self.levels)]

    def __call__(self, Z, time_last=False):
        """`Z` is (chunk, *shape), or (*shape, chunk) if `time_last`; returns (len, chunk)."""
        chunk = Z.shape[-1] if time_last else Z.shape[0]
        if self.count == 0:
            return np.zeros((0, chunk))
        if self.dense:
            if not time_last:
                Z = np.ascontiguousarray(Z.reshape(chunk, -1).T).reshape(self.shape + (chunk,))
            return _ttm(Z, self.matrices, 0).reshape(-1, chunk)[self.flat]
        if time_last:
            Z = np.ascontiguousarray(Z.reshape(-1, chunk).T)
        # One matrix product per time with the distinct first coordinates' rows, then the
        # later axes on the (small) distinct prefixes.
        with blas_threads_for(self.heads[0].size * (Z.size // chunk)):
            Y = np.matmul(self.heads[0], Z.reshape(chunk, self.shape[0], -1))
        with blas_threads_for(0):
            for d in range(1, len(self.shape)):
                Y = Y.reshape(chunk, Y.shape[1], self.shape[d], -1)[:, self.levels[d][2]]
                Y = np.matmul(self.heads[d][None, :, None, :], Y)[:, :, 0]
        return Y.reshape(chunk, -1)[:, self.levels[-1][1]].T


class _Scatter:
    """``(kron_d M_d^T) E u`` for inputs ``u`` at chosen multi-indices (_Gather transposed)."""

    def __init__(self, matrices, coords, shape):
        self.transposed = [m.T for m in matrices]
        self.shape = shape
        self.flat = np.ravel_multi_index(tuple(coords.T), shape)
        self.levels = _levels(coords)
        self.dense = _full_products(self.levels, shape)
        if not self.dense:
            self.heads = [matrices[d][coords[level[0], d]]
                          for d, level in enumerate(self.levels)]
            self.starts = [None] + [
                np.flatnonzero(np.r_[True, level[2][1:] != level[2][:-1]])
                for level in self.levels[1:]]

    def __call__(self, U):
        """`U` is (len(coords), chunk); returns (*shape, chunk)."""
        chunk = U.shape[1]
        if self.dense:
            box = np.zeros((math.prod(self.shape), chunk))
            box[self.flat] = U
            return _ttm(box.reshape(self.shape + (chunk,)), self.transposed, 0)
        Y = U[self.levels[-1][0]]
        for d in range(len(self.shape) - 1, 0, -1):
            terms = self.heads[d][:, :, None] * Y.reshape(Y.shape[0], 1, -1)
            Y = np.add.reduceat(terms, self.starts[d], axis=0)
        with blas_threads_for(self.heads[0].size * (Y.size // Y.shape[0])):
            F = self.heads[0].T @ Y.reshape(Y.shape[0], -1)
        return F.reshape(self.shape + (chunk,))
