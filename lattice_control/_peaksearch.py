"""The frequency-peak search behind the H-infinity norms: ``sup_w sigma_max(G(j w))``.

The model is ``p'' + diag(b) p' + L p = B_d w`` with outputs ``C_o p`` (and ``C_o p'``), so on
the imaginary axis ``G(j w) = C_o M(w)^{-1} B_d`` with ``M(w) = L - w^2 I + j w diag(b)``
(times ``[I; j w I]`` with velocity outputs).  This module holds the machinery, shared by
every analysis that needs such a peak:

* evaluators of ``F(w) = sigma_max(G(j w))`` and ``dF/dw`` (`Response` and its dense,
  sparse-LU and tridiagonal subclasses);
* `maximize`: a scan over ``w = 0``, candidate frequencies and log-spaced points, local
  maxima refined by a root search on the analytic derivative (`refine`), a maximum at
  ``w = 0`` decided by the curvature there (`Response.dc_peak`); where the response has an
  upper bound of ``F`` on an interval (`TridiagonalResponse.interval_bound`, one-directional
  blocks) the points whose bracket it puts below the best sample are skipped
  (`bounded_samples`);
* `top_singular_triple`: the largest singular triple of a transfer given by its solves
  (also the norm gradients' of :mod:`lattice_control._sensitivity`);
* `LevelSet` and `certify`: the Hamiltonian level-set test that certifies the peak of a
  small system (Boyd, Balakrishnan and Kabamba 1989; Bruinsma and Steinbuch 1990);
* the scan range (`frequency_range`), the modal candidate frequencies
  (`modal_frequencies`) and the default scan density (`default_scan`).

Loops over frequencies run with one BLAS thread (:mod:`lattice_control._threads`): each
evaluation is a small dense or sparse problem, and a multithreaded pool only adds wake-up
and synchronisation costs (12 to 57 times slower on a loaded two-core machine).
:func:`lattice_control.hinfnorm` documents the method and its accuracy.
"""

import math
import warnings

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.linalg.blas import zdotc, zgemv
from scipy.linalg.lapack import dtbtrs, zgttrf, zgttrs
from scipy.optimize import brentq, minimize_scalar

from . import _limits, _spectral
from ._dynamics import stiffness
from ._threads import small_dense_loop

__all__ = []

#: Poles found near the scan frequencies (large systems) that become candidates.
POLE_CANDIDATES = 12

#: Shift-invert Arnoldi steps per scan point to find the poles nearest ``j w``.
POLE_STEPS = 16

#: The seed of the Krylov start vectors when no rng is given (reproducible results).
DEFAULT_SEED = 1234

#: Conjugate-gradient steps of the curvature test at ``w = 0`` (`Response.dc_peak`) before it
#: leaves the decision to the root search.
DC_CG_STEPS = 60
#: Power steps for the top singular vector of ``G(0)`` in that test, and the agreement of
#: consecutive iterates that ends them.
DC_POWER_STEPS = 60
DC_VECTOR_RTOL = 1e-14
#: Rounding of the curvature, in units of ``sqrt(n) eps`` times the size of its cancelling
#: terms: the solves' componentwise errors add up along the block like a random walk
#: (measured on predecessor platoons at the threshold, where c = 0 exactly: at most 0.4
#: from 10^2 to 10^6 vehicles).
DC_ROUNDING = 2

#: A scan point of a tridiagonal block ends its Lanczos steps once the top Ritz pair's
#: residual is below this, relative (`short_lanczos`): the value is then within 1e-6 of an
#: eigenvalue of ``G^H G``, far finer than the scan needs (it only ranks local maxima, which
#: are refined accurately), and the Ritz value stays a lower bound.
SCAN_RTOL = 1e-6

#: Level-set iterations before the search gives up certifying (it converges quadratically,
#: Boyd and Balakrishnan 1990; two or three iterations are typical).
CERTIFY_ITERATIONS = 8

#: A Hamiltonian eigenvalue with ``|Re| <= CROSSING_RTOL ||H||`` counts as imaginary.  The
#: two imaginary eigenvalues that merge where the gain touches the level form a Jordan block
#: and move by about ``sqrt(eps) ||H|| = 1.5e-8 ||H||`` under rounding; a sevenfold safety
#: factor keeps them.  Spurious crossings (lightly damped poles, say) cost evaluations only.
CROSSING_RTOL = 1e-7

#: The level-set test starts from the assembled ``L``, so (as slycot) it resolves the gain
#: to about ``eps kappa`` relative, ``kappa = gain ||L||_inf``; where that exceeds this the
#: test still runs (it finds peaks far above the level) but the result is not certified.
CERTIFY_ACCURACY = 1e-6


