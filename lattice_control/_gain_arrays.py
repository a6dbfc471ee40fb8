"""Which entries of per-node gain arrays name an edge, and filling the others.

A lattice-shaped gain array ``forward[d]`` has an entry for every node, but only vehicles
with a neighbour in the ``+x_d`` direction use theirs (``backward[d]``: ``-x_d``; damping:
vehicles only).  Resampling a design onto another lattice, and the optimizers' variables,
work on the used entries and fill the rest from their nearest used neighbour.
"""

import numpy as np
from scipy.ndimage import distance_transform_edt

__all__ = []


def edge_masks(lattice):
    """Lattice-shaped masks of the entries of forward[d], backward[d], damping that are used."""
    vehicle = ~lattice.reference_mask
    forward, backward = [], []
    for d, n in enumerate(lattice.shape):
        position = np.arange(n).reshape([-1 if e == d else 1 for e in range(lattice.ndim)])
        forward.append(vehicle & (position < n - 1))
        backward.append(vehicle & (position > 0))
    return forward, backward, vehicle


def nearest_fill_index(used):
    """Flat index of the nearest used entry for every entry of a boolean array."""
    if used.all() or not used.any():
        return np.arange(used.size)
    _, index = distance_transform_edt(~used, return_indices=True)
    return np.ravel_multi_index(tuple(index), used.shape)
