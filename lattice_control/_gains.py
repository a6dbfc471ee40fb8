"""Gains on an information graph (:class:`Gains`, :class:`GraphGains`): what a formation holds.

The storage (compact broadcastable arrays, one per edge direction) and the valid values are
documented in :mod:`lattice_control.gains`, which re-exports these classes beside the gain
designs.  :func:`symmetric_gains` is here too: the formation core makes one from a single
relative velocity gain.
"""

import functools
import numbers

import numpy as np

from ._display import gains_html
from ._lattice import InformationGraph, Lattice
from ._validation import (as_real_array, check_gain, check_gain_array, check_edge_gain_array,
                          is_bool, per_axis)

__all__ = []


def _compress(array):
    """Shrink every axis along which `array` is constant to length 1 (a broadcast view)."""
    for axis in range(array.ndim):
        if array.shape[axis] > 1:
            first = array.take([0], axis=axis)
            if np.array_equal(array, np.broadcast_to(first, array.shape)):
                array = first
    return np.ascontiguousarray(array)


def _as_lattice_array(name, value, lattice):
    array = as_real_array(name, value, allow_bool=False)
    if array.ndim > lattice.ndim:
        raise ValueError(f"{name} must be shaped like the lattice {lattice.shape} (or "
                         f"broadcastable to it), got shape {array.shape}")
    array = array.reshape((1,) * (lattice.ndim - array.ndim) + array.shape)
    try:
        np.broadcast_shapes(array.shape, lattice.shape)
        if any(a not in (1, n) for a, n in zip(array.shape, lattice.shape)):
            raise ValueError
    except ValueError:
        raise ValueError(f"{name} must be shaped like the lattice {lattice.shape} (or "
                         f"broadcastable to it), got shape {array.shape}") from None
    return _compress(array)


def _used(array, axis, direction, n):
    """The entries of a forward (+1) or backward (-1) gain array that name existing edges.

    `n` is the lattice's length along `axis`; with ``n == 1`` no entry names an edge.
    """
    if n == 1:
        return array.take([], axis=axis)
    if array.shape[axis] == 1:
        return array
    index = [slice(None)] * array.ndim
    index[axis] = slice(None, -1) if direction > 0 else slice(1, None)
    return array[tuple(index)]


def _varies_only_along(array, axis):
    """True when `array` is constant along every axis other than `axis`."""
    for other in range(array.ndim):
        if other != axis and array.shape[other] > 1:
            if not np.array_equal(array, np.broadcast_to(array.take([0], axis=other),
                                                          array.shape)):
                return False
    return True


