"""Extended-precision references for the analyses of small lattice formations (mpmath).

Nothing here calls lattice_control's numerics.  A :class:`Case` is the plain description of
a formation (lattice shape, reference faces or nodes, full gain and damping arrays); the
closed-loop model is assembled from the definitions of :mod:`lattice_control.lattice` and
:mod:`lattice_control.gains` (C-order node numbering, neighbours at distance 1, vehicle ``i``
applies ``forward[d][i]`` toward ``i^{d+}`` and ``backward[d][i]`` toward ``i^{d-}``) with
the gains summed exactly in mpmath, so the reference is the model the gains define, free of
the rounding of an assembled double-precision Laplacian.  Then:

* eigenvalues: ``mpmath.eig`` of ``A = [[0, I], [-L, -diag(b)]]`` (of ``L`` and the roots of
  ``s^2 + b s + lambda`` when the damping is uniform);
* H-infinity: ``max_w ||M(w)^{-1}||_2`` with ``M(w) = L - w^2 I + j w diag(b)`` (the transfer
  from accelerations to positions on the imaginary axis), from a double-precision scan that
  locates the peaks and inverses of ``M`` in mpmath at the candidates;
* H2: ``trace(C P C^T)`` with ``A P + P A^T + B B^T = 0`` solved by complex Schur
  (Bartels-Stewart) in mpmath;
* responses: ``mpmath.expm(A h)`` (and the input-augmented exponential for steps) applied
  step by step on the equally spaced grid.

The working precision is raised with the conditioning that the diagonal similarity of the
gain ratios can cause (``10^(max phi - min phi)``; see :func:`similarity_digits`).
"""

import itertools
import math
from collections import deque

import mpmath as mp
import numpy as np

__all__ = ['Case', 'BASE_DPS', 'reference_mask', 'sort_rightmost', 'solve_triangular_lyapunov',
           'similarity_digits']

#: Digits carried beyond what the gain ratios can cost (see :func:`similarity_digits`).
BASE_DPS = 40

_FACE_NAMES = ('-', '+')


def reference_mask(shape, references):
    """Boolean lattice-shaped mask of the reference nodes, from the Lattice definitions.

    `references` is None (none), a face name ``'x<d><+|->'``, ``'all'``, a list of face
    names, or an integer array of node numbers (C order).
    """
    mask = np.zeros(shape, dtype=bool)
    if references is None:
        return mask
    if isinstance(references, str):
        references = [references]
    if isinstance(references, np.ndarray):
        mask.reshape(-1)[references] = True
        return mask
    for face in references:
        if face == 'all':
            sides = [(d, s) for d in range(len(shape)) for s in (0, 1)]
        else:
            sides = [(int(face[1:-1]) - 1, _FACE_NAMES.index(face[-1]))]
        for axis, side in sides:
            index = [slice(None)] * len(shape)
            index[axis] = 0 if side == 0 else shape[axis] - 1
            mask[tuple(index)] = True
    return mask


def _mpc_matrix(array):
    array = np.asarray(array)
    out = mp.matrix(array.shape[0], array.shape[1])
    for (i, j), value in np.ndenumerate(array):
        if value != 0:
            out[i, j] = mp.mpc(complex(value)) if np.iscomplexobj(array) else mp.mpf(
                float(value))
    return out


def _to_numpy(matrix, dtype=complex):
    return np.array([[dtype(matrix[i, j]) for j in range(matrix.cols)]
                     for i in range(matrix.rows)])


