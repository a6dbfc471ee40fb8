"""Sensitivities of the stability margin and of the H-infinity norm to every gain.

The private core of :mod:`lattice_control.sensitivity` (the public gradient) and of
:mod:`lattice_control.design` (the optimizers): each returns *pieces*, a value with its
gradient with respect to every gain and damping coefficient, for the ``k`` rightmost modes
or for the H-infinity peak (and the gains at a few other frequencies).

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
theorem).  With the top singular pair ``G v = gamma u``, ``u^H G = gamma v^H`` and
``G v = gamma u`` give ``d gamma = -gamma^2 Re(v^H dM u)``.

The peak ``(gamma, w*)`` comes from :func:`lattice_control.hinfnorm` (structured where it
applies, sparse otherwise; its callers pass it in), the pair from one factorization at ``w*``: a sparse LU of
``M(w*)`` and Lanczos on ``G^H G`` through it (dense up to ``DENSE_TRIPLE_STATES``).  For a
separable formation with uniform damping and at most one non-symmetric axis ``a`` (the
structured case (b) of :mod:`lattice_control.sysnorm`), the unit Perron vectors ``q_e`` of
the symmetric axes split ``M`` into 1-D blocks along ``a``; the block of the least
eigenvalue of the others carries the peak, so ``v = v_a (x) q`` and ``u = u_a (x) q`` with
the top singular pair of one ``n_a x n_a`` block, and the derivative with respect to a
profile value (shared by every node with that ``i_d``) is the 1-D edge term times the sums
``sum_i conj(v_e) u_e`` of the other axes: no N-sized array.

During an optimization the peak of each design after the first is found from the latest
one (:func:`warm_peak`): the gain there and at ``w = 0``, raised to the global peak by the
same Hamiltonian level-set certificate as ``hinfnorm``'s; the full scan runs where the level
set does not apply or cannot certify.

The follow-up models (relative velocity feedback, actuator lags; :mod:`lattice_control._dynamics`)
take their margin sensitivities from the eigen-triples of the state matrix ``A``
(``ds = y^H dA x / y^H x``) and their H-infinity sensitivities from the singular vectors of
``G(j w) = M(j w)^{-1} n(j w)`` (``d gamma = -gamma^2 Re(v^H N^{-1} dM u)``, ``N = diag(n)``).

Solvers for the margin
----------------------
``"structured"``
    Profile gains, uniform damping and reference faces: ``L`` is a Kronecker sum of 1-D
    tridiagonal operators with real spectra, ``Re s+`` decreases with ``lambda`` (the proof
    of Theorem 1) and the least stable mode is the Perron mode, ``lambda_min = sum_d
    mu_min(L_d)``, simple, so the margin is a smooth function of the profiles.  Each
    ``mu_min`` and its eigenvector come from the symmetrized operator
    (:mod:`lattice_control._spectral`); no N-sized array is built.
``"dense"``
    ``scipy.linalg.eig`` of ``L`` (uniform damping) or of ``A`` (non-uniform damping) with
    left and right eigenvectors, all eigenvalues.
``"sparse"``
    Shift-invert ARPACK at 0 on ``L`` (or ``A``) for the eigenvalues nearest the origin, left
    vectors by inverse iteration.  Exact when the least stable modes are the slow ones
    nearest the origin (overdamped slow modes, the paper's regime); the final margin is
    always recomputed with :func:`lattice_control.stability_margin`, which certifies it,
    and a disagreement is reported as a warning.
"""

import contextlib
import dataclasses
import math

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import _dynamics, _limits, _peaksearch, _separable, _spectral
from ._threads import single_threaded_blas

__all__ = []

# AUTO_DENSE_VEHICLES ("auto" takes the dense solver up to this many vehicles) and
# DENSE_MAX_VEHICLES (the dense solver's limit) are read from _limits (the one place of every
# size limit).
__getattr__ = _limits.forward(__name__, {
    'AUTO_DENSE_VEHICLES': 'SENSITIVITY_AUTO_DENSE_VEHICLES',
    'DENSE_MAX_VEHICLES': 'SENSITIVITY_DENSE_MAX_VEHICLES',
    'DESIGN_SCAN_VEHICLES': 'DESIGN_SCAN_VEHICLES',
    'DENSE_TRIPLE_STATES': 'SENSITIVITY_DENSE_TRIPLE_STATES'})