class Response:
    """``F(w) = sqrt(1 + w^2)^v sigma_max(C_o M(w)^{-1} B_d)`` and ``dF/dw`` at one frequency.

    ``M(w) = L - w^2 I + j w diag(b)``.  Subclasses supply the factorisation; the singular
    triple comes from a dense SVD when the restricted transfer is small, else from ARPACK on
    ``G^H G`` (or ``G G^H``) applied through the factors.
    """

    #: Relative residual that ends a scan point's Lanczos steps early (None: all 8 steps).
    scan_rtol = None

    def __init__(self, n, damping, inputs, outputs, velocity, rng=None,
                 explicit_max=None):
        self.n = n
        self.damping = damping
        self.inputs = inputs
        self.outputs = outputs
        self.velocity = velocity
        self.n_in = n if inputs is None else len(inputs)
        self.n_out = n if outputs is None else len(outputs)
        self._start = None
        self._workspace = {}
        self._rng = np.random.default_rng(DEFAULT_SEED if rng is None else rng)
        self.evaluations = 0
        # None: NORM_EXPLICIT_MAX_SIGNALS, read when the response is built.
        self.explicit_max = (_limits.NORM_EXPLICIT_MAX_SIGNALS if explicit_max is None
                             else explicit_max)

    # Subclasses: factor(w) -> (solve, solve_adjoint) acting on (n,) or (n, k) arrays.
    def _embed(self, x, index):
        if index is None:
            return x.astype(complex, copy=False)
        full = np.zeros((self.n,) + x.shape[1:], dtype=complex)
        full[index] = x
        return full

    @staticmethod
    def _restrict(x, index):
        return x if index is None else x[index]

    def __call__(self, w, accurate=True, derivative=True, tol=1e-10):
        self.evaluations += 1
        solve, solve_adjoint = self.factor(w, accurate)
        apply = lambda v: self._restrict(solve(self._embed(v, self.inputs)), self.outputs)
        apply_adjoint = lambda u: self._restrict(solve_adjoint(self._embed(u, self.outputs)),
                                                 self.inputs)
        sigma, u, v = self._top_singular(apply, apply_adjoint, accurate, tol, derivative)
        weight = np.sqrt(1.0 + w * w) if self.velocity else 1.0
        if not derivative or not np.isfinite(sigma) or sigma == 0:
            return weight * sigma, None
        # d sigma / dw = Re(u^H G' v) with G' = -C X M' X B, X = M^{-1}.
        p = solve(self._embed(v, self.inputs))
        q = solve_adjoint(self._embed(u, self.outputs))
        dsigma = -np.real(np.vdot(q, (-2.0 * w + 1j * self.damping) * p))
        if self.velocity:
            return weight * sigma, w / weight * sigma + weight * dsigma
        return sigma, dsigma

    def _top_singular(self, apply, apply_adjoint, accurate, tol, vectors=True):
        sigma, u, v, last = top_singular_triple(
            apply, apply_adjoint, self.n_in, self.n_out, tol, explicit_max=self.explicit_max,
            accurate=accurate, vectors=vectors, rng=self._rng, previous=self._start,
            scan_rtol=self.scan_rtol, workspace=self._workspace)
        if last is not None:
            self._start = last
        return sigma, u, v

    def dc_peak(self, tol, w_first):
        """``F(0)`` when ``w = 0`` is the peak of ``F`` on ``[0, w_first]`` to `tol`, else None.

        ``F`` is even in ``w``, so ``F(w)^2 = F(0)^2 + c w^2 + O(w^4)``, and ``w = 0`` is the
        local maximum to `tol` when ``c w_first^2 <= 2 tol F(0)^2`` (`dc_curvature`), or
        when ``c`` is zero to the rounding of its terms (the threshold case ``k0 = b0^2/2`` of
        predecessor platoons, where ``c = 0`` exactly; ``F`` then exceeds ``F(0)`` on
        ``[0, w_first]`` by at most ``noise w_first^2 / (4 F(0)^2)`` relative, the resolution
        of the problem in floating point there): no root search on a derivative that
        vanishes at 0 (and is rounding noise near it) is needed.
        """
        found = self.dc_curvature(tol, w_first)
        if found is None:
            return None
        gain, c, noise = found
        if c > max(self._dc_limit(gain, tol, w_first), noise):
            return None
        return gain             # F(0) = sigma(0), velocity outputs too

    @staticmethod
    def _dc_limit(s0, tol, w_first):
        return 2.0 * max(tol, 4 * np.finfo(float).eps) * s0 * s0 / (w_first * w_first)

    def dc_curvature(self, tol, w_first=None):
        """``(F(0), c, noise)``: ``F(w)^2 = F(0)^2 + c w^2 + O(w^4)``, ``c`` to about
        ``noise`` (rounding), or None when not settled.

        With `w_first`, ``c`` may be a lower bound that already exceeds the limit of
        `dc_peak` (the computation stops there).  With ``X = M(0)^{-1}`` (real),
        ``M' = j D`` and ``M'' = -2 I`` (``D = diag(b)``),
        ``G(j w) = G0 + j w G1 + w^2 G2 + O(w^3)`` with ``G0 = C X B``,
        ``G1 = -C X D X B`` and ``G2 = C (X^2 - X D X D X) B``, all real, and second-order
        perturbation of the top eigenvalue ``s0^2`` of ``G^H G`` (unit real ``v``,
        ``G0 v = s0 u``) gives

            ``c = |G1 v|^2 + 2 s0 u^T G2 v + r^T (s0^2 I - G0^T G0)^+ r``,
            ``r = G0^T G1 v - s0 G1^T u``

        (``r`` is orthogonal to ``v``; with velocity outputs ``F^2 = (1 + w^2) sigma^2`` adds
        ``s0^2``).  The last term is nonnegative and is summed over the SVD of an explicit
        ``G0``, or by conjugate gradients on the complement of ``v`` (each step two solves
        with the factors at 0), ``v`` then from power iteration to rounding (the terms
        cancel where ``c ~ 0``); None when they do not settle.  The factors at ``w = 0`` are
        the accurate ones of the subclass (row sums of the tridiagonal block).
        """
        solve, solve_adjoint = self.factor(0.0, True)
        cols = lambda x: self._embed(x, self.inputs)
        rows = lambda y: self._embed(y, self.outputs)
        apply = lambda v: self._restrict(solve(cols(v)), self.outputs)
        adjoint = lambda u: self._restrict(solve_adjoint(rows(u)), self.inputs)
        gram = lambda x: adjoint(apply(x)).real
        if min(self.n_in, self.n_out) <= self.explicit_max:
            s0, u, v = self._top_singular(apply, adjoint, True, tol, True)
            if not (np.isfinite(s0) and s0 > 0):
                return None
            # The top pair of a real G0 is real up to one phase.
            phase = v[np.argmax(np.abs(v))]
            v = (v * (abs(phase) / phase)).real
            v /= np.linalg.norm(v)
        else:
            # The terms of c are of size s0^4 b^2 and cancel where c ~ 0, so v must be
            # accurate to rounding, not to tol: power iteration on G0^T G0 (nonnegative,
            # X being the inverse of an M-matrix) from the positive vector of ones, until
            # the iterates agree to DC_VECTOR_RTOL.
            v = np.full(self.n_in, 1.0 / math.sqrt(self.n_in))
            for _ in range(DC_POWER_STEPS):
                y = gram(v)
                size = float(np.linalg.norm(y))
                if not (np.isfinite(size) and size > 0):
                    return None
                y /= size
                change = float(np.linalg.norm(y - v))
                v = y
                if change <= DC_VECTOR_RTOL:
                    break
            else:
                return None
        p = solve(cols(v)).real                       # X B v
        s0 = float(np.linalg.norm(self._restrict(p, self.outputs)))
        if not (np.isfinite(s0) and s0 > 0):
            return None
        u = self._restrict(p, self.outputs) / s0
        d = np.asarray(self.damping, dtype=float)
        dp = solve(d * p).real                        # X D X B v
        g1v = -self._restrict(dp, self.outputs)
        xp = self._restrict(solve(p).real, self.outputs)
        xdxdp = self._restrict(solve(d * dp).real, self.outputs)
        g2v = xp - xdxdp
        xu = solve_adjoint(rows(u)).real              # X^T C^T u
        g1tu = -self._restrict(solve_adjoint(d * xu).real, self.inputs)
        r = adjoint(g1v).real - s0 * g1tu
        r -= v * (v @ r)
        frozen = float(g1v @ g1v + 2.0 * s0 * (u @ g2v))
        # The terms of `frozen` are of size `terms` (s0^4 b^2) and cancel where c ~ 0: c
        # is known to about DC_ROUNDING sqrt(n) eps terms.
        terms = float(g1v @ g1v + 2.0 * s0 * (abs(u @ xp) + abs(u @ xdxdp)))
        if self.velocity:
            frozen += s0 * s0
            terms += s0 * s0
        noise = (DC_ROUNDING * math.sqrt(max(self.n_in, self.n_out)) * np.finfo(float).eps
                 * terms)
        limit = np.inf if w_first is None else max(self._dc_limit(s0, tol, w_first), noise)
        if frozen > limit:
            return float(s0), frozen, noise       # the correction only adds
        lam0 = s0 * s0
        if min(self.n_in, self.n_out) <= self.explicit_max:
            G = apply(np.eye(self.n_in, dtype=complex)).real
            _, sv, Vh = np.linalg.svd(G, full_matrices=True)
            values = np.zeros(self.n_in)
            values[:sv.size] = sv * sv
            coefficients = Vh @ r
            gaps = lam0 - values
            keep = np.abs(Vh @ v) < 0.5               # every vector but v's
            if np.any(gaps[keep] <= 0):
                return None
            correction = float(np.sum(coefficients[keep] ** 2 / gaps[keep]))
        else:
            # Conjugate gradients on (s0^2 I - G0^T G0) x = r, x orthogonal to v: the energy
            # r^T x grows monotonically to the correction.
            project = lambda x: x - v * (v @ x)
            x = np.zeros_like(r)
            residual, direction = r.copy(), r.copy()
            rr = float(r @ r)
            norm_r = math.sqrt(rr)
            correction, settled = 0.0, norm_r == 0
            for _ in range(DC_CG_STEPS):
                if settled:
                    break
                q = project(lam0 * direction - gram(direction))
                curvature = float(direction @ q)
                if not curvature > 0:
                    return None
                alpha = rr / curvature
                x += alpha * direction
                residual -= alpha * q
                correction = float(r @ x)
                if frozen + correction > limit:
                    return float(s0), frozen + correction, noise
                rr_next = float(residual @ residual)
                settled = math.sqrt(rr_next) <= 1e-10 * norm_r
                direction = residual + (rr_next / rr) * direction
                rr = rr_next
            if not settled:
                return None
        return float(s0), frozen + correction, noise