class Case:
    """A formation described by plain arrays, with its mpmath model and references.

    Parameters
    ----------
    shape : tuple of int
    references : None, str, list of str, or ndarray of int
        As for ``lattice_control.Lattice``.
    forward, backward : list of ndarray
        Per axis, full lattice-shaped gain arrays (the package's convention).
    damping : ndarray
        Lattice-shaped ``b_i``.
    label : str
        Description for failure messages.
    """

    def __init__(self, shape, references, forward, backward, damping, label=''):
        self.shape = tuple(int(n) for n in shape)
        self.references = references
        self.forward = [np.broadcast_to(np.asarray(a, dtype=float), self.shape).copy()
                        for a in forward]
        self.backward = [np.broadcast_to(np.asarray(a, dtype=float), self.shape).copy()
                         for a in backward]
        self.damping_full = np.broadcast_to(np.asarray(damping, dtype=float),
                                            self.shape).copy()
        self.label = label
        self.mask = reference_mask(self.shape, references)
        self.vehicle_nodes = np.flatnonzero(~self.mask.ravel())
        self.N = self.vehicle_nodes.size
        self._assemble()
        self.dps = BASE_DPS + similarity_digits(self)
        self._cache = {}

    def __repr__(self):
        return f"<Case {self.label} shape={self.shape} N={self.N} dps={self.dps}>"

    # -- the model -----------------------------------------------------------------------
    def _assemble(self):
        """Edges ``(row, col or -1, gain)`` and the double-precision A (exactly rounded sums)."""
        coords = list(itertools.product(*[range(n) for n in self.shape]))
        vehicle = {int(node): row for row, node in enumerate(self.vehicle_nodes)}
        self.edges = []
        for node in self.vehicle_nodes:
            c = coords[node]
            for axis in range(len(self.shape)):
                for direction, table in ((+1, self.forward), (-1, self.backward)):
                    target = list(c)
                    target[axis] += direction
                    if not 0 <= target[axis] < self.shape[axis]:
                        continue
                    j = int(np.ravel_multi_index(target, self.shape))
                    self.edges.append((vehicle[int(node)], vehicle.get(j, -1),
                                       float(table[axis][c])))
        N = self.N
        L = np.zeros((N, N))
        terms = [[] for _ in range(N)]
        for row, col, k in self.edges:
            terms[row].append(k)
            if col >= 0:
                L[row, col] -= k
        for row in range(N):
            L[row, row] = math.fsum(terms[row])
        self.L = L
        self.b = self.damping_full.reshape(-1)[self.vehicle_nodes].copy()
        self.A = np.block([[np.zeros((N, N)), np.eye(N)], [-L, -np.diag(self.b)]])
        self.grounded = self._grounded()
        self.uniform_damping = bool(np.all(self.b == self.b[0]))

    def _grounded(self):
        """Every connected group of vehicles has a reference neighbour."""
        adjacent = [set() for _ in range(self.N)]
        touched = np.zeros(self.N, dtype=bool)
        for row, col, _ in self.edges:
            if col < 0:
                touched[row] = True
            else:
                adjacent[row].add(col)
                adjacent[col].add(row)
        seen = np.zeros(self.N, dtype=bool)
        for start in range(self.N):
            if seen[start]:
                continue
            group, queue = [], deque([start])
            seen[start] = True
            while queue:
                i = queue.popleft()
                group.append(i)
                for j in adjacent[i]:
                    if not seen[j]:
                        seen[j] = True
                        queue.append(j)
            if not touched[group].any():
                return False
        return True

    def mp_L(self):
        """L in mpmath, each diagonal entry the exact sum of its gains."""
        L = mp.matrix(self.N, self.N)
        for row, col, k in self.edges:
            L[row, row] += mp.mpf(k)
            if col >= 0:
                L[row, col] -= mp.mpf(k)
        return L

    def mp_A(self):
        N = self.N
        L = self.mp_L()
        A = mp.matrix(2 * N, 2 * N)
        for i in range(N):
            A[i, N + i] = 1
            A[N + i, N + i] = -mp.mpf(float(self.b[i]))
            for j in range(N):
                A[N + i, j] = -L[i, j]
        return A

    def _cached(self, key, compute):
        if key not in self._cache:
            with mp.workdps(self.dps):
                self._cache[key] = compute()
        return self._cache[key]

    # -- eigenvalues ---------------------------------------------------------------------
    def eigenvalues(self):
        """All 2N eigenvalues of A (mpc), in the package's documented order."""
        return self._cached('eig', self._eigenvalues)

    def _eigenvalues(self):
        if self.uniform_damping:
            b = mp.mpf(float(self.b[0]))
            values = []
            for lam in mp.eig(self.mp_L(), left=False, right=False):
                root = mp.sqrt(b * b - 4 * lam)
                if mp.re(root) < 0:
                    root = -root
                far = -(b + root) / 2           # no cancellation: Re(b + root) >= b
                near = lam / far if far != 0 else mp.mpc(0)
                values += [mp.mpc(far), mp.mpc(near)]
        else:
            values = [mp.mpc(v) for v in mp.eig(self.mp_A(), left=False, right=False)]
        return sort_rightmost(values)

    def margin(self):
        """``-max Re s`` (mpf); 0 for an ungrounded formation."""
        return -max(mp.re(s) for s in self.eigenvalues())

    @property
    def stable(self):
        return self.grounded and self.margin() > 0

    def condition_number(self, s):
        """Eigenvalue condition number ``||x|| ||y|| / |y^H x|`` of a simple eigenvalue `s`."""
        def compute():
            A = self.mp_A()
            n = A.rows
            shift = s + mp.mpf(10) ** (-self.dps // 2) * (1 + abs(s))
            M = A - shift * mp.eye(n)
            start = mp.matrix([mp.mpf(1) / (k + 2) for k in range(n)])
            x = mp.lu_solve(M, start)
            x = mp.lu_solve(M, x / mp.norm(x))
            y = mp.lu_solve(M.H, start)
            y = mp.lu_solve(M.H, y / mp.norm(y))
            return mp.norm(x) * mp.norm(y) / abs((y.H * x)[0])
        return self._cached(('kappa', complex(s)), compute)

    # -- H-infinity ----------------------------------------------------------------------
    def mp_gain(self, w):
        """``||M(w)^{-1}||_2`` for frequency `w` (float), M inverted in mpmath."""
        def compute():
            M = self.mp_L()
            w_mp = mp.mpf(float(w))
            for i in range(self.N):
                M[i, i] += -w_mp * w_mp + mp.mpc(0, 1) * w_mp * mp.mpf(float(self.b[i]))
            inverse = mp.inverse(M)
            # Rounding the accurate inverse to double costs u sqrt(N) relative in its norm.
            return float(np.linalg.norm(_to_numpy(inverse), 2))
        return self._cached(('gain', float(w)), compute)

    def _double_gains(self, w):
        w = np.asarray(w, dtype=float)
        M = self.L[None] + (-w ** 2)[:, None, None] * np.eye(self.N) \
            + 1j * w[:, None, None] * np.diag(self.b)
        return 1.0 / np.linalg.svd(M, compute_uv=False)[:, -1]

    def hinf(self):
        """``(gain, frequency)`` of the H-infinity norm; ``(inf, None)`` if not stable."""
        if not self.stable:
            return math.inf, None
        if 'hinf' not in self._cache:
            self._cache['hinf'] = self._hinf()
        return self._cache['hinf']

    def _hinf(self):
        poles = np.array([complex(s) for s in self.eigenvalues()])
        size = np.abs(poles)
        low, high = size[size > 0].min() * 1e-3, 10.0 * (np.abs(self.A).sum(axis=1).max() + 1)
        grid = [np.zeros(1), np.geomspace(low, high, 3000)]
        for s in poles[poles.imag > 0]:
            # Lightly damped poles: the resonance is |Re s| wide, finer than the log scan.
            grid.append(s.imag + abs(s.real) * np.linspace(-8, 8, 81))
        grid = np.unique(np.concatenate(grid))
        grid = grid[grid >= 0]
        values = self._double_gains(grid)
        inner = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1
        peaks = ([0] if values[0] >= values[1] else []) + inner.tolist()
        peaks = sorted(peaks, key=lambda k: -values[k])[:4]
        best = (-math.inf, 0.0)
        for k in peaks:
            if values[k] < 0.5 * values[peaks[0]]:
                continue
            a, c = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
            w = self._golden(self._double_gains_scalar, a, c, 80)
            # Double evaluation error u ||M|| / sigma_min: refine in mpmath where it is large.
            error = 1e-16 * (np.abs(self.L).sum(axis=1).max() + w * w
                             + w * self.b.max()) * values[k]
            if error > 1e-13:
                w = self._golden(self.mp_gain, a, c, 40)
            for candidate in (w, grid[k]):
                gain = self.mp_gain(candidate)
                if gain > best[0]:
                    best = (gain, float(candidate))
        return best

    def _double_gains_scalar(self, w):
        return float(self._double_gains([w])[0])

    @staticmethod
    def _golden(function, a, c, iterations):
        """Maximiser of `function` on [a, c] by golden-section search."""
        ratio = (math.sqrt(5) - 1) / 2
        x1, x2 = c - ratio * (c - a), a + ratio * (c - a)
        f1, f2 = function(x1), function(x2)
        for _ in range(iterations):
            if f1 >= f2:
                c, x2, f2 = x2, x1, f1
                x1 = c - ratio * (c - a)
                f1 = function(x1)
            else:
                a, x1, f1 = x1, x2, f2
                x2 = a + ratio * (c - a)
                f2 = function(x2)
        ends = [(function(a), a), (f1, x1), (f2, x2), (function(c), c)]
        return max(ends)[1]

    # -- H2 ------------------------------------------------------------------------------
    def h2(self):
        """``||G_we||_2`` (position outputs, every vehicle disturbed); inf if not stable."""
        if not self.stable:
            return math.inf
        return float(mp.sqrt(self._cached('h2', self._h2_squared)))

    def _h2_squared(self):
        N = self.N
        A = self.mp_A()
        Q, T = mp.schur(A)
        n = 2 * N
        # F = Q^H B B^T Q with B B^T = diag(0, I): the lower half of Q's rows.
        F = mp.matrix(n, n)
        for i in range(n):
            for j in range(n):
                F[i, j] = mp.fsum(mp.conj(Q[r, i]) * Q[r, j] for r in range(N, n))
        Y = solve_triangular_lyapunov(T, F)
        P = Q * Y * Q.H
        self._cache['gramian trace'] = float(mp.re(mp.fsum(P[i, i] for i in range(n))))
        return mp.re(mp.fsum(P[i, i] for i in range(N)))

    def gramian_trace(self):
        """``trace P`` of the whole Gramian (positions and velocities), >= ``||P||_2``."""
        self.h2()
        return self._cache['gramian trace']

    def lyapunov(self):
        """The controllability Gramian P (mpmath, real part), for validation."""
        def compute():
            A = self.mp_A()
            Q, T = mp.schur(A)
            n = A.rows
            F = mp.matrix(n, n)
            for i in range(n):
                for j in range(n):
                    F[i, j] = mp.fsum(mp.conj(Q[r, i]) * Q[r, j] for r in range(self.N, n))
            return Q * solve_triangular_lyapunov(T, F) * Q.H
        return self._cached('gramian', compute)

    # -- responses -----------------------------------------------------------------------
    def initial_response(self, T, x0):
        """Positions ``p(t)`` (N x len(T)) from ``x(0) = x0`` on the equally spaced `T`."""
        def compute():
            h = mp.mpf(float(T[1] - T[0]))
            E = mp.expm(self.mp_A() * h)
            x = mp.matrix([mp.mpf(float(v)) for v in x0])
            out = [x]
            for _ in range(len(T) - 1):
                x = E * x
                out.append(x)
            return np.array([[float(col[i]) for col in out] for i in range(self.N)])
        return self._cached(('initial', tuple(T), tuple(x0)), compute)

    def modal_initial_response(self, T, x0):
        """As :meth:`initial_response`, by the eigenvectors of L (uniform damping only).

        ``L = V diag(lambda) V^{-1}``; each modal coordinate obeys ``z'' + b z' + lambda z = 0``
        with the closed form ``((s2 z0 - v0) e^{s1 t} - (s1 z0 - v0) e^{s2 t}) / (s2 - s1)``.
        Much cheaper than the exponential of A for longer formations; needs distinct roots.
        """
        if not self.uniform_damping:
            raise ValueError("modal_initial_response needs uniform damping")

        def compute():
            N = self.N
            b = mp.mpf(float(self.b[0]))
            lam, V = mp.eig(self.mp_L(), left=False, right=True)
            z0 = mp.lu_solve(V, mp.matrix([mp.mpf(float(v)) for v in x0[:N]]))
            v0 = mp.lu_solve(V, mp.matrix([mp.mpf(float(v)) for v in x0[N:]]))
            out = np.zeros((N, len(T)))
            for step, t in enumerate(T):
                t = mp.mpf(float(t))
                z = mp.matrix(N, 1)
                for i in range(N):
                    root = mp.sqrt(b * b - 4 * lam[i])
                    s1, s2 = (-b + root) / 2, (-b - root) / 2
                    z[i] = ((s2 * z0[i] - v0[i]) * mp.exp(s1 * t)
                            - (s1 * z0[i] - v0[i]) * mp.exp(s2 * t)) / (s2 - s1)
                p = V * z
                out[:, step] = [float(mp.re(p[i])) for i in range(N)]
            return out
        return self._cached(('modal', tuple(T), tuple(x0)), compute)

    def step_response(self, T, inputs):
        """Positions for a unit step on each input in `inputs`: (N, len(inputs), len(T)).

        The exact zero-order-hold update ``x+ = E x + F u`` with ``[[E, F], [0, I]] =
        expm([[A, B], [0, 0]] h)``.
        """
        def compute():
            N, n, m = self.N, 2 * self.N, len(inputs)
            h = mp.mpf(float(T[1] - T[0]))
            augmented = mp.matrix(n + m, n + m)
            A = self.mp_A()
            for i in range(n):
                for j in range(n):
                    augmented[i, j] = A[i, j]
            for col, vehicle in enumerate(inputs):
                augmented[N + vehicle, n + col] = 1
            expo = mp.expm(augmented * h)
            out = np.zeros((N, m, len(T)))
            for col in range(m):
                x = mp.matrix(n, 1)
                for step in range(1, len(T)):
                    x = mp.matrix([mp.fsum(expo[i, j] * x[j] for j in range(n)) + expo[i, n + col]
                                   for i in range(n)])
                    out[:, col, step] = [float(x[i]) for i in range(N)]
            return out
        return self._cached(('step', tuple(T), tuple(inputs)), compute)


def solve_triangular_lyapunov(T, F):
    """Y with ``T Y + Y T^H + F = 0`` for upper triangular T (back substitution)."""
    n = T.rows
    Y = mp.matrix(n, n)
    for i in range(n - 1, -1, -1):
        for j in range(n - 1, -1, -1):
            total = F[i, j]
            total += mp.fsum(T[i, k] * Y[k, j] for k in range(i + 1, n))
            total += mp.fsum(Y[i, k] * mp.conj(T[j, k]) for k in range(j + 1, n))
            Y[i, j] = -total / (T[i, i] + mp.conj(T[j, j]))
    return Y


def sort_rightmost(values, tie_rtol=1e-12):
    """The package's documented order: Re descending; neighbouring real parts within
    ``1e-12`` of the larger modulus of the two tie, ties by |Im| ascending (grouped by the
    same local rule), the member with ``Im > 0`` first."""
    values = list(values)
    if not values:
        return values

    def groups(items, key):
        out, current = [], [items[0]]
        for s in items[1:]:
            if abs(key(s) - key(current[-1])) > tie_rtol * max(abs(s), abs(current[-1])):
                out.append(current)
                current = [s]
            else:
                current.append(s)
        out.append(current)
        return out

    values.sort(key=lambda s: -mp.re(s))
    ordered = []
    for cluster in groups(values, mp.re):
        # Within a tie, |Im| ascending (conjugates, equal to rounding, kept together), then
        # the member with Im > 0 first.
        cluster.sort(key=lambda s: abs(mp.im(s)))
        for group in groups(cluster, lambda s: abs(mp.im(s))):
            ordered += sorted(group, key=lambda s: -mp.im(s))
    return ordered


def similarity_digits(case):
    """Digits that the diagonal similarity of the gain ratios can cost.

    For gains whose ratios multiply to 1 around every cycle, ``D^{-1} L D`` is symmetric with
    ``d_j / d_i = sqrt(k_ji / k_ij)``; eigenvector matrices then have condition numbers up to
    ``max d / min d``.  Potentials are accumulated along a breadth-first spanning tree of the
    vehicles (for other gains a heuristic), plus the spread of the gains and dampings.
    """
    if case.N == 0:
        return 0
    gain = {}
    for row, col, k in case.edges:
        if col >= 0:
            gain[row, col] = k
    adjacent = [[] for _ in range(case.N)]
    for (i, j) in gain:
        adjacent[i].append(j)
    phi = np.full(case.N, np.nan)
    for start in range(case.N):
        if not np.isnan(phi[start]):
            continue
        phi[start] = 0.0
        queue = deque([start])
        while queue:
            i = queue.popleft()
            for j in adjacent[i]:
                if np.isnan(phi[j]):
                    phi[j] = phi[i] + 0.5 * math.log10(gain[j, i] / gain[i, j])
                    queue.append(j)
    values = [k for _, _, k in case.edges] or [1.0]
    spread = math.log10(max(values) / min(values)) + math.log10(case.b.max() / case.b.min())
    return int(math.ceil(np.ptp(phi) + spread))
