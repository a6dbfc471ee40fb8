"""Shared test fixtures and the independent dense references the fast paths are checked against."""

import itertools

import numpy as np
from hypothesis import settings

settings.register_profile('ci', max_examples=60, deadline=None, derandomize=True)
settings.load_profile('ci')


def brute_force_laplacian(shape, reference_mask, forward, backward):
    """Grounded Laplacian from the paper's definitions, by brute force over node pairs.

    Two nodes are neighbours when their coordinates are at Euclidean distance 1; the gain of
    node i toward j = i^{d+} is forward[d][coords(i)], toward i^{d-} backward[d][coords(i)].
    Written independently of lattice_control's vectorised assembly.
    """
    coords = list(itertools.product(*[range(n) for n in shape]))  # C order
    vehicles = [k for k, c in enumerate(coords) if not reference_mask[c]]
    number = {node: row for row, node in enumerate(vehicles)}
    N = len(vehicles)
    L = np.zeros((N, N))
    for i in vehicles:
        ci = np.array(coords[i])
        for j, cj in enumerate(coords):
            diff = np.array(cj) - ci
            if np.abs(diff).sum() != 1:
                continue
            axis = int(np.flatnonzero(diff)[0])
            table = forward if diff[axis] > 0 else backward
            k = np.broadcast_to(table[axis], shape)[tuple(ci)]
            L[number[i], number[i]] += k
            if j in number:
                L[number[i], number[j]] -= k
    return L