class Gains:
    """Proportional and damping gains on a lattice, one array per edge direction.

    Parameters
    ----------
    lattice : Lattice
    forward, backward : float, array_like, or sequence of D of these
        ``forward[d]`` holds ``k_(i,i^{d+})`` at node ``i`` and ``backward[d]`` holds
        ``k_(i,i^{d-})``, each shaped like the lattice (or broadcastable to it).  A single
        scalar or array (not in a list) applies to every axis.  Entries that name no edge
        (``forward[d]`` on the face ``i_d = n_d - 1``, ``backward[d]`` on ``i_d = 0``, both
        along an axis of length 1) are ignored; every other entry must be finite and in
        :data:`GAIN_RANGE`, or exactly 0 (that edge is not looked along).
    damping : float or array_like
        ``b_i`` at every node, shaped like the lattice or broadcastable to it; finite and
        in :data:`GAIN_RANGE`.
    description : str, optional
        A short text for ``repr`` (the factory functions set it).

    Attributes
    ----------
    forward, backward : tuple of ndarray
        Compact broadcastable arrays (see :mod:`lattice_control.gains`).
    damping : ndarray
    parameters : dict
        The design parameters when made by a factory (``kind``, ``k0``, ``b0``, ...).

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> lat = lc.Lattice((4, 3))
    >>> g = lc.Gains(lat, forward=[np.full((4, 3), 2.0), 1.0], backward=1.0, damping=0.5)
    >>> g.forward[0].shape, g.is_separable, g.uniform_damping
    ((1, 1), True, 0.5)
    """

    def __init__(self, lattice, forward, backward, damping, *, description=None,
                 parameters=None):
        if not isinstance(lattice, Lattice):
            raise TypeError(f"lattice must be a lattice_control.Lattice, got "
                            f"{type(lattice).__name__}; use GraphGains for general graphs")
        self.lattice = lattice
        D = lattice.ndim
        self.forward = tuple(_as_lattice_array(f"forward[{d}]", value, lattice)
                             for d, value in enumerate(per_axis('forward', forward, D)))
        self.backward = tuple(_as_lattice_array(f"backward[{d}]", value, lattice)
                              for d, value in enumerate(per_axis('backward', backward, D)))
        self.damping = _as_lattice_array('damping', damping, lattice)
        for d in range(D):
            n = lattice.shape[d]
            check_edge_gain_array(f"forward[{d}]", _used(self.forward[d], d, +1, n))
            check_edge_gain_array(f"backward[{d}]", _used(self.backward[d], d, -1, n))
        check_gain_array('damping', self.damping)
        self.description = description or 'custom'
        self.parameters = dict(parameters or {})

    def axis_profile(self, axis):
        """Return ``(forward, backward)`` along `axis` as 1-D arrays of length ``n_d``.

        Returns None unless both depend on ``i_d`` alone on the entries that name edges
        (the others may hold anything; the profile then carries the value at the first
        node of the face without an edge).
        """
        n = self.lattice.shape[axis]
        profiles = []
        for array, direction in ((self.forward[axis], +1), (self.backward[axis], -1)):
            if not _varies_only_along(_used(array, axis, direction, n), axis):
                return None
            line = array[tuple(slice(None) if e == axis else 0 for e in range(array.ndim))]
            profiles.append(np.broadcast_to(line, (n,)).copy())
        return tuple(profiles)

    @functools.cached_property
    def is_separable(self):
        """True when direction d's gains depend only on ``i_d`` for every axis d.

        Only entries that name an edge count (see :mod:`lattice_control.gains`).
        """
        return all(self.axis_profile(d) is not None for d in range(self.lattice.ndim))

    @functools.cached_property
    def is_directed(self):
        """True when some gain that names an edge is 0 (a one-directional edge).

        Such formations are *directed*: ``L`` is reducible and typically not diagonalizable.
        """
        for d, n in enumerate(self.lattice.shape):
            for array, direction in ((self.forward[d], +1), (self.backward[d], -1)):
                if np.any(_used(array, d, direction, n) == 0):
                    return True
        return False

    @property
    def uniform_damping(self):
        """The common damping ``b0`` when every ``b_i`` is equal, else None."""
        return float(self.damping.reshape(-1)[0]) if self.damping.size == 1 else None

    def full(self, which, axis=None):
        """A read-only lattice-shaped view of ``'forward'``, ``'backward'`` or ``'damping'``."""
        if which == 'damping':
            return np.broadcast_to(self.damping, self.lattice.shape)
        if which not in ('forward', 'backward'):
            raise ValueError(f"Unknown value {which!r} for which; valid options are "
                             "'forward', 'backward', 'damping'")
        return np.broadcast_to(getattr(self, which)[axis], self.lattice.shape)

    def __repr__(self):
        return f"<Gains {self.description} on {self.lattice!r}>"

    def _repr_html_(self):
        return gains_html(self)


