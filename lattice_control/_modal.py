"""Extrema of a per-mode quantity over the spectrum of a separable formation.

A structured formation (:func:`lattice_control._dynamics.modal_model`) decouples into one
scalar problem per eigenvalue ``lambda`` of ``L_p``, and its analyses are extrema over the
spectrum of a scalar function ``g(lambda)``: the rightmost real part of the mode's roots
(the stability margin), the shortest delay at which a mode crosses the imaginary axis (the
delay margin), the peak gain of the modal transfer (the H-infinity norm when ``L_p`` is
normal).  The spectrum of a separable ``L_p`` is the set of Kronecker sums
``mu_1[i_1] + ... + mu_D[i_D]`` of the axis eigenvalues (all real: every axis operator is
similar to a symmetric one), up to 10^9 of them.  :func:`spectrum_maximum` finds the
maximum of ``g`` over that set exactly, without forming it:

* up to :data:`ENUMERATE_MAX` eigenvalues it evaluates ``g`` on all of them;
* beyond, ``g`` is sampled on :data:`SAMPLES` points across ``[lambda_min, lambda_max]``
  (geometrically dense near ``lambda_min``, where the small eigenvalues crowd in relative
  terms).  Between consecutive local extrema ``g`` is monotone, so on each monotone piece
  its maximum over the discrete spectrum is at the spectrum point nearest the piece's top:
  the candidates are ``lambda_min``, ``lambda_max`` and, for each interior local maximum
  ``c`` above both ends, the largest Kronecker sum ``<= c`` and the smallest ``>= c``
  (:func:`nearest_sums`).  This is exact when the sampling resolves ``g``'s local extrema
  (``g`` is a smooth function of one variable; features narrower than the sampling step
  are the one failure mode, and would need a spectrum denser than that step anyway to
  matter less than the step's variation of ``g``).

The smallest eigenvalues of every axis are relatively accurate
(:func:`lattice_control._separable.axis_smallest`); the others carry absolute errors of
about ``eps ||L_d||``, which is what ``g`` can resolve there.
"""

import numpy as np
import scipy.linalg as la
from scipy.optimize import minimize_scalar

from . import _limits, _separable, _spectral

__all__ = []

# ENUMERATE_MAX (spectra with at most this many eigenvalues are enumerated) and
# NEAREST_SUMS_MAX (the sums of all axes but one are formed explicitly up to this many) are
# read from _limits, the one place of every size limit.
__getattr__ = _limits.forward(__name__, {'ENUMERATE_MAX': 'MODAL_ENUMERATE_MAX',
                                         'NEAREST_SUMS_MAX': 'MODAL_NEAREST_SUMS_MAX'})

#: Points at which ``g`` is sampled across the spectrum of a larger formation.
SAMPLES = 4097

#: Relatively accurate smallest eigenvalues kept per axis (the rest from a full solve).
ACCURATE_SMALLEST = 8


def axis_largest(op):
    """The largest eigenvalue of one axis operator (absolute accuracy ``eps ||L_d||``).

    A directed axis (:func:`_spectral.split_axis`) has the largest over its blocks.
    """
    if _separable.is_directed_axis(op):
        singles, blocks = _spectral.split_axis(op)
        return float(max([np.max(singles)] if singles.size else []
                         + [axis_largest(block) for _, block in blocks]))
    diagonal, off, _ = _spectral.symmetrize(op)
    if diagonal.size == 1:
        return float(diagonal[0])
    m = diagonal.size
    return float(la.eigh_tridiagonal(diagonal, off, eigvals_only=True, select='i',
                                     select_range=(m - 1, m - 1))[0])


def axis_spectrum(op):
    """All eigenvalues of one axis operator, ascending, the smallest relatively accurate.

    A directed axis has the union of its blocks' spectra (:func:`_spectral.split_axis`).
    """
    if _separable.is_directed_axis(op):
        singles, blocks = _spectral.split_axis(op)
        return np.sort(np.concatenate([singles] + [axis_spectrum(block)
                                                   for _, block in blocks]))
    values = np.sort(np.asarray(_spectral.axis_eigh(op), dtype=float))
    count = min(ACCURATE_SMALLEST, values.size)
    values[:count] = _separable.axis_smallest(op, count)
    return np.sort(values)


def spectrum_bounds(operators):
    """``(lambda_min, lambda_max)`` of the Kronecker sum of `operators`."""
    return (_separable.least_eigenvalue(operators),
            float(sum(axis_largest(op) for op in operators)))