#: Frequencies of the design's H-infinity scans (``hinfnorm``'s `scan_points`, on top of
#: ``w = 0`` and the modes) for formations of up to ``DESIGN_SCAN_VEHICLES`` vehicles (read
#: from _limits), where ``hinfnorm`` would scan 400; larger ones keep ``hinfnorm``'s
#: default (fewer points).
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


def _edge_bilinear(shape, left, right):
    """``conj(left_i) (right_i - right_j)`` for every directed edge ``i -> j = i^{d+-}``.

    `left` and `right` are node arrays of the lattice `shape` (zero at references).
    """
    D = len(shape)
    forward, backward = [], []
    for d in range(D):
        f = np.zeros(shape, dtype=complex)
        b = np.zeros(shape, dtype=complex)
        if shape[d] > 1:
            low = tuple(slice(None, -1) if e == d else slice(None) for e in range(D))
            high = tuple(slice(1, None) if e == d else slice(None) for e in range(D))
            f[low] = np.conj(left[low]) * (right[low] - right[high])
            b[high] = np.conj(left[high]) * (right[high] - right[low])
        forward.append(f)
        backward.append(b)
    return forward, backward


def _outer(arrays):
    """The outer product of 1-D arrays, one axis each (a Kronecker vector as an array)."""
    result = np.ones(())
    for array in arrays:
        result = np.multiply.outer(result, array)
    return result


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
    method: str = None    # the H-infinity method of hinfnorm that found the peak


def _eigen_piece(lattice, s, x, w, damping, with_damping):
    """The margin ``-Re s`` and its gradient from the quadratic eigen-triple ``(s, x, w)``."""
    denominator = np.vdot(w, (2 * s + damping) * x)
    left, right = _on_nodes(lattice, w), _on_nodes(lattice, x)
    forward, backward = _edge_bilinear(lattice.shape, left, right)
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


def _state_piece(formation, s, right, left, denominator, with_damping):
    """The margin ``-Re s`` and its gradient from an eigen-triple of the state matrix ``A``.

    For the follow-up models (:mod:`lattice_control._dynamics`): the control row block of
    ``A`` (``v'``, or ``a'`` with a lag) holds ``-T (L_p p + (L_v + diag(b)) v)`` with
    ``T = diag(1 / tau)`` (the identity without lag), so a position gain ``k_(i,j)`` moves
    it by ``dA = -T e_i (e_i - e_j)^T`` in the position columns and ``b_i`` by ``-T e_i
    e_i^T`` in the velocity columns; ``ds = y^H dA x / y^H x`` (`left` ``y``, `right`
    ``x``, `denominator` ``y^H x``).
    """
    lattice, N = formation.lattice, formation.N
    row = 2 if formation.lag is not None else 1
    control = left[row * N:(row + 1) * N]
    if formation.lag is not None:
        control = control / formation.lag_times
    left_nodes = _on_nodes(lattice, control)
    forward, backward = _edge_bilinear(lattice.shape, left_nodes, _on_nodes(lattice, right[:N]))
    # d margin = -Re ds = Re(y_c^H T dL x_p / den).
    forward = [np.real(f / denominator) for f in forward]
    backward = [np.real(b / denominator) for b in backward]
    damping_gradient = None
    if with_damping:
        damping_gradient = np.real(np.conj(left_nodes) * _on_nodes(lattice, right[N:2 * N])
                                   / denominator)
    return Piece(float(-s.real), Gradient(forward, backward, damping_gradient), complex(s))


def dense_margin_pieces(formation, count, with_damping):
    lattice = formation.lattice
    if not formation.is_classic:
        A = formation.state_matrix().toarray()
        values, left, right = la.eig(A, left=True, right=True)
        return [_state_piece(formation, values[k], right[:, k], left[:, k],
                             np.vdot(left[:, k], right[:, k]), with_damping)
                for k in _rightmost(values, count)]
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
    uniform = b is not None and not with_damping and formation.is_classic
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
        if formation.is_classic:
            pieces.append(_eigen_piece(lattice, values[j], vectors[:N, j], left[N:],
                                       formation.damping, with_damping))
        else:
            pieces.append(_state_piece(formation, values[j], vectors[:, j], left,
                                       np.vdot(left, vectors[:, j]), with_damping))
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

    full_forward = [_outer([weights[e] if e != d else forward[d] for e in range(D)])
                    for d in range(D)]
    full_backward = [_outer([weights[e] if e != d else backward[d] for e in range(D)])
                     for d in range(D)]
    # ds/db_i = -s y_i x_i / ((2 s + b) y^T x): d margin / d b_i = Re(s / (2 s + b)) y_i x_i.
    damping = (s / (2 * s + b)).real * _outer(weights)
    return Piece(float(-s.real), Gradient(full_forward, full_backward, damping), s)


