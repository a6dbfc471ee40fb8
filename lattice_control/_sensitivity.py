"""Sensitivities of the stability margin and of the H-infinity norm to every gain.

The private core of :mod:`lattice_control.sensitivity` (the public gradient) and of
:mod:`lattice_control.design` (the optimizers): each returns *pieces*, a value with its
gradient with respect to every gain and damping coefficient, for the ``k`` rightmost modes
or the highest H-infinity peaks.

Sensitivities
-------------
Vehicle ``i``'s gain ``k = k_(i,j)`` toward neighbour ``j`` enters the grounded Laplacian as
``dL = e_i (e_i - e_j)^T dk`` (``e_j = 0`` for a reference vehicle), and ``b_i`` enters
``diag(b)`` as ``e_i e_i^T db``.  For a simple closed-loop eigenvalue ``s`` with position
eigenvector ``x`` and left vector ``w`` of the quadratic problem ``(s^2 I + s diag(b) + L) x = 0``,
``w^H (s^2 I + s diag(b) + L) = 0``,

    ds = -w^H (dL + s d(diag b)) x / (w^H (2 s I + diag(b)) x).

With uniform damping ``b`` the eigenvectors are those of ``L`` (``d lambda = y^H dL x / y^H x``)
mapped through ``s^2 + b s + lambda = 0``, ``ds = -d lambda / (2 s + b)``.  For the H-infinity
norm ``gamma = sup_w sigma_max(G(j w))``, ``G = M^{-1}``, ``M(w) = L - w^2 I + j w diag(b)``, at a
peak frequency where the largest singular value is simple, ``d gamma = Re(u^H dG v)`` with
``dG = -G dM G`` (the peak frequency moves, but ``d sigma / d w = 0`` there: the envelope
theorem); in terms of the smallest singular triple ``M v = sigma u`` of ``M``,
``d gamma = -gamma^2 Re(u^H dM v)``.

Solvers for the objective values
--------------------------------
``"structured"``
    Profile gains, uniform damping and reference faces: ``L`` is a Kronecker sum of 1-D
    tridiagonal operators with real spectra, ``Re s+`` decreases with ``lambda`` (the proof
    of Theorem 1) and the least stable mode is the Perron mode, ``lambda_min = sum_d
    mu_min(L_d)``, simple, so the margin is a smooth function of the profiles.  Each
    ``mu_min`` and its eigenvector come from the symmetrized operator
    (:mod:`lattice_control._spectral`); no N-sized array is built.
``"dense"``
    ``scipy.linalg.eig`` of ``L`` (uniform damping) or of ``A`` (non-uniform damping) with
    left and right eigenvectors, all eigenvalues; for the H-infinity norm a scan of
    ``sigma_min(M(w))`` (batched SVDs) with bounded-Brent refinement of the best local peaks.
``"sparse"``
    Shift-invert ARPACK at 0 on ``L`` (or ``A``) for the eigenvalues nearest the origin, left
    vectors by inverse iteration.  Exact when the least stable modes are the slow ones
    nearest the origin (overdamped slow modes, the paper's regime); the final margin is
    always recomputed with :func:`lattice_control.stability_margin`, which certifies it,
    and a disagreement is reported as a warning.
"""

import dataclasses
import math

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import minimize_scalar

from . import _limits, _separable, _spectral

__all__ = []

# AUTO_DENSE_VEHICLES ("auto" takes the dense solver up to this many vehicles),
# DENSE_MAX_VEHICLES (the dense solver's limit) and HINF_MAX_VEHICLES (the H-infinity pieces
# scan dense SVDs) are read from _limits (the one place of every size limit).
__getattr__ = _limits.forward(__name__, {
    'AUTO_DENSE_VEHICLES': 'SENSITIVITY_AUTO_DENSE_VEHICLES',
    'DENSE_MAX_VEHICLES': 'SENSITIVITY_DENSE_MAX_VEHICLES',
    'HINF_MAX_VEHICLES': 'HINF_DESIGN_MAX_VEHICLES'})
#: Frequencies per H-infinity scan (plus 0 and the previous peaks).
SCAN_POINTS = 48
#: Solver names for the margin pieces.
SOLVERS = ('auto', 'structured', 'dense', 'sparse')


# -- pieces of one quantity -----------------------------------------------------------
@dataclasses.dataclass
class Gradient:
    """Derivatives of a real quantity w.r.t. each node's gains.

    ``profile=False``: lattice-shaped arrays, entry ``i`` of ``forward[d]`` is the derivative
    w.r.t. ``k_(i, i^{d+})``.  ``profile=True``: 1-D arrays along each axis, the derivative
    w.r.t. a gain shared by all nodes with that ``i_d`` (the structured solver).
    """
    forward: list
    backward: list
    damping: np.ndarray = None
    profile: bool = False


