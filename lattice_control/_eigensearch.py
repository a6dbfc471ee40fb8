"""Certified rightmost eigenvalues of a formation's closed loop (the sparse eigen-search).

:class:`_SparseSolver` finds the ``k`` rightmost eigenvalues of ``A = [[0, I], [-L, -B]]``
for one :class:`~lattice_control.Formation` and says whether it proved that none was
missed; :mod:`lattice_control.stability` holds the public functions and picks the method.
The paths, cheapest first:

* uniform damping, symmetrisable ``L``: Lanczos on the symmetrised ``T`` and Sylvester's
  inertia (:meth:`_SparseSolver._symmetric_smallest`);
* uniform damping, any grounded M-matrix ``L``, ``k = 1``: the Perron root of ``L`` and the
  field-of-values certificate (the comment above :func:`_two_sum`,
  :meth:`_SparseSolver._fov_margin`);
* otherwise: shift-invert Arnoldi on ``A`` through sparse LUs of ``s^2 I + s B + T``, a
  covering of the spectral enclosure, Rayleigh-quotient refinement and a count (Sylvester's
  inertia or the argument principle) whose cost is bounded by a multiple of the first
  Arnoldi run; an uncertified result carries the best lower bound on the margin proved.

The caller passes the size limits (the shift budget, the size below which a failed search
falls back to dense ``eig``) and the certificate's relative tolerance.

:class:`_PencilSolver` does the same for the follow-up models without delay (relative
velocity feedback, per-vehicle damping and lags, general graphs): shift-invert Arnoldi on the
matrix polynomial ``s^3 T + s^2 I + s D + K`` through sparse LUs of ``P(sigma)``, certified
by the Hurwitz test of the numerical range (the comment above the class).
"""

import math
import time

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from . import _limits, _separable, _spectral
from .exceptions import MarginNoConvergence
from ._threads import single_threaded_blas, small_dense_loop

__all__ = []

# Estimated relative error above which the sparse methods warn.
_SPARSE_WARN_RTOL = 1e-8
# ARPACK retries per shift.
_RETRIES = 2
# Backward error above which an ARPACK pair is not accepted as converged.
_RESIDUAL_TOL = 1e-8
# Backward error accepted of the Ritz pairs that are refined before they are returned (an
# eigenvalue next to the shift limits the others' accuracy to eps times its |1/(s - sigma)|).
_RITZ_TOL = 1e-6
# Rayleigh-quotient steps that refine each returned eigenvalue.
_REFINE_STEPS = 6
# The seed of the Krylov start vectors when no rng is given (reproducible results).
_DEFAULT_SEED = 1234
# Most LU factorisations of P(s) that one argument-principle count may use, and most
# wall time, in multiples of the first Krylov run (shift-invert Arnoldi) of the search.
_COUNT_MAX_FACTORISATIONS = 3000
_COUNT_TIME_FACTOR = 20
# ... but never less than this (small formations certify in well under it).
_COUNT_MIN_SECONDS = 10.0
# Relative accuracy (of the scale of T and B) assumed of the eigenvalue estimates that
# flatten the argument in a count.
_POLE_TRUST = 1e-9
# Unit eigenvectors of numerically equal values further apart than this are independent.
_INDEPENDENT = 1e-4


class _Incomplete(Exception):
    """Internal: a count shows eigenvalues that the shifts did not find."""


class _Unconverged(Exception):
    """Internal: ARPACK failed after its retries; `partial` holds the converged values."""

    def __init__(self, partial):
        super().__init__("ARPACK did not converge")
        self.partial = np.asarray(partial)


def _format_complex(z):
    return f"({z.real:.6g}{z.imag:+.6g}j)"