# -- H-infinity --------------------------------------------------------------------------------
# Up to DENSE_TRIPLE_STATES (read from _limits) the singular triple of G(j w) comes from a
# dense SVD of M(w) (cheaper than ARPACK's setup); above, from one sparse LU and Lanczos.
#: Relative distance below which two frequencies are the same padding candidate.
_SAME_FREQUENCY = 1e-8


def resolvent(L, damping, w):
    """``M(w) = L - w^2 I + j w diag(b)`` (sparse CSC; real at ``w = 0``)."""
    n = L.shape[0]
    shift = sp.diags_array(1j * w * np.broadcast_to(damping, (n,)) - w * w) if w else None
    M = sp.csc_array(L, dtype=complex if w else float)
    return M + shift if w else M


def top_singular_triple(M, tol=1e-12):
    """``(gamma, v, u)``: the largest singular value of ``G = M^{-1}``, ``G v = gamma u``.

    The dense SVD of `M` up to :data:`DENSE_TRIPLE_STATES`; above, one sparse LU of `M`
    and Lanczos on ``G^H G`` applied through the factors, no dense N x N array
    (:func:`lattice_control._peaksearch.top_singular_triple`, the routine of the
    H-infinity search).
    Both are backward stable: the pair is accurate to about ``eps gamma ||M||`` relative
    to the gap below ``gamma`` (the value itself comes from ``hinfnorm`` at the peak).
    """
    n = M.shape[0]
    if n <= _limits.SENSITIVITY_DENSE_TRIPLE_STATES:
        # The least singular triple of M, M v_M = s u_M, is G u_M = v_M / s: no inverse
        # (whose LAPACK condition warning would fire on exponentially non-normal blocks).
        U, S, Vh = la.svd(M.toarray())
        return 1.0 / float(S[-1]), U[:, -1], np.conj(Vh[-1])
    # Complex factors (also at w = 0) for the complex Lanczos vectors of the shared routine.
    lu = spla.splu(sp.csc_array(M, dtype=complex))
    # A positive start overlaps the Perron-like top singular vector of the low modes.
    start = np.ones(n, dtype=complex) / math.sqrt(n)
    gamma, u, v, _ = _peaksearch.top_singular_triple(
        lu.solve, lambda x: lu.solve(x, trans='H'), n, n, tol, explicit_max=0, start=start)
    return gamma, v, u


def _hinf_gradient(gamma, w, terms, weights, damping_weights, profile, with_damping):
    """``d gamma = -gamma^2 Re(v^H dM u)`` assembled from per-axis factors.

    ``terms[d]`` are the (forward, backward) edge terms along axis ``d`` and ``weights[e]``
    the node weights ``conj(v_e) u_e`` of the other axes, for Kronecker vectors
    ``v = v_1 (x) .. (x) v_D``; a profile value is shared by every node with that ``i_d``,
    so its derivative sums the weights of the other axes.
    """
    D = len(terms)
    scale = -gamma * gamma
    forward, backward = [], []
    for d in range(D):
        others = [weights[e] if e != d else None for e in range(D)]
        for target, term in ((forward, terms[d][0]), (backward, terms[d][1])):
            if profile:
                factor = np.prod([o.sum() for o in others if o is not None])
                target.append(scale * np.real(factor * term))
            else:
                target.append(scale * np.real(_outer([term if o is None else o
                                                      for o in others])))
    damping = None
    if with_damping:
        # dM = j w e_i e_i^T db_i: the node weight times j w.
        damping = scale * np.real(1j * w * _outer(damping_weights))
    return Gradient(forward, backward, damping, profile=profile)