def _edge_bilinear(lattice, left, right):
    """``conj(left_i) (right_i - right_j)`` for every directed edge ``i -> j = i^{d+-}``."""
    D = lattice.ndim
    forward, backward = [], []
    for d in range(D):
        f = np.zeros(lattice.shape, dtype=complex)
        b = np.zeros(lattice.shape, dtype=complex)
        if lattice.shape[d] > 1:
            low = tuple(slice(None, -1) if e == d else slice(None) for e in range(D))
            high = tuple(slice(1, None) if e == d else slice(None) for e in range(D))
            f[low] = np.conj(left[low]) * (right[low] - right[high])
            b[high] = np.conj(left[high]) * (right[high] - right[low])
        forward.append(f)
        backward.append(b)
    return forward, backward


def _on_nodes(lattice, vector):
    full = np.zeros(lattice.num_nodes, dtype=complex)
    full[lattice.vehicle_nodes] = vector
    return full.reshape(lattice.shape)


@dataclasses.dataclass
class Piece:
    value: float
    gradient: Gradient
    eigenvalue: complex = None
    frequency: float = None
    peak: bool = True     # False for a padding frequency that is not a local maximum


def _eigen_piece(lattice, s, x, w, damping, with_damping):
    """The margin ``-Re s`` and its gradient from the quadratic eigen-triple ``(s, x, w)``."""
    denominator = np.vdot(w, (2 * s + damping) * x)
    left, right = _on_nodes(lattice, w), _on_nodes(lattice, x)
    forward, backward = _edge_bilinear(lattice, left, right)
    # ds = -w^H dL x / den, and the margin is -Re s: d margin = Re(w^H dL x / den).
    forward = [np.real(f / denominator) for f in forward]
    backward = [np.real(b / denominator) for b in backward]
    damping_gradient = None
    if with_damping:
        damping_gradient = np.real(s * np.conj(left) * right / denominator)
    return Piece(float(-s.real), Gradient(forward, backward, damping_gradient), complex(s))


def _rightmost(values, count):
    """Indices of the `count` rightmost eigenvalues (upper members of conjugate pairs only)."""
    order = _separable.rightmost_order(values)
    return order[values[order].imag >= 0][:count]


def dense_margin_pieces(formation, count, with_damping):
    lattice = formation.lattice
    b = formation.uniform_damping
    if b is not None and not with_damping:
        L = formation.laplacian.toarray()
        lam, left, right = la.eig(L, left=True, right=True)
        s = _spectral.closed_loop_roots(lam.astype(complex), b)[0]
        index = _rightmost(s, count)
        return [_eigen_piece(lattice, s[k], right[:, k], left[:, k], b, False) for k in index]
    damping = formation.damping
    A = formation.state_matrix().toarray()
    values, left, right = la.eig(A, left=True, right=True)
    N = formation.N
    index = _rightmost(values, count)
    return [_eigen_piece(lattice, values[k], right[:N, k], left[N:, k], damping, with_damping)
            for k in index]


def _left_vector(matrix, value, start):
    """Left eigenvector ``w^H matrix = value w^H`` of a real matrix, by inverse iteration.

    ``matrix^T w = conj(value) w``: iterate with ``matrix^T - conj(value) I`` (shifted off
    the eigenvalue by a relative 1e-10 so that the factorization exists).
    """
    n = matrix.shape[0]
    value = np.conj(value)
    shift = value * (1 + 1e-10) + 1e-14 * max(abs(value), 1e-300)
    dtype = complex if np.iscomplexobj(shift) and shift.imag != 0 else float
    shifted = (matrix.T - (shift.real if dtype is float else shift) * sp.identity(n)).tocsc()
    solve = spla.splu(shifted.astype(dtype)).solve
    vector = start.astype(dtype)
    for _ in range(3):
        vector = solve(vector)
        vector /= np.linalg.norm(vector)
    return vector.astype(complex)


