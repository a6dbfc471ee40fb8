"""Exact time propagation of formations: the solvers behind the time responses.

One spatial coordinate at a time, from ``x0`` (state order of
:mod:`lattice_control._dynamics`) and disturbances on chosen vehicles, every solver samples
the exact solution of the continuous model with python-control's first-order hold of the
input:

* :class:`_ModalSolver`: separable formations whose modes decouple, mode by mode with the
  exact exponential of each mode's companion matrix, the modal transforms by per-axis
  products (:mod:`lattice_control._axisproducts`);
* :class:`_SparseSolver`: any formation, Taylor steps of the sparse ``A`` (Al-Mohy and
  Higham 2011);
* :class:`_DenseSolver`: python-control on the dense ``StateSpace``.

Each reports its work arrays (``work_bytes``) and operation count (``operations``) for the
request checks of :mod:`lattice_control.timeresp`, and carries a growth bound of the exact
solution (:class:`_GrowthBound`, :class:`_EigenBound`) against which the result is checked.
:func:`_solver` chooses among them.
"""

import math

import control as ct
import numpy as np
import scipy.sparse as sp

from . import _dynamics, _limits, _separable, _spectral
from ._axisproducts import _HEAD_BYTES, _Gather, _Scatter, _ttm
from ._delaysteps import _DelayModalSolver
from ._threads import small_dense_loop
from ._validation import check_method
from .exceptions import MethodNotApplicableError

__all__ = []

#: Largest rounding-error amplification ``prod_d max(S_d) / min(S_d)`` accepted by ``'structured'``
#: (a product of 1e6 with the unit roundoff keeps responses good to about 1e-10 relative).
MODAL_MAX_CONDITION = 1e6

#: Largest condition number (of the diagonal scaling that symmetrizes ``L``, else of the
#: eigenvector matrix of ``A``) for which ``'auto'`` uses ``'dense'``.  Measured against
#: 60-digit references on mistuned platoons over 100 steps: 6e-12 relative at 2.6e4, 7e-8 at
#: 5.9e5, 7e-5 at 1.1e9 (the sparse method: 2e-12 to 4e-12 on all of them).
DENSE_AUTO_MAX_CONDITION = 1e4

# Bytes of modal or output work arrays per time chunk.
_CHUNK_BYTES = 2 ** 26

# Modes advanced together (a few cache-resident arrays of this length).
_MODE_BLOCK = 16384

# Relative and absolute (times the data's scale) allowance for rounding in the bound check;
# the bounds themselves over-estimate the exact solution by cond(S) (1 + K t).
_BOUND_RTOL = 1e-6

# Factor allowed beyond the Kreiss-type bound computed in floating point (_EigenBound).
_EIGEN_SLACK = 1e3

# theta_m of Al-Mohy and Higham (2011), Table 3.1 (unit roundoff 2^-53): the Taylor polynomial
# of degree m, applied s times, is accurate when ||h A||_1 / s <= theta_m.
_THETA = {5: 2.40e-3, 10: 1.44e-1, 15: 6.41e-1, 20: 1.44, 25: 2.43, 30: 3.54, 35: 4.7,
          40: 6.0, 45: 7.2, 50: 8.5, 55: 9.9}
# The methods of the time responses (the dispatch of _solver).
_METHODS = ('auto', 'structured', 'sparse', 'dense')


def _separable_smallest_eigenvalue(formation):
    """The least eigenvalue of a separable formation's ``L``, to high relative accuracy."""
    return float(_separable.least_eigenvalue(formation.axis_operators()))


