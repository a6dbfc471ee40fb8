"""Information graphs: D-dimensional lattices and general undirected graphs.

Orderings used everywhere in lattice_control
--------------------------------------------
Node numbering
    A lattice of shape ``(n_1, ..., n_D)`` has ``n_1 * ... * n_D`` nodes numbered in C order,
    ``node = np.arange(num_nodes).reshape(shape)[i_1, ..., i_D]``, so the last axis varies
    fastest.  The coordinate of a node is the integer vector ``(i_1, ..., i_D)`` with
    ``0 <= i_d < n_d``; the paper's drawing places it at ``x_d = i_d / (n_d - 1)`` in
    ``[0, 1]^D`` (``x_d = 0`` when ``n_d = 1``).
Reference vehicles
    A node is a reference vehicle when it lies on one of the chosen faces (``"x1+"`` is the
    face ``i_1 = n_1 - 1``, ``"x1-"`` the face ``i_1 = 0``, ...) or in an explicit set of
    node numbers.  The default ``"x1+"`` is the paper's Assumption 2.
Vehicles
    The real vehicles are the remaining nodes, numbered ``0 .. N-1`` in the same C order.
    ``lattice.vehicle_nodes[k]`` is the node of vehicle ``k``.  All signals, states and
    matrices of lattice_control are indexed by vehicle number.

Edges join nodes at Euclidean distance 1.  The neighbour of node ``i`` in the positive
(negative) ``x_d`` direction is ``i^{d+}`` (``i^{d-}``) in the paper; see
:meth:`Lattice.neighbors`.
"""

from ._lattice import InformationGraph, Lattice

# Documented, imported and pickled from this public module (defined in its core).
InformationGraph.__module__ = Lattice.__module__ = __name__

__all__ = ['Lattice', 'InformationGraph']