def sparse_margin_pieces(formation, count, with_damping):
    lattice = formation.lattice
    b = formation.uniform_damping
    uniform = b is not None and not with_damping
    matrix = formation.laplacian if uniform else formation.state_matrix()
    matrix = sp.csc_matrix(matrix)
    n = matrix.shape[0]
    k = min(max(2 * count + 2, 6), n - 2)
    start = np.ones(n) / math.sqrt(n)           # overlaps the positive Perron vector
    try:
        values, vectors = spla.eigs(matrix, k=k, sigma=0, which='LM', v0=start, tol=1e-13)
    except spla.ArpackNoConvergence as exc:     # pragma: no cover - not seen in the tests
        raise RuntimeError(f"ARPACK did not converge for the sparse margin: {exc}") from exc
    N = formation.N
    if uniform:
        s = _spectral.closed_loop_roots(values.astype(complex), b)[0]
        index = _rightmost(s, count)
        pieces = []
        for j in index:
            left = _left_vector(matrix, values[j], start)
            pieces.append(_eigen_piece(lattice, s[j], vectors[:, j], left, b, False))
        return pieces
    index = _rightmost(values, count)
    pieces = []
    for j in index:
        left = _left_vector(matrix, values[j], start)
        pieces.append(_eigen_piece(lattice, values[j], vectors[:N, j], left[N:],
                                   formation.damping, with_damping))
    return pieces


def _axis_terms(op, q):
    """``d mu_min`` w.r.t. each vehicle's forward and backward gain along the axis.

    With ``x = S^{-1} q``, ``y = S q`` (``y^T x = 1``): ``d mu / d u_a = y_a (x_a - x_{a+1}) =
    q_a^2 - q_a q_{a+1} sqrt(l_a / u_a)`` and ``d mu / d l_a = q_a^2 - q_a q_{a-1}
    sqrt(u_{a-1} / l_{a-1})``, free of the (possibly huge) scaling ``S``.
    """
    u = -np.asarray(op.upper, dtype=float)
    l = -np.asarray(op.lower, dtype=float)
    forward = q * q
    backward = q * q
    if q.size > 1:
        forward[:-1] -= q[:-1] * q[1:] * np.sqrt(l / u)
        backward[1:] -= q[1:] * q[:-1] * np.sqrt(u / l)
    return forward, backward


def structured_margin_piece(formation, full=False):
    """The Perron mode's margin and gradient for a separable, uniformly damped formation.

    With ``full=False`` the gradient is per profile value (1-D arrays, what the profile
    parametrization needs, O(n_d) work); with ``full=True`` per node, with the damping.
    """
    lattice = formation.lattice
    b = formation.uniform_damping
    operators = formation.axis_operators()
    perron = [_separable.axis_perron(op)[:2] for op in operators]
    lam = sum(mu for mu, _ in perron)
    s_plus, _ = _spectral.closed_loop_roots(lam, b)
    s = complex(s_plus.item())
    # d margin / d lambda = Re(1 / (2 s+ + b)): 1/sqrt(b^2 - 4 lam) overdamped, 0 otherwise.
    slope = 1.0 / math.sqrt(b * b - 4 * lam) if b * b > 4 * lam else 0.0
    forward, backward, weights = [], [], []
    for d, (op, (_, q)) in enumerate(zip(operators, perron)):
        first, stop = lattice.vehicle_box[d]
        n = lattice.shape[d]
        f = np.zeros(n)
        bk = np.zeros(n)
        if np.any(np.asarray(op.ground) > 0):
            f_terms, b_terms = _axis_terms(op, q)
            f[first:stop] = slope * f_terms
            bk[first:stop] = slope * b_terms
        # else: rows of L_d sum to 0 for all gains, mu_min = 0 identically: zero gradient.
        f[n - 1] = 0.0   # no edge beyond the last node, nor before the first
        bk[0] = 0.0
        forward.append(f)
        backward.append(bk)
        w = np.zeros(n)
        w[first:stop] = q * q   # y_a x_a of the 1-D Perron pair (y^T x = 1)
        weights.append(w)
    if not full:
        return Piece(float(-s.real), Gradient(forward, backward, None, profile=True), s)
    # Per node: the Kronecker eigenvector pair has y_i x_i = prod_e q_e[i_e]^2.
    D = lattice.ndim

    def outer(arrays):
        result = np.ones(())
        for array in arrays:
            result = np.multiply.outer(result, array)
        return result

    full_forward = [outer([weights[e] if e != d else forward[d] for e in range(D)])
                    for d in range(D)]
    full_backward = [outer([weights[e] if e != d else backward[d] for e in range(D)])
                     for d in range(D)]
    # ds/db_i = -s y_i x_i / ((2 s + b) y^T x): d margin / d b_i = Re(s / (2 s + b)) y_i x_i.
    damping = (s / (2 * s + b)).real * outer(weights)
    return Piece(float(-s.real), Gradient(full_forward, full_backward, damping), s)