# -- ordering --------------------------------------------------------------------------------
@small_dense_loop
def _distinct(values, vectors, errors):
    """Indices of the distinct eigenvalues among `values`, multiple ones by eigenvectors.

    Values closer than their error estimates (and at least ``1e-9`` of the largest) form a
    cluster; its members are taken in order of increasing error, and one is kept when its
    unit eigenvector (a column of `vectors`) lies further than ``_INDEPENDENT`` from the span
    of those already kept.  Two numerically equal values are thus one eigenvalue unless their
    eigenvectors are independent.
    """
    values = np.asarray(values, dtype=complex)
    if values.size < 2:
        return np.arange(values.size)
    errors = np.asarray(errors, dtype=float)
    scale = max(float(np.max(np.abs(values))), 1e-300)
    radius = max(1e-9 * scale, 100 * float(np.max(errors)))
    pairs = cKDTree(np.column_stack([values.real, values.imag])).query_pairs(
        radius, output_type='ndarray')
    links = sp.coo_array((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                         shape=(values.size, values.size))
    _, cluster = connected_components(links, directed=False)
    keep = []
    for label in np.unique(cluster):
        members = np.flatnonzero(cluster == label)
        if members.size == 1:
            keep.append(members[0])
            continue
        basis = np.zeros((vectors.shape[0], 0), dtype=complex)
        for j in members[np.argsort(errors[members], kind='stable')]:
            v = vectors[:, j] / np.linalg.norm(vectors[:, j])
            r = v - basis @ (basis.conj().T @ v)
            size = np.linalg.norm(r)
            if size > _INDEPENDENT:
                keep.append(j)
                basis = np.column_stack([basis, r / size])
    return np.sort(np.array(keep, dtype=np.intp))


def _parity(permutation):
    """0 for an even permutation, 1 for an odd one (cycle count by pointer doubling)."""
    p = np.asarray(permutation, dtype=np.intp)
    n = p.size
    label, step = np.arange(n), p.copy()
    for _ in range(max(1, int(n).bit_length())):
        label = np.minimum(label, label[step])
        step = step[step]
    return int(n - np.count_nonzero(label == np.arange(n))) % 2


def _far_from(points, others, rtol):
    """The `points` further than `rtol` times their modulus from every one of `others`."""
    points = np.asarray(points, dtype=complex)
    others = np.asarray(others, dtype=complex)
    if points.size == 0 or others.size == 0:
        return points
    tree = cKDTree(np.column_stack([others.real, others.imag]))
    distance, _ = tree.query(np.column_stack([points.real, points.imag]))
    return points[distance > rtol * np.abs(points)]


def _segment_distance(a, b, points):
    """Distance from the segment ``[a, b]`` of the complex plane to the nearest of `points`."""
    d = b - a
    t = np.clip(((points - a) * np.conj(d)).real / (abs(d)**2), 0.0, 1.0)
    return float(np.min(np.abs(points - (a + t * d))))


def _from_log(log_magnitude, phase):
    """Entries ``exp(log_magnitude) * phase`` scaled so the largest modulus is 1."""
    with np.errstate(divide='ignore', invalid='ignore'):
        shifted = log_magnitude - np.max(log_magnitude)
    return np.exp(shifted) * phase


# -- the field-of-values certificate (uniform damping, any grounded M-matrix L) ------------
#
# With uniform damping b the closed-loop eigenvalues are the roots of s^2 + b s + lambda over
# the eigenvalues lambda of L.  The curve Re s = -sigma (0 < sigma < b/2) is the image of the
# parabola {lambda = v + c^2 / q + i c} with v = b sigma - sigma^2, q = (b - 2 sigma)^2: from
# s = -sigma + i w, lambda = -s^2 - b s = v + w^2 + i w (2 sigma - b).  Every lambda strictly
# right of it, in P(sigma) = {a + i c : a > v + c^2 / q}, has both roots left of -sigma, and
# P(sigma) is convex.
#
# Every eigenvalue of L is one of K = D L D^-1 for any positive diagonal D, so it lies in the
# field of values W(K) = {u^* K u : |u| = 1}, which lies in each half plane
# {a cos t + c sin t >= lambda_min(cos t H + sin t F)} with H = (K + K^T)/2, F = (K - K^T)/(2i)
# (the Hermitian parts of K and of e^{-it} K).  The Perron root lambda_1 of L (real, of least
# real part) has positive right and left vectors x and y; with d = sqrt(y / x), z = d x is a
# right eigenvector of K and of K^T, so that lambda_min(H) = lambda_1: the half plane at t = 0
# touches W(K) at lambda_1.  Lower bounds of lambda_min(cos t H + sin t F) cost one sparse
# product each, without a factorisation:
#
# * comparison matrix: for Hermitian M, u^* M u >= |u|^T M' |u| with M' = diag(Re M) - |offdiag
#   M| (a symmetric Z-matrix), and lambda_min(M') >= min_i (M' p)_i / p_i for any p > 0
#   (Collatz-Wielandt).  Here |M_ij| = cos t |H_ij| + e_ij with e_ij = sin^2 t S_ij^2 /
#   (sqrt(cos^2 t H_ij^2 + sin^2 t S_ij^2) + cos t |H_ij|) >= 0 (S = (K - K^T)/2), so with p = z
#   the bound is min_i (cos t (H z)_i / z_i - (E z)_i / z_i), and (H z)_i / z_i is the mean of
#   the quotients (L x)_i / x_i and (L^T y)_i / y_i, which Collatz-Wielandt also bounds:
#   lambda_1 in [min_i (L x)_i / x_i, max_i (L x)_i / x_i].
# * The quotients are evaluated in double-double arithmetic, with x and y carried as float
#   pairs (the ARPACK vector and one step of inverse iteration's correction): a float vector
#   alone leaves a residual of eps ||L|| next to lambda_1 ~ ||L|| / n^2, which would bound the
#   certificate at eps n^2 (2e-10 at n = 1000).
#
# The half planes at angles t_0 = 0 < t_1 < ... < t_m = pi/2 (and their mirror images, K being
# real) cut out a polygon that holds W(K); it lies in P(sigma) when each vertex does (P is
# convex and the last edge is a horizontal ray).  Then Re s <= -sigma for every eigenvalue of
# A.  The angles grow geometrically from one small enough for the vertex next to lambda_1,
# and a failing vertex gets an angle between its two.
_FOV_MAX_ANGLES = 200
# Most factorisations of cos t H + sin t F where the comparison bound is too weak.
_FOV_MAX_FACTORISATIONS = 40
# Relative safety factor on the products that enter the comparison bound in plain float.
_FOV_SAFETY = 1e-12


def parabola_gap(a, c, b, sigma):
    """``a - v - c^2 / q``: positive where ``lambda = a + i c`` lies in ``P(sigma)``.

    ``P(sigma)`` (the comment above, ``0 <= sigma < b / 2``) is where both roots of
    ``s^2 + b s + lambda`` lie left of ``-sigma``; elementwise over arrays.  The one test
    of the field-of-values certificate here and of the dense certificate of the norms'
    stability verdicts (:mod:`lattice_control._verdicts`).
    """
    v, q = b * sigma - sigma * sigma, (b - 2 * sigma)**2
    return a - v - c * c / q


def _two_sum(a, b):
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _split(a):
    c = 134217729.0 * a         # 2^27 + 1 (Dekker)
    high = c - (c - a)
    return high, a - high


def _two_product(a, b):
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


class _Ell:
    """Rows of a sparse matrix padded to equal length, for slot-wise double-double sums."""

    def __init__(self, matrix):
        matrix = sp.csr_array(matrix)
        matrix.sum_duplicates()
        counts = np.diff(matrix.indptr)
        width = int(counts.max()) if counts.size else 0
        n = matrix.shape[0]
        self.columns = np.zeros((width, n), dtype=np.intp)
        self.values = np.zeros((width, n))
        rows = np.repeat(np.arange(n), counts)
        slot = np.arange(matrix.nnz) - matrix.indptr[rows]
        self.columns[slot, rows] = matrix.indices
        self.values[slot, rows] = matrix.data
        self.absolute = np.abs(self.values)

    def product(self, high, low):
        """``M (high + low)`` as a float pair, and a bound on its rounding error."""
        total, error = np.zeros(high.size), np.zeros(high.size)
        size_high, size_low = np.zeros(high.size), np.zeros(high.size)
        for values, columns, absolute in zip(self.values, self.columns, self.absolute):
            p, e = _two_product(values, high[columns])
            total, e2 = _two_sum(total, p)
            error += e + e2 + values * low[columns]
            size_high += absolute * np.abs(high[columns])
            size_low += absolute * np.abs(low[columns])
        total, error = _two_sum(total, error)
        eps = np.finfo(float).eps
        width = self.values.shape[0]
        # The pair loses at most a few eps^2 of each term of `high` (the float sum of the
        # small parts, error, holds them to eps of its own size), and eps of the `low` terms.
        bound = (4 * width + 8) * eps * (eps * size_high + size_low) \
            + 4 * eps * np.abs(error)
        return total, error, bound


def _quotients(ell, high, low):
    """Enclosures ``[lo, hi]`` of ``(M v)_i / v_i`` for ``v = high + low > 0`` (exact reals)."""
    total, error, bound = ell.product(high, low)
    value = total + error
    denominator = high + low
    eps = np.finfo(float).eps
    quotient = value / denominator
    spread = bound / denominator + 4 * eps * np.abs(quotient)
    return quotient - spread, quotient + spread


def _pair_residual(ell, lam, high, low):
    """``lam (high + low) - M (high + low)`` accurate to its own size (float)."""
    total, error, _ = ell.product(high, low)
    p, e = _two_product(np.full(high.size, lam), high)
    r, e2 = _two_sum(p, -total)
    return r + (e2 + e - error + lam * low)


class _FovPolygon:
    """Half planes that hold the field of values of ``K = D L D^-1``, ``D = sqrt(y / x)``.

    `h_lower` bounds ``(H z)_i / z_i`` from below (``z = sqrt(x y)``), computed by the
    caller in double-double arithmetic; the other terms of the comparison bound are
    nonnegative corrections, computed in float with a relative safety factor.
    """

    def __init__(self, L, x, y, h_lower):
        N = L.shape[0]
        off = sp.coo_array(L)
        keep = off.row != off.col
        rows, cols, weights = off.row[keep], off.col[keep], -off.data[keep]
        d = np.sqrt(y / x)
        self.z = np.sqrt(x * y)
        k = weights * d[rows] / d[cols]
        # |K_ij| and |K_ji| on the union of both patterns (coordinates listed in both
        # orientations, so both arrays get the same canonical pattern).
        both_rows, both_cols = np.concatenate([rows, cols]), np.concatenate([cols, rows])
        zeros = np.zeros_like(k)
        direct = sp.csr_array((np.concatenate([k, zeros]), (both_rows, both_cols)),
                              shape=(N, N))
        reverse = sp.csr_array((np.concatenate([zeros, k]), (both_rows, both_cols)),
                               shape=(N, N))
        direct.sum_duplicates()
        reverse.sum_duplicates()
        self.pattern = direct
        self.h = 0.5 * (direct.data + reverse.data)
        eps = np.finfo(float).eps
        self.signed_s = 0.5 * (direct.data - reverse.data)
        self.s = np.abs(self.signed_s) + 8 * eps * self.h
        self.diagonal = L.diagonal()
        self.h_lower = h_lower
        self.angles = {}
        self.factorisations = 0
        self.tried = set()

    def bound(self, t):
        """``(c, s, m)``: ``a c + b s >= m`` on the field of values (``w = a + i b``)."""
        if t not in self.angles:
            c, s = (0.0, 1.0) if t == math.pi / 2 else (math.cos(t), math.sin(t))
            h, skew = self.h, self.s
            extra = s * s * skew * skew / (np.sqrt(c * c * h * h + s * s * skew * skew)
                                           + c * h)
            matrix = sp.csr_array((extra, self.pattern.indices, self.pattern.indptr),
                                  shape=self.pattern.shape)
            correction = (matrix @ self.z) / self.z * (1 + _FOV_SAFETY)
            m = float(np.min(c * self.h_lower - correction))
            self.angles[t] = (c, s, m)
        return self.angles[t]

    def _factorised(self, t, level):
        """Prove ``lambda_min(cos t H + sin t F) > level`` by an ``L D L^H`` factorisation.

        Where the comparison bound is too weak (strong asymmetry: the skew part is not
        small next to the Hermitian one), all pivots positive in a factorisation without
        row interchanges of ``H_t - level I`` prove it (Sylvester's law of inertia), at the
        price of one complex sparse LU.  The pivots must clear their rounding (a multiple
        of eps times the matrix's scale).  Raises the stored bound of angle `t` on success.
        """
        if self.factorisations >= _FOV_MAX_FACTORISATIONS:
            return False
        self.factorisations += 1
        c, s, _ = self.angles[t]
        # K's entries: -|K_ij| off the diagonal, L's diagonal on it; H_t = c H - i s S.
        off = sp.csr_array((-(c * self.h - 1j * s * self.signed_s), self.pattern.indices,
                            self.pattern.indptr), shape=self.pattern.shape)
        matrix = off + sp.diags_array(c * self.diagonal - level + 0j)
        try:
            lu = spla.splu(sp.csc_array(matrix), permc_spec='MMD_AT_PLUS_A',
                           diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        except RuntimeError:
            return False
        if not np.array_equal(lu.perm_r, lu.perm_c):
            return False
        pivots = lu.U.diagonal()
        scale = float(np.max(np.abs(self.diagonal))) + 1e-300
        if not np.min(pivots.real) > 100 * np.finfo(float).eps * scale:
            return False
        self.angles[t] = (c, s, level)
        return True

    def vertices(self, ts):
        """Consecutive intersections of the half planes' lines (lower half plane)."""
        points = []
        for t0, t1 in zip(ts, ts[1:]):
            c0, s0, m0 = self.bound(t0)
            c1, s1, m1 = self.bound(t1)
            det = math.sin(t1 - t0)
            points.append(((m0 * s1 - s0 * m1) / det, (c0 * m1 - m0 * c1) / det))
        return points

    @staticmethod
    def _inside(point, b, sigma):
        a, c = point
        return parabola_gap(a, c, b, sigma) >= 4 * np.finfo(float).eps * abs(a)

    def certify(self, b, sigma):
        """True when the polygon lies right of the parabola of ``Re s = -sigma``."""
        if not 0 < sigma < b / 2:
            return False
        v, q = b * sigma - sigma * sigma, (b - 2 * sigma)**2
        c0, _, m0 = self.bound(0.0)
        if not m0 > v:
            return False
        # First angle: the vertex next to lambda_1 sits at height ~ t (e + m0/2), e the
        # skew correction's curvature; it must stay within sqrt(q (m0 - v)) of the axis.
        probe = 1e-3
        e = max(m0 * math.cos(probe) - self.bound(probe)[2], 0.0) / probe**2
        first = min(0.5 * math.sqrt(q * (m0 - v)) / (e + m0 / 2 + 1e-300), 0.5)
        ts = [0.0]
        t = first
        while t < math.pi / 2:
            ts.append(t)
            t *= 4
        ts.append(math.pi / 2)
        while len(ts) <= _FOV_MAX_ANGLES:
            failing = [j for j, point in enumerate(self.vertices(ts))
                       if not self._inside(point, b, sigma)]
            if not failing:
                self.accepted = ts
                return True
            inserted = []
            for j in failing:
                t0, t1 = ts[j], ts[j + 1]
                close = t0 > 0 and t1 < 1.05 * t0
                upgraded = False
                for t_end in (t0, t1):
                    c, s, m = self.bound(t_end)
                    if not 0 < t_end < math.pi / 2 or t_end in self.tried:
                        continue
                    support = c * v - q * s * s / (4 * c)
                    if m < support or close:
                        # Aim at half the room the field of values leaves to the parabola
                        # (lambda_min(H_t) ~ cos t lambda_1 = support + q sin^2 t / 4).
                        self.tried.add(t_end)
                        if not self._factorised(t_end, support + q * s * s / 8):
                            return False    # the half plane cuts the parabola
                        upgraded = True
                if upgraded:
                    continue
                if close:
                    return False
                inserted.append(t1 / 8 if t0 == 0 else math.sqrt(t0 * t1))
            ts = sorted(set(ts) | set(inserted))
        return False

    def best_margin(self, b, sigma):
        """The largest margin below `sigma` that the angles computed so far prove, or None."""
        ts = sorted(self.angles)
        if len(ts) < 2 or ts[0] != 0.0 or ts[-1] != math.pi / 2:
            ts = sorted(set(ts) | {0.0, math.pi / 2} | {math.pi / 2 / 4**j for j in range(1, 12)})
        points = self.vertices(ts)
        lo, hi = -b, min(sigma, 0.5 * b * (1 - 1e-12))
        if not all(self._inside(p, b, lo) for p in points):
            return None
        for _ in range(60):
            middle = 0.5 * (lo + hi)
            if all(self._inside(p, b, middle) for p in points):
                lo = middle
            else:
                hi = middle
        return lo


# -- sparse method ---------------------------------------------------------------------------
def _splu(matrix, symmetric):
    """Sparse LU with a symmetric fill-reducing ordering (and diagonal pivots when allowed)."""
    return spla.splu(sp.csc_array(matrix), permc_spec='MMD_AT_PLUS_A',
                     diag_pivot_thresh=0.0 if symmetric else 0.1,
                     options=dict(SymmetricMode=True))


class _SparseSolver:
    """Shift-invert Krylov solver of the closed-loop spectrum of one formation."""

    def __init__(self, formation, rng=None, *, tol=1e-10, max_shifts=128,
                 rescue_dense_states=0):
        self.formation = formation
        # Relative accuracy to which the margin is certified, the shift budget, and the
        # size below which a failed search falls back to dense eig (set by the caller).
        self.tol = float(tol)
        self.max_shifts = int(max_shifts)
        self.rescue_dense_states = int(rescue_dense_states)
        self.N = formation.N
        self.b = np.asarray(formation.damping, dtype=float)
        self.b_min, self.b_max = float(self.b.min()), float(self.b.max())
        self.uniform = formation.uniform_damping is not None
        self.grounded = formation.is_grounded
        L = sp.csr_array(formation.laplacian)
        phi = _spectral.symmetrizing_potential(L)
        self.phi = phi
        if phi is not None:
            # T = S L S^-1 with S = exp(phi), formed entrywise as -sqrt(k_ij k_ji): exactly
            # symmetric and free of the overflow of exp(phi) on long mistuned lattices.
            off = L - sp.diags_array(L.diagonal())
            root = sp.csr_array(off.multiply(sp.csr_array(off.T))).sqrt()
            self.T = sp.csr_array(sp.diags_array(L.diagonal()) - root)
        else:
            self.T = L
        self.symmetric = phi is not None
        # Start vectors of the Krylov runs; None is a fixed seed, so results reproduce.
        self.rng = np.random.default_rng(_DEFAULT_SEED if rng is None else rng)
        # Set to a message when a result could not be certified complete, or accurate.
        self.uncertified = None
        self.inaccurate = None
        # The best lower bound on the margin proved on the way (None: none), and the time of
        # the first Krylov run, which bounds the cost of the count.
        self.lower_bound = None
        self.first_run_seconds = None
        self._pattern = None
        self._norm = None

    # Operators -----------------------------------------------------------------------------
    def _arpack(self, solver, operator, nev, v0, relaxed=None):
        """ARPACK's `nev` largest-magnitude eigenpairs of `operator`, with retries.

        Each retry doubles ``ncv``, multiplies ``maxiter`` by 5 and restarts from a new
        random vector; after the last, :class:`_Unconverged` carries the converged values.
        With `relaxed`, one more try asks ARPACK for that relative tolerance instead of
        machine precision, which values far below the largest cannot reach (an eigenvalue
        very near the shift makes ``||operator||`` huge); the caller refines them.
        """
        n = operator.shape[0]
        ncv = min(n, max(2 * nev + 1, 20))
        maxiter = max(100 * n, 1000)
        tolerances = [0] * (_RETRIES + 1) + ([relaxed] if relaxed else [])
        for attempt, tol in enumerate(tolerances):
            try:
                # ARPACK's orthogonalisations are small dense products, many per step: one
                # BLAS thread (the factorisation behind `operator` is done already).
                with single_threaded_blas():
                    return solver(operator, k=nev, which='LM', v0=v0, ncv=ncv,
                                  maxiter=maxiter, tol=tol)
            except spla.ArpackNoConvergence as exc:
                partial = np.asarray(exc.eigenvalues)
                ncv = min(n, 2 * ncv)
                maxiter *= 5
                v0 = (self.rng.standard_normal(n) + 1.0).astype(operator.dtype)
        raise _Unconverged(partial)

    # Uniform damping, symmetrisable: Lanczos on T --------------------------------------------
    def _symmetric_smallest(self, count, want_vector):
        N, T = self.N, self.T
        if count >= N - 1:
            if N > _limits.DENSE_MAX_STATES:
                raise ValueError(f"k={count} asks for nearly all {N} eigenvalues of L, too "
                                 "many for the sparse method; ask for fewer")
            lam, q = la.eigh(T.toarray())
            return lam[:count], (q[:, 0] if want_vector else None)
        shift = 0.0 if self.grounded else -1e-3 * float(T.diagonal().max())
        lu = _splu(T - shift * sp.identity(N, format='csr'), True)
        operator = spla.LinearOperator((N, N), matvec=lu.solve, dtype=float)
        nev = min(N - 1, count if count == 1 else count + 5)
        for attempt in range(_RETRIES + 1):
            # The least eigenvector of an M-matrix is positive (Perron-Frobenius), so a
            # positive start vector cannot miss it; for more eigenvalues a random start, as
            # ones is orthogonal to every antisymmetric mode of a symmetric lattice.
            v0 = np.ones(N) if attempt == 0 and nev == 1 else self.rng.random(N) + 0.5
            try:
                theta, q = self._arpack(spla.eigsh, operator, nev, v0)
            except _Unconverged as exc:
                theta = exc.partial
                lam = np.sort(shift + 1.0 / theta[theta != 0].real)
                raise MarginNoConvergence(
                    f"ARPACK did not converge for the smallest eigenvalues of L (N={N}) "
                    f"after {_RETRIES} retries; the eigenvalues carried are the converged "
                    "ones only", self._roots_of(lam)) from None
            order = np.argsort(-theta)
            lam = shift + 1.0 / theta[order]
            q = q[:, order]
            residual = np.linalg.norm(T @ q - q * lam, axis=0)
            if np.any(residual > _RESIDUAL_TOL * max(float(abs(T).sum(axis=1).max()), 1e-300)):
                continue
            if count == 1 or self._inertia_confirms(lam, count):
                return lam[:count], (q[:, 0] if want_vector else None)
            if nev == N - 1:
                break       # ARPACK cannot hold more: a multiple eigenvalue may be cut
            nev = min(N - 1, 2 * nev)
        if 2 * N <= self.rescue_dense_states:
            # Small enough for the whole spectrum (highly symmetric lattices have eigenvalues
            # of multiplicity D or more, which Lanczos with nev <= N - 1 can cut).
            lam, q = la.eigh(T.toarray())
            return lam[:count], (q[:, 0] if want_vector else None)
        raise MarginNoConvergence(
            f"the Lanczos eigenvalues of L (N={N}) could not be certified complete by an "
            "inertia count (a repeated eigenvalue may have been missed); the eigenvalues "
            "carried are the converged ones found", self._roots_of(np.sort(lam)))

    def _inertia_confirms(self, lam, count):
        """Sylvester's inertia: are all eigenvalues of T below a cut above lam[count-1] found?"""
        lam = np.sort(lam)
        cut_index = None
        for j in range(count - 1, lam.size - 1):
            if lam[j + 1] - lam[j] > 1e-8 * abs(lam[j + 1]):
                cut_index = j
                break
        if cut_index is None:
            return False
        scale = float(abs(self.T).sum(axis=1).max())
        # A cut that makes a pivot (nearly) vanish forces row interchanges or loses the
        # sign: try a few places in the gap.
        for fraction in (0.5, 0.31, 0.73, 0.12, 0.89):
            cut = lam[cut_index] + fraction * (lam[cut_index + 1] - lam[cut_index])
            try:
                lu = _splu(self.T - cut * sp.identity(self.N, format='csr'), True)
            except RuntimeError:
                continue
            pivots = lu.U.diagonal()
            if not np.array_equal(lu.perm_r, lu.perm_c) \
                    or np.min(np.abs(pivots)) < 1e-12 * scale:
                continue   # not a congruence (pivoting happened), or unreliable signs
            return int(np.sum(pivots < 0)) == cut_index + 1
        return False

    def _roots_of(self, lam):
        s_plus, s_minus = _spectral.closed_loop_roots(lam, self.b_min)
        return _separable.sort_rightmost(np.concatenate([s_plus, s_minus]))

    def _position_vector(self, q):
        """Right eigenvector of L from an eigenvector of T (``x = exp(-phi) q``), in log space."""
        phi = self.phi if self.phi is not None else np.zeros(self.N)
        q = np.asarray(q, dtype=complex)
        with np.errstate(divide='ignore'):
            log_magnitude = -phi + np.log(np.abs(q))
        phase = np.where(q != 0, q / np.where(q != 0, np.abs(q), 1.0), 0.0)
        return _from_log(log_magnitude, phase)

    # Public entry ------------------------------------------------------------------------
    def solve(self, k, want_vector):
        if self.uniform and self.symmetric:
            count = min(k, self.N)
            lam, q = self._symmetric_smallest(count, want_vector)
            if not self.grounded:
                # The null eigenvalue comes back as shift + 1/theta: rounding away from 0.
                lam = np.where(np.abs(lam) < 1e-12 * float(np.max(np.abs(lam))), 0.0, lam)
            lam = np.maximum(lam, 0.0)
            s_plus, s_minus = _spectral.closed_loop_roots(lam, self.b_min)
            values = _separable.sort_rightmost(np.concatenate([s_plus, s_minus]))[:k]
            # Lanczos gives lambda to eps ||T||; the root moves by that over |2 s + b|.
            slope = np.abs(2 * values + self.b_min)
            with np.errstate(divide='ignore'):
                errors = np.where(slope > 0, np.finfo(float).eps * self._t_norm() / slope,
                                  np.inf)
            self._check_accuracy(values, errors)
            vector = None
            if want_vector:
                vector = self._position_vector(q)
            return values, vector
        if k == 1 and self.uniform and self.grounded:
            found = self._fov_margin(want_vector)
            if found is not None:
                return found
        return self._quadratic(k, want_vector)

    # Uniform damping, any grounded M-matrix L: the Perron root and a field-of-values proof -
    def _fov_margin(self, want_vector):
        """The margin's eigenvalue, certified by the field of values, or None.

        See the comment above :func:`_two_sum`.  One sparse LU of ``L`` serves the right and
        left Perron vectors (ARPACK on ``L^-1`` and ``L^-T``) and their refinement; the
        certificate costs a few sparse products.  Sets ``self.lower_bound`` to the best
        margin the polygon proves (also when it does not reach ``tol``) and returns None
        when the Perron vectors are not positive, ``lambda_1 >= b^2/4`` or the polygon does
        not lie in the parabola of ``(1 - tol)`` times the margin.
        """
        N, L, b = self.N, sp.csr_array(self.T), self.b_min
        started = time.perf_counter()
        lu = _splu(L, False)
        right = self._perron(lu, N, 'N')
        left = self._perron(lu, N, 'T') if right is not None else None
        self.first_run_seconds = time.perf_counter() - started
        if left is None:
            return None
        (x, x_low), (y, y_low) = right, left
        forward, backward = _Ell(L), _Ell(L.T)
        for _ in range(2):      # inverse iteration on the pairs: x + x_low ~ L^-1 lam x
            lam = self._rayleigh_lambda(forward, x, x_low, y, y_low)
            x_low = x_low + lu.solve(_pair_residual(forward, lam, x, x_low))
            y_low = y_low + lu.solve(_pair_residual(backward, lam, y, y_low), trans='T')
        if not (np.all(x + x_low > 0) and np.all(y + y_low > 0)
                and np.all(np.isfinite(x_low)) and np.all(np.isfinite(y_low))):
            return None
        qx_lo, qx_hi = _quotients(forward, x, x_low)
        qy_lo, qy_hi = _quotients(backward, y, y_low)
        lam_lo = max(float(qx_lo.min()), float(qy_lo.min()))
        lam_hi = min(float(qx_hi.max()), float(qy_hi.max()))
        lam = min(max(self._rayleigh_lambda(forward, x, x_low, y, y_low), lam_lo), lam_hi)
        if not 0 < lam_lo <= lam_hi < b * b / 4:
            return None
        sigma_1 = float(-_spectral.closed_loop_roots(np.array([lam]), b)[0].real[0])
        sigma_hi = float(-_spectral.closed_loop_roots(np.array([lam_hi]), b)[0].real[0])
        # Lower bounds of (H z)_i / z_i for z = sqrt(x y) (exact in the pairs' values).
        h_lower = 0.5 * (qx_lo + qy_lo)
        polygon = _FovPolygon(L, x + x_low, y + y_low, h_lower)
        target = sigma_1 * (1 - self.tol)
        proved = polygon.certify(b, target)
        self.lower_bound = target if proved else polygon.best_margin(b, target)
        if not proved or sigma_hi > sigma_1 * (1 + self.tol):
            return None
        s = complex(-sigma_1)
        self._check_accuracy(np.array([s]), [sigma_1 * self.tol])
        vector = None
        if want_vector:
            vector = (x + x_low).astype(complex)
        return np.array([s]), vector

    def _perron(self, lu, N, trans):
        """The Perron vector of ``L`` (``trans='N'``) or ``L^T``, positive, largest entry 1."""
        operator = spla.LinearOperator((N, N), dtype=float,
                                       matvec=lambda r: lu.solve(np.asarray(r).ravel(),
                                                                 trans=trans))
        try:
            theta, vectors = self._arpack(spla.eigs, operator, 1, np.ones(N))
        except _Unconverged:
            return None
        u = vectors[:, 0]
        u = u * np.exp(-1j * np.angle(u[np.argmax(np.abs(u))]))
        if abs(theta[0].imag) > 1e-12 * abs(theta[0]) \
                or np.max(np.abs(u.imag)) > 1e-8 * np.max(np.abs(u)):
            return None
        u = u.real / np.max(u.real)
        if not np.min(u) > 0:
            return None         # underflow (long mistuned lattices), or not the Perron pair
        return u, np.zeros(N)

    @staticmethod
    def _rayleigh_lambda(forward, x, x_low, y, y_low):
        total, error, _ = forward.product(x, x_low)
        return float(np.dot(y + y_low, total + error) / np.dot(y + y_low, x + x_low))

    # General case: shift-invert Arnoldi on A with a covering of the enclosure ---------------
    def _enclosure(self):
        T = self.T
        absolute_rows = np.asarray(abs(T).sum(axis=1)).ravel()
        if self.symmetric:
            omega_max = math.sqrt(max(float(absolute_rows.max()) - self.b_min**2 / 4, 0.0))
            return dict(kappa=0.0, omega_max=omega_max, radius=math.inf, real_top=0.0,
                        left=-self.b_max / 2, alpha_lo=0.0)
        absolute_cols = np.asarray(abs(T).sum(axis=0)).ravel()
        rho = math.sqrt(float(absolute_rows.max()) * float(absolute_cols.max()))
        radius = (self.b_max + math.sqrt(self.b_max**2 + 4 * rho)) / 2
        skew = abs(T - T.T)
        kappa = 0.5 * float(np.asarray(skew.sum(axis=1)).max())
        hermitian = (T + T.T) * 0.5
        off = abs(hermitian - sp.diags_array(hermitian.diagonal()))
        alpha_lo = float(np.min(hermitian.diagonal() - np.asarray(off.sum(axis=1)).ravel()))
        real_top = 0.0 if alpha_lo >= 0 else \
            (-self.b_min + math.sqrt(self.b_min**2 - 4 * alpha_lo)) / 2
        return dict(kappa=kappa, omega_max=radius, radius=radius, real_top=real_top,
                    left=-math.inf, alpha_lo=alpha_lo)

    def _top(self, omega, box):
        """Right edge of the enclosure at height omega >= 0 (upper half plane)."""
        omega = np.asarray(omega, dtype=float)
        with np.errstate(divide='ignore', invalid='ignore'):
            top = np.where(omega > 0, -self.b_min / 2 + box['kappa'] / (2 * omega), np.inf)
        if math.isfinite(box['radius']):
            top = np.minimum(top, np.sqrt(np.maximum(box['radius']**2 - omega**2, 0.0)))
        top = np.where(omega > box['omega_max'], -np.inf, top)
        return np.where(omega == 0, box['real_top'], top)

    def _shift_operator(self, sigma):
        """``(A_T - sigma I)^-1`` through one N x N factorisation of ``sigma^2 + sigma B + T``."""
        N = self.N
        complex_shift = sigma.imag != 0
        dtype = complex if complex_shift else float
        shift = sigma if complex_shift else sigma.real
        P = self.T + sp.diags_array(shift**2 + shift * self.b)
        # Real shifts >= 0 keep P positive definite (T is an M-matrix): no pivoting needed.
        lu = _splu(P, not complex_shift and shift >= 0)
        b = self.b

        def matvec(z):
            z = np.asarray(z).ravel()
            f, g = z[:N], z[N:]
            u = -lu.solve(np.ascontiguousarray(g + (b + shift) * f))
            return np.concatenate([u, f + shift * u])

        return spla.LinearOperator((2 * N, 2 * N), matvec=matvec, dtype=dtype)

    def _apply_A(self, z):
        u, v = z[:self.N], z[self.N:]
        return np.concatenate([v, -(self.T @ u) - self.b * v])

    def _run_shift(self, sigma, nev, tolerance=_RESIDUAL_TOL):
        """Eigenvalues of A nearest `sigma`, checked: (values, vectors, radius, errors)."""
        n = 2 * self.N
        operator = self._shift_operator(sigma)
        # Random (seeded): any structured start vector is orthogonal to some modes.
        v0 = (self.rng.random(n) + 0.5).astype(operator.dtype)
        try:
            theta, vectors = self._arpack(spla.eigs, operator, nev, v0, relaxed=1e-10)
        except _Unconverged as exc:
            return None, sigma + 1.0 / exc.partial[exc.partial != 0], None, None
        values = sigma + 1.0 / theta
        scale = float(abs(self.T).sum(axis=1).max()) + self.b_max + 1.0
        applied = np.column_stack([self._apply_A(vectors[:, j]) for j in range(nev)])
        residual = np.linalg.norm(applied - vectors * values, axis=0) / (
            (scale + np.abs(values)) * np.linalg.norm(vectors, axis=0))
        if np.any(residual > tolerance):
            return None, values[residual <= tolerance], None, None
        radius = float(np.max(np.abs(values - sigma)))
        # The backward error times the scale estimates each value's error (cond ~ 1).
        return values, vectors, radius, residual * (scale + np.abs(values))

    def _quadratic(self, k, want_vector):
        n = 2 * self.N
        if n <= max(k, 20) + 2:
            # Too small for ARPACK (it needs nev < n - 1): dense eig of the same A, refined.
            return self._dense_refined(k, want_vector)
        box = self._enclosure()
        discs = []          # (centre, radius, values, vectors, errors)
        origin = 0.0 if self.grounded else 1e-2 * self.b_min
        # Few eigenvalues at the origin (ARPACK's cost grows with them, and the origin's
        # disc only has to reach the least stable ones); more at the scanning shifts.
        nev = min(n - 2, k + 3)
        sigma = complex(origin)
        found = np.empty(0, dtype=complex)
        if k == 1 and self.symmetric and self.grounded:
            perron_shift = complex(self._perron_shift())
            values, vectors, radius, errors = self._run_shift(perron_shift, 1)
            if values is not None:
                if self._perron_certifies(values[0], vectors[:self.N, 0]):
                    u = vectors[:self.N, 0]
                    slope = abs(np.sum(u * (2 * values[0] + self.b) * u))
                    error = np.finfo(float).eps * self._t_norm() * np.vdot(u, u).real / slope \
                        if slope > 0 else math.inf
                    self._check_accuracy(values[:1], [error])
                    discs.append((perron_shift, radius, values, vectors, errors))
                    vector = self._quadratic_vector(discs, values[0]) if want_vector else None
                    return _separable.sort_rightmost(values), vector
        for _ in range(self.max_shifts):
            # Looser than for a value returned as is: these are refined before they are.
            started = time.perf_counter()
            values, vectors, radius, errors = self._run_shift(sigma, nev, _RITZ_TOL)
            if not discs:
                self.first_run_seconds = max(self.first_run_seconds or 0.0,
                                             time.perf_counter() - started)
            if values is None:
                converged = vectors
                if n <= self.rescue_dense_states:
                    return self._dense_refined(k, want_vector)
                raise MarginNoConvergence(
                    f"ARPACK did not converge at the shift {_format_complex(sigma)} "
                    f"(N={self.N}) after {_RETRIES} retries; the eigenvalues carried are the "
                    "converged ones found so far", _separable.sort_rightmost(
                        np.concatenate([found, converged, np.conj(converged)])))
            discs.append((sigma, radius, values, vectors, errors))
            found, found_vectors, found_errors = self._merge(discs, self.N)
            ordered = _separable.sort_rightmost(found)
            if ordered.size >= k:
                bound = ordered[k - 1].real - _separable.TIE_RTOL * float(np.max(np.abs(ordered)))
                gap = self._uncovered(discs, bound, box)
                if gap is None:
                    try:
                        return self._certified(found, found_vectors, found_errors, found, k,
                                               want_vector)
                    except _Incomplete as exc:
                        if n <= self.rescue_dense_states:
                            return self._dense_refined(k, want_vector)
                        raise MarginNoConvergence(
                            f"{exc}; the shifts covered the enclosure but missed some "
                            f"(N={self.N}); the eigenvalues carried are those found",
                            _separable.sort_rightmost(found)) from None
            else:
                bound = -math.inf
                gap = (0.0, origin, origin)
            sigma = self._next_shift(gap, discs)
            if len(discs) == 1:
                nev = min(n - 2, max(k + 10, 20))
            elif len(discs) % 16 == 0:
                nev = min(n - 2, 2 * nev)
        raise MarginNoConvergence(
            f"{self.max_shifts} shifts did not cover the strip of the spectral enclosure where "
            f"an unfound eigenvalue could lie right of Re s = {bound:.6g} (N={self.N}, "
            f"damping in [{self.b_min:.6g}, {self.b_max:.6g}]"
            + ("" if self.symmetric else ", gains not symmetrisable") +
            "); the eigenvalues carried are those found; method='dense' is exact for small N",
            _separable.sort_rightmost(found))

    def _perron_shift(self):
        """A shift right of the rightmost real eigenvalue and near it, or 0.

        For ``u > 0`` with ``P(s) u >= 0`` the symmetric Z-matrix ``P(s)`` is an M-matrix,
        so ``s`` lies right of every real eigenvalue in ``(-b_min/2, 0]`` (Collatz-Wielandt
        for the pencil).  With ``u = 1`` the least such ``s`` is the largest of the rows'
        roots of ``s^2 + b_i s + (T 1)_i``.  Shift-invert at it instead of at 0 converges
        faster where the pencil's eigenvalues cluster near the rightmost (mistuned gains
        give ``T`` a nearly constant row sum, and ``lambda_2 / lambda_1 -> 1``).
        """
        rho = self.T @ np.ones(self.N)
        b = self.b
        with np.errstate(invalid='ignore'):
            roots = np.where(b * b >= 4 * rho,
                             -2 * rho / (b + np.sqrt(np.maximum(b * b - 4 * rho, 0.0))),
                             -np.inf)
        shift = float(np.max(roots))
        if not -self.b_min / 2 < shift < 0:
            return 0.0
        # Slightly right, so that P(shift) stays nonsingular when 1 is the Perron vector.
        return shift * (1 - 1e-6)

    def _dense_refined(self, k, want_vector):
        """All eigenvalues of the dense A, the leading ones refined and certified by a count.

        Dense ``eig`` is accurate to ``eps ||A||`` only, which a large damping or a tiny
        Laplacian eigenvalue makes relatively large; the refinement restores the digits.
        """
        if self.uniform:
            # s^2 + b0 s + lambda = 0 over the eigenvalues of L: accurate to eps ||L||, not
            # eps ||A||, and the roots without cancellation.
            lam, positions = np.linalg.eig(self.T.toarray())
            s_plus, s_minus = _spectral.closed_loop_roots_complex(lam, self.b_min)
            values = np.concatenate([s_plus, s_minus])
            positions = np.hstack([positions, positions])
            slope = np.abs(2 * values + self.b_min)
            with np.errstate(divide='ignore'):
                errors = np.where(slope > 0, np.finfo(float).eps * self._t_norm() / slope,
                                  np.inf)
        else:
            A = self._dense_A()
            values, vectors = np.linalg.eig(A)
            positions = vectors[:self.N]
            errors = np.full(values.size, np.finfo(float).eps * float(np.linalg.norm(A)))
        try:
            return self._certified(values, positions, errors, values, k, want_vector)
        except _Incomplete as exc:
            raise MarginNoConvergence(
                f"{exc} (N={self.N}); the eigenvalues carried are those of dense eig",
                _separable.sort_rightmost(values)) from None

    # Refinement, distinct eigenvectors and the count -----------------------------------------
    def _t_norm(self):
        if self._norm is None:
            self._norm = float(abs(self.T).sum(axis=1).max())
        return self._norm

    def _scale(self):
        return self._t_norm() + self.b_max + 1e-300

    def _pencil_lu(self, s):
        """Sparse LU of ``P(s) = s^2 I + s B + T`` (real for real s); None when singular."""
        shift = s.real if s.imag == 0 else s
        if self._pattern is None:
            # T's CSC pattern with its diagonal: P(s) only changes the diagonal entries.
            T = sp.csc_array(self.T + sp.diags_array(np.zeros(self.N)), copy=True)
            T.sum_duplicates()
            T.sort_indices()
            rows = T.indices
            columns = np.repeat(np.arange(self.N), np.diff(T.indptr))
            self._pattern = T, np.flatnonzero(rows == columns)
        T, diagonal = self._pattern
        data = T.data.astype(complex if isinstance(shift, complex) else float)
        data[diagonal] += shift * shift + shift * self.b
        matrix = sp.csc_array((data, T.indices, T.indptr), shape=T.shape)
        try:
            return spla.splu(matrix, permc_spec='MMD_AT_PLUS_A', diag_pivot_thresh=0.1,
                             options=dict(SymmetricMode=True))
        except RuntimeError:
            return None

    def _rayleigh(self, s, u, w):
        """The root nearest `s` of ``w^H P(z) u = 0``, solved without cancellation."""
        a = np.vdot(w, u)
        beta = np.vdot(w, self.b * u)
        ell = np.vdot(w, self.T @ u)
        if a == 0:
            return None
        if np.isrealobj(u) and np.isrealobj(w) and beta * beta >= 4 * a * ell:
            root = math.sqrt(beta * beta - 4 * a * ell)
            q = -(beta + math.copysign(root, beta)) / 2
        else:
            root = np.sqrt(complex(beta * beta - 4 * a * ell))
            if (np.conj(beta) * root).real < 0:
                root = -root
            q = -(beta + root) / 2
        candidates = [q / a] + ([ell / q] if q != 0 else [])
        best = min(candidates, key=lambda z: abs(z - s))
        return complex(best) if np.iscomplexobj(best) and complex(best).imag != 0 \
            else float(np.real(best))

    def _refine(self, s, u):
        """Two-sided Rayleigh quotient iteration for ``P(s) u = 0``, from ``(s, u)``.

        Each step solves with the sparse LU of ``P(s)`` (and of ``P(s)^H`` for the left
        vector ``w`` when ``T`` is not symmetric; for a symmetric ``T`` it is ``conj(u)``)
        and takes the nearest root of the scalar quadratic ``w^H P(z) u = 0``.  The
        coefficients are those of ``T`` and ``B`` separately, so the eigenvalue comes out
        accurate relative to the scale of ``T`` and ``s B``, without the ``eps ||A||`` floor
        of ``A``'s damping entries.  Returns ``(s, u, backward_error, error)``, the last a
        first-order estimate of the eigenvalue's error.
        """
        real = s.imag == 0
        u = np.asarray(u, dtype=complex)
        if real:
            u = (u * np.exp(-1j * np.angle(u[np.argmax(np.abs(u))]))).real
            s = float(s.real)
        u = u / np.linalg.norm(u)
        w = np.conj(u) if self.symmetric else u.copy()
        # The estimate's own vector gives a better start than its value where that value
        # is off by eps ||A|| (two tiny eigenvalues would both refine to the nearer one).
        start = self._rayleigh(s, u, w)
        if start is not None and np.isfinite(start):
            s = start
        for _ in range(_REFINE_STEPS):
            lu = self._pencil_lu(complex(s))
            if lu is None:
                break       # singular to working precision: s is an eigenvalue
            derivative = 2 * s + self.b
            rhs = derivative * u
            if np.iscomplexobj(rhs) and lu.U.dtype.kind != 'c':
                u_next = lu.solve(np.ascontiguousarray(rhs.real)) \
                    + 1j * lu.solve(np.ascontiguousarray(rhs.imag))
            else:
                u_next = lu.solve(np.ascontiguousarray(rhs))
            if self.symmetric:
                w_next = np.conj(u_next)
            else:
                left = np.conj(derivative) * w
                if np.iscomplexobj(left) and lu.U.dtype.kind != 'c':
                    w_next = lu.solve(np.ascontiguousarray(left.real), trans='T') \
                        + 1j * lu.solve(np.ascontiguousarray(left.imag), trans='T')
                else:
                    w_next = lu.solve(np.ascontiguousarray(left), trans='H')
            norms = np.linalg.norm(u_next), np.linalg.norm(w_next)
            if not (np.all(np.isfinite(norms)) and min(norms) > 0):
                break
            u_next, w_next = u_next / norms[0], w_next / norms[1]
            s_next = self._rayleigh(s, u_next, w_next)
            if s_next is None or not np.isfinite(s_next):
                break
            u, w = u_next, w_next
            converged = abs(s_next - s) <= 4 * np.finfo(float).eps * abs(s_next)
            s = s_next
            if converged:
                break
        s = complex(s)
        # First-order error: eps ||P|| ||u|| ||w|| / |w^H P'(s) u| (the QEP's condition).
        slope = abs(np.vdot(w, (2 * s + self.b) * u))
        size = self._t_norm() + abs(s) * self.b_max + abs(s)**2
        eps = np.finfo(float).eps
        error = eps * size * np.linalg.norm(w) * np.linalg.norm(u) / slope if slope > 0 \
            else math.inf
        return s, u, self._backward_error(s, u), error

    def _backward_error(self, s, u):
        residual = self.T @ u + (s * s + s * self.b) * u
        return float(np.linalg.norm(residual) / (
            (self._t_norm() + abs(s) * self.b_max + abs(s)**2) * np.linalg.norm(u)))

    def _certified(self, values, vectors, errors, poles, k, want_vector):
        """The `k` rightmost of the candidates, refined, distinct and certified complete.

        `values` (with position vectors and error estimates) are the eigenvalues found; the
        leading ones are refined (:meth:`_refine`), numerically equal ones are kept once per
        independent eigenvector, and the eigenvalues right of a cut ``Re s = c`` just left of
        the ``k``-th are counted (:meth:`_count_right_of`).  Raises :class:`_Incomplete`
        when the count shows more eigenvalues than were found; records a warning (the
        result is uncertified) when the count cannot be completed.
        """
        values = np.asarray(values, dtype=complex)
        order = _separable.rightmost_order(values)
        values, vectors, errors = values[order], vectors[:, order], np.asarray(errors)[order]
        scale = max(float(np.max(np.abs(values))), 1e-300) if values.size else 1.0
        if values.size < k:
            raise _Incomplete(f"only {values.size} eigenvalues were found, {k} asked for")
        kth = values[k - 1].real
        slack = _separable.TIE_RTOL * scale + 10 * float(np.max(errors[:k]))
        chosen = np.flatnonzero((np.arange(values.size) < k + 2) | (values.real >= kth - slack))
        refined, refined_vectors, refined_errors = [], [], []
        for j in chosen:
            s = values[j]
            real = abs(s.imag) <= max(10 * errors[j], 1e-12 * scale)
            if not real and s.imag < 0:
                continue        # the conjugate of an upper member, added below
            start = complex(s.real) if real else s
            s_new, u, backward, error = self._refine(start, vectors[:, j])
            if not backward <= _RESIDUAL_TOL:
                s_new, u, error = s, vectors[:, j], errors[j]
            refined.append(s_new)
            refined_vectors.append(u)
            refined_errors.append(error)
            if s_new.imag != 0:
                refined.append(np.conj(s_new))
                refined_vectors.append(np.conj(u))
                refined_errors.append(refined_errors[-1])
        refined = np.array(refined, dtype=complex)
        refined_vectors = np.column_stack(refined_vectors)
        refined_errors = np.array(refined_errors)
        keep = _distinct(refined, refined_vectors, refined_errors)
        refined, refined_vectors = refined[keep], refined_vectors[:, keep]
        refined_errors = refined_errors[keep]
        # Two candidates may refine to one eigenvalue; candidates left with no refined value
        # near them stay, unrefined (the count below says whether they are real).
        unmatched = []
        for j in chosen:
            distance = np.abs(refined - values[j])
            nearest = int(np.argmin(distance))
            if distance[nearest] > 10 * (errors[j] + refined_errors[nearest]) \
                    + 1e-14 * abs(values[j]):
                unmatched.append(j)
        if unmatched:
            refined = np.concatenate([refined, values[unmatched]])
            refined_vectors = np.column_stack([refined_vectors, vectors[:, unmatched]])
            refined_errors = np.concatenate([refined_errors, errors[unmatched]])
        order = _separable.rightmost_order(refined)
        refined, refined_vectors = refined[order], refined_vectors[:, order]
        refined_errors = refined_errors[order]
        if refined.size < k:
            raise _Incomplete(f"only {refined.size} distinct eigenvalues were found near the "
                              f"{k} rightmost")
        kth = refined[k - 1].real
        tie = _separable.TIE_RTOL * max(float(np.max(np.abs(refined))), 1e-300)
        # The known points (refined, and the other estimates not close to a refined one) flatten
        # the argument of det P in the count; the cut goes midway to the next one left.
        # Estimates within 1e-7 (relative) of a better one are the same eigenvalue.
        poles = np.asarray(poles, dtype=complex)
        if poles.size < 2 * self.N and 2 * self.N <= self.rescue_dense_states:
            # Cheap here, and with every eigenvalue estimated the count needs few points.
            dense = np.linalg.eigvals(self._dense_A())
            poles = np.concatenate([poles, _far_from(dense, poles, 1e-7)])
        poles = np.concatenate([refined, _far_from(poles, refined, 1e-7)])
        below = poles.real[poles.real < kth - tie - refined_errors[k - 1]]
        next_re = float(below.max()) if below.size else kth - 0.2 * scale
        cut = 0.5 * (kth + next_re)
        count = self._count_right_of(cut, poles)
        found = int(np.sum(refined.real > cut))
        if count is None:
            self.uncertified = (
                f"the sparse eigenvalues could not be certified complete: the argument-"
                f"principle count of the zeros of det(s^2 I + s B + L) right of Re s = "
                f"{cut:.6g} did not converge within its budget ({self._count_budget()} "
                f"factorisations, {_COUNT_TIME_FACTOR} times the first Krylov run) "
                f"(N={self.N}); the result is uncertified (an eigenvalue may be missing); "
                + self._bound_note())
        elif count != found:
            raise _Incomplete(f"a count of the zeros of det(s^2 I + s B + L) finds {count} "
                              f"eigenvalues right of Re s = {cut:.6g}, the shifts found {found}")
        self._check_accuracy(refined[:k], refined_errors[:k])
        vector = None
        if want_vector:
            vector = self._position_vector(refined_vectors[:, 0])
        return refined[:k], vector

    def _bound_note(self):
        """What is proved about the margin when the search is not certified."""
        bound = self.lower_bound
        if bound is None and self.grounded:
            if self.symmetric:
                # Real eigenvalues of a grounded symmetrisable formation are negative, and
                # non-real ones have Re s <= -b_min/2.
                bound = 0.0
            else:
                box = self._enclosure()
                reach = max(self.b_min**2 - 4 * box['alpha_lo'], 0.0) + 2 * box['kappa']
                bound = -min(box['radius'], (-self.b_min + math.sqrt(reach)) / 2)
        if bound is None:
            return "no lower bound on the margin was proved"
        return (f"the margin is proved to be at least {bound:.6g} (every eigenvalue has "
                f"Re s <= {-bound:.6g})")

    def _check_accuracy(self, values, errors):
        """Record a warning when the estimated errors are large next to ``|Re s|``."""
        if not self.grounded:
            return
        real = np.abs(np.asarray(values).real)
        errors = np.asarray(errors, dtype=float)
        with np.errstate(divide='ignore', invalid='ignore'):
            relative = np.where(real > 0, errors / real, np.where(errors > 0, np.inf, 0.0))
        worst = float(np.max(relative)) if relative.size else 0.0
        if worst > _SPARSE_WARN_RTOL:
            self.inaccurate = (
                f"the rightmost eigenvalues are only accurate to about {worst:.2g} of |Re s| "
                f"(their first-order error, eps times the scale of L and B times their "
                f"condition number, is not small next to the margin); the margin may have "
                "lost its relative accuracy and its sign")

    def _count_budget(self):
        return int(min(_COUNT_MAX_FACTORISATIONS, 3e7 / (self.T.nnz + self.N)))

    def _count_right_of(self, cut, poles):
        """How many eigenvalues of A have ``Re s > cut``; None when the count fails.

        For a symmetric ``T`` and ``-b_min/2 < cut < 0`` only real eigenvalues lie there,
        and they are counted by Sylvester's inertia of ``P(cut)`` (each eigenvalue branch of
        the increasing ``P(s)`` crosses zero once between ``cut`` and 0, where ``P = T``
        is positive semidefinite).  Otherwise by the argument principle on a rectangle that
        holds the enclosure's part right of ``cut``: the winding of ``det P(s) / prod (s - p)``
        over the known points ``p`` (which only flatten the argument; the count does not
        depend on them) plus the number of ``p`` inside.  The boundary is sampled adaptively,
        finer near the points ``p``, until each step changes ``log`` of the ratio by less
        than ``pi/4`` on each half, the halves add up to the whole, and the step is shorter
        than twice the distance to a point ``p`` that lies within ``_POLE_TRUST`` (relative)
        of it: the points are estimates accurate to that.
        """
        scale = self._scale()
        if self.symmetric and -self.b_min / 2 < cut < 0:
            lu = self._pencil_lu(complex(cut))
            if lu is not None and np.array_equal(lu.perm_r, lu.perm_c):
                pivots = lu.U.diagonal()
                if np.min(np.abs(pivots)) > 1e-12 * scale:
                    return int(np.sum(pivots < 0))
        box = self._enclosure()
        if self.symmetric:
            re_bound, im_bound = 0.0, box['omega_max']
        else:
            # Re s = (-beta + Re sqrt(beta^2 - 4 ell)) / 2 with Re ell >= alpha_lo and
            # |Im ell| <= kappa: Re sqrt(.) <= sqrt(max(beta^2 - 4 alpha_lo, 0) + 2 kappa),
            # largest at beta = b_min.
            reach = max(self.b_min**2 - 4 * box['alpha_lo'], 0.0) + 2 * box['kappa']
            re_bound = min(box['radius'], (-self.b_min + math.sqrt(reach)) / 2)
            im_bound = box['radius']
        if cut > -self.b_min / 2:
            # Right of -b_min/2 an eigenvalue has |Im s| <= kappa / (2 (Re s + b_min/2)).
            im_bound = min(im_bound, box['kappa'] / (2 * (cut + self.b_min / 2)))
        if cut >= re_bound:
            return 0
        # The edges other than Re s = cut keep `margin` from every eigenvalue.
        margin = 0.5 * (re_bound - cut + im_bound) + 1e-12 * scale
        right, height = re_bound + margin, im_bound + margin
        budget = self._count_budget()
        poles = np.asarray(poles, dtype=complex)
        evaluations = [0]
        # A count costs at most _COUNT_TIME_FACTOR times the first Krylov run: beyond that
        # an uncertified result with its bound is worth more than minutes of work.
        deadline = math.inf if self.first_run_seconds is None else \
            time.perf_counter() + max(_COUNT_TIME_FACTOR * self.first_run_seconds,
                                      _COUNT_MIN_SECONDS)

        def log_ratio(z):
            evaluations[0] += 1
            if time.perf_counter() > deadline:
                return None
            lu = self._pencil_lu(complex(z))
            if lu is None:
                return None
            pivots = lu.U.diagonal()
            if np.any(pivots == 0):
                return None
            modulus = float(np.sum(np.log(np.abs(pivots))))
            angle = float(np.sum(np.angle(pivots)))
            angle += math.pi * (_parity(lu.perm_r) + _parity(lu.perm_c))
            if poles.size:
                difference = z - poles
                modulus -= float(np.sum(np.log(np.abs(difference))))
                angle -= float(np.sum(np.angle(difference)))
            return modulus, angle

        corners = [complex(cut, -height), complex(right, -height), complex(right, height),
                   complex(cut, height)]
        # First steps short enough that the zeros and points not cancelled, at distance
        # `margin` or more, cannot turn the argument by 7 pi / 4 on a half step (which the
        # sampling would not see); closer ones show as local changes and are refined.
        unmatched = abs(2 * self.N - poles.size) + 8
        distances = [margin, margin, margin, right - cut]
        edges = list(zip(corners, corners[1:] + corners[:1]))
        steps = [max(8, int(math.ceil(abs(stop - start) * unmatched / (11 * distance))))
                 for (start, stop), distance in zip(edges, distances)]
        if sum(steps) > budget / 2:
            return None     # hopeless within the budget: say so at once
        points = []
        for (start, stop), count in zip(edges, steps):
            points.extend(start + (stop - start) * np.arange(count) / count)
        points.append(corners[0])
        logs = []
        for z in points[:-1]:
            value = log_ratio(z)
            if value is None:
                return None
            logs.append(value)
        logs.append(logs[0])
        stack = [(points[j], points[j + 1], logs[j], logs[j + 1])
                 for j in range(len(points) - 2, -1, -1)]
        smallest = 1e-13 * (height + abs(cut) + right)
        guard = _POLE_TRUST * scale

        def change(fa, fb):
            angle = (fb[1] - fa[1] + math.pi) % (2 * math.pi) - math.pi
            return complex(fb[0] - fa[0], angle)

        total = 0.0
        while stack:
            a, b, fa, fb = stack.pop()
            if evaluations[0] >= budget or abs(b - a) < smallest:
                return None
            middle = 0.5 * (a + b)
            fm = log_ratio(middle)
            if fm is None:
                return None
            whole, first, second = change(fa, fb), change(fa, fm), change(fm, fb)
            near = _segment_distance(a, b, poles) if poles.size else math.inf
            # Both halves small and adding up to the whole: no 2 pi slipped through unseen.
            # A point p closer than `guard` may be a zero's estimate on the other side of the
            # boundary: the two would cancel in the sampled ratio unless steps stay short
            # next to p.  Further away, p and its zero are on the same side.
            if max(abs(first.real), abs(first.imag), abs(second.real),
                   abs(second.imag)) <= math.pi / 4 \
                    and abs(first + second - whole) <= 1e-2 \
                    and (abs(b - a) <= 2 * near or near > guard):
                total += first.imag + second.imag
                continue
            stack.append((middle, b, fm, fb))
            stack.append((a, middle, fa, fm))
        inside = int(np.sum((poles.real > cut) & (poles.real < right)
                            & (np.abs(poles.imag) < height)))
        return int(round(total / (2 * math.pi))) + inside

    def _perron_certifies(self, s, x):
        """Is the real eigenvalue `s` with position vector `x` certainly the rightmost?

        For real ``s`` in ``(-b_min/2, 0]`` the matrix ``P(s) = s^2 I + s B + T`` is a
        symmetric Z-matrix that increases with ``s`` (``P(s) - P(r) = (s - r)(s + r + B)``),
        so each of its eigenvalue branches crosses zero at most once there, and the rightmost
        real eigenvalue of the pencil is where the smallest branch does.  The smallest
        branch's null vector is the positive Perron vector (connected vehicles), while no
        other eigenvector has one sign.  A one-signed ``x`` thus certifies that no real
        eigenvalue lies right of ``s``; non-real ones have ``Re <= -b_min/2`` (enclosure).
        """
        if abs(s.imag) > 1e-12 * abs(s) or not -self.b_min / 2 < s.real < 0:
            return False
        x = np.asarray(x)
        if np.max(np.abs(x.imag)) > 1e-8 * np.max(np.abs(x)):
            x = x * np.exp(-1j * np.angle(x[np.argmax(np.abs(x))]))
        x = x.real
        x = x if x[np.argmax(np.abs(x))] > 0 else -x
        return bool(np.min(x) > 1e-8 * np.max(x))

    def _dense_A(self):
        N = self.N
        return np.block([[np.zeros((N, N)), np.eye(N)],
                         [-self.T.toarray(), -np.diag(self.b)]])

    @staticmethod
    def _merge(discs, N):
        """Union of the eigenvalues of all discs (with mirror images), once per eigenvector.

        Values within their error estimates of each other are one eigenvalue unless their
        eigenvectors are independent (:func:`_distinct`): a value found in several discs, or
        twice in one (a spurious copy of a poorly resolved Ritz value), is kept once, while a
        multiple eigenvalue keeps one value per independent eigenvector.  Returns the values,
        their position vectors and error estimates.
        """
        values, vectors, errors = [], [], []
        for disc in discs:
            disc_values, disc_vectors, disc_errors = disc[2], disc[3][:N], disc[4]
            values += [disc_values, np.conj(disc_values)]
            vectors += [disc_vectors, np.conj(disc_vectors)]
            errors += [disc_errors, disc_errors]
        values, vectors, errors = np.concatenate(values), np.hstack(vectors), \
            np.concatenate(errors)
        keep = _distinct(values, vectors, errors)
        return values[keep], vectors[:, keep], errors[keep]

    def _chords(self, discs, omega):
        """Intervals of Re s covered at heights omega by each disc and its mirror image."""
        centres = np.array([d[0] for d in discs] + [np.conj(d[0]) for d in discs])
        radii = np.array([d[1] for d in discs] * 2) * (1 - 1e-9)
        half = np.sqrt(np.maximum(radii[None, :]**2 - (omega[:, None] - centres.imag)**2, 0))
        inside = radii[None, :]**2 >= (omega[:, None] - centres.imag)**2
        return centres.real - half, centres.real + half, inside

    def _uncovered(self, discs, bound, box):
        """Lowest point (omega, re_lo, re_hi) of the enclosure right of `bound` not covered."""
        radii = [d[1] for d in discs]
        omega_max = box['omega_max']
        step = max(min(radii) / 16, omega_max / 20000) if omega_max > 0 else 1.0
        count = int(min(max(omega_max / step, 1), 20000)) + 1
        omega = np.linspace(0.0, omega_max, count)
        right = self._top(omega, box)
        left = np.where(omega > 0, max(bound, box['left']), bound)
        need = right > left
        if not need.any():
            return None
        lo, hi, inside = self._chords(discs, omega)
        reach = np.where(need, left, np.inf)
        # Sweep the chords from the left: `reach` is how far each row is covered.
        order = np.argsort(lo, axis=1)
        lo_sorted = np.take_along_axis(lo, order, axis=1)
        hi_sorted = np.take_along_axis(hi, order, axis=1)
        ok_sorted = np.take_along_axis(inside, order, axis=1)
        for j in range(lo.shape[1]):
            usable = ok_sorted[:, j] & (lo_sorted[:, j] <= reach)
            reach = np.where(usable, np.maximum(reach, hi_sorted[:, j]), reach)
        failing = np.flatnonzero(need & (reach < right))
        if failing.size == 0:
            return None
        row = failing[0]
        return float(omega[row]), float(reach[row]), float(right[row])

    @staticmethod
    def _next_shift(gap, discs):
        omega, lo, hi = gap
        lo = max(lo, -1e300)
        if not math.isfinite(hi):
            hi = lo + max(discs[-1][1], 1e-300)
        width = (hi - lo) / 2
        radius = discs[-1][1]
        rise = 0.7 * math.sqrt(max(radius**2 - width**2, 0.0))
        return complex(lo + width, omega + rise)

    def _quadratic_vector(self, discs, target):
        best, vector = math.inf, None
        for _, _, values, vectors, _ in discs:
            for mirrored in (False, True):
                candidate = np.conj(values) if mirrored else values
                index = int(np.argmin(np.abs(candidate - target)))
                distance = abs(candidate[index] - target)
                if distance < best:
                    column = vectors[:self.N, index]
                    best, vector = distance, np.conj(column) if mirrored else column
        return self._position_vector(vector)


# -- the follow-up models without delay: the matrix polynomial ---------------------------------
#
# Relative or mixed velocity feedback and actuator lag (lattice_control._dynamics) give the
# characteristic matrix P(s) = s^3 T + s^2 I + s D + K, with K = L_p, D = L_v + diag(b) and
# T = diag(tau) (T = 0 without lag); the closed-loop eigenvalues are the s with P(s) x = 0.
#
# The certificate (the numerical-range argument).  Let x be a unit null vector of P(s), and
# c a real cut.  Expanding P around c, x^* P(s) x = sum_j a_j (s - c)^j = 0 with
# a_j = x^* P^(j)(c) x / j!.  When K, D (and T) are symmetric, every a_j is real, so s - c
# is a root of a real polynomial of degree 2 or 3, and Re s < c as soon as that polynomial
# is Hurwitz:
#
# * quadratic (no lag): a_0 = x^* P(c) x > 0 and a_1 = x^* (D + 2 c I) x > 0;
# * cubic (lag): a_3 = t = x^* T x in [tau_min, tau_max], a_2 = 1 + 3 c t, a_1 = x^* P'(c) x
#   and a_0 = x^* P(c) x, Hurwitz iff all are positive and a_2 a_1 > a_3 a_0.  The last is
#   (1 + 3 c t) a_1 - t a_0, linear in t, so it holds for every t in [tau_min, tau_max]
#   when it holds at both ends: x^* H_t x > 0 with H_t = (1 + 3 c t) P'(c) - t P(c),
#   t = tau_min and t = tau_max.
#
# Each condition is "a symmetric matrix is positive definite" for every x at once, which an
# L D L^T factorisation without row interchanges proves (Sylvester's law of inertia: all
# pivots positive).  The factorisation is exact for a matrix within its backward error
# (a multiple of eps |L| |D| |L^T|, bounded by eps times the longest column of L times the
# matrix's scale); the test is made on the matrix minus eta I with eta above that bound, so
# that positive pivots prove the matrix itself positive definite.  A cut c just right of the
# rightmost eigenvalue found passes exactly when that eigenvalue is real and no other lies
# right of it, or complex with its x^* D x the least value of the numerical range of D
# (uniform damping, no relative velocity feedback): then the margin is proved.  Otherwise
# the cuts that do pass prove a lower bound on the margin, which is reported with the
# uncertified value.  Gains that a diagonal similarity makes symmetric (the same one for
# L_p and L_v) are symmetrised first; other gains get no certificate.
#
# The k > 1 rightmost eigenvalues of the quadratic are certified complete by an inertia
# count: for a real cut c with D + 2 c I positive definite only real eigenvalues lie right
# of c (a non-real root of the scalar quadratic has Re s = -a_1' / 2 with a_1' = x^* D x),
# and for real s >= c every eigenvalue branch of the symmetric P(s) increases (P'(s) =
# 2 s I + D is positive definite), so the eigenvalues right of c are as many as the
# negative pivots of P(c).
_PENCIL_NEV = 20
# Relative residual ||P(s) x|| / (scale ||x||) above which a Ritz pair is rejected.
_PENCIL_RESIDUAL = 1e-8
# Bisection steps on the cut when only a lower bound on the margin can be proved.
_PENCIL_BOUND_STEPS = 12
# Most restarts of the unshifted ARPACK run that looks for eigenvalues of largest real part.
_PENCIL_LR_ITERATIONS = 300
# ... run only up to this many states (beyond, it converges too slowly to be worth its cost).
_PENCIL_LR_MAX_STATES = 20000


class _PencilSolver:
    """Rightmost eigenvalues of ``P(s) = s^3 T + s^2 I + s D + K`` (sparse), certified.

    See the comment above.  ``solve(k, want_vector)`` returns the `k` rightmost
    eigenvalues in the order of :func:`lattice_control._separable.sort_rightmost` and the
    position part of the first eigenvector; :attr:`uncertified` and :attr:`inaccurate` are
    set to messages when the result is not proved complete or not accurate to `tol`.
    """

    _arpack = _SparseSolver._arpack

    def __init__(self, formation, rng=None, *, tol=1e-10):
        self.formation = formation
        self.tol = float(tol)
        self.N = formation.N
        self.rng = np.random.default_rng(_DEFAULT_SEED if rng is None else rng)
        L = sp.csr_array(formation.laplacian)
        Lv = formation.velocity_laplacian
        damping = sp.diags_array(np.asarray(formation.damping, dtype=float))
        D = sp.csr_array(damping if Lv is None else sp.csr_array(Lv) + damping)
        tau = formation.lag_times
        self.tau = None if tau is None else np.asarray(tau, dtype=float)
        phi = _spectral.symmetrizing_potential(L)
        if phi is not None and Lv is not None and not _same_potential(sp.csr_array(Lv), phi):
            phi = None
        self.phi = phi
        self.symmetric = phi is not None
        if self.symmetric:
            self.K, self.D = _symmetrized(L), _symmetrized(D)
        else:
            self.K, self.D = L, D
        self.degree = 2 if self.tau is None else 3
        self.uncertified = None
        self.inaccurate = None
        self.lower_bound = None

    # The polynomial --------------------------------------------------------------------
    def _matrix(self, s, order=0):
        """``P^(order)(s) / order!`` at a real `s` (sparse, CSC)."""
        N = self.N
        tau = self.tau if self.tau is not None else np.zeros(N)
        if order == 0:
            diagonal = s ** 3 * tau + s * s
            return sp.csc_array(self.K + s * self.D + sp.diags_array(diagonal))
        if order == 1:
            return sp.csc_array(self.D + sp.diags_array(3 * s * s * tau + 2 * s))
        raise ValueError(order)

    def _apply(self, s, x):
        """``P(s) x`` (complex `s` allowed)."""
        out = self.K @ x + s * (self.D @ x) + s * s * x
        if self.tau is not None:
            out = out + s ** 3 * (self.tau * x)
        return out

    def _scale(self, s):
        a = abs(s)
        t = 0.0 if self.tau is None else float(self.tau.max())
        return (float(abs(self.K).sum(axis=1).max()) + a * float(abs(self.D).sum(axis=1).max())
                + a * a + t * a ** 3 + 1e-300)

    def _operator(self, sigma):
        """``(A - sigma I)^-1`` through one sparse LU of ``P(sigma)`` (module comment)."""
        N = self.N
        lu = _splu(self._matrix(sigma), False)
        D, tau = self.D, self.tau
        if tau is None:
            def matvec(z):
                z = np.asarray(z).ravel()
                f, g = z[:N], z[N:]
                x = -lu.solve(np.ascontiguousarray(g + D @ f + sigma * f))
                return np.concatenate([x, f + sigma * x])
            n = 2 * N
        else:
            def matvec(z):
                z = np.asarray(z).ravel()
                f, g, h = z[:N], z[N:2 * N], z[2 * N:]
                rhs = -tau * h - D @ f - (g + sigma * f) - sigma * tau * (g + sigma * f)
                x = lu.solve(np.ascontiguousarray(rhs))
                y = f + sigma * x
                return np.concatenate([x, y, g + sigma * y])
            n = 3 * N
        return spla.LinearOperator((n, n), matvec=matvec, dtype=float)

    def _rayleigh(self, s, x):
        """The root nearest `s` of ``x^T P(z) x = 0`` (symmetric ``P``: stationary)."""
        c0, c1, c2 = x @ (self.K @ x), x @ (self.D @ x), x @ x
        if self.tau is None:
            disc = np.sqrt(complex(c1 * c1 - 4 * c2 * c0))
            if (np.conj(c1) * disc).real < 0:
                disc = -disc
            q = -(c1 + disc) / 2
            roots = [q / c2] + ([c0 / q] if q != 0 else [])
        else:
            roots = list(np.roots([x @ (self.tau * x), c2, c1, c0]))
        best = min(roots, key=lambda z: abs(z - s))
        return complex(best)

    # Search ----------------------------------------------------------------------------
    def _candidates(self, k):
        """Eigenvalues and position vectors nearest the origin (and their conjugates)."""
        n = self.degree * self.N
        nev = min(n - 2, max(k + 10, _PENCIL_NEV))
        if n <= nev + 2 or n <= 2 * _PENCIL_NEV:
            # Too small for ARPACK: the dense linearisation (still certified below).
            A = self.formation.state_matrix().toarray()
            if self.symmetric:
                A = _similar_state_matrix(A, self.phi, self.degree)
            values, vectors = np.linalg.eig(A)
            return values, vectors[:self.N]
        operator = self._operator(0.0)
        v0 = self.rng.random(n) + 0.5
        try:
            theta, vectors = self._arpack(spla.eigs, operator, nev, v0, relaxed=1e-10)
        except _Unconverged as exc:
            raise MarginNoConvergence(
                f"ARPACK did not converge for the eigenvalues nearest the origin (N={self.N}) "
                f"after {_RETRIES} retries; the eigenvalues carried are the converged ones",
                _separable.sort_rightmost(1.0 / exc.partial[exc.partial != 0])) from None
        values = 1.0 / theta
        return values, vectors[:self.N]

    def _apply_A(self, z):
        """The state matrix (in the symmetrised coordinates) times `z`."""
        N = self.N
        p, v = z[:N], z[N:2 * N]
        force = -(self.K @ p) - self.D @ v
        if self.tau is None:
            return np.concatenate([v, force])
        a = z[2 * N:]
        return np.concatenate([v, a, (force - a) / self.tau])

    def _largest_real(self, nev):
        """Eigenvalues of largest real part by ARPACK on the state matrix itself (no shift):
        the modes that shift-invert at the origin reaches last, such as the oscillatory
        instability of a long lag.  Converged values only (None when none converged)."""
        n = self.degree * self.N
        operator = spla.LinearOperator((n, n), matvec=lambda z: self._apply_A(
            np.asarray(z).ravel()), dtype=float)
        v0 = self.rng.random(n) + 0.5
        try:
            with single_threaded_blas():
                values, vectors = spla.eigs(operator, k=nev, which='LR', v0=v0,
                                            ncv=min(n, max(2 * nev + 1, 40)),
                                            maxiter=_PENCIL_LR_ITERATIONS)
        except spla.ArpackNoConvergence as exc:
            values, vectors = exc.eigenvalues, exc.eigenvectors
        if values is None or len(values) == 0:
            return None
        return np.asarray(values), np.asarray(vectors)[:self.N]

    def solve(self, k, want_vector):
        values, vectors = self._candidates(k)
        values, vectors = self._merged(values, vectors, k)
        if self._margin_failed and 2 * _PENCIL_NEV < self.degree * self.N \
                <= _PENCIL_LR_MAX_STATES:
            extra = self._largest_real(min(self.degree * self.N - 2, max(k + 4, 8)))
            if extra is not None and np.max(extra[0].real) > values[0].real:
                self.uncertified = None
                values, vectors = self._merged(np.concatenate([values, extra[0]]),
                                               np.hstack([vectors, extra[1]]), k)
        refined, positions, errors = values, vectors, self._errors
        self._check_accuracy(refined[:k], errors[:k])
        vector = self._position_vector(positions[:, 0]) if want_vector else None
        return refined[:k], vector

    def _merged(self, values, vectors, k):
        """Refined, distinct, ordered candidates (and their certificate, :meth:`_certify`)."""
        refined, positions, errors = [], [], []
        for s, x in zip(values, vectors.T):
            norm = np.linalg.norm(x)
            if not norm > 0:
                continue
            x = x / norm
            if self.symmetric:
                real = abs(s.imag) <= 1e-12 * max(abs(s), 1e-300)
                if real:
                    x = (x * np.exp(-1j * np.angle(x[np.argmax(np.abs(x))]))).real
                    x = x / np.linalg.norm(x)
                t = self._rayleigh(s, x)
                if abs(self._apply(t, x)).max() <= abs(self._apply(s, x)).max():
                    s = complex(t.real) if real else t
            scale = self._scale(s)
            if np.linalg.norm(self._apply(s, x)) > _PENCIL_RESIDUAL * scale:
                continue
            slope = abs(np.vdot(np.conj(x), self.D @ x + 2 * s * x
                                + (0 if self.tau is None else 3 * s * s * self.tau * x)))
            refined.append(s)
            positions.append(x)
            errors.append(np.finfo(float).eps * scale / slope if slope > 0 else math.inf)
            if s.imag != 0 and not np.any(np.isclose(values, np.conj(s), rtol=1e-9, atol=0)):
                refined.append(np.conj(s))
                positions.append(np.conj(x))
                errors.append(errors[-1])
        if len(refined) < k:
            raise MarginNoConvergence(
                f"the sparse search found {len(refined)} converged eigenvalues, fewer than "
                f"k={k} (N={self.N})", _separable.sort_rightmost(np.asarray(refined)))
        refined = np.array(refined, dtype=complex)
        positions = np.column_stack(positions)
        errors = np.array(errors)
        keep = _distinct(refined, positions, errors)
        refined, positions, errors = refined[keep], positions[:, keep], errors[keep]
        order = _separable.rightmost_order(refined)
        refined, positions, errors = refined[order], positions[:, order], errors[order]
        if refined.size < k:
            raise MarginNoConvergence(
                f"the sparse search found {refined.size} distinct eigenvalues, fewer than "
                f"k={k} (N={self.N})", refined)
        self.uncertified = None
        self._margin_failed = False
        self._certify(refined, k, errors)
        self._errors = errors
        return refined, positions

    def _check_accuracy(self, values, errors):
        real = np.abs(values.real)
        with np.errstate(divide='ignore', invalid='ignore'):
            relative = np.where(real > 0, errors / real, np.inf)
        worst = float(np.max(relative)) if relative.size else 0.0
        if worst > _SPARSE_WARN_RTOL:
            self.inaccurate = (
                f"the rightmost eigenvalues are only accurate to about {worst:.2g} of |Re s| "
                "(eps times the scale of P(s) over |x^T P'(s) x|); the margin may have lost "
                "its relative accuracy and its sign")

    _position_vector = _SparseSolver._position_vector

    # Certificate -----------------------------------------------------------------------
    def _definite(self, matrix):
        """True when the symmetric sparse `matrix` is proved positive definite."""
        matrix = sp.csc_array(matrix)
        scale = float(abs(matrix).sum(axis=1).max()) + 1e-300
        eps = np.finfo(float).eps
        eta = 1e3 * eps * scale
        for _ in range(2):
            shifted = sp.csc_array(matrix - eta * sp.identity(self.N, format='csc'))
            try:
                lu = _splu(shifted, True)
            except RuntimeError:
                return False
            if not np.array_equal(lu.perm_r, lu.perm_c):
                return False
            # The backward error of L D L^T: eps times the longest column of L times the
            # matrix's scale (times a safety factor of 8).
            needed = 8 * eps * float(np.max(np.diff(sp.csc_array(lu.L).indptr))) * scale
            if needed <= eta:
                return bool(np.all(lu.U.diagonal() > 0))
            eta = needed
        return False

    def _hurwitz(self, c):
        """Is every eigenvalue proved to have ``Re s < c`` (the comment above)?"""
        if not self.symmetric:
            return False
        tau = self.tau
        if tau is not None and not np.all(1 + 3 * c * tau > 0):
            return False
        P, dP = self._matrix(c), self._matrix(c, 1)
        if tau is None:
            return self._definite(dP) and self._definite(P)
        for t in sorted({float(tau.min()), float(tau.max())}):
            if not self._definite((1 + 3 * c * t) * dP - t * P):
                return False
        return self._definite(dP) and self._definite(P)

    def _inertia_count(self, c):
        """Eigenvalues right of the real cut `c` (no lag, ``D + 2 c I`` definite), or None."""
        if not self.symmetric or self.tau is not None or not self._definite(self._matrix(c, 1)):
            return None
        try:
            lu = _splu(self._matrix(c), True)
        except RuntimeError:
            return None
        pivots = lu.U.diagonal()
        scale = self._scale(c)
        if not np.array_equal(lu.perm_r, lu.perm_c) \
                or np.min(np.abs(pivots)) < 1e3 * np.finfo(float).eps * scale:
            return None
        return int(np.sum(pivots < 0))

    def _certify(self, values, k, errors):
        first = values[0]
        size = max(abs(first), 1e-300)
        # The cut must clear the factorisations' rounding: P(c) grows like (c - s) P'(s).
        floor = 4e3 * float(errors[0]) if np.isfinite(errors[0]) else math.inf
        offset = max(self.tol * max(abs(first.real), 1e-300), floor, 1e-15 * size)
        if not math.isfinite(offset):
            self.uncertified = ("the sparse margin could not be certified: the rightmost "
                                "eigenvalue found is ill-conditioned (x^T P'(s) x = 0)")
            return
        if k > 1:
            kth, rest = values[k - 1].real, values.real[k:]
            below = rest[rest < kth - _separable.TIE_RTOL * size]
            if below.size == 0:
                self.uncertified = (
                    f"the {k} rightmost eigenvalues could not be certified complete: the "
                    "sparse search found no eigenvalue left of the k-th to place a cut")
                return
            cut = 0.5 * (kth + float(below.max()))
            count = self._inertia_count(cut)
            found = int(np.sum(values.real > cut))
            if count is None:
                self.uncertified = (
                    f"the {k} rightmost eigenvalues could not be certified complete: an "
                    "inertia count of P(c) needs symmetric (or symmetrisable) gains, no lag "
                    "and only real eigenvalues right of the cut; the margin itself is "
                    + ("proved" if self._hurwitz(first.real + offset) else "not proved"))
            elif count != found:
                raise MarginNoConvergence(
                    f"an inertia count finds {count} eigenvalues right of Re s = {cut:.6g}, the "
                    f"sparse search found {found} (N={self.N})", values)
            return
        if self._hurwitz(first.real + offset):
            self.lower_bound = -(first.real + offset)
            return
        self._margin_failed = True
        self.uncertified = ("the sparse margin could not be certified: "
                            + self._bound_note(first.real + offset))

    def _bound_note(self, low):
        if not self.symmetric:
            return ("the numerical-range certificate needs gains that one diagonal similarity "
                    "makes symmetric for both L_p and L_v; no lower bound on the margin was "
                    "proved (an eigenvalue right of the one found may have been missed)")
        high = max(0.0, low) + 1e-300
        if not self._hurwitz(high):
            return ("no cut Re s = c with c <= 0 passes the numerical-range test, so no lower "
                    "bound on the margin was proved (an eigenvalue right of the one found may "
                    "have been missed)")
        for _ in range(_PENCIL_BOUND_STEPS):
            middle = 0.5 * (low + high)
            if self._hurwitz(middle):
                high = middle
            else:
                low = middle
        self.lower_bound = -high
        return (f"the numerical-range test proves every eigenvalue has Re s < {high:.6g}, a "
                f"margin of at least {-high:.6g}; the value returned is the rightmost "
                "eigenvalue found (the rightmost one is non-real with x^* D x above the least "
                "value of D's numerical range, or another lies right of it)")


def _symmetrized(M):
    """``S M S^-1`` for the diagonal ``S`` that symmetrises `M`, entrywise: ``-sqrt(m_ij m_ji)``
    off the diagonal (no overflow of ``S`` on long mistuned lattices)."""
    off = M - sp.diags_array(M.diagonal())
    root = sp.csr_array(abs(off).multiply(sp.csr_array(abs(off).T))).sqrt()
    return sp.csr_array(sp.diags_array(M.diagonal()) - root)


def _same_potential(M, phi):
    """Does ``exp(phi)`` symmetrise `M` too (``phi_i - phi_j = log(m_ji / m_ij) / 2``)?"""
    coo = sp.coo_array(M)
    off = coo.row != coo.col
    rows, cols, vals = coo.row[off], coo.col[off], -coo.data[off]
    if rows.size == 0:
        return True
    if np.any(vals <= 0):
        return False
    W = sp.csr_array((vals, (rows, cols)), shape=M.shape)
    W.sum_duplicates()
    transposed = sp.csr_array(W.T)
    W.sort_indices()
    transposed.sort_indices()
    if not (np.array_equal(W.indptr, transposed.indptr)
            and np.array_equal(W.indices, transposed.indices)):
        return False
    r = np.repeat(np.arange(M.shape[0]), np.diff(W.indptr))
    c = W.indices
    wanted = 0.5 * (np.log(transposed.data) - np.log(W.data))
    have = phi[r] - phi[c]
    return bool(np.all(np.abs(wanted - have) <= 1e-10 * (1 + np.abs(have))))


def _similar_state_matrix(A, phi, degree):
    """``blockdiag(S, .., S) A blockdiag(S, .., S)^-1`` with ``S = exp(phi)`` (small A only)."""
    s = np.tile(np.exp(phi - phi.max()), degree)
    return (A * s[:, None]) / s[None, :]
