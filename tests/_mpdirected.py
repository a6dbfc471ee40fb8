"""Extended-precision references for directed (one-directional) formations, in mpmath.

Nothing here calls lattice_control.  The Laplacian is assembled from the definitions (C-order
nodes, vehicle ``i`` applies ``forward[d][i]`` toward ``i^{d+}`` and ``backward[d][i]`` toward
``i^{d-}``, a zero gain meaning no edge), and:

* eigenvalues: ``mpmath.eig`` of ``L`` at ``dps`` digits, with ``dps`` raised with ``N``: a
  Jordan block of size ``m`` perturbs its eigenvalue by ``10^(-dps/m)``, so ``dps = 40 + 25 N``
  keeps every eigenvalue to more than 25 digits whatever the block sizes;
* the H-infinity norm of a predecessor-following platoon: ``sigma_max`` of
  ``G(j w) = (z I - k S)^{-1}``, ``z = k - w^2 + j w b``, by power iteration on ``G G^H`` with
  bidiagonal substitutions in mpmath (``O(n)`` per step), maximised over ``w`` by golden
  section;
* the H2 norm of the same platoon: ``(1/pi) int_0^inf ||G(j w)||_F^2 dw`` with
  ``||G||_F^2 = sum_m (n - m) k^(2m) / |z|^(2m+2)``, by mpmath quadrature.
"""

import mpmath as mp
import numpy as np

__all__ = ['laplacian', 'eigenvalues', 'closed_loop', 'platoon_gain', 'platoon_hinf',
           'platoon_h2']


def laplacian(shape, reference_mask, forward, backward):
    """The grounded Laplacian (float ndarray, vehicles in C order) of full gain arrays."""
    shape = tuple(shape)
    nodes = np.arange(int(np.prod(shape))).reshape(shape)
    vehicles = nodes[~reference_mask]
    row_of = {int(v): r for r, v in enumerate(vehicles)}
    N = vehicles.size
    L = np.zeros((N, N))
    for node in vehicles:
        index = np.unravel_index(int(node), shape)
        for axis in range(len(shape)):
            for step, table in ((1, forward), (-1, backward)):
                target = list(index)
                target[axis] += step
                if not 0 <= target[axis] < shape[axis]:
                    continue
                k = float(table[axis][index])
                if k == 0:
                    continue
                L[row_of[int(node)], row_of[int(node)]] += k
                j = int(nodes[tuple(target)])
                if j in row_of:
                    L[row_of[int(node)], row_of[j]] -= k
    return L


def eigenvalues(L, dps=None):
    """All eigenvalues of `L` (list of mpc) at ``40 + 25 N`` digits (see the module docstring)."""
    N = L.shape[0]
    with mp.workdps(dps or 40 + 25 * N):
        M = mp.matrix(L.tolist())
        return [mp.mpc(v) for v in mp.eig(M, left=False, right=False)]


def closed_loop(lam, b):
    """Both roots of ``s^2 + b s + lam = 0`` for every ``lam`` (mpc), without cancellation."""
    out = []
    with mp.workdps(60):
        b = mp.mpf(b)
        for value in lam:
            root = mp.sqrt(b * b - 4 * value)
            if mp.re(root) < 0:
                root = -root
            far = -(b + root) / 2
            out += [far, value / far]
    return out


def platoon_gain(n, k, b, w, iterations=400, dps=40):
    """``||G(j w)||_2`` (mpf) of the n-vehicle predecessor platoon, by power iteration."""
    with mp.workdps(dps):
        k, b, w = mp.mpf(k), mp.mpf(b), mp.mpf(w)
        z = k - w * w + mp.mpc(0, 1) * w * b
        zc = mp.conj(z)
        # M = z I - k S (S: the superdiagonal shift).  x = M^{-1} y: back substitution.
        v = [mp.mpf(1) / (i + 1) for i in range(n)]
        previous = mp.mpf(0)
        for step in range(iterations):
            # u = M^{-H} v: M^H = conj(z) I - k S^T, lower bidiagonal.
            u = [None] * n
            for i in range(n):
                u[i] = (v[i] + (k * u[i - 1] if i > 0 else 0)) / zc
            x = [None] * n
            for i in range(n - 1, -1, -1):
                x[i] = (u[i] + (k * x[i + 1] if i < n - 1 else 0)) / z
            norm = mp.sqrt(mp.fsum(abs(c) ** 2 for c in x))
            v = [c / norm for c in x]
            # ||G G^H v|| -> sigma_max^2 for unit v.
            if step > 5 and abs(norm - previous) <= mp.mpf(10) ** (-dps + 8) * norm:
                break
            previous = norm
        return mp.sqrt(norm)


def platoon_hinf(n, k, b, dps=40):
    """``(gain, w)`` of the platoon's H-infinity norm: a scan in mpmath, then golden section."""
    def gain(w):
        return platoon_gain(n, k, b, w, dps=dps)
    top = 2.0 * max(np.sqrt(k), b, 1.0)
    grid = np.concatenate([[0.0], np.linspace(top / 200, top, 200)])
    values = [gain(w) for w in grid]
    best = int(np.argmax([float(v) for v in values]))
    if best == 0:
        low, high = 0.0, grid[1]
    else:
        low, high = grid[best - 1], grid[min(best + 1, grid.size - 1)]
    ratio = (np.sqrt(5) - 1) / 2
    x1, x2 = high - ratio * (high - low), low + ratio * (high - low)
    f1, f2 = gain(x1), gain(x2)
    for _ in range(60):
        if f1 >= f2:
            high, x2, f2 = x2, x1, f1
            x1 = high - ratio * (high - low)
            f1 = gain(x1)
        else:
            low, x1, f1 = x1, x2, f2
            x2 = low + ratio * (high - low)
            f2 = gain(x2)
    candidates = [(values[best], grid[best]), (f1, x1), (f2, x2), (gain(low), low)]
    value, w = max(candidates, key=lambda pair: pair[0])
    return value, float(w)


def platoon_h2(n, k, b, dps=30):
    """``||G_we||_2`` (mpf) of the platoon: quadrature of the Frobenius norm over frequency."""
    with mp.workdps(dps):
        k, b = mp.mpf(k), mp.mpf(b)

        def frobenius(w):
            z2 = (k - w * w) ** 2 + (b * w) ** 2
            r2 = k * k / z2
            return mp.fsum((n - m) * r2 ** m for m in range(n)) / z2

        peak = mp.sqrt(max(k - b * b / 2, mp.mpf(0)))
        points = [0, peak, peak + 1, 2 * (peak + 1), mp.inf] if peak > 0 else [0, 1, 4, mp.inf]
        return mp.sqrt(mp.quad(frobenius, points) / mp.pi)
