"""The Kronecker-sum structure of separable formations, and the one rightmost ordering.

A separable formation (:attr:`Formation.is_separable`) has ``L = L_1 (+) ... (+) L_D``, a
Kronecker sum of 1-D tridiagonal axis operators (:meth:`Formation.axis_operators`): its
eigenvalues are the sums ``mu_1[i_1] + ... + mu_D[i_D]`` of the axis eigenvalues and its
eigenvectors the Kronecker products of the axis eigenvectors.  Every analysis that uses this
structure (margins, norms, responses, the PDE comparison, gain design) calls the routines
here, which take the relatively accurate 1-D spectra from :mod:`lattice_control._spectral`:

* :func:`axis_smallest` / :func:`axis_least` — the smallest eigenvalues of one axis, also for
  an ungrounded (Neumann-Neumann) axis, whose least eigenvalue is exactly 0;
* :func:`least_eigenvalue` and :func:`smallest_sums` — ``lambda_min(L)`` and the ``k``
  smallest Kronecker sums, without forming the ``N`` sums;
* :func:`axis_perron` — the Perron pair of one axis (its least eigenvalue and the positive
  eigenvector of the symmetrized operator, with the log-scale that maps it back);
* :func:`rightmost_order` — the ordering of closed-loop eigenvalues every analysis reports.

Directed axes
-------------
An axis with a zero gain in one direction of some edge (:func:`is_directed_axis`:
predecessor following, ``eps = k0``) is block triangular across that edge and typically not
diagonalizable (a predecessor-following axis is one Jordan block).  Its spectrum is still
exact: the union of the spectra of the diagonal blocks between such edges
(:func:`lattice_control._spectral.split_axis`), each a symmetrizable tridiagonal M-matrix,
solved by the same relatively accurate routines (a 1 x 1 block is its diagonal entry).  The
eigenvalues of a Kronecker sum are the sums of the axis eigenvalues whether or not the axes
are diagonalizable (Schur triangularise each axis), so :func:`axis_smallest`,
:func:`axis_least`, :func:`least_eigenvalue` and :func:`smallest_sums` stay exact.  What
needs an eigenvector basis (:func:`axis_perron`, modal expansions) refuses such axes with
:class:`~lattice_control.exceptions.MethodNotApplicableError`.

Ordering
--------
Eigenvalues are ordered by real part, descending ("rightmost first").  Neighbouring real
parts that agree to ``TIE_RTOL`` times the larger modulus of the two eigenvalues count as
equal, so that rounding does not scatter a cluster (the complex pairs at ``-b/2`` of a
uniformly damped formation all share one real part), while slow eigenvalues of a stiff
spectrum (``~1e-8`` beside fast ones at ``-1e7``) keep their order; inside a cluster the
smaller ``|imag|`` comes first (frequencies tie by the same local rule), and of a conjugate
pair the member with positive imaginary part.
"""

import numpy as np
import scipy.linalg as la
from scipy.linalg.lapack import dpttrs

from . import _spectral
from ._formation import AxisOperator
from .exceptions import MethodNotApplicableError

__all__ = []

#: Relative tolerance on real parts below which two eigenvalues tie in the rightmost order.
TIE_RTOL = 1e-12


def rightmost_order(values):
    """Indices that sort `values` rightmost first, with the tie rule of the module docstring."""
    values = np.asarray(values, dtype=complex).ravel()
    if values.size == 0:
        return np.zeros(0, dtype=np.intp)
    order = np.argsort(-values.real, kind='stable')
    ordered = values[order]
    cluster = _bands(-ordered.real, np.abs(ordered))
    # Frequencies are grouped to the same relative precision, so that the two members of a
    # computed conjugate pair (equal |imag| only up to rounding) stay upper-member first.
    frequency = np.abs(ordered.imag)
    by_frequency = np.argsort(frequency, kind='stable')
    band = np.empty(values.size, dtype=np.intp)
    band[by_frequency] = _bands(frequency[by_frequency], np.abs(ordered[by_frequency]))
    inner = np.lexsort((-ordered.real, -ordered.imag, band, cluster))
    return order[inner]


def _bands(ascending, modulus):
    """Group labels of an ascending sequence: a new group where a step exceeds ``TIE_RTOL``
    times the larger modulus of the two neighbours (a local, scale-free tie)."""
    step = np.diff(ascending)
    local = TIE_RTOL * np.maximum(modulus[:-1], modulus[1:])
    return np.concatenate([[0], np.cumsum(step > local)])


def sort_rightmost(values):
    """`values` as a flat complex array, rightmost first (see :func:`rightmost_order`)."""
    values = np.asarray(values, dtype=complex).ravel()
    return values[rightmost_order(values)]


def is_symmetric_axis(op):
    """Whether a 1-D axis operator is symmetric (equal gains both ways on every edge)."""
    return np.array_equal(np.asarray(op.upper), np.asarray(op.lower))


def is_directed_axis(op):
    """Whether an axis operator has an edge looked along in one direction only (or neither)."""
    return _spectral.is_directed_axis(op)


def is_directed(operators):
    """Whether any of the axis operators is directed (:func:`is_directed_axis`)."""
    return any(is_directed_axis(op) for op in operators)


def refuse_directed(operators, what, instead):
    """Raise MethodNotApplicableError when an axis is directed: `what` needs eigenvectors.

    `instead` names what to use (a method, or an analysis that stays exact).
    """
    for axis, op in enumerate(operators):
        if is_directed_axis(op):
            raise MethodNotApplicableError(
                f"{what} needs a basis of eigenvectors of every axis operator, but axis {axis} "
                "has a zero gain in one direction (a one-directional or predecessor-following "
                "axis: L is not diagonalizable); " + instead)