def all_sums(per_axis):
    """Every Kronecker sum of the ascending arrays `per_axis`, sorted."""
    total = np.zeros(1)
    for values in per_axis:
        total = np.add.outer(total, np.asarray(values, dtype=float)).ravel()
    return np.sort(total)


def nearest_sums(per_axis, target):
    """``(below, above)``: the largest Kronecker sum ``<= target`` and the smallest
    ``>= target`` (``-inf`` / ``inf`` where there is none).

    The sums of all axes but the longest are formed (at most :data:`NEAREST_SUMS_MAX`),
    and the longest axis is searched for each of them.
    """
    per_axis = [np.asarray(values, dtype=float) for values in per_axis]
    longest = int(np.argmax([values.size for values in per_axis]))
    others = [values for d, values in enumerate(per_axis) if d != longest]
    count = int(np.prod([values.size for values in others])) if others else 1
    if count > _limits.MODAL_NEAREST_SUMS_MAX:
        raise ValueError(
            f"finding the eigenvalues nearest a point needs the {count} sums of all axes "
            f"but the longest, more than {_limits.MODAL_NEAREST_SUMS_MAX}")
    partial = all_sums(others) if others else np.zeros(1)
    axis = per_axis[longest]
    rest = target - partial
    index = np.searchsorted(axis, rest, side='right')
    below = np.where(index > 0, partial + axis[np.maximum(index - 1, 0)], -np.inf)
    index = np.searchsorted(axis, rest, side='left')
    above = np.where(index < axis.size, partial + axis[np.minimum(index, axis.size - 1)],
                     np.inf)
    return float(below.max()), float(above.min())


def sample_points(low, high, count=SAMPLES):
    """Sampling points of ``[low, high]``: half geometric from ``low``, half linear."""
    if high <= low:
        return np.array([low])
    linear = np.linspace(low, high, count // 2 + 1)
    start = max(low, high * 1e-14) if low > 0 else max(high * 1e-14, np.finfo(float).tiny)
    geometric = np.geomspace(start, high, count - count // 2) if start < high else []
    points = np.unique(np.concatenate([[low, high], linear, geometric]))
    return points[(points >= low) & (points <= high)]


def spectrum_maximum(operators, g, *, samples=SAMPLES, enumerate_max=None):
    """``(value, lam)``: the maximum of ``g`` over the eigenvalues of ``L = (+)_d L_d``.

    Parameters
    ----------
    operators : list of AxisOperator
        The axis operators of a separable formation.
    g : callable
        ``g(lam)`` for a 1-D float array, vectorized, returning a float array (``nan`` is
        not allowed).
    samples, enumerate_max : int, optional
        See the module docstring.

    Returns
    -------
    value : float
    lam : float
        An eigenvalue of ``L`` where the maximum is attained.
    """
    if enumerate_max is None:
        enumerate_max = _limits.MODAL_ENUMERATE_MAX
    sizes = [op.size for op in operators]
    total = int(np.prod(sizes, dtype=object))
    if total <= enumerate_max:
        spectrum = all_sums([axis_spectrum(op) for op in operators])
        values = np.asarray(g(spectrum), dtype=float)
        best = int(np.argmax(values))
        return float(values[best]), float(spectrum[best])
    low, high = spectrum_bounds(operators)
    ends = np.array([low, high])
    end_values = np.asarray(g(ends), dtype=float)
    points = sample_points(low, high, samples)
    values = np.asarray(g(points), dtype=float)
    threshold = end_values.max()
    interior = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])
                              & (values[1:-1] > threshold)) + 1
    candidates = [ends]
    if interior.size:
        spectra = [axis_spectrum(op) for op in operators]
        for i in interior:
            a, c0, b = points[i - 1], points[i], points[i + 1]
            found = minimize_scalar(lambda x: -float(np.asarray(g(np.array([x])))[0]),
                                    bounds=(a, b), method='bounded',
                                    options={'xatol': 1e-15 * max(abs(b), 1e-300)})
            peak = float(found.x) if found.success else c0
            below, above = nearest_sums(spectra, peak)
            candidates.append([x for x in (below, above) if np.isfinite(x)])
    candidates = np.unique(np.concatenate([np.asarray(c, dtype=float) for c in candidates]))
    candidate_values = np.asarray(g(candidates), dtype=float)
    best = int(np.argmax(candidate_values))
    return float(candidate_values[best]), float(candidates[best])