def _separable_triple(formation, w, axis):
    """The Kronecker singular triple of ``G(j w)`` of a separable, uniformly damped formation.

    The eigenvectors of the symmetric axes split ``M(w)`` into 1-D blocks along `axis`
    (``sysnorm``'s structured case (b)); the block of the least eigenvalue of the others
    carries the peak, so ``v = v_axis (x) q`` and ``u = u_axis (x) q`` with the unit Perron
    vectors ``q`` of the symmetric axes, and only the 1-D block is factored.
    """
    lattice = formation.lattice
    operators = formation.axis_operators()
    b = formation.uniform_damping
    mu, vectors = 0.0, []
    for d, op in enumerate(operators):
        if d != axis:
            value, q, _ = _separable.axis_perron(op)
            mu += value
            vectors.append(q)
        else:
            vectors.append(None)
    block = op_block = operators[axis].to_sparse()
    block = op_block + mu * sp.identity(op_block.shape[0], format='csr')
    gamma, v_axis, u_axis = top_singular_triple(resolvent(block, b, w))
    left, right = [], []
    for d, vector in enumerate(vectors):
        first, stop = lattice.vehicle_box[d]
        lv = np.zeros(lattice.shape[d], dtype=complex)
        rv = np.zeros(lattice.shape[d], dtype=complex)
        lv[first:stop] = v_axis if vector is None else vector
        rv[first:stop] = u_axis if vector is None else vector
        left.append(lv)
        right.append(rv)
    return gamma, left, right


def _single_axis(formation):
    """The axis of a separable formation whose blocks carry ``M(w)``: the non-symmetric one
    (there is at most one where ``hinfnorm`` is structured), else the longest."""
    operators = formation.axis_operators()
    flags = [_separable.is_symmetric_axis(op) for op in operators]
    if flags.count(False) > 1:
        return None
    if False in flags:
        return flags.index(False)
    return int(np.argmax([op.size for op in operators]))


def hinf_piece(formation, w, with_damping, profile=False, gamma=None):
    """The largest singular value of ``G(j w)`` and its gradient, at a fixed frequency `w`.

    At the H-infinity peak ``w*`` (from :func:`lattice_control.hinfnorm`, whose value
    `gamma` then replaces the triple's) this is the norm's gradient (the envelope theorem:
    ``d sigma / d w = 0`` there); elsewhere it is the gradient of ``sigma_max(G(j w))``,
    a lower bound of the norm.  Separable formations with uniform damping and at most one
    non-symmetric axis use Kronecker vectors of 1-D triples (no N-sized factorization);
    `profile` then gives per-profile-value derivatives with no N-sized array.
    """
    lattice = formation.lattice
    if not formation.is_classic:
        return _model_hinf_piece(formation, w, with_damping, gamma)
    axis = None
    if formation.is_separable and formation.uniform_damping is not None:
        axis = _single_axis(formation)
    if axis is not None:
        sigma, left, right = _separable_triple(formation, w, axis)
        terms = []
        for l, r in zip(left, right):
            (forward,), (backward,) = _edge_bilinear(l.shape, l, r)   # 1-D: one axis each
            terms.append((forward, backward))
        weights = [np.conj(l) * r for l, r in zip(left, right)]
        gradient = _hinf_gradient(gamma or sigma, w, terms, weights, weights, profile,
                                  with_damping)
        return Piece(float(gamma or sigma), gradient, frequency=float(w))
    sigma, v, u = top_singular_triple(resolvent(formation.laplacian, formation.damping, w))
    return _edge_piece(lattice, gamma or sigma, w, _on_nodes(lattice, v), _on_nodes(lattice, u),
                       with_damping)


def _edge_piece(lattice, gamma, w, left, right, with_damping):
    """The piece ``sigma = gamma`` at `w` with ``d sigma = -gamma^2 Re(left^H dM right)``:
    an edge gain enters ``M`` as ``e_i (e_i - e_j)^T``, a damping ``b_i`` as ``j w e_i e_i^T``."""
    forward, backward = _edge_bilinear(lattice.shape, left, right)
    scale = -gamma * gamma
    forward = [scale * np.real(f) for f in forward]
    backward = [scale * np.real(g) for g in backward]
    damping = None
    if with_damping:
        damping = scale * np.real(1j * w * np.conj(left) * right)
    return Piece(float(gamma), Gradient(forward, backward, damping), frequency=float(w))