def is_grounded_axis(op):
    """Whether some vehicle of the axis sees a reference (nonzero row sums)."""
    return bool(np.any(np.asarray(op.ground) > 0))


def axis_smallest(op, count):
    """The `count` smallest eigenvalues of one axis operator, ascending, relatively accurate.

    Exact for directed axes too (the union over the blocks of :func:`_spectral.split_axis`).
    """
    count = min(count, op.size)
    if is_directed_axis(op):
        singles, blocks = _spectral.split_axis(op)
        if singles.size > count:
            singles = np.partition(singles, count - 1)[:count]
        values = np.concatenate([singles] + [axis_smallest(block, count)
                                             for _, block in blocks])
        return np.sort(values)[:count]
    if is_grounded_axis(op):
        return _spectral.axis_smallest_eigenvalues(op, count)
    values = np.zeros(count)
    if count > 1:
        values[1:] = _spectral.axis_smallest_eigenvalues(_difference_operator(op), count - 1)
    return values


def axis_least(op):
    """The least eigenvalue of one axis operator: relatively accurate, exactly 0 if ungrounded.

    An ungrounded axis operator has zero row sums, so the constant vector is an exact null
    vector (and all its eigenvalues are real and nonnegative).
    """
    if is_directed_axis(op):
        singles, blocks = _spectral.split_axis(op)
        candidates = [axis_least(block) for _, block in blocks]
        if singles.size:
            candidates.append(float(singles.min()))
        return min(candidates)
    if not is_grounded_axis(op):
        return 0.0
    return float(_spectral.axis_smallest_eigenvalues(op, 1)[0])


def least_eigenvalue(operators):
    """``lambda_min(L)`` of the Kronecker sum of `operators` (no N-sized array)."""
    return sum(axis_least(op) for op in operators)


def _difference_operator(op):
    """The grounded operator whose spectrum is that of an ungrounded ``L_d`` without its 0.

    With no reference across the axis the rows of ``L_d`` sum to zero: 0 is its smallest
    eigenvalue (eigenvector ones) and ``L_d = E D`` with the difference map
    ``(D x)_a = x_{a+1} - x_a``.  ``D E`` has the other eigenvalues, and its transpose is a
    tridiagonal M-matrix with nonnegative row sums (``f_0`` and ``g_{m-2}`` at its ends), so
    the accurate grounded solver gives them to a few ulps relative, as for grounded axes.
    """
    forward = -np.asarray(op.upper, dtype=float)      # f_a: vehicle a toward a + 1
    backward = -np.asarray(op.lower, dtype=float)     # g_a: vehicle a + 1 toward a
    ground = np.zeros(forward.size)
    ground[0] += forward[0]
    ground[-1] += backward[-1]
    return AxisOperator(lower=-forward[1:], diagonal=forward + backward, upper=-backward[:-1],
                        ground=ground)


def smallest_sums(per_axis, count):
    """The `count` smallest sums ``a_1[i_1] + ... + a_D[i_D]`` of ascending arrays.

    For two ascending arrays the `count` smallest pairwise sums lie among the pairs with
    ``(i + 1) (j + 1) <= count`` (each pair is preceded by ``(i+1)(j+1)`` no larger sums),
    so only ``O(count log count)`` candidates are formed per axis.
    """
    total = np.zeros(1)
    for values in per_axis:
        values = np.asarray(values[:count], dtype=float)
        rows = np.arange(min(total.size, count))
        counts = np.minimum(count // (rows + 1), values.size)
        starts = np.cumsum(counts) - counts
        row_index = np.repeat(rows, counts)
        col_index = np.arange(int(counts.sum())) - np.repeat(starts, counts)
        sums = total[row_index] + values[col_index]
        if sums.size > count:
            sums = np.partition(sums, count - 1)[:count]
        total = np.sort(sums)
    return total


def axis_perron(op):
    """``(mu_min, q, log_scale)``: the Perron pair of one axis operator.

    ``mu_min`` is the least eigenvalue (relatively accurate, 0 for an ungrounded axis) and
    ``q`` the unit, positive eigenvector of the symmetrized ``T = S L_d S^{-1}``,
    ``S = diag(exp(log_scale))``; ``L_d``'s right eigenvector is ``exp(-log_scale) q`` and its
    left one ``exp(log_scale) q`` (kept as logarithms: ``S`` may overflow).
    """
    m = op.size
    if m == 1:
        return float(op.diagonal[0]), np.ones(1), np.zeros(1)
    refuse_directed([op], "the Perron pair (least eigenvalue with its left and right "
                          "eigenvectors)", "the least eigenvalue alone is exact (axis_least)")
    diagonal, off, log_scale = _spectral.symmetrize(op)
    if not is_grounded_axis(op):
        # Zero row sums: the constant vector is the exact null vector of L_d itself.
        q = np.exp(log_scale - log_scale.max())
        return 0.0, q / np.linalg.norm(q), log_scale
    _, q = la.eigh_tridiagonal(diagonal, off, select='i', select_range=(0, 0))
    d, e = _spectral.ldl_factor(op)
    for _ in range(2):   # inverse iteration with the accurate factors sharpens q
        q = dpttrs(d, e, q)[0]
        q /= np.linalg.norm(q)
    q = q[:, 0]
    return float(_spectral.axis_smallest_eigenvalues(op, 1)[0]), q * np.sign(q.sum()), \
        log_scale