def top_singular_triple(apply, apply_adjoint, n_in, n_out, tol, *, explicit_max,
                        accurate=True, vectors=True, rng=None, previous=None, start=None,
                        scan_rtol=None, workspace=None):
    """``(sigma, u, v, last)``: the largest singular value of ``G``, ``G v = sigma u``.

    ``G`` (``n_out x n_in``) is given by its action `apply` and that of ``G^H``,
    `apply_adjoint` (on vectors and on ``(n, k)`` blocks), e.g. through the LU factors of
    ``M(w)``.  The one routine for the singular triples of the H-infinity search and of the
    norm gradients (:mod:`lattice_control._sensitivity`):

    * up to `explicit_max` inputs or outputs ``G`` is formed and its SVD taken;
    * else Lanczos on ``G^H G`` (or ``G G^H``, the smaller): ARPACK on its real symmetric
      embedding to `tol` when `accurate`, 8 steps of :func:`short_lanczos` otherwise
      (scan points: a lower bound good to a few digits; with `scan_rtol` they stop once the
      residual certifies that relative accuracy, `workspace` keeps their basis).  The start
      is `start`, or a fresh random
      vector of `rng` plus the `previous` call's vector (the previous vector alone can lie in
      an invariant subspace, a formation in several disconnected pieces, and hide the
      largest singular value from the Krylov space).

    `last` is the Krylov vector to pass as `previous` at the next frequency (None when ``G``
    was formed); ``u`` and ``v`` are None when not `vectors` or not `accurate`.
    """
    if min(n_in, n_out) <= explicit_max:
        if n_in <= n_out:
            G = apply(np.eye(n_in, dtype=complex))
        else:
            G = apply_adjoint(np.eye(n_out, dtype=complex)).conj().T
        if not np.all(np.isfinite(G)):
            return np.inf, None, None, None
        if not vectors:
            return float(np.linalg.svd(G, compute_uv=False)[0]), None, None, None
        U, s, Vh = np.linalg.svd(G)
        return float(s[0]), U[:, 0], Vh[0].conj(), None
    if n_in <= n_out:
        size, first, second = n_in, apply, apply_adjoint
    else:
        size, first, second = n_out, apply_adjoint, apply
    if start is None:
        start = rng.standard_normal(size) + 1j * rng.standard_normal(size)
        start /= np.linalg.norm(start)
        if previous is not None and previous.size == size:
            start = start + previous
    scale = np.linalg.norm(first(start)) / np.linalg.norm(start)
    if not np.isfinite(scale):
        return np.inf, None, None, None
    scale = scale or 1.0

    if not accurate:
        x, theta = short_lanczos(lambda x: second(first(x / scale)) / scale, start,
                                  min(size, 8), scan_rtol, workspace)
        return float(scale * np.sqrt(max(theta, 0.0))), None, None, x

    # ARPACK has no complex Hermitian driver: Lanczos on the real symmetric embedding
    # [[Re H, -Im H], [Im H, Re H]] of H = G^H G / scale^2 (each eigenvalue doubled).
    def matvec(x):
        y = second(first((x[:size] + 1j * x[size:]) / scale)) / scale
        return np.concatenate([y.real, y.imag])
    operator = spla.LinearOperator((2 * size, 2 * size), dtype=float, matvec=matvec)
    try:
        _, vector = spla.eigsh(operator, k=1, which='LA',
                               v0=np.concatenate([start.real, start.imag]),
                               tol=tol, maxiter=100 * size)
    except spla.ArpackNoConvergence as exc:
        if len(exc.eigenvalues) == 0:
            raise
        vector = exc.eigenvectors
    x = vector[:size, 0] + 1j * vector[size:, 0]
    x /= np.linalg.norm(x)
    y = first(x)
    sigma = float(np.linalg.norm(y))
    y = y / sigma if sigma > 0 else y
    # With the adjoint side first, x is a left singular vector: swap the roles.
    if first is apply:
        return sigma, y, x, x
    return sigma, x, y, x


def short_lanczos(matvec, start, steps, rtol=None, workspace=None):
    """Largest Ritz pair of a Hermitian operator after `steps` Lanczos steps (or fewer).

    Each step orthogonalises against the last two basis vectors only (twice, classical
    Gram-Schmidt): in so few steps the three-term recurrence keeps the basis orthogonal
    to about ``eps`` times the growth of the Ritz value's convergence, and a full
    reorthogonalisation against every earlier vector costs ``O(steps^2 n)`` memory passes,
    more than the solves themselves for long 1-D blocks (10^6 vehicles).  The Ritz value is a
    lower bound of the largest eigenvalue to that accuracy, which is what a scan point needs.

    With `rtol` the iteration stops as soon as the largest Ritz pair's residual
    ``beta_k |y_k|`` (last entry of its eigenvector of the tridiagonal matrix) is at most
    `rtol` times the Ritz value: the Ritz value then lies within that relative distance of
    an eigenvalue of the operator (Parlett, *The Symmetric Eigenvalue Problem*, Thm 4.5.1).
    `workspace`, a dict, keeps the basis between calls of one scan (the same size each
    time): writing a fresh ``(steps, n)`` array faults in its pages at every call.
    """
    # The basis vectors are rows (contiguous); rows past the last step are never read.  The
    # last two rows, read as the columns of a Fortran-ordered (n, 2) matrix, are projected
    # out of w by two BLAS matrix-vector products per pass, in place: numpy's
    # ``w -= vdot(row, w) * row`` allocates and writes an N-sized temporary per term, which
    # costs as much as the solves themselves on 10^6 vehicles.
    key = (steps, start.size)
    basis = None if workspace is None else workspace.get(key)
    if basis is None:
        basis = np.empty(key, dtype=complex)
        if workspace is not None:
            workspace.clear()
            workspace[key] = basis
    np.divide(start, _norm(start), out=basis[0])
    alpha, beta = [], []
    for k in range(steps):
        w = np.asarray(matvec(basis[k]), dtype=complex)
        if not (w.flags.c_contiguous and w.flags.writeable) or np.may_share_memory(w, basis):
            w = np.array(w, dtype=complex)
        alpha.append(float(zdotc(basis[k], w).real))
        rows = basis[max(k - 1, 0):k + 1].T
        for _ in range(2):
            w = zgemv(-1.0, rows, zgemv(1.0, rows, w, trans=2), beta=1.0, y=w,
                      overwrite_y=1)
        norm = _norm(w)
        if k == steps - 1 or norm <= 1e-12 * abs(alpha[0]):
            break
        if rtol is not None and k > 0:
            values, vectors = la.eigh_tridiagonal(np.array(alpha), np.array(beta))
            if norm * abs(vectors[-1, -1]) <= rtol * abs(values[-1]):
                break
        beta.append(norm)
        np.divide(w, norm, out=basis[k + 1])
    values, vectors = la.eigh_tridiagonal(np.array(alpha), np.array(beta[:len(alpha) - 1]))
    ritz = vectors[:, -1].astype(complex) @ basis[:len(alpha)]
    return ritz / _norm(ritz), float(values[-1])