def _model_hinf_piece(formation, w, with_damping, gamma=None):
    """:func:`hinf_piece` for the follow-up models: ``G(j w) = M(j w)^{-1} n(j w)``.

    With ``N = diag(n)`` the triple of ``G`` is that of ``(N^{-1} M)^{-1}``, and ``dG = -G
    N^{-1} dM G`` gives ``d sigma = -sigma^2 Re(v^H N^{-1} dM u)``; a position gain
    ``k_(i,j)`` enters ``M`` as ``e_i (e_i - e_j)^T`` (no delay) and ``b_i`` as ``s e_i
    e_i^T``.
    """
    lattice = formation.lattice
    s = 1j * w
    n = _dynamics.numerator(formation, s)
    scaled = sp.csc_array(sp.diags_array(1.0 / n) @ _dynamics.stiffness(formation, s))
    sigma, v, u = top_singular_triple(scaled)
    return _edge_piece(lattice, gamma or sigma, w, _on_nodes(lattice, v / np.conj(n)),
                       _on_nodes(lattice, u), with_damping)


def hinf_pieces(formation, norm, count, with_damping, profile=False, previous=(), tol=1e-12):
    """The H-infinity norm's piece and `count` - 1 padding pieces at other frequencies.

    The first piece is the norm of `formation` with its gradient at the peak frequency.
    `norm` is the :func:`lattice_control.hinfnorm` result, or a function of no arguments that
    computes it (the caller supplies it: this core sits below the analyses); with a function,
    :func:`warm_peak` first tries to certify the peak from `previous`, and the function runs
    only where it cannot.  The others are
    ``sigma_max(G(j w))`` at the frequencies `previous` (earlier peaks, most recent first),
    then at ``w = 0`` and at octaves around the peak: each is a lower bound of the norm, so
    an epigraph constraint ``sigma(w) <= t`` on it is implied by the norm's and informs the
    linearization where the peak jumps between resonances.
    """
    # The structured norm and pairs are loops of small dense problems (1-D blocks, the
    # certificate's Hamiltonian of order 2 n_a), as is everything up to DENSE_TRIPLE_STATES:
    # one BLAS thread.  Large sparse factorizations keep every thread.
    small = formation.N <= _limits.SENSITIVITY_DENSE_TRIPLE_STATES or (
        formation.is_classic and formation.is_separable
        and formation.uniform_damping is not None)
    with single_threaded_blas() if small else contextlib.nullcontext():
        return _hinf_pieces(formation, norm, count, with_damping, profile, previous, tol)


def _hinf_pieces(formation, norm, count, with_damping, profile, previous, tol):
    found = warm_peak(formation, previous, tol) if callable(norm) else None
    if found is None:
        norm = norm() if callable(norm) else norm
        found = (float(norm.gain), float(norm.frequency), norm.method)
    gain, peak, method = found
    pieces = [hinf_piece(formation, peak, with_damping, profile, gamma=gain)]
    pieces[0].method = method
    if count > 1:
        reference = peak if peak > 0 else max(
            [w for w in previous if w > 0],
            default=math.sqrt(formation.laplacian.diagonal().min()) / 4)
        octaves = [reference * 2.0 ** k for j in range(1, count + 1) for k in (-j, j)]
        chosen = [peak]
        for w in list(previous) + [0.0] + octaves:
            if len(chosen) >= count:
                break
            if all(abs(w - c) > _SAME_FREQUENCY * max(w, c, 1e-300) for c in chosen):
                chosen.append(float(w))
        for w in chosen[1:]:
            piece = hinf_piece(formation, w, with_damping, profile)
            piece.peak = False
            pieces.append(piece)
    return pieces


#: The level-set test's eigenvalues are relatively accurate for gains in this range (no
#: rescaling, unlike ``hinfnorm``'s).
_WARM_GAIN_RANGE = (1e-100, 1e100)


