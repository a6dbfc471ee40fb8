"""Shared cases of the gain-design and sensitivity tests: random gains and perturbations."""

import control as ct
import numpy as np

import lattice_control as lc
from lattice_control import _gain_arrays

K0, B0 = 0.01, 0.5          # the paper's margin figures (Figs. Eig-trend-early, mistuned)
B0_LIGHT = 0.05             # the paper's H-infinity figure (lightly damped)
SHAPES = [(5,), (6,), (3, 3), (4, 3), (3, 4), (3, 2, 2)]
REFERENCES = ['x1+', ['x1+', 'x2-'], 'all']


def random_gains(lattice, rng, eps, damping_spread=0.0, b0=B0):
    D = lattice.ndim
    forward = [K0 + eps * rng.uniform(-1, 1, lattice.shape) for _ in range(D)]
    backward = [K0 + eps * rng.uniform(-1, 1, lattice.shape) for _ in range(D)]
    damping = b0 * (1 + damping_spread * rng.uniform(-1, 1, lattice.shape))
    return lc.Gains(lattice, forward, backward, damping)


def dense_margin(formation):
    return -np.linalg.eigvals(formation.state_matrix().toarray()).real.max()


def slycot_hinf(formation):
    return ct.linfnorm(formation.to_ss(), tol=1e-12)[0]


def perturbed(gains, which, axis, index, h):
    """Copy of `gains` with one entry of forward/backward[axis] (or damping) moved by h."""
    lattice = gains.lattice
    arrays = {'forward': [np.broadcast_to(a, lattice.shape).copy() for a in gains.forward],
              'backward': [np.broadcast_to(a, lattice.shape).copy() for a in gains.backward],
              'damping': np.broadcast_to(gains.damping, lattice.shape).copy()}
    if which == 'damping':
        arrays['damping'][index] += h
    else:
        arrays[which][axis][index] += h
    return lc.Gains(lattice, arrays['forward'], arrays['backward'], arrays['damping'])


def used_entries(lattice, rng, count):
    """A few (which, axis, index) naming gains that exist, drawn with rng."""
    forward, backward, vehicle = _gain_arrays.edge_masks(lattice)
    entries = []
    for which, masks in (('forward', forward), ('backward', backward)):
        for d, mask in enumerate(masks):
            entries += [(which, d, tuple(i)) for i in np.argwhere(mask)]
    entries += [('damping', None, tuple(i)) for i in np.argwhere(vehicle)]
    pick = rng.choice(len(entries), size=min(count, len(entries)), replace=False)
    return [entries[k] for k in pick]


def dense_gain_peaks(formation, points=400):
    """Local maxima of ``sigma_max(G(j w))`` on a log grid (plus w = 0), descending.

    numpy SVDs of ``M(w)^{-1}``, ``M = L - w^2 I + j w diag(b)``, assembled here from the
    dense Laplacian; the grid spans the modes (up to twice the Gershgorin bound of ``L``).
    """
    L = formation.laplacian.toarray()
    B = np.diag(formation.damping)
    top = np.sqrt(2 * np.abs(L).sum(axis=1).max())
    grid = np.concatenate([[0.0], np.geomspace(1e-4 * top, top, points)])
    gains = np.array([np.linalg.svd(np.linalg.inv(L - w * w * np.eye(len(L)) + 1j * w * B),
                                    compute_uv=False)[0] for w in grid])
    inner = np.r_[gains[0] >= gains[1], (gains[1:-1] >= gains[:-2]) & (gains[1:-1] >= gains[2:]),
                  gains[-1] > gains[-2]]
    return np.sort(gains[inner])[::-1]