def _norm(x):
    """The 2-norm of a complex vector by one BLAS dot (``np.linalg.norm`` forms ``|x|``)."""
    x = np.ascontiguousarray(x, dtype=complex)
    return math.sqrt(max(float(zdotc(x, x).real), 0.0))


class DenseResponse(Response):
    """A small system: the dense inverse ``M(w)^{-1}`` (LU with partial pivoting) and SVD."""

    dc_peak = None      # its root search at 0 is cheap

    def __init__(self, L, damping, inputs, outputs, velocity, ground=None):
        super().__init__(L.shape[0], damping, inputs, outputs, velocity)
        self.L = np.asarray(L, dtype=float)
        self.rows = slice(None) if outputs is None else np.asarray(outputs)
        self.cols = slice(None) if inputs is None else np.asarray(inputs)
        self.ground = None if ground is None else np.asarray(ground, dtype=float)

    def __call__(self, w, accurate=True, derivative=True, tol=1e-10):
        self.evaluations += 1
        if w == 0 and self.ground is not None:
            # G(0) = L^{-1}: plain LU loses log10 cond(L) digits (1/lambda_min can be 1e10
            # and more); the subtraction-free elimination on the gains and ground weights
            # keeps every entry relatively accurate, and so the peak when it is at DC.
            weights = -(self.L - np.diag(np.diag(self.L)))
            X = _spectral.mmatrix_solve(weights, self.ground, np.eye(self.n)).astype(complex)
        else:
            M = self.L + np.diag(-w * w + 1j * w * self.damping)
            X = np.linalg.inv(M)
        G = X[self.rows][:, self.cols]
        weight = np.sqrt(1.0 + w * w) if self.velocity else 1.0
        if not np.all(np.isfinite(G)):
            return np.inf, None
        if not derivative:
            return weight * float(np.linalg.svd(G, compute_uv=False)[0]), None
        U, s, Vh = np.linalg.svd(G)
        sigma, u, v = float(s[0]), U[:, 0], Vh[0].conj()
        p = X[:, self.cols] @ v
        q = X[self.rows].conj().T @ u
        dsigma = -np.real(np.vdot(q, (-2.0 * w + 1j * self.damping) * p))
        if self.velocity:
            return weight * sigma, w / weight * sigma + weight * dsigma
        return sigma, dsigma


class SparseResponse(Response):
    """A large system: one ``splu`` of ``M(w)`` per frequency (minimum degree on ``M + M^T``)."""

    def __init__(self, L, damping, inputs, outputs, velocity, rng=None,
                 explicit_max=None):
        super().__init__(L.shape[0], damping, inputs, outputs, velocity, rng, explicit_max)
        self.L = sp.csc_matrix(L)
        self.poles = []
        self.pole_search = True     # at scan points (`maximize` sets it per frequency)
        # With no rng each pole search starts from its own fixed seed (reproducible).
        self._seed = DEFAULT_SEED if rng is None else None

    def factor(self, w, accurate=True):
        M = sp.csc_matrix(self.L + sp.diags_array(-w * w + 1j * w * self.damping,
                                                  format='csc'))
        # Diagonal pivots are preferred (threshold 0.1) so the symmetric ordering holds.
        lu = spla.splu(M, permc_spec='MMD_AT_PLUS_A', diag_pivot_thresh=0.1,
                       options={'SymmetricMode': True})
        if not accurate and w > 0 and self.pole_search:
            self.poles.append(self._nearest_poles(lu, w))
        return (lambda x: lu.solve(np.ascontiguousarray(x)),
                lambda x: lu.solve(np.ascontiguousarray(x), trans='H'))

    def _nearest_poles(self, lu, w):
        """Ritz values of ``(A - j w I)^{-1}`` after a few Arnoldi steps: the poles near ``j w``.

        ``(A - s I)^{-1} [f; g] = [x; f + s x]`` with ``x = -M^{-1} (g + (B + s) f)``, and
        ``M = L + s B + s^2 I`` is the matrix just factorised, so each step costs one solve.
        """
        s = 1j * w
        n = self.n

        def apply(v):
            f, g = v[:n], v[n:]
            x = -lu.solve(np.ascontiguousarray(g + (self.damping + s) * f))
            return np.concatenate([x, f + s * x])

        if self._seed is None:
            start = self._rng.standard_normal(2 * n) + 0j
        else:
            start = np.random.default_rng(self._seed).standard_normal(2 * n) + 0j
            self._seed += 1
        basis = np.zeros((POLE_STEPS + 1, 2 * n), dtype=complex)     # rows, as above
        basis[0] = start / np.linalg.norm(start)
        H = np.zeros((POLE_STEPS + 1, POLE_STEPS), dtype=complex)
        steps = POLE_STEPS
        for k in range(POLE_STEPS):
            v = apply(basis[k])
            for _ in range(2):      # classical Gram-Schmidt, twice
                h = (v.conj() @ basis[:k + 1].T).conj()
                v = v - basis[:k + 1].T @ h
                H[:k + 1, k] += h
            H[k + 1, k] = np.linalg.norm(v)
            if H[k + 1, k] <= 1e-12 * abs(H[0, 0]):
                steps = k + 1
                break
            basis[k + 1] = v / H[k + 1, k]
        theta, vectors = np.linalg.eig(H[:steps, :steps])
        # Keep converged Ritz values only (residual |h_(k+1,k) y_k| small): unconverged ones
        # are spurious "poles" that can sit arbitrarily close to the imaginary axis.
        residual = np.abs(H[steps, steps - 1] * vectors[-1])
        keep = (np.abs(theta) > 0) & (residual <= 1e-4 * np.abs(theta))
        return s + 1.0 / theta[keep]