def warm_peak(formation, previous, tol):
    """``(gain, frequency, method)``: ``hinfnorm``'s certified peak, found from earlier peaks.

    An optimizer evaluates the norm at a sequence of nearby designs, so the peak frequency
    of the previous one (``previous[0]``, the latest peak) is a good starting point: the
    gain at ``w = 0`` and there, refined on the analytic derivative, is a lower bound that the Hamiltonian
    level-set test of :func:`lattice_control._peaksearch.certify` then raises to the global
    peak, on the same response and level set as :func:`lattice_control.hinfnorm` ('sparse'
    for a dense system, 'structured' case (b) for a separable one) and to the same
    tolerance (``10 tol``); only ``hinfnorm``'s scan of every mode and of log-spaced
    frequencies is skipped, which costs more than the certificate for small systems.
    None where this does not apply (no earlier peak, not the paper's model, too many
    states for the level set, a formation whose stability is not evident from its dense
    eigenvalues) or when the test cannot certify the result: then ``hinfnorm`` decides.
    """
    if not previous or not formation.is_classic or not formation.is_grounded:
        return None
    L = formation.laplacian
    damping = np.asarray(formation.damping, dtype=float)
    size = np.abs(L.data).max() if L.nnz else 0.0
    low, high = _WARM_GAIN_RANGE
    if not (low < size < high and low < damping.min() and damping.max() < high):
        return None
    axis = None
    if formation.is_separable and formation.uniform_damping is not None:
        operators = formation.axis_operators()
        flags = [_separable.is_symmetric_axis(op) for op in operators]
        if all(flags):
            return None         # hinfnorm's closed form (structured case (a)) is cheaper
        if flags.count(False) == 1:
            axis = flags.index(False)
    if axis is not None:
        # Structured case (b): every gain in the box is positive, so the 1-D block is
        # similar to a symmetric positive definite matrix and the formation is stable.
        op = operators[axis]
        n = op.size
        if 2 * n > _limits.NORM_CERTIFY_MAX_STATES or _separable.is_directed_axis(op):
            return None
        b = float(formation.uniform_damping)
        mu = _separable.least_eigenvalue(o for d, o in enumerate(operators) if d != axis)
        response = _peaksearch.TridiagonalResponse(op, mu, b,
                                                   _limits.NORM_TRIDIAGONAL_LAPACK_NODES)
        level_set = _peaksearch.LevelSet(op.toarray() + mu * np.eye(n), np.full(n, b), None,
                                         None, False, _peaksearch.CERTIFY_ITERATIONS)
        method = 'structured'
    else:
        N = formation.N
        if 2 * N > _limits.NORM_CERTIFY_MAX_STATES or (L != L.T).nnz == 0:
            return None         # too large, or hinfnorm's closed form for a symmetric L
        dense = L.toarray()
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-dense, -np.diag(damping)]])
        scale = float(np.abs(dense).sum(axis=1).max()) + float(damping.max())
        if np.linalg.eigvals(A).real.max() >= -1e-8 * scale:
            return None         # (nearly) unstable: hinfnorm's verdict and warning
        response = _peaksearch.DenseResponse(dense, damping, None, None, False,
                                             ground=formation.ground_weights)
        level_set = _peaksearch.LevelSet(dense, damping, None, None, False,
                                         _peaksearch.CERTIFY_ITERATIONS)
        method = 'sparse'
    evaluate, _ = _peaksearch.accurate_evaluations(response, tol)

    # The latest peak alone: the level set finds any other resonance that rose above it.
    found = [0.0]
    if previous[0] > 0:
        w = float(previous[0])
        found.append(_peaksearch.refine(evaluate, [0.0, w / 1.1, w, w * 1.1], 2, tol))
    best = max(evaluate(w)[0] for w in found)
    best_w = min(w for w in found if evaluate(w)[0] >= best * (1 - 1e-13))
    gain, frequency, certified = _peaksearch.certify(level_set, evaluate,
                                                      float(evaluate(best_w)[0]), best_w, tol)
    if not certified:
        return None
    return float(gain), float(frequency), method


# -- solver choice ---------------------------------------------------------------------------
def margin_solver(formation, solver, with_damping, profile):
    structured = (profile and formation.is_classic and formation.is_separable
                  and not with_damping and formation.uniform_damping is not None)
    if solver == 'auto':
        if structured:
            return 'structured'
        return 'dense' if formation.N <= _limits.SENSITIVITY_AUTO_DENSE_VEHICLES else 'sparse'
    if solver == 'structured' and not formation.is_classic:
        raise ValueError(
            "solver='structured' applies to the paper's model (absolute damping, no lag); "
            f"this formation has{_dynamics.model_text(formation)}: use solver='dense' or "
            "'sparse'")
    if solver == 'structured' and not structured:
        raise ValueError(
            "solver='structured' needs parametrization='profile', reference faces and fixed "
            "uniform damping (a separable formation); use solver='dense' or 'sparse'")
    if solver == 'dense' and formation.N > _limits.SENSITIVITY_DENSE_MAX_VEHICLES:
        raise ValueError(f"solver='dense' is limited to N <= "
                         f"{_limits.SENSITIVITY_DENSE_MAX_VEHICLES} vehicles, "
                         f"got N={formation.N}; use solver='sparse'")
    return solver