class _GrowthBound:
    """A rigorous bound on ``||x(t)||_2`` for formations with a diagonally symmetrizable ``L``.

    ``S L S^{-1} = T`` is symmetric positive semidefinite for ``S = diag(exp(phi))`` (``L``
    has nonnegative row sums, so its real spectrum is >= 0).  In ``y = S x`` the closed loop
    is ``y'' + diag(b) y' + T y = S B w``, and two facts hold for any input:

    * the energy ``E = ||y'||^2 + y^T T y`` satisfies ``d sqrt(E) / dt <= ||S B w||`` (the
      damping only removes energy), so ``||y'|| <= sqrt(E)``, ``||y(t)|| <= ||y0|| +
      int sqrt(E)`` and, with ``lambda_min(T) > 0``, ``||y|| <= sqrt(E / lambda_min)``;
    * with uniform damping ``b``, ``Q^T T Q = diag(lambda)`` splits the model into modes
      ``M = [[0, 1], [-lambda, -b]]`` whose ``exp(M t) = c0 I + c1 M`` has ``|c1| <= t
      exp(-sigma_lambda t)`` and ``|c0| <= exp(-sigma_lambda t) + |s_+| |c1|``, hence
      ``||exp(M t)||_2 <= exp(-sigma t) (1 + K t)`` with ``sigma`` the least decay rate and
      ``K = sqrt(lambda_max) + sqrt(1 + lambda_max^2 + b^2)``.

    ``lambda_max`` is bounded by Gershgorin's discs of ``T`` and ``lambda_min`` from below
    by the accurate per-axis eigenvalues of a separable formation (else by 0).  Everything
    is computed in logarithms: ``cond(S)`` may exceed the floating-point range.
    """

    def __init__(self, phi, lam_low, lam_high, damping, N):
        self.shift = float(phi.max())
        self.weight = np.exp(phi - self.shift)          # S / max(s): entries in (0, 1]
        self.log_condition = float(self.shift - phi.min())
        self.lam_low, self.lam_high = float(lam_low), float(lam_high)
        self.damping = damping                          # uniform b, or None
        self.N = N

    @classmethod
    def of(cls, formation):
        """The bound of `formation`, or None when no diagonal scaling symmetrizes ``L``."""
        b0 = formation.uniform_damping
        if formation.is_separable and not formation.is_directed:
            operators = formation.axis_operators()
            phi = np.zeros(())
            lam_high = 0.0
            for op in operators:
                diagonal, off, log_scale = _spectral.symmetrize(op)
                phi = np.add.outer(phi, log_scale)
                radius = np.abs(np.concatenate([[0.0], off])) + np.abs(np.r_[off, 0.0])
                lam_high += float(np.max(diagonal + radius))
            # Relative accuracy of a few ulps (axis_smallest_eigenvalues); 1e-9 is margin.
            lam_low = _separable_smallest_eigenvalue(formation) * (1.0 - 1e-9)
            return cls(phi.reshape(-1), lam_low, lam_high, b0, formation.N)
        L = sp.csr_array(formation.laplacian)
        phi = _spectral.symmetrizing_potential(L)
        if phi is None:
            return None
        off = L - sp.diags_array(L.diagonal())
        root = sp.csr_array(off.multiply(sp.csr_array(off.T))).sqrt()
        lam_high = float(np.max(L.diagonal() + np.asarray(root.sum(axis=1)).reshape(-1)))
        return cls(np.asarray(phi, dtype=float), 0.0, lam_high, b0, formation.N)

    slack = 0.0

    @property
    def condition(self):
        return math.exp(min(self.log_condition, 700.0))

    @property
    def description(self):
        return "the energy of the symmetrized model" + (
            " and its decay at the stability margin" if self.damping is not None else "")

    def log_bound(self, T, x0, U, disturbance):
        """``log`` of the bound on ``||x(t_k)||_2`` for one coordinate, for every time."""
        N = self.N
        w = self.weight
        t = np.asarray(T, dtype=float) - float(T[0])
        a_p = float(np.linalg.norm(w * x0[:N]))
        a_v = float(np.linalg.norm(w * x0[N:]))
        if U is None:
            u_max = np.zeros(t.size)
        else:
            weighted = w[disturbance][:, None] * U
            # First-order hold: between samples ||w(s)|| is at most the larger end's norm.
            u_max = np.maximum.accumulate(np.sqrt(np.einsum('ij,ij->j', weighted, weighted)))
        lam_high, lam_low = self.lam_high, self.lam_low
        # Energy bound (any damping).
        root_e = math.sqrt(a_v ** 2 + lam_high * a_p ** 2) + t * u_max
        y_bound = a_p + t * math.sqrt(a_v ** 2 + lam_high * a_p ** 2) + 0.5 * t * t * u_max
        if lam_low > 0:
            y_bound = np.minimum(y_bound, root_e / math.sqrt(lam_low))
        with np.errstate(divide='ignore'):
            log_bound = np.log(np.hypot(y_bound, root_e))
            if self.damping is not None:
                b = float(self.damping)
                sigma = float(_spectral.margin_from_eigenvalue(max(lam_low, 0.0), b))
                K = math.sqrt(lam_high) + math.sqrt(1.0 + lam_high ** 2 + b * b)
                log_g = -sigma * t + np.log1p(K * t)
                # G(t) = int_0^t exp(-sigma s) (1 + K s) ds, or its upper bound t + K t^2 / 2.
                G = t + 0.5 * K * t * t
                if sigma > 0:
                    x = sigma * t
                    exact = -np.expm1(-x) / sigma + K * (-np.expm1(-x) - x * np.exp(-x)) \
                        / sigma ** 2
                    G = np.where(x > 1e-3, np.minimum(G, exact * (1 + 1e-12)), G)
                modal = np.logaddexp(log_g + np.log(math.hypot(a_p, a_v)),
                                     np.log(G) + np.log(u_max))
                log_bound = np.minimum(log_bound, modal)
        return log_bound + self.log_condition