class TridiagonalResponse(Response):
    """The 1-D block ``L_a + mu I`` of the structured case (b), by tridiagonal LU.

    The LU factors come from elimination written in the row-sum parametrisation of
    :func:`lattice_control._spectral.ldl_factor`: with ``z = mu - w^2 + j w b`` the Schur
    row sums are ``s_a = (g_a + z) + l_(a-1) s_(a-1) / p_(a-1)`` and the pivots
    ``p_a = s_a + u_a``.  At ``w = 0`` every term is positive (no cancellation, however
    small the row sums get: the exponentially ill-conditioned mistuned platoons with their
    reference at the wrong end keep full relative accuracy); for ``w > 0`` the imaginary part
    ``w b`` bounds the pivots away from the cancellation.  LAPACK ``zgttrs`` then solves
    with these factors (no interchanges).  Scan points of large blocks use plain ``zgttrf``,
    and their Lanczos steps stop once the top Ritz value is certified to `SCAN_RTOL`
    relative (about 5 of the 8 steps, 10 solves instead of 16).
    """

    scan_rtol = SCAN_RTOL

    def __init__(self, op, mu, b, lapack_above=None):
        n = len(op.diagonal)
        super().__init__(n, np.full(n, b), None, None, False)
        self.u = -np.asarray(op.upper, dtype=float)
        self.l = -np.asarray(op.lower, dtype=float)
        self.g = np.asarray(op.ground, dtype=float)
        self.mu = mu
        self.b = b
        self.pivots = np.arange(1, n + 1, dtype=np.int32)
        self.lapack_above = (_limits.NORM_TRIDIAGONAL_LAPACK_NODES if lapack_above is None
                             else lapack_above)
        # The real part of the diagonal at w = 0: C_a = g_a + mu + u_a + l_(a-1).
        self.constant = self.g + mu
        self.constant[:-1] += self.u
        self.constant[1:] += self.l
        if n > 1 and not np.any(self.l):
            self.triangle = 'U'
        elif n > 1 and not np.any(self.u):
            self.triangle = 'L'
        else:
            self.triangle = None if n > 1 else 'U'

    def interval_bound(self, w_low, w_high):
        """An upper bound of ``F`` on ``[w_low, w_high]`` for a one-directional block, else None.

        ``M(w) = T + z(w) I`` is triangular (bidiagonal) with diagonal ``C_a + z(w)``,
        ``z = -w^2 + j w b``.  Each entry of the inverse of a triangular matrix is a sum over
        paths of products of off-diagonal entries divided by diagonal ones, so
        ``|M(w)^{-1}| <= K^{-1}`` entrywise for the comparison matrix ``K`` with diagonal
        ``m_a = min |C_a - w^2 + j w b|`` over the interval (at ``w^2 = C_a - b^2/2``, clipped
        to it: ``|.|^2 = (C_a - t)^2 + b^2 t`` is a parabola in ``t = w^2``) and off-diagonals
        ``-|T_ab|``.  Hence ``F(w) <= ||K^{-1}||_2 <= sqrt(||K^{-1}||_1 ||K^{-1}||_inf)``, and
        ``K^{-1} 1`` and ``K^{-T} 1`` come from substitutions with positive terms only
        (relative rounding below ``3 n eps``; the bound is inflated by ``8 (n + 1) eps``).
        ``inf`` where the bound overflows or ``K`` is singular.
        """
        if self.triangle is None:
            return None
        n, b = self.n, self.b
        t = np.clip(self.constant - b * b / 2, w_low * w_low, w_high * w_high)
        band = np.empty((2, n))
        band[1 if self.triangle == 'U' else 0] = np.sqrt((self.constant - t) ** 2 + b * b * t)
        if self.triangle == 'U':
            band[0, 0] = 0.0
            band[0, 1:] = -self.u
        else:
            band[1, -1] = 0.0
            band[1, :-1] = -self.l
        ones = np.ones((n, 1))
        with np.errstate(all='ignore'):
            rows, info = dtbtrs(band, ones, uplo=self.triangle)
            columns, info_t = dtbtrs(band, ones, uplo=self.triangle, trans='T')
            bound = math.sqrt(float(rows.max()) * float(columns.max()))
        if info != 0 or info_t != 0 or not np.isfinite(bound):
            return np.inf
        return bound * (1.0 + 8 * (n + 1) * np.finfo(float).eps)

    def _factors(self, w):
        z = self.mu - w * w + 1j * w * self.b
        n, u, l = self.n, self.u.tolist(), self.l.tolist()
        shifted = (self.g + z).tolist()
        pivots = [0j] * n
        schur = shifted[0]
        for a in range(n):
            if a > 0:
                schur = shifted[a] + l[a - 1] * schur / pivots[a - 1]
            pivots[a] = schur + (u[a] if a < n - 1 else 0.0)
        d = np.array(pivots, dtype=complex)
        return -self.l / d[:-1], d, -self.u + 0j

    def factor(self, w, accurate=True):
        n = self.n
        if not accurate and n > self.lapack_above:
            diagonal = (self.g + self.mu - w * w + 1j * w * self.b)
            diagonal[:-1] += self.u
            diagonal[1:] += self.l
            dl, d, du, du2, ipiv, _ = zgttrf(-self.l + 0j, diagonal, -self.u + 0j)
        else:
            dl, d, du = self._factors(w)
            du2, ipiv = np.zeros(max(n - 2, 0), dtype=complex), self.pivots
        if n < 3:
            # scipy's zgttrs wrapper rejects n < 3: substitute by hand.
            def solve(x, trans='N'):
                y = np.array(x, dtype=complex).reshape(n, -1)
                if trans == 'N':
                    for a in range(1, n):
                        y[a] -= dl[a - 1] * y[a - 1]
                    y[n - 1] /= d[n - 1]
                    for a in range(n - 2, -1, -1):
                        y[a] = (y[a] - du[a] * y[a + 1]) / d[a]
                else:
                    y[0] /= np.conj(d[0])
                    for a in range(1, n):
                        y[a] = (y[a] - np.conj(du[a - 1]) * y[a - 1]) / np.conj(d[a])
                    for a in range(n - 2, -1, -1):
                        y[a] -= np.conj(dl[a]) * y[a + 1]
                return y.reshape(np.shape(x))
            return solve, lambda x: solve(x, 'C')

        def solve(x, trans='N'):
            matrix = np.asarray(x, dtype=complex).reshape(n, -1)
            result, _ = zgttrs(dl, d, du, du2, ipiv, matrix, trans=trans)
            return result.reshape(np.shape(x))
        return solve, lambda x: solve(x, 'C')


# -- the frequency search ------------------------------------------------------------------
def merge(scan, candidates, w_low, w_high):
    """Scan points and candidate frequencies as one sorted grid starting at 0.

    Candidates below the scan range are indistinguishable from 0 and dropped.  Candidates
    from different formulas can coincide to rounding, and scan points can fall next to a
    candidate: brackets are kept distinct (to 0.1 %), preferring the candidates.
    """
    candidates = np.unique(np.asarray([c for c in candidates if w_low <= c < w_high],
                                      dtype=float))
    if candidates.size:
        candidates = candidates[np.concatenate([[True], np.diff(candidates)
                                                > 1e-3 * candidates[1:]])]
        if scan.size:
            nearest = np.min(np.abs(scan[:, None] - candidates[None, :]), axis=1)
            scan = scan[nearest > 1e-3 * scan]
    return np.unique(np.concatenate([[0.0], scan, candidates]))