# -- H-infinity ------------------------------------------------------------------------------
class HinfScanner:
    """Peaks of ``sigma_max(G(j w)) = 1 / sigma_min(M(w))`` for a dense formation."""

    def __init__(self, scan_points=SCAN_POINTS):
        self.scan_points = scan_points
        self.previous = np.zeros(0)

    def pieces(self, formation, count, with_damping):
        lattice = formation.lattice
        L = formation.laplacian.toarray()
        b = formation.damping
        N = L.shape[0]
        identity = np.eye(N)
        B = np.diag(b)

        def sigma_min(w):
            w = np.atleast_1d(np.asarray(w, dtype=float))
            out = np.empty(w.size)
            for start in range(0, w.size, 16):   # bounded memory for the batched SVDs
                part = w[start:start + 16, None, None]
                M = L[None] - part ** 2 * identity + 1j * part * B
                out[start:start + 16] = np.linalg.svd(M, compute_uv=False)[:, -1]
            return out

        dc = float(sigma_min(0.0)[0])
        norm_bound = math.sqrt(np.abs(L).sum(axis=0).max() * np.abs(L).sum(axis=1).max())
        # Above w_hi, sigma_min(M) >= w^2 - ||L|| > sigma_min(L): no peak there.
        w_hi = 1.05 * math.sqrt(norm_bound + dc)
        w_lo = 0.05 * min(dc / b.max(), math.sqrt(dc), w_hi / 10)
        grid = np.unique(np.concatenate([
            [0.0], np.geomspace(w_lo, w_hi, self.scan_points),
            self.previous[(self.previous > 0) & (self.previous < w_hi)]]))
        values = sigma_min(grid)
        values[0] = dc
        # Local minima of sigma_min (maxima of the gain) on the grid.
        interior = np.r_[values[0] <= values[1],
                         (values[1:-1] <= values[:-2]) & (values[1:-1] <= values[2:]),
                         values[-1] < values[-2]]
        candidates = np.flatnonzero(interior)
        candidates = candidates[np.argsort(values[candidates])][:max(count, 1)]
        peaks = []
        for i in candidates:
            low = grid[i - 1] if i > 0 else 0.0
            high = grid[i + 1] if i + 1 < grid.size else grid[i]
            best_w, best = grid[i], values[i]
            if high > low:
                result = minimize_scalar(lambda w: float(sigma_min(w)[0]), bounds=(low, high),
                                         method='bounded',
                                         options={'xatol': 1e-10 * max(high, 1e-300)})
                if result.fun < best:
                    best_w, best = float(result.x), float(result.fun)
            if not any(abs(best_w - w) <= 1e-8 * w_hi for w, _, _ in peaks):
                peaks.append((best_w, best, True))
        peaks.sort(key=lambda p: p[1])
        # Pad with the next-best grid frequencies: sigma(w_fixed) <= gamma is still valid.
        for i in np.argsort(values):
            if len(peaks) >= count:
                break
            if not any(abs(grid[i] - w) <= 1e-8 * w_hi for w, _, _ in peaks):
                peaks.append((float(grid[i]), float(values[i]), False))
        self.previous = np.array([w for w, _, _ in peaks])
        result = []
        for w, _, is_peak in peaks[:count]:
            M = L - w * w * identity + 1j * w * B
            U, S, Vh = np.linalg.svd(M)
            u, v, sigma = U[:, -1], np.conj(Vh[-1]), S[-1]
            gamma = 1.0 / sigma
            left, right = _on_nodes(lattice, u), _on_nodes(lattice, v)
            forward, backward = _edge_bilinear(lattice, left, right)
            # d gamma = -gamma^2 Re(u^H dM v), dM = dL (gains) or j w e_i e_i^T (damping).
            forward = [-gamma ** 2 * np.real(f) for f in forward]
            backward = [-gamma ** 2 * np.real(g) for g in backward]
            damping = None
            if with_damping:
                damping = -gamma ** 2 * np.real(1j * w * np.conj(left) * right)
            result.append(Piece(float(gamma), Gradient(forward, backward, damping),
                                 frequency=float(w), peak=is_peak))
        return result


# -- solver choice ---------------------------------------------------------------------------
def margin_solver(formation, solver, with_damping, profile):
    structured = (profile and formation.is_separable and not with_damping
                  and formation.uniform_damping is not None)
    if solver == 'auto':
        if structured:
            return 'structured'
        return 'dense' if formation.N <= _limits.SENSITIVITY_AUTO_DENSE_VEHICLES else 'sparse'
    if solver == 'structured' and not structured:
        raise ValueError(
            "solver='structured' needs parametrization='profile', reference faces and fixed "
            "uniform damping (a separable formation); use solver='dense' or 'sparse'")
    if solver == 'dense' and formation.N > _limits.SENSITIVITY_DENSE_MAX_VEHICLES:
        raise ValueError(f"solver='dense' is limited to N <= "
                         f"{_limits.SENSITIVITY_DENSE_MAX_VEHICLES} vehicles, "
                         f"got N={formation.N}; use solver='sparse'")
    return solver