def _chunk_length(N, T, budget=_CHUNK_BYTES):
    return int(max(1, min(T, budget // (8 * max(N, 1)))))


def _mode_propagators(lam, b, h, with_inputs):
    """Exact one-step maps of the modes ``z'' + b z' + lam z = f`` (first-order hold on f).

    Returns ``E = exp(A h)`` as four arrays (``A = [[0, 1], [-lam, -b]]``) and, with inputs,
    ``G0 = h phi1(A h) [0; 1]`` and ``G1 = h phi2(A h) [0; 1]`` (two arrays each), so that
    ``x_{k+1} = E x_k + G0 f_k + G1 (f_{k+1} - f_k)``: the blocks of python-control's
    ``expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]])``.  Scaling and squaring of a degree-18
    Taylor series (``||A h / 2^s||_1 <= 1/2``, truncation below 1e-22) with no division by
    ``b^2 - 4 lam``: critical damping is an ordinary case.
    """
    lam = np.asarray(lam, dtype=float)
    b = np.broadcast_to(np.asarray(b, dtype=float), lam.shape)
    norm = max(float(np.max(lam, initial=0.0)) * h, h + float(np.max(b, initial=0.0)) * h)
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0 else 0
    scale = 2.0 ** -s
    x12, x21, x22 = h * scale, -lam * (h * scale), -b * (h * scale)
    m = 18
    e11, e12 = np.ones_like(lam), np.zeros_like(lam)
    e21, e22 = np.zeros_like(lam), np.ones_like(lam)
    for j in range(m, 0, -1):
        # E <- I + X E / j with X = [[0, x12], [x21, x22]]
        e11, e12, e21, e22 = (1.0 + x12 * e21 / j, x12 * e22 / j,
                              (x21 * e11 + x22 * e21) / j, 1.0 + (x21 * e12 + x22 * e22) / j)
    if not with_inputs:
        for _ in range(s):
            e11, e12, e21, e22 = (e11 * e11 + e12 * e21, e11 * e12 + e12 * e22,
                                  e21 * e11 + e22 * e21, e21 * e12 + e22 * e22)
        return (e11, e12, e21, e22), None
    y2 = h * scale      # y = B h / 2^s = [0, y2]
    # phi1(X) y = y + X/2 (y + X/3 (y + ...)),  phi2(X) y = (y + X/3 (y + X/4 (...))) / 2
    p1, p2 = np.zeros_like(lam), np.full_like(lam, y2)
    for j in range(m + 1, 1, -1):
        p1, p2 = x12 * p2 / j, y2 + (x21 * p1 + x22 * p2) / j
    q1, q2 = np.zeros_like(lam), np.full_like(lam, y2)
    for j in range(m + 2, 2, -1):
        q1, q2 = x12 * q2 / j, y2 + (x21 * q1 + x22 * q2) / j
    tau = scale
    q1, q2 = tau * q1 / 2.0, tau * q2 / 2.0
    for _ in range(s):
        # [[E, P, Q], [0, 1, tau], [0, 0, 1]]^2 = [[E^2, E P + P, E Q + tau P + Q], ...]
        q1, q2 = (e11 * q1 + e12 * q2 + tau * p1 + q1, e21 * q1 + e22 * q2 + tau * p2 + q2)
        p1, p2 = e11 * p1 + e12 * p2 + p1, e21 * p1 + e22 * p2 + p2
        e11, e12, e21, e22 = (e11 * e11 + e12 * e21, e11 * e12 + e12 * e22,
                              e21 * e11 + e22 * e21, e21 * e12 + e22 * e22)
        tau *= 2.0
    return (e11, e12, e21, e22), (p1, p2, q1, q2)


class _ModalSolver:
    """Exact modal responses of a separable formation with uniform damping.

    ``L = R diag(lambda) W^T`` with ``R = kron(S_d^{-1} Q_d)`` and ``W = kron(S_d Q_d)`` from
    the symmetrized 1-D axis operators (:func:`lattice_control._spectral.symmetrize`).  Modal
    coordinates are formed, and outputs of chosen vehicles recovered, by per-axis matrix
    products on the lattice-shaped array; no N x N matrix exists.  Each mode
    ``z'' + b0 z' + lambda z = f`` is advanced by the exact exponential of its 2 x 2 companion
    matrix (with python-control's first-order hold of the input), computed by scaling and
    squaring of a Taylor series, so critical damping ``b0^2 = 4 lambda`` needs no special
    case.  The products with ``S_d^{+-1}`` amplify rounding errors by up to
    ``prod_d max(S_d)/min(S_d)``; above :data:`MODAL_MAX_CONDITION` (strongly mistuned long
    axes) the method refuses and ``'auto'`` uses ``'sparse'``.
    """

    def __init__(self, formation, modal=None):
        if not formation.is_separable:
            raise MethodNotApplicableError(
                "method='structured' needs a separable formation (a lattice with reference faces "
                "and per-axis gain profiles); use method='sparse'")
        b0 = formation.uniform_damping
        if b0 is None:
            raise MethodNotApplicableError(
                "method='structured' needs uniform damping (every b_i equal): non-uniform damping "
                "couples the modes; use method='sparse'")
        operators = formation.axis_operators()
        if formation.is_directed:
            raise MethodNotApplicableError(
                "method='structured' needs the eigenvectors of every axis operator, but this "
                "formation has a zero gain in one direction of some edge (a one-directional "
                "axis: L is not diagonalizable); use method='sparse' (exact Taylor steps of "
                "the sparse A) or 'dense'")
        scales = [_spectral.symmetrize(op)[2] for op in operators]
        spread = sum(float(ls.max() - ls.min()) for ls in scales)
        self.condition = math.exp(min(spread, 700.0))
        if self.condition > MODAL_MAX_CONDITION:
            raise MethodNotApplicableError(
                f"method='structured' would amplify rounding errors by prod_d max(S_d)/min(S_d) = "
                f"{self.condition:.3g} > MODAL_MAX_CONDITION = {MODAL_MAX_CONDITION:g} (the "
                "eigenvectors of the mistuned axes are that ill-conditioned); use "
                "method='sparse'")
        self.shape = tuple(op.size for op in operators)
        self.right, self.left, eigenvalues = [], [], []
        for op, ls in zip(operators, scales):
            lam, q = _spectral.axis_eigh(op, eigvecs=True)
            ls = ls - 0.5 * (ls.max() + ls.min())
            self.right.append(np.exp(-ls)[:, None] * q)
            self.left.append(np.exp(ls)[:, None] * q)
            eigenvalues.append(lam)
        total = eigenvalues[0]
        for lam in eigenvalues[1:]:
            total = np.add.outer(total, lam)
        self.eigenvalues = np.asarray(total, dtype=float).reshape(-1)
        self.b0 = b0
        if modal is not None:
            # L_v = beta L_p + c I shares the eigenvectors of L_p: each mode's velocity
            # feedback is b + c + beta lambda (per mode; the paper's model has b alone).
            self.b0 = modal.b + modal.c + modal.beta * self.eigenvalues
        self.N = formation.N
        self._propagators = {}

    name = 'structured'

    def work_bytes(self, n, rows, forced):
        """Bytes of the work arrays beyond the result, for `n` times and `rows` outputs."""
        N = self.N
        chunk = _chunk_length(N, n)
        # Z, Zd and their time-last copies and per-axis intermediates (chunk x N each), the
        # propagators and their powers, the per-axis bases, the input chunk, the plans' rows.
        per_mode = 16 + 4 * max(1, math.ceil(math.log2(max(chunk, 2))))
        bases = sum(4 * m * m for m in self.shape)
        heads = min(rows * sum(self.shape), 3 * _HEAD_BYTES // 8)  # outputs and inputs
        return 8 * (per_mode * N + bases + heads + (8 if forced else 6) * chunk * N)

    def operations(self, n, h, rows, forced):
        """Multiply-adds of one coordinate's simulation, or their equivalent in memory traffic.

        The per-mode updates are elementwise and memory-bound: about 100 bytes move per mode
        and time (the state pair, the doubling or forcing terms, their time-last copies),
        which costs what 16 multiply-adds do at the rate the run-time estimate assumes
        (``lattice_control.timeresp._OPERATIONS_PER_SECOND``; measured: about 20 ns per mode
        and time at N = 10^6 on one core of a loaded two-core machine).
        """
        return n * (self.N * (32 if forced else 16) + max(rows, 1) * sum(self.shape))

    def _coords(self, vehicles):
        return np.stack(np.unravel_index(vehicles, self.shape), axis=-1).reshape(-1, len(
            self.shape))

    def propagators(self, h, with_inputs):
        key = (h, with_inputs)
        if key not in self._propagators:
            self._propagators = {key: _mode_propagators(self.eigenvalues, self.b0, h,
                                                        with_inputs)}
        return self._propagators[key]

    def chunk_rows(self, n):
        """Times per chunk of the solvers that keep every state component of a time."""
        return _chunk_length(self.N, n, _CHUNK_BYTES // 4)

    def record_components(self, Z, rows, start, stop, order, Yp, Yv, X, gather_p, gather_v,
                          pos_vehicles, vel_vehicles):
        """Outputs (and states) of the times ``start:stop`` from their modal states
        ``Z[:rows]``, shape (rows, order, N): components ``p, v[, a]``."""
        N, shape = self.N, self.shape
        keep = X is not None
        if keep:
            for component in range(order):
                Zt = np.ascontiguousarray(Z[:rows, component].T).reshape(shape + (rows,))
                part = X[component * N:(component + 1) * N, start:stop] = \
                    _ttm(Zt, self.right, 0).reshape(N, rows)
                if component == 0:
                    Yp[:, start:stop] = part[pos_vehicles]
                elif component == 1:
                    Yv[:, start:stop] = part[vel_vehicles]
        if not keep:
            Yp[:, start:stop] = gather_p(Z[:rows, 0].reshape((rows,) + shape))
            Yv[:, start:stop] = gather_v(Z[:rows, 1].reshape((rows,) + shape))

    @staticmethod
    def _force(row, rowd, t, f0, f1, coefficients):
        """Add ``(G0 - G1) f_k + G1 f_{k+1}`` to the new modal state (both components)."""
        a1, a2, c1, c2 = coefficients
        for out, a, c in ((row, a1, c1), (rowd, a2, c2)):
            np.multiply(a, f0, out=t)
            out += t
            np.multiply(c, f1, out=t)
            out += t

    def solve(self, T, x0, U, disturbance, pos_vehicles, vel_vehicles, keep_states,
              tick=None):
        N, n = self.N, T.size
        shape = self.shape
        h = float(T[1] - T[0]) if n > 1 else 0.0
        leftT = [w.T for w in self.left]
        z = _ttm(x0[:N].reshape(shape), leftT, 0).reshape(-1)
        zd = _ttm(x0[N:].reshape(shape), leftT, 0).reshape(-1)
        (e11, e12, e21, e22), gains = self.propagators(h, U is not None)
        if U is not None:
            a1, a2 = gains[0] - gains[2], gains[1] - gains[3]   # G0 - G1 multiplies f_k
            c1, c2 = gains[2], gains[3]                         # G1 multiplies f_{k+1}
            scatter = _Scatter(self.left, self._coords(disturbance), shape)
        gather_p = _Gather(self.right, self._coords(pos_vehicles), shape)
        gather_v = _Gather(self.right, self._coords(vel_vehicles), shape)
        Yp = np.empty((pos_vehicles.size, n))
        Yv = np.empty((vel_vehicles.size, n))
        X = np.empty((2 * N, n)) if keep_states else None
        # Full per-axis products (states, or many outputs) want time-last copies of Z, and
        # their intermediates: smaller chunks then keep the peak memory down.
        time_last = keep_states or ((gather_p.count == 0 or gather_p.dense)
                                    and (gather_v.count == 0 or gather_v.dense))
        chunk = _chunk_length(N, n, _CHUNK_BYTES // 4 if time_last else _CHUNK_BYTES)
        Z = np.empty((chunk, N))
        Zd = np.empty((chunk, N))
        if U is None:
            powers = [(e11, e12, e21, e22)]
            while 2 ** len(powers) < chunk:
                p11, p12, p21, p22 = powers[-1]
                powers.append((p11 * p11 + p12 * p21, p11 * p12 + p12 * p22,
                               p21 * p11 + p22 * p21, p21 * p12 + p22 * p22))
        tmp = np.empty(min(_MODE_BLOCK, N))
        work = np.empty((chunk, min(_MODE_BLOCK, N))) if U is None else None
        for start in range(0, n, chunk):
            stop = min(start + chunk, n)
            rows = stop - start
            if U is not None:
                first = max(start - 1, 0)
                F = np.ascontiguousarray(scatter(U[:, first:stop]).reshape(N, -1).T)
                offset = start - first          # F[k - start + offset] is f at time k
            for lo in range(0, N, _MODE_BLOCK):
                blk = slice(lo, min(lo + _MODE_BLOCK, N))
                t = tmp[:blk.stop - lo]
                zb, zdb = z[blk], zd[blk]
                E11, E12, E21, E22 = e11[blk], e12[blk], e21[blk], e22[blk]
                Zb, Zdb = Z[:rows, blk], Zd[:rows, blk]
                if start == 0:
                    Zb[0], Zdb[0] = zb, zdb
                else:
                    Zb[0] = E11 * zb + E12 * zdb
                    Zdb[0] = E21 * zb + E22 * zdb
                    if U is not None:
                        self._force(Zb[0], Zdb[0], t, F[offset - 1, blk], F[offset, blk],
                                    (a1[blk], a2[blk], c1[blk], c2[blk]))
                if U is None:
                    # Doubling: rows [m, 2m) are E^m times rows [0, m).
                    filled = 1
                    for p11, p12, p21, p22 in powers:
                        if filled >= rows:
                            break
                        m = min(filled, rows - filled)
                        old, oldd = Zb[:m], Zdb[:m]
                        new, newd = Zb[filled:filled + m], Zdb[filled:filled + m]
                        w = work[:m, :blk.stop - lo]
                        np.multiply(old, p11[blk], out=new)
                        np.multiply(oldd, p12[blk], out=w)
                        new += w
                        np.multiply(old, p21[blk], out=newd)
                        np.multiply(oldd, p22[blk], out=w)
                        newd += w
                        filled += m
                else:
                    coefficients = (a1[blk], a2[blk], c1[blk], c2[blk])
                    for k in range(start + 1, stop):
                        row, rowd = Zb[k - start], Zdb[k - start]
                        previous, previousd = Zb[k - 1 - start], Zdb[k - 1 - start]
                        np.multiply(E11, previous, out=row)
                        np.multiply(E12, previousd, out=t)
                        row += t
                        np.multiply(E21, previous, out=rowd)
                        np.multiply(E22, previousd, out=t)
                        rowd += t
                        self._force(row, rowd, t, F[k - 1 - start + offset, blk],
                                    F[k - start + offset, blk], coefficients)
                z[blk], zd[blk] = Zb[rows - 1], Zdb[rows - 1]
            if time_last:
                Zt = np.ascontiguousarray(Z[:rows].T).reshape(shape + (rows,))
                Zdt = np.ascontiguousarray(Zd[:rows].T).reshape(shape + (rows,))
            else:
                Zt = Z[:rows].reshape((rows,) + shape)
                Zdt = Zd[:rows].reshape((rows,) + shape)
            if keep_states:
                for Zc, part, rows_out, vehicles in ((Zt, slice(0, N), Yp, pos_vehicles),
                                                      (Zdt, slice(N, 2 * N), Yv, vel_vehicles)):
                    Xpart = X[part, start:stop] = _ttm(Zc, self.right, 0).reshape(N, rows)
                    rows_out[:, start:stop] = Xpart[vehicles]
            else:
                Yp[:, start:stop] = gather_p(Zt, time_last)
                Yv[:, start:stop] = gather_v(Zdt, time_last)
            if tick is not None:
                tick(rows)
        # The solution at the first time is x0 itself: keep it free of basis round trips.
        Yp[:, 0], Yv[:, 0] = x0[pos_vehicles], x0[N + vel_vehicles]
        if keep_states:
            X[:, 0] = x0
        return Yp, Yv, X


def _block_propagators(X, y, with_inputs, block=_MODE_BLOCK):
    """Exact one-step maps of per-mode linear systems ``x' = A x + b f`` (first-order hold).

    `X` is ``A h`` per mode, shape ``(n, n, M)``, and `y` is ``b h``, shape ``(n, M)``.
    Returns ``E = exp(A h)`` (shape ``(n, n, M)``) and, with inputs, ``G0 = h phi1(A h) b``
    and ``G1 = h phi2(A h) b`` (shape ``(n, M)`` each): the blocks of python-control's
    ``expm([[A h, b h, 0], [0, 0, 1], [0, 0, 0]])``, as :func:`_mode_propagators` forms them
    for ``n = 2``.  Scaling and squaring of the same degree-18 Taylor series (``||A h / 2^s||_1
    <= 1/2``, one ``s`` for every mode), on blocks of `block` modes; no eigenvalues, so
    repeated roots and ``lambda -> 0`` are ordinary cases.
    """
    n, M = X.shape[0], X.shape[2]
    norm = float(np.abs(X).sum(axis=0).max(initial=0.0))
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0 else 0
    scale = 2.0 ** -s
    m = 18
    E = np.empty((n, n, M))
    G0 = np.empty((n, M)) if with_inputs else None
    G1 = np.empty((n, M)) if with_inputs else None
    eye = np.eye(n)[:, :, None]

    def times(A, B):
        return np.einsum('ijm,jkm->ikm', A, B)

    for lo in range(0, M, block):
        part = slice(lo, min(lo + block, M))
        Xs = X[:, :, part] * scale
        e = np.broadcast_to(eye, Xs.shape).copy()
        for j in range(m, 0, -1):
            e = eye + times(Xs, e) / j
        if with_inputs:
            ys = y[:, part] * scale
            p, q = ys.copy(), ys.copy()
            for j in range(m + 1, 1, -1):
                p = ys + np.einsum('ijm,jm->im', Xs, p) / j
            for j in range(m + 2, 2, -1):
                q = ys + np.einsum('ijm,jm->im', Xs, q) / j
            tau = scale
            q = tau * q / 2.0
            for _ in range(s):
                q = np.einsum('ijm,jm->im', e, q) + tau * p + q
                p = np.einsum('ijm,jm->im', e, p) + p
                e = times(e, e)
                tau *= 2.0
            G0[:, part], G1[:, part] = p, q
        else:
            for _ in range(s):
                e = times(e, e)
        E[:, :, part] = e
    return E, G0, G1


class _LagModalSolver(_ModalSolver):
    """Exact modal responses of a formation with a uniform actuator lag whose modes decouple.

    The modes of :func:`lattice_control._dynamics.modal_model` without a delay: per
    eigenvalue ``lambda`` of ``L_p``, the states ``(p, v, a)`` of the mode obey ``p' = v``,
    ``v' = a + f``, ``tau a' = -lambda p - d v - a`` with ``d = b + c + beta lambda`` (the
    characteristic polynomial ``tau s^3 + s^2 + d s + lambda``), advanced by the exact
    exponential of this 3 x 3 matrix (:func:`_block_propagators`) with python-control's
    first-order hold of ``f``.  Modal transforms, outputs and the conditioning check are
    those of :class:`_ModalSolver`.
    """

    def __init__(self, formation, modal):
        super().__init__(formation, modal)
        self.tau = float(modal.tau)
        self.damping = self.b0

    order = 3

    def _mode_matrix(self, h):
        """``A h`` per mode, shape (3, 3, N)."""
        N, tau = self.N, self.tau
        X = np.zeros((3, 3, N))
        X[0, 1] = h
        X[1, 2] = h
        X[2, 0] = -self.eigenvalues * (h / tau)
        X[2, 1] = -self.damping * (h / tau)
        X[2, 2] = -h / tau
        return X

    def propagators(self, h, with_inputs):
        key = (h, with_inputs)
        if key not in self._propagators:
            y = np.zeros((3, self.N))
            y[1] = h                  # the disturbance enters v'
            self._propagators = {key: _block_propagators(self._mode_matrix(h), y,
                                                         with_inputs)}
        return self._propagators[key]

    def work_bytes(self, n, rows, forced):
        N = self.N
        chunk = _chunk_length(N, n)
        # Per mode: E, G0, G1 (15), the mode matrices they come from (9), the forcing
        # coefficients (6), the state (3) and the damping and eigenvalues; the propagators'
        # block temporaries; three state components per time of a chunk with their
        # time-last copies, and the input chunk.
        per_mode = 36
        bases = sum(4 * m * m for m in self.shape)
        heads = min(rows * sum(self.shape), 3 * _HEAD_BYTES // 8)
        block = 12 * 9 * min(_MODE_BLOCK, N)
        return 8 * (per_mode * N + bases + heads + block + (10 if forced else 8) * chunk * N)

    def operations(self, n, h, rows, forced):
        # Nine multiply-adds of E and six of the forcing per mode and time, memory-bound
        # like _ModalSolver's updates.
        return n * (self.N * (60 if forced else 36) + max(rows, 1) * sum(self.shape))

    def solve(self, T, x0, U, disturbance, pos_vehicles, vel_vehicles, keep_states,
              tick=None):
        N, n = self.N, T.size
        shape = self.shape
        h = float(T[1] - T[0]) if n > 1 else 0.0
        leftT = [w.T for w in self.left]
        z = np.stack([_ttm(x0[k * N:(k + 1) * N].reshape(shape), leftT, 0).reshape(-1)
                      for k in range(3)])
        E, G0, G1 = self.propagators(h, U is not None)
        if U is not None:
            before, after = G0 - G1, G1        # multiply f_k and f_{k+1}
            scatter = _Scatter(self.left, self._coords(disturbance), shape)
        gather_p = _Gather(self.right, self._coords(pos_vehicles), shape)
        gather_v = _Gather(self.right, self._coords(vel_vehicles), shape)
        Yp = np.empty((pos_vehicles.size, n))
        Yv = np.empty((vel_vehicles.size, n))
        X = np.empty((3 * N, n)) if keep_states else None
        chunk = self.chunk_rows(n)
        Z = np.empty((chunk, 3, N))
        tmp = np.empty((3, min(_MODE_BLOCK, N)))
        for start in range(0, n, chunk):
            stop = min(start + chunk, n)
            rows = stop - start
            if U is not None:
                first = max(start - 1, 0)
                F = np.ascontiguousarray(scatter(U[:, first:stop]).reshape(N, -1).T)
                offset = start - first          # F[k - start + offset] is f at time k
            # Modes in cache-sized blocks, times inside: nine multiply-adds per mode and
            # time on arrays that stay in cache.
            for lo in range(0, N, _MODE_BLOCK):
                blk = slice(lo, min(lo + _MODE_BLOCK, N))
                Eb = E[:, :, blk]
                t = tmp[:, :blk.stop - lo]
                for k in range(start, stop):
                    row = Z[k - start, :, blk]
                    if k == 0:
                        row[...] = z[:, blk]
                        continue
                    previous = Z[k - 1 - start, :, blk] if k > start else z[:, blk]
                    for i in range(3):
                        np.multiply(Eb[i, 0], previous[0], out=row[i])
                        np.multiply(Eb[i, 1], previous[1], out=t[i])
                        row[i] += t[i]
                        np.multiply(Eb[i, 2], previous[2], out=t[i])
                        row[i] += t[i]
                    if U is not None:
                        f0, f1 = F[k - 1 - start + offset, blk], F[k - start + offset, blk]
                        for i in range(3):
                            np.multiply(before[i, blk], f0, out=t[i])
                            row[i] += t[i]
                            np.multiply(after[i, blk], f1, out=t[i])
                            row[i] += t[i]
            z = Z[rows - 1].copy()
            self.record_components(Z, rows, start, stop, 3, Yp, Yv, X, gather_p, gather_v,
                                   pos_vehicles, vel_vehicles)
            if tick is not None:
                tick(rows)
        Yp[:, 0], Yv[:, 0] = x0[pos_vehicles], x0[N + vel_vehicles]
        if keep_states:
            X[:, 0] = x0
        return Yp, Yv, X


def _taylor_parameters(norm):
    """Degree m and number of substeps s minimising m * s with norm / s <= theta_m."""
    if norm == 0:
        return 0, 1
    best = min(((m * max(1, math.ceil(norm / theta)), m, max(1, math.ceil(norm / theta)))
                for m, theta in _THETA.items()))
    return best[1], best[2]


class _SparseSolver:
    """Exact discretization applied with sparse products (no N x N matrix).

    The sparse ``A = formation.state_matrix()`` is advanced one time step at a time by a
    truncated Taylor series of the exponential of the input-augmented matrix (the algorithm
    of Al-Mohy and Higham, "Computing the action of the matrix exponential", 2011, with
    their parameter selection), which is python-control's exact discretization without
    forming ``expm(A h)``.  Its rounding errors are componentwise small, so a diagonal
    scaling (the eigenvector scaling ``S`` of a mistuned formation) leaves them small.  When
    ``cond(S)`` exceeds :data:`DENSE_AUTO_MAX_CONDITION` on a grounded formation, forced
    responses are formed as the particular solution of each step's linear input (sparse
    solves with ``L``) plus the freely decaying transient (``split``): stepping the state
    itself would cancel a transient of up to ``cond(S)`` times the steady state at every
    step.
    """

    def __init__(self, formation, A=None):
        self.A = (formation.state_matrix() if A is None else A).tocsr()
        self.N = formation.N
        self.n = self.A.shape[0]
        self.norm1 = float(abs(self.A).sum(axis=0).max()) if self.A.nnz else 0.0

    name = 'sparse'

    def work_bytes(self, n, rows, forced):
        # A, h A and its scaled copy (CSR), and about ten state vectors.
        return 3 * (12 * self.A.nnz + 4 * (self.n + 1)) + 8 * 10 * self.n

    def operations(self, n, h, rows, forced):
        degree, substeps = _taylor_parameters(h * self.norm1)
        return max(n - 1, 0) * substeps * max(degree, 1) * (self.A.nnz + 6 * self.N)

    @staticmethod
    def _advance(hA, x, degree, substeps, h, rows_b=None, alpha=None, beta=None):
        """``x`` after one time step (`substeps` Taylor substeps); inputs when `alpha` given."""
        tol = 2.0 ** -53
        forced = alpha is not None
        for _ in range(substeps):
            # One substep of exp(M / s) on (x, alpha, beta) with
            # M (x, alpha, beta) = (h A x + h B alpha, beta, 0): the input-augmented
            # matrix of python-control's first-order hold.
            term = hA @ x
            if forced:
                term[rows_b] += (h / substeps) * alpha
            total = x + term
            previous = np.inf
            for j in range(2, degree + 1):
                new = hA @ term
                if forced and j == 2:
                    new[rows_b] += (h / substeps) * beta / substeps
                term = new / j
                total += term
                size = np.abs(term).max()
                if size + previous <= tol * np.abs(total).max():
                    break
                previous = size
            x = total
            if forced:
                alpha = alpha + beta / substeps
        return x

    @small_dense_loop     # sparse products, and SuperLU's small dense kernels per step
    def solve(self, T, x0, U, disturbance, pos_vehicles, vel_vehicles, keep_states,
              tick=None):
        N, n = self.N, T.size
        h = float(T[1] - T[0]) if n > 1 else 0.0
        hA = (h * self.A).tocsr()
        norm = float(abs(hA).sum(axis=0).max()) if hA.nnz else 0.0
        degree, substeps = _taylor_parameters(norm)
        hA = hA / substeps
        rows_b = N + disturbance
        pos, vel = pos_vehicles, N + vel_vehicles
        Yp = np.empty((pos.size, n))
        Yv = np.empty((vel.size, n))
        X = np.empty((self.n, n)) if keep_states else None
        x = x0.astype(float).copy()

        def record(k, x):
            Yp[:, k] = x[pos]
            Yv[:, k] = x[vel]
            if keep_states:
                X[:, k] = x
            if tick is not None:
                tick(1)

        record(0, x)
        if U is not None and getattr(self, 'split', False) and n > 1:
            self._solve_split(hA, x, U, disturbance, h, degree, substeps, record)
            return Yp, Yv, X
        for k in range(1, n):
            if U is not None:
                x = self._advance(hA, x, degree, substeps, h, rows_b, U[:, k - 1].copy(),
                                  U[:, k] - U[:, k - 1])
            else:
                x = self._advance(hA, x, degree, substeps, h)
            record(k, x)
        return Yp, Yv, X

    def _solve_split(self, hA, x, U, disturbance, h, degree, substeps, record):
        """Forced response as a particular solution plus a free transient.

        On each step the input ``alpha + beta s`` (first-order hold) has the particular
        solution ``P0 + P1 s`` with ``P1 = -A^{-1} B beta`` and ``P0 = A^{-1} (P1 - B alpha)``;
        the rest ``z = x - P0`` evolves freely, ``z <- exp(A h) z``, and at the next step it
        changes by ``A^{-1} (P1_k - P1_{k+1})``, formed from input differences.  Stepping
        ``x`` itself cancels the large transient of a strongly mistuned formation against its
        steady state at every step and loses all digits of the latter; here the two are added
        once per output.  ``A^{-1} [a; b] = [-L^{-1} (b + diag(b_i) a); a]``.
        """
        import scipy.sparse.linalg as spla
        N = self.N
        damping = np.asarray(self.formation.damping, dtype=float)
        if getattr(self, '_laplacian_lu', None) is None:
            self._laplacian_lu = spla.splu(sp.csc_array(self.formation.laplacian))
        solve = self._laplacian_lu.solve

        def A_inverse(p_part, v_part):
            return np.concatenate([-solve(v_part + damping * p_part), p_part])

        def particular_rate(beta):             # P1 = -A^{-1} B beta = [L^{-1} B beta; 0]
            force = np.zeros(N)
            force[disturbance] = beta
            return np.concatenate([solve(force), np.zeros(N)])

        def inputs_at(values):
            force = np.zeros(N)
            force[disturbance] = values
            return force

        beta = (U[:, 1] - U[:, 0]) / h
        P1 = particular_rate(beta)
        P0 = A_inverse(P1[:N], P1[N:] - inputs_at(U[:, 0]))
        z = x - P0
        for k in range(1, U.shape[1]):
            z = self._advance(hA, z, degree, substeps, h)
            # The particular solution at the end of this step, P0 + P1 h.
            record(k, (P0 + P1 * h) + z)
            if k + 1 < U.shape[1]:
                beta_next = (U[:, k + 1] - U[:, k]) / h
                P1_next = particular_rate(beta_next)
                P0 = A_inverse(P1_next[:N], P1_next[N:] - inputs_at(U[:, k]))
                jump = P1 - P1_next
                z = z + A_inverse(jump[:N], jump[N:])
                P1 = P1_next


class _DenseSolver:
    """python-control's forced_response on the dense StateSpace of one coordinate."""

    def __init__(self, formation, pade_order=None, A=None):
        self.formation = formation
        self.N = formation.N
        self.pade_order = pade_order
        # The other models' A, already assembled by _general_solver (None: the paper's).
        self.A = None if A is None else A.toarray()
        self.n = len(_dynamics.state_kinds(formation, pade_order)) * formation.N
        self._systems = {}

    name = 'dense'

    def _size(self, forced):
        return self.n + (self.N if forced else 0)

    def work_bytes(self, n, rows, forced):
        # python-control: the dense model, expm of the input-augmented matrix (about a
        # dozen square temporaries) and its states, outputs (all positions) and inputs.
        size = self._size(forced)
        return 8 * (12 * size * size + (4 * self.N) * n)

    def operations(self, n, h, rows, forced):
        size = self._size(forced)
        return 30 * size ** 3 + n * size * size

    @small_dense_loop     # expm of at most DENSE_AUTO_STATES states, then one product per step
    def solve(self, T, x0, U, disturbance, pos_vehicles, vel_vehicles, keep_states,
              tick=None):
        key = tuple(disturbance.tolist())
        if key not in self._systems and self.A is not None:
            B = np.zeros((self.n, disturbance.size))
            B[self.N + disturbance, np.arange(disturbance.size)] = 1.0
            self._systems = {key: ct.ss(self.A, B, np.zeros((1, self.n)),
                                        np.zeros((1, disturbance.size)))}
        elif key not in self._systems:
            self._systems = {key: self.formation.to_ss(disturbance_vehicles=disturbance)}
        sys = self._systems[key]
        inputs = 0.0 if U is None else U
        response = ct.forced_response(sys, T, inputs, x0, return_states=True)
        x = response.x
        if tick is not None:
            tick(T.size)
        return x[pos_vehicles], x[self.N + vel_vehicles], (x if keep_states else None)


class _EigenBound:
    """Kreiss-type bound ``||exp(A t)||_2 <= cond(V) exp(alpha t)`` from a dense ``A = V D V^-1``.

    For formations without a symmetrizing scaling and at most :data:`DENSE_AUTO_STATES`
    states.  ``cond(V)`` and ``alpha`` (the largest real part, raised by the eigenvalues'
    error bound ``cond(V) u ||A||_2``) are computed in floating point, so the bound is a
    sound estimate rather than a proof; the check allows a factor :data:`_EIGEN_SLACK`.
    With inputs, ``int_0^t cond(V) exp(alpha (t - s)) ||w(s)|| ds`` is added.
    """

    description = "the eigenvector condition number of A (a Kreiss-type bound)"
    slack = math.log(_EIGEN_SLACK)

    def __init__(self, formation, A=None):
        A = (formation.state_matrix() if A is None else A).toarray()
        try:
            if formation.is_directed:
                # Typically defective (no eigenvector basis): no bound of this kind.
                raise np.linalg.LinAlgError
            values, vectors = np.linalg.eig(A)
            condition = float(np.linalg.cond(vectors))
        except np.linalg.LinAlgError:
            values, condition = np.zeros(1), math.inf
        self.log_condition = math.log(condition) if condition > 0 else 0.0
        self.condition = condition
        error = condition * np.finfo(float).eps * float(np.linalg.norm(A, 2)) \
            if math.isfinite(condition) else math.inf
        self.alpha = float(values.real.max()) + error

    def log_bound(self, T, x0, U, disturbance):
        if not math.isfinite(self.condition):
            return np.full(T.size, np.inf)
        t = np.asarray(T, dtype=float) - float(T[0])
        alpha = self.alpha
        u_max = np.zeros(t.size) if U is None else \
            np.maximum.accumulate(np.sqrt(np.einsum('ij,ij->j', U, U)))
        # int_0^t exp(alpha s) ds, without cancellation for small alpha t.
        growth = t if alpha == 0 else np.expm1(alpha * t) / alpha
        with np.errstate(divide='ignore'):
            log_bound = np.logaddexp(alpha * t + math.log(max(np.linalg.norm(x0), 0.0))
                                     if np.any(x0) else np.full(t.size, -np.inf),
                                     np.log(growth) + np.log(u_max))
        return log_bound + self.log_condition + self.slack


@small_dense_loop
def _solver(model, method, tol=_BOUND_RTOL):
    """The solver for `method`, with the growth bound of its formation attached (or None).

    `tol` is the relative error accepted beyond the growth bound in the check of the result.
    For ``'auto'``, accuracy, not size, decides between dense and sparse: ``'dense'`` works
    in the formation's own coordinates with normwise-accurate matrix exponentials, whose
    errors the transient growth of a strongly mistuned formation amplifies beyond any
    accuracy; the sparse Taylor steps make componentwise-small errors, which a diagonal
    scaling leaves small.
    """
    method = check_method(method, _METHODS)
    formation = model.formation
    if not formation.is_classic:
        return _general_solver(model, method, tol)
    bound = _GrowthBound.of(formation)
    if bound is None and 2 * model.N <= _limits.DENSE_AUTO_STATES:
        bound = _EigenBound(formation)
    solver = None
    if method in ('structured', 'auto'):
        try:
            solver = _ModalSolver(formation)
        except MethodNotApplicableError:
            if method == 'structured':
                raise
    if solver is None:
        if method == 'auto' and 2 * model.N <= _limits.DENSE_AUTO_STATES:
            # Accuracy, not size, decides: dense exponentials lose what the transient growth
            # of an ill-conditioned formation amplifies (up to cond(S)^2 relative).
            dense = bound.condition <= DENSE_AUTO_MAX_CONDITION
        else:
            dense = method == 'dense'
        solver = _DenseSolver(formation) if dense else _SparseSolver(formation)
    solver.bound = bound
    solver.tol = tol
    if solver.name == 'sparse' and isinstance(bound, _GrowthBound) \
            and formation.is_grounded and bound.condition > DENSE_AUTO_MAX_CONDITION:
        # Strong transient growth: forced responses as steady part plus free transient.
        solver.split = True
        solver.formation = formation
    return solver


def _general_solver(model, method, tol):
    """The solver of a model other than the paper's.

    Where the modes decouple (:func:`lattice_control._dynamics.modal_model`: a separable
    lattice, uniform damping and lag, velocity gains ``beta`` times the position gains up to
    a constant) and there is no delay, ``'structured'`` and ``'auto'`` solve mode by mode
    (:class:`_ModalSolver` with per-mode damping ``b + c + beta lambda``, or
    :class:`_LagModalSolver` with a lag).  Otherwise ``A =
    formation.state_matrix(pade_order=...)`` (:mod:`lattice_control._dynamics`: states
    ``p, v``, then ``a`` with lag, then the Pade states of a delay) is simulated exactly as the
    paper's model is: python-control on the dense ``StateSpace`` (``'dense'``), or the same
    Taylor steps of the sparse ``A`` (``'sparse'``).  ``'auto'`` takes ``'dense'`` up to
    :data:`DENSE_AUTO_STATES` states per coordinate when the eigenvector matrix of ``A`` is
    well conditioned (at most :data:`DENSE_AUTO_MAX_CONDITION`), else ``'sparse'``; the
    Kreiss-type bound of that eigendecomposition checks the result.
    """
    formation = model.formation
    modal = _dynamics.modal_model(formation)
    solver = None
    if formation.delay is None and modal is not None and method in ('structured', 'auto'):
        try:
            solver = (_LagModalSolver if modal.tau > 0 else _ModalSolver)(formation, modal)
        except MethodNotApplicableError:
            if method == 'structured':
                raise
    if formation.delay is not None and modal is not None and method == 'structured':
        solver = _DelayModalSolver(_ModalSolver(formation), modal)
        solver.bound = None         # no growth bound of the delay equation is known here
        solver.tol = tol
        return solver
    if solver is None and method == 'structured':
        raise MethodNotApplicableError(
            "method='structured' solves the paper's model and the follow-up models whose "
            "modes decouple (a separable lattice, uniform damping and lag, velocity gains "
            "proportional to the position gains; a delay by the method of steps) mode by "
            f"mode; this formation has{_dynamics.model_text(formation)[1:]}: use "
            "method='sparse' (exact Taylor steps of the sparse A) or 'dense'")
    states = len(_dynamics.state_kinds(formation, model.pade_order)) * formation.N
    small = states <= _limits.DENSE_AUTO_STATES
    if solver is not None:
        # Its own conditioning check (MODAL_MAX_CONDITION) guards the modal solver; the
        # dense eigendecomposition of a Kreiss-type bound would cost more than the response.
        solver.bound = None
        solver.tol = tol
        return solver
    A = formation.state_matrix(pade_order=model.pade_order)
    bound = _EigenBound(formation, A) if small else None
    if solver is None:
        if method == 'auto':
            dense = small and bound.condition <= DENSE_AUTO_MAX_CONDITION
        else:
            dense = method == 'dense'
        solver = _DenseSolver(formation, model.pade_order, A) if dense else \
            _SparseSolver(formation, A)
    solver.bound = bound
    solver.tol = tol
    return solver