@small_dense_loop
def maximize(response, candidates, w_low, w_high, scan_points, tol, level_set=None):
    """Global-by-scan, local-by-derivative maximisation of ``response`` over ``w >= 0``.

    Runs with one BLAS thread (module docstring).  Returns ``(gain, frequency, certified)``: with a `level_set` (`LevelSet`) the result is
    then raised by `certify` until the level-set test passes.
    """
    scan = np.geomspace(w_low, w_high, scan_points) if scan_points > 0 else np.array([])
    grid = merge(scan, candidates, w_low, w_high)
    scanned = set(scan.tolist())

    def sample(w):
        # Poles are searched near the log-spaced scan points only: the candidates are modes
        # and poles already found, and their neighbourhoods are what the search found.
        if hasattr(response, 'pole_search'):
            response.pole_search = w in scanned
        return response(w, accurate=False, derivative=False, tol=tol)[0]

    bound = getattr(response, 'interval_bound', None)
    gains = (bounded_samples(grid, sample, bound) if bound is not None
             else {w: sample(w) for w in grid})
    pruned = {w for w, gain in gains.items() if gain is None}
    poles = getattr(response, 'poles', None)
    if poles:
        # The least damped of the poles seen near the scan frequencies: their normal-mode
        # peak height 1/(2 |Re s| |s|) (times |1 + s^2|^(1/2) with velocity outputs) ranks
        # them; the top ones join the grid.
        poles = np.concatenate(poles)
        poles = poles[(poles.imag > 1e-8 * np.abs(poles)) & (poles.real < 0)]
        height = 1.0 / (np.abs(poles.real) * np.abs(poles))
        if response.velocity:
            height *= np.sqrt(1.0 + np.abs(poles) ** 2)
        ranked = []
        for pole in poles[np.argsort(height)[::-1]]:
            # The same pole is found from several neighbouring scan points.
            if all(abs(pole - other) > 1e-3 * abs(other) for other in ranked):
                ranked.append(pole)
                if len(ranked) == POLE_CANDIDATES:
                    break
        grid = merge(np.asarray(sorted(gains)[1:]), np.imag(ranked), w_low, w_high)
        for w in grid:
            if w not in gains:
                gains[w] = sample(w)
    values = np.array([-np.inf if w in pruned else gains[w] for w in grid])
    overflow = ~np.isfinite(values) & (values != -np.inf)
    if np.any(overflow):
        k = int(np.flatnonzero(overflow)[0])
        warnings.warn(f"the gain of G_we overflows double precision near w = {grid[k]:.4g} "
                      "rad/s (it exceeds 1.8e308): reporting inf", RuntimeWarning,
                      stacklevel=4)
        return np.inf, float(grid[k]), False
    # Local maxima among the sampled points (the skipped ones are neither higher nor lower);
    # each is refined in its bracket of the whole grid.
    sampled = np.flatnonzero(values > -np.inf)
    padded = np.concatenate([[-np.inf], values[sampled], [-np.inf]])
    peaks = sampled[(padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])]
    peaks = peaks[np.argsort(values[peaks])[::-1][:3]]
    # A local maximum sampled below a quarter of the best is not refined: narrow peaks sit
    # at candidate frequencies (modes, poles), so their samples are near their tops.
    peaks = peaks[values[peaks] >= 0.25 * values[peaks].max()]
    evaluate, cache = accurate_evaluations(response, tol)

    found = [0.0]
    for k in peaks:
        if k == 0 and len(grid) > 1 and getattr(response, 'dc_peak', None) is not None:
            # The even F peaks at 0 when its curvature there says so: F(0) is evaluated
            # once, accurately, and no root search runs toward 0.
            gain = response.dc_peak(tol, float(grid[1]))
            if gain is not None:
                cache[0.0] = (gain, 0.0)
                continue
        found.append(refine(evaluate, grid, k, tol))
        if k > 0:
            found.append(float(grid[k]))    # evaluated accurately by the refinement
    best = max(evaluate(w)[0] for w in found)
    # Among gains equal to rounding, report the lowest frequency (a DC peak found as a
    # root of the derivative at w ~ 1e-12 is reported as w = 0).
    best_w = min(w for w in found if evaluate(w)[0] >= best * (1 - 1e-13))
    best = float(evaluate(best_w)[0])
    if level_set is None:
        return best, float(best_w), False
    return certify(level_set, evaluate, best, float(best_w), tol)


def bounded_samples(grid, sample, bound):
    """Scan samples ``{w: F(w)}`` of `grid`, None where `bound` proves them unnecessary.

    Point ``k`` stands for its bracket ``[grid[k-1], grid[k+1]]`` (the last one's up to
    ``2 grid[k]``, as in `refine`).  ``w = 0`` is sampled first, then the points in decreasing
    order of ``bound(bracket)``, an upper bound of ``F`` on the bracket; once that falls below
    the best sample (a lower bound of the peak), ``F`` is below the peak on the whole bracket,
    so no maximum there can be the peak and the point is skipped (None).  The brackets of
    the skipped points are searched no further: `refine` evaluates inside the brackets of
    the sampled local maxima only.
    """
    grid = np.asarray(grid, dtype=float)
    gains = {float(grid[0]): sample(float(grid[0]))}
    best = gains[float(grid[0])]
    if grid.size == 1:
        return gains
    lows = np.concatenate([[grid[0]], grid[:-1]])
    highs = np.concatenate([grid[1:], [2.0 * grid[-1]]])
    upper = [bound(lo, hi) for lo, hi in zip(lows[1:], highs[1:])]
    if any(value is None for value in upper):
        # No bound (a two-directional block): every point is sampled, in order.
        gains.update((float(w), sample(float(w))) for w in grid[1:])
        return gains
    upper = np.array(upper)
    for k in np.argsort(-upper, kind='stable') + 1:
        w = float(grid[k])
        if upper[k - 1] < best:
            gains[w] = None
            continue
        gains[w] = sample(w)
        if gains[w] > best:
            best = gains[w]
    return gains


def refine(evaluate, grid, k, tol):
    """Locate the local maximum bracketed by ``grid[k-1], grid[k+1]`` (``grid[0] = 0``)."""
    # A gain that underflows to 0 far from a geometric peak (one-directional strings of
    # thousands of vehicles) has no derivative (None): it is flat there.
    gradient = lambda w: evaluate(w)[1] or 0.0
    if k == 0:
        # F is even in w, so F'(0) = 0: the sign of F' just above 0 tells whether w = 0 is
        # the local maximum or a resonance sits below the first scan point.
        if len(grid) == 1 or gradient(grid[1] * 1e-3) <= 0:
            return 0.0
        low, high = grid[1] * 1e-3, grid[1]
    else:
        low = grid[k - 1]
        high = grid[k + 1] if k + 1 < len(grid) else 2.0 * grid[k]
        slope = gradient(grid[k])
        if slope == 0:
            return float(grid[k])
        if slope > 0:
            low = grid[k]
        else:
            high = grid[k]
        if low == 0.0:
            low = high * 1e-3
    rtol = max(tol, 4 * np.finfo(float).eps)
    try:
        return float(brentq(gradient, low, high, xtol=1e-14 * high, rtol=rtol, maxiter=80))
    except ValueError:
        # No sign change at the ends (the bracket holds a dip as well): plain Brent.
        result = minimize_scalar(lambda w: -evaluate(w)[0], bounds=(low, high),
                                 method='bounded', options={'xatol': 1e-12 * high})
        return float(result.x)