class GraphGains:
    """Per-edge gains on a general :class:`InformationGraph`.

    Parameters
    ----------
    graph : InformationGraph
    edge_gains : float or mapping
        A single gain for every edge, or a mapping ``{(i, j): k_ij}`` over node labels
        giving the gain vehicle ``i`` applies to ``j``'s relative position.  An edge listed
        in one direction only gets the same gain both ways; an unlisted edge is an error.
        A mapped gain may be exactly 0 (``i`` does not look at ``j``: a directed graph);
        the single gain must be positive.
    damping : float, mapping or array_like
        ``b_i``: one value, a mapping from node labels, or an array in node order.

    Examples
    --------
    >>> import networkx as nx
    >>> import lattice_control as lc
    >>> g = lc.InformationGraph(nx.path_graph(3), references=[2])
    >>> gains = lc.GraphGains(g, {(0, 1): 1.0, (1, 0): 2.0, (1, 2): 1.0}, damping=0.5)
    >>> sorted(zip(gains.source.tolist(), gains.target.tolist(), gains.values.tolist()))
    [(0, 1, 1.0), (1, 0, 2.0), (1, 2, 1.0), (2, 1, 1.0)]
    """

    def __init__(self, graph, edge_gains, damping, *, description=None, parameters=None):
        if not isinstance(graph, InformationGraph):
            raise TypeError(f"graph must be a lattice_control.InformationGraph, got "
                            f"{type(graph).__name__}")
        self.graph = graph
        edges = graph.edges()
        source = np.concatenate([edges[:, 0], edges[:, 1]])
        target = np.concatenate([edges[:, 1], edges[:, 0]])
        if isinstance(edge_gains, numbers.Real) and not is_bool(edge_gains):
            values = np.full(source.size, check_gain('edge_gains', edge_gains))
        elif hasattr(edge_gains, 'items'):
            position = {label: k for k, label in enumerate(graph.labels)}
            table = {}
            for pair, k in edge_gains.items():
                try:
                    u, v = pair
                    known = u in position and v in position
                except (TypeError, ValueError):
                    raise TypeError(f"edge_gains keys must be pairs (i, j) of node labels, "
                                    f"got {pair!r}") from None
                if is_bool(k) or not isinstance(k, numbers.Real):
                    raise TypeError(f"edge_gains[{pair!r}] must be a positive real number, "
                                    f"got {k!r}")
                if not known:
                    raise ValueError(f"edge_gains names ({u!r}, {v!r}), which is not an edge "
                                     "of the graph")
                table[position[u], position[v]] = k
            known = set(map(tuple, edges.tolist())) | {(b, a) for a, b in edges.tolist()}
            for pair in table:
                if pair not in known:
                    u, v = graph.labels[pair[0]], graph.labels[pair[1]]
                    raise ValueError(f"edge_gains names ({u!r}, {v!r}), which is not an "
                                     "edge of the graph")
            values = []
            for a, b in zip(source.tolist(), target.tolist()):
                k = table.get((a, b), table.get((b, a)))
                if k is None:
                    raise ValueError(
                        f"edge_gains has no gain for the edge ({graph.labels[a]!r}, "
                        f"{graph.labels[b]!r})")
                values.append(k)
            values = as_real_array('edge_gains', values, allow_bool=False)
        else:
            raise TypeError("edge_gains must be a positive number or a mapping "
                            f"{{(i, j): k}}, got {type(edge_gains).__name__}")
        check_edge_gain_array('edge_gains', values)
        self.source, self.target, self.values = source, target, values
        if hasattr(damping, 'items'):
            position = {label: k for k, label in enumerate(graph.labels)}
            array = np.full(graph.num_nodes, np.nan)
            given = np.zeros(graph.num_nodes, dtype=bool)
            for label, b in damping.items():
                try:
                    known = label in position
                except TypeError:
                    known = False
                if not known:
                    raise ValueError(f"damping names {label!r}, which is not a node of the "
                                     "graph")
                if is_bool(b) or not isinstance(b, numbers.Real):
                    raise TypeError(f"damping[{label!r}] must be a positive real number, "
                                    f"got {b!r}")
                array[position[label]] = b
                given[position[label]] = True
            missing = [graph.labels[i] for i in graph.vehicle_nodes if not given[i]]
            if missing:
                raise ValueError(f"damping given as a mapping has no value for the vehicle "
                                 f"{missing[0]!r} ({len(missing)} vehicles missing)")
            damping = array
        damping = as_real_array('damping', damping, allow_bool=False)
        if damping.ndim == 0:
            damping = np.full(graph.num_nodes, float(damping))
        if damping.shape != (graph.num_nodes,):
            raise ValueError(f"damping must have one entry per node ({graph.num_nodes}), "
                             f"got shape {damping.shape}")
        check_gain_array('damping', damping[graph.vehicle_nodes])
        self.damping = damping
        self.description = description or 'custom'
        self.parameters = dict(parameters or {})

    @property
    def is_directed(self):
        """True when some edge gain is 0 (``i`` does not look at ``j``: a directed graph)."""
        return bool(np.any(self.values == 0))

    @property
    def uniform_damping(self):
        """The common damping when every vehicle's ``b_i`` is equal, else None."""
        b = self.damping[self.graph.vehicle_nodes]
        return float(b[0]) if np.all(b == b[0]) else None

    is_separable = False

    def __repr__(self):
        return f"<GraphGains {self.description} on {self.graph!r}>"

    def _repr_html_(self):
        return gains_html(self)


def symmetric_gains(graph, k0, b0):
    """The paper's symmetric control: ``k_(i,j) = k0`` on every edge and ``b_i = b0``.

    Parameters
    ----------
    graph : Lattice or InformationGraph
    k0, b0 : float
        Positive proportional and damping gains, in :data:`GAIN_RANGE`.

    Returns
    -------
    Gains or GraphGains

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.symmetric_gains(lc.Lattice((5, 4)), k0=0.01, b0=0.5)
    <Gains symmetric(k0=0.01, b0=0.5) on <Lattice 5 x 4: N=16 vehicles, references x1+>>
    """
    k0 = check_gain('k0', k0)
    b0 = check_gain('b0', b0)
    parameters = {'kind': 'symmetric', 'k0': k0, 'b0': b0, 'eps': 0.0}
    description = f"symmetric(k0={k0:g}, b0={b0:g})"
    if isinstance(graph, InformationGraph):
        return GraphGains(graph, k0, b0, description=description, parameters=parameters)
    _check_lattice(graph, 'symmetric_gains')
    return Gains(graph, k0, k0, b0, description=description, parameters=parameters)


def _check_lattice(lattice, caller):
    if not isinstance(lattice, Lattice):
        raise TypeError(f"{caller} needs a lattice_control.Lattice, got "
                        f"{type(lattice).__name__}")