class LevelSet:
    """The Hamiltonian level-set test of ``G(s) = C (s I - A)^{-1} B`` (``D = 0``).

    Some singular value of ``G(j w)`` equals ``gamma`` if and only if ``j w`` is an
    eigenvalue of ``H(gamma) = [[A, B B^T / gamma], [-C^T C / gamma, -A^T]]`` (Boyd,
    Balakrishnan and Kabamba 1989; Bruinsma and Steinbuch 1990).  The model is
    ``p'' + diag(b) p' + L p = B_d w`` with outputs ``C_o p`` (and ``C_o p'``).  With
    ``w0^2 = ||L||_inf`` and time scaled by ``w0`` the state matrix is O(1):
    ``G(j w) = G~(j w / w0) / w0^2`` for ``L~ = L / w0^2``, ``b~ = b / w0`` and the velocity
    outputs weighted by ``w0`` (the formation's gains can be tiny or huge).
    """

    def __init__(self, L, damping, inputs, outputs, velocity, iterations=CERTIFY_ITERATIONS):
        L = np.asarray(L, dtype=float)
        n = L.shape[0]
        self.iterations = iterations
        bound = float(np.abs(L).sum(axis=1).max())
        self.scale = math.sqrt(bound) if bound > 0 else 1.0
        w0 = self.scale
        self.A = np.block([[np.zeros((n, n)), np.eye(n)],
                           [-L / (w0 * w0), -np.diag(np.asarray(damping, dtype=float) / w0)]])
        inputs = np.arange(n) if inputs is None else np.asarray(inputs)
        outputs = np.arange(n) if outputs is None else np.asarray(outputs)
        # B B^T and C^T C are diagonal: selectors of the disturbed velocities and the
        # observed positions (and velocities, weighted by w0).
        # kappa = gain ||L||_inf, the condition the test resolves (`certify`); the velocity
        # rows of the scaled C weigh w0, so their gain carries that factor on top.
        self.condition_scale = bound / (max(1.0, w0) if velocity else 1.0)
        self.bb = np.zeros(2 * n)
        self.bb[n + inputs] = 1.0
        self.cc = np.zeros(2 * n)
        self.cc[outputs] = 1.0
        if velocity:
            self.cc[n + outputs] = w0 * w0

    def crossings(self, gamma):
        """Frequencies ``w >= 0`` (rad/s) where a singular value may equal `gamma`, sorted."""
        level = gamma * self.scale * self.scale
        H = np.block([[self.A, np.diag(self.bb / level)],
                      [-np.diag(self.cc / level), -self.A.T]])
        eigenvalues = la.eigvals(H, overwrite_a=True, check_finite=False)
        size = float(np.abs(H).sum(axis=0).max()) if np.all(np.isfinite(H)) else np.inf
        near = np.abs(eigenvalues.real) <= CROSSING_RTOL * size
        return np.unique(np.abs(eigenvalues[near].imag)) * self.scale


def certify(level_set, evaluate, best, best_w, tol):
    """Raise the scan's peak until the level-set test finds no frequency above it.

    At ``gamma' = best (1 + 10 tol)`` every interval where ``sigma_max > gamma'`` has
    crossings at its ends; midpoints of consecutive crossings (spurious ones included) lie
    inside it, so when none exceeds ``gamma'`` the peak is certified.  Otherwise the best
    local maxima of those samples are refined and the test repeats at the new level.  `tol`
    is floored at 1e-12: the level must clear the rounding of the computed peak, or the
    touching point itself is found again at every iteration.  Returns ``(best, best_w,
    certified)``; not certified when ``eps kappa > CERTIFY_ACCURACY``.
    """
    if not (np.isfinite(best) and best > 0):
        return best, best_w, False
    margin = 10.0 * max(tol, 1e-12)
    for _ in range(level_set.iterations):
        level = best * (1.0 + margin)
        crossings = level_set.crossings(level)
        resolved = np.finfo(float).eps * best * level_set.condition_scale <= CERTIFY_ACCURACY
        if crossings.size == 0:
            return best, best_w, resolved
        points = np.unique(np.concatenate([[0.0], crossings]))
        grid = np.unique(np.concatenate([points, (points[:-1] + points[1:]) / 2]))
        values = np.array([evaluate(w)[0] for w in grid])
        padded = np.concatenate([[-np.inf], values, [-np.inf]])
        peaks = np.flatnonzero((padded[1:-1] >= padded[:-2]) & (padded[1:-1] >= padded[2:])
                               & (values > level))
        if peaks.size == 0:
            return best, best_w, resolved
        for k in peaks[np.argsort(values[peaks])[::-1][:3]]:
            for w in (refine(evaluate, grid, k, tol), float(grid[k])):
                if evaluate(w)[0] > best:
                    best, best_w = float(evaluate(w)[0]), float(w)
    return best, best_w, False


def gershgorin(L):
    return float(abs(L).sum(axis=1).max())


def frequency_range(bound, velocity, lam_low):
    """Scan range: above ``w_high`` the gain is below its value at 0 (module docstring)."""
    if velocity:
        w_high = np.sqrt(2.0 * bound + bound * bound)
    else:
        w_high = np.sqrt(2.0 * bound)
    w_low = min(np.sqrt(lam_low) / 10.0, w_high * 1e-4) if lam_low > 0 else w_high * 1e-5
    return w_low, w_high


def modal_frequencies(eigenvalues, mean_damping):
    """Candidate peak frequencies of the modes with the given (complex) eigenvalues of L."""
    lam = np.asarray(eigenvalues)
    real = lam.real
    b2 = mean_damping ** 2
    return np.concatenate([np.sqrt(np.clip(real - b2 / 2, 0, None)),
                           np.sqrt(np.clip(real - b2 / 4, 0, None)), np.sqrt(np.abs(lam))])


def default_scan(n, dense):
    """Log-spaced scan points: 400 for a dense system, ``4e4 / n`` (12 to 200) for a sparse one.

    Each sparse scan point costs one LU and about 32 solves (the pole search and the
    Lanczos estimate).  The scan's job is to find the poles near the axis (their
    frequencies join the grid, as do the lowest modes) and the broad maxima; narrow peaks
    sit at those candidates, so the density falls with the size of the system.
    """
    if dense:
        return 400
    return int(np.clip(4e4 / max(n, 1), 12, 200))


# -- the general vehicle/controller models (lattice_control._dynamics) ----------------------
class ModelResponse(Response):
    """``F(w) = sqrt(1 + w^2)^v sigma_max(C_o M(j w)^{-1} n(j w) B_d)`` for any model.

    ``M(s)`` and ``n(s)`` are those of :mod:`lattice_control._dynamics` (relative velocity
    feedback, actuator lags, an exact delay ``e^{-s h}``); one sparse LU of ``M(j w)`` per
    frequency, or a dense LU for `dense` systems.  The derivative is
    ``d sigma / dw = Re(u^H G' v)`` with ``G' = C (-X M' X N + X N') B``, ``X = M^{-1}``,
    ``N = diag(n)`` and ``M' = dM/dw = j dM/ds`` (:meth:`stiffness_derivative`).
    """

    dc_peak = None      # M(s) is not L - w^2 I + j w D: no curvature formula at 0

    def __init__(self, formation, inputs, outputs, velocity, rng=None,
                 explicit_max=None, dense=False):
        super().__init__(formation.N, None, inputs, outputs, velocity, rng, explicit_max)
        self.formation = formation
        self.dense = dense
        tau = formation.lag_times
        self.tau = np.zeros(formation.N) if tau is None else np.asarray(tau, dtype=float)
        self.damping_vector = np.asarray(formation.damping, dtype=float)
        self.Lv = formation.velocity_laplacian
        if dense:
            self.Lp_dense = formation.laplacian.toarray()
            self.Lv_dense = None if self.Lv is None else self.Lv.toarray()

    def _dense_stiffness(self, s):
        """``M(s)`` as a dense array (the sparse assembly costs more than the LU here)."""
        f = self.formation
        relative = self.Lp_dense.astype(complex)
        if self.Lv_dense is not None:
            relative = relative + s * self.Lv_dense
        e = 1.0 if f.delay is None else np.exp(-s * f.delay)
        index = np.arange(self.n)
        if f.delay_on == 'relative':
            M = e * relative
            M[index, index] += s * self.damping_vector
        else:
            M = e * relative
            M[index, index] += e * s * self.damping_vector
        M[index, index] += s * s * (1.0 + self.tau * s)
        return M

    def stiffness_derivative(self, s):
        """``dM/ds`` (sparse CSC) at one complex `s`."""
        f = self.formation
        N = f.N
        inertia = 3.0 * self.tau * s * s + 2.0 * s
        Lv = self.Lv if self.Lv is not None else sp.csr_array((N, N))
        b = self.damping_vector
        if f.delay is None:
            return sp.csc_array(sp.diags_array(inertia + b) + Lv)
        h = f.delay
        e = np.exp(-s * h)
        relative = f.laplacian + s * Lv
        if f.delay_on == 'relative':
            return sp.csc_array(sp.diags_array(inertia + b) + e * (Lv - h * relative))
        feedback = sp.diags_array(b * s) + relative
        return sp.csc_array(sp.diags_array(inertia) + e * (sp.diags_array(b) + Lv
                                                            - h * feedback))

    def _factorised(self, w):
        if self.dense:
            factors = la.lu_factor(self._dense_stiffness(1j * w), check_finite=False)
            return (lambda x: la.lu_solve(factors, x, check_finite=False),
                    lambda x: la.lu_solve(factors, x, trans=2, check_finite=False))
        lu = spla.splu(stiffness(self.formation, 1j * w), permc_spec='MMD_AT_PLUS_A',
                       diag_pivot_thresh=0.1, options={'SymmetricMode': True})
        return (lambda x: lu.solve(np.ascontiguousarray(x)),
                lambda x: lu.solve(np.ascontiguousarray(x), trans='H'))

    def __call__(self, w, accurate=True, derivative=True, tol=1e-10):
        self.evaluations += 1
        solve, solve_adjoint = self._factorised(w)
        n = 1.0 + 1j * w * self.tau
        scale = lambda x: (n.reshape((-1,) + (1,) * (x.ndim - 1)) * x)
        scale_conj = lambda x: (np.conj(n).reshape((-1,) + (1,) * (x.ndim - 1)) * x)
        apply = lambda v: self._restrict(solve(scale(self._embed(v, self.inputs))),
                                         self.outputs)
        apply_adjoint = lambda u: self._restrict(
            scale_conj(solve_adjoint(self._embed(u, self.outputs))), self.inputs)
        sigma, u, v = self._top_singular(apply, apply_adjoint, accurate, tol, derivative)
        weight = np.sqrt(1.0 + w * w) if self.velocity else 1.0
        if not derivative or not np.isfinite(sigma) or sigma == 0:
            return weight * sigma, None
        full_v = self._embed(v, self.inputs)
        p = solve(scale(full_v))
        q = solve_adjoint(self._embed(u, self.outputs))
        dM = 1j * self.stiffness_derivative(1j * w)
        dsigma = np.real(-np.vdot(q, dM @ p) + np.vdot(q, 1j * self.tau * full_v))
        if self.velocity:
            return weight * sigma, w / weight * sigma + weight * dsigma
        return sigma, dsigma


class StateLevelSet:
    """The Hamiltonian level-set test (as `LevelSet`) for any ``(A, B, C)`` with ``D = 0``.

    Time is scaled by ``w0`` (`scale`) so that the state matrix is O(1): ``G(j w) =
    G~(j w / w0) / w0`` for ``A~ = A / w0``.  ``condition_scale`` is the ``||L||_inf`` of
    `LevelSet` (``kappa = gain * condition_scale``).
    """

    def __init__(self, A, B, C, scale, condition_scale, iterations=CERTIFY_ITERATIONS):
        self.iterations = iterations
        self.scale = float(scale) if scale > 0 else 1.0
        self.A = np.asarray(A, dtype=float) / self.scale
        self.BB = np.asarray(B, dtype=float) @ np.asarray(B, dtype=float).T
        self.CC = np.asarray(C, dtype=float).T @ np.asarray(C, dtype=float)
        self.condition_scale = condition_scale

    def crossings(self, gamma):
        """Frequencies ``w >= 0`` (rad/s) where a singular value may equal `gamma`, sorted."""
        level = gamma * self.scale
        H = np.block([[self.A, self.BB / level], [-self.CC / level, -self.A.T]])
        eigenvalues = la.eigvals(H, overwrite_a=True, check_finite=False)
        size = float(np.abs(H).sum(axis=0).max()) if np.all(np.isfinite(H)) else np.inf
        near = np.abs(eigenvalues.real) <= CROSSING_RTOL * size
        return np.unique(np.abs(eigenvalues[near].imag)) * self.scale


def model_frequency_bound(position_norm, velocity_norm, gain_low, velocity):
    """A frequency above which the gain of a general model is below `gain_low`.

    ``M(s) = diag(s^2 n(s)) + F(s)`` with ``|n(j w)| >= 1`` and ``||F(j w)|| <= k_p + w k_v``
    (`position_norm`, `velocity_norm`, the delay factors having modulus 1), so
    ``||M^{-1} N|| = ||(I + (s^2 N)^{-1} F)^{-1}|| / w^2 <= 1 / (w^2 - k_p - w k_v)``, times
    ``sqrt(1 + w^2) <= 1 + w`` with velocity outputs; this is below ``gain_low`` once
    ``w^2 - (k_v + v / g) w - (k_p + 1 / g) >= 0``.  Vectorised over its arguments.
    """
    a = np.asarray(velocity_norm, dtype=float) + (1.0 / gain_low if velocity else 0.0)
    c = np.asarray(position_norm, dtype=float) + 1.0 / np.asarray(gain_low, dtype=float)
    return (a + np.sqrt(a * a + 4.0 * c)) / 2.0


def accurate_evaluations(response, tol):
    """``(evaluate, cache)``: ``evaluate(w) = response(w, accurate=True, derivative=True,
    tol=tol)``, each frequency computed once into `cache` (a refinement revisits its
    bracket's ends; a caller may seed a value it knows)."""
    cache = {}

    def evaluate(w):
        if w not in cache:
            cache[w] = response(w, accurate=True, derivative=True, tol=tol)
        return cache[w]
    return evaluate, cache
