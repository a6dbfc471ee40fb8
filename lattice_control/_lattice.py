"""Information graphs (:class:`Lattice`, :class:`InformationGraph`): the model's first layer.

The public module :mod:`lattice_control.lattice` re-exports both and documents the orderings
used everywhere (node numbering, reference vehicles, vehicles).  Every layer above builds on
these classes, so they sit in the core, below the formation and its analyses.
"""

import functools
import math
import numbers

import numpy as np

from ._display import lattice_html
from ._validation import as_index_array, check_shape, integral_value, is_bool

__all__ = []


def _parse_face(face, ndim, given):
    """Return (axis, side) for a face name such as 'x2-' (side 0 is i_d = 0, side 1 is n_d-1).

    `given` is the `references` argument, quoted in the error message.
    """
    valid = ', '.join(f"x{d + 1}{s}" for d in range(ndim) for s in '-+')
    if isinstance(face, str) and len(face) >= 3 and face[0] == 'x' and face[-1] in '+-':
        digits = face[1:-1]
        # ASCII digits without a leading zero: one spelling per face.
        if (digits.isascii() and digits.isdigit() and digits[0] != '0'
                and 1 <= int(digits) <= ndim):
            return int(digits) - 1, 1 if face[-1] == '+' else 0
    raise ValueError(
        f"Unknown face {face!r} for a {ndim}-D lattice; valid faces are {valid} and 'all' "
        f"(got references={given!r})")


class Lattice:
    """An ``n_1 x ... x n_D`` lattice information graph with its reference vehicles.

    Parameters
    ----------
    shape : int or sequence of int
        Number of nodes ``n_d >= 1`` along each axis, reference vehicles included.
        Integral values of any numeric type count as integers (``4``, ``4.0``,
        ``np.int64(4)``, ``np.float64(4.0)``); ``4.5`` and booleans raise TypeError.
    references : str, sequence of str, int, array_like of int, or None, optional
        Which nodes are reference vehicles.  A face name ``"x1+"`` (the default, the paper's
        Assumption 2: every node with ``i_1 = n_1 - 1``), ``"x1-"``, ``"x2+"``, ...; a list of
        face names; ``"all"`` for every face (the all-Dirichlet corollaries); a node number
        or an array of node numbers (C order, see :mod:`lattice_control.lattice`; integral
        values of any numeric type, such as ``4.0``, count as integers, booleans do not); or
        ``None`` / ``[]`` for no references (an ungrounded formation).

    Attributes
    ----------
    shape : tuple of int
    ndim : int
        The lattice dimension ``D``.
    num_nodes : int
        ``n_1 * ... * n_D``.
    N : int
        Number of real vehicles.
    faces : tuple of str or None
        The reference faces, or None when the references were given as node numbers.

    Examples
    --------
    The paper's Example 1, a 3 x 3 lattice with reference vehicles on the face x1+:

    >>> import lattice_control as lc
    >>> lat = lc.Lattice((3, 3))
    >>> lat.N, lat.num_nodes, len(lat.edges())
    (6, 9, 12)
    >>> lat.reference_nodes.tolist()
    [6, 7, 8]
    >>> lat.neighbors(4, axis=0, direction=+1), lat.neighbors(4, axis=1, direction=-1)
    (7, 3)
    """

    def __init__(self, shape, references='x1+'):
        self.shape = check_shape(shape)
        self.ndim = len(self.shape)
        self.num_nodes = math.prod(self.shape)
        self._explicit = None
        self._face_sides = None
        given = references
        if references is None:
            references = ()
        if isinstance(references, np.ndarray) and references.ndim == 0:
            references = references[()]
        if isinstance(references, str) or integral_value(references) is not None:
            # One face name, or one node number.
            references = [references]
        elif is_bool(references) or isinstance(references, numbers.Number):
            raise TypeError(
                "references must be a face name, a sequence of face names, node numbers or "
                f"None, got references={references!r}")
        if not isinstance(references, np.ndarray):
            try:
                references = list(references)
            except TypeError:
                raise TypeError(
                    "references must be a face name, a sequence of face names, node numbers "
                    f"or None, got {type(references).__name__} {references!r}") from None
        if len(references) > 0 and all(isinstance(r, str) for r in references):
            sides = [[False, False] for _ in range(self.ndim)]
            for face in references:
                if face == 'all':
                    sides = [[True, True] for _ in range(self.ndim)]
                    continue
                axis, side = _parse_face(face, self.ndim, given)
                sides[axis][side] = True
            self._face_sides = tuple(tuple(s) for s in sides)
        elif len(references) == 0:
            self._face_sides = tuple((False, False) for _ in range(self.ndim))
        else:
            if any(isinstance(r, str) for r in np.asarray(references, dtype=object).ravel()):
                raise TypeError(
                    "references must be face names or node numbers, not a mixture; "
                    f"got {references!r}")
            nodes = as_index_array('references given as nodes', references)
            if nodes.size and (nodes.min() < 0 or nodes.max() >= self.num_nodes):
                bad = nodes[(nodes < 0) | (nodes >= self.num_nodes)][0]
                raise ValueError(
                    f"reference node {int(bad)} is outside 0..{self.num_nodes - 1} "
                    f"for a lattice of shape {self.shape}")
            self._explicit = np.unique(nodes.astype(np.int64))
        self.N = self._count_vehicles()
        if self.N == 0:
            raise ValueError(
                f"references={given!r} cover every node of the lattice of shape "
                f"{self.shape}: there are no vehicles")

    def _count_vehicles(self):
        if self._explicit is not None:
            return self.num_nodes - self._explicit.size
        return math.prod(max(n - lo - hi, 0) for n, (lo, hi) in zip(self.shape,
                                                                     self._face_sides))

    # -- references and vehicles -------------------------------------------------------
    @property
    def faces(self):
        if self._face_sides is None:
            return None
        return tuple(f"x{d + 1}{'-+'[side]}" for d, sides in enumerate(self._face_sides)
                     for side in (0, 1) if sides[side])

    @property
    def face_sides(self):
        """Per axis, ``(low, high)`` booleans telling which faces are references.

        None when the references are an explicit set of nodes.  With faces, the vehicles
        form the box ``low_d <= i_d <= n_d - 1 - high_d`` (see :attr:`vehicle_box`).
        """
        return self._face_sides

    @property
    def vehicle_box(self):
        """Per axis, the ``(first, last + 1)`` range of ``i_d`` spanned by vehicles.

        Available only when the references are faces; the vehicles are then exactly the
        nodes of this box and their numbering is C order over the box.
        """
        if self._face_sides is None:
            raise ValueError("vehicle_box needs references given as faces; these references "
                             "are an explicit set of nodes")
        return tuple((int(lo), n - int(hi)) for n, (lo, hi) in zip(self.shape,
                                                                    self._face_sides))

    @functools.cached_property
    def reference_mask(self):
        """Boolean array shaped like the lattice, True at reference vehicles."""
        mask = np.zeros(self.shape, dtype=bool)
        if self._explicit is not None:
            mask.reshape(-1)[self._explicit] = True
            return mask
        for axis, (lo, hi) in enumerate(self._face_sides):
            index = [slice(None)] * self.ndim
            if lo:
                index[axis] = 0
                mask[tuple(index)] = True
            if hi:
                index[axis] = -1
                mask[tuple(index)] = True
        return mask

    @functools.cached_property
    def reference_nodes(self):
        """Node numbers of the reference vehicles, increasing."""
        return np.flatnonzero(self.reference_mask)

    @functools.cached_property
    def vehicle_nodes(self):
        """Node numbers of the real vehicles; entry k is the node of vehicle k."""
        return np.flatnonzero(~self.reference_mask)

    @functools.cached_property
    def vehicle_index(self):
        """Array over nodes: the vehicle number of each node, -1 for reference vehicles."""
        index = np.full(self.num_nodes, -1, dtype=np.int64)
        index[self.vehicle_nodes] = np.arange(self.N)
        return index

    # -- geometry ----------------------------------------------------------------------
    def coordinates(self, nodes=None):
        """Integer coordinates ``(i_1, ..., i_D)`` of `nodes` (default all), shape (len, D)."""
        nodes = np.arange(self.num_nodes) if nodes is None else np.asarray(nodes)
        self._check_nodes(nodes)
        return np.stack(np.unravel_index(nodes, self.shape), axis=-1)

    def positions(self, nodes=None):
        """The paper's drawing in ``[0, 1]^D``: ``x_d = i_d / (n_d - 1)``, shape (len, D)."""
        spacing = np.array([1.0 / (n - 1) if n > 1 else 0.0 for n in self.shape])
        return self.coordinates(nodes) * spacing

    def axis_positions(self, axis):
        """Positions ``x_d`` of the ``n_d`` nodes along one axis."""
        n = self.shape[axis]
        return np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)

    def grid(self):
        """Open grid of positions: D arrays, axis d shaped ``(1, .., n_d, .., 1)``.

        Functions of position evaluated on it broadcast to the lattice shape, and a function
        of ``x_d`` alone stays one-dimensional (this is how per-axis profiles stay cheap).
        """
        return tuple(
            self.axis_positions(d).reshape([-1 if e == d else 1 for e in range(self.ndim)])
            for d in range(self.ndim))

    def neighbors(self, node, axis, direction):
        """The node ``i^{d+}`` (`direction` = +1) or ``i^{d-}`` (-1) of `node`, or -1 if absent.

        `node` may be an int or an array of node numbers; `axis` is 0-based (``x1`` is 0).
        """
        index = integral_value(axis)
        if index is None or not 0 <= index < self.ndim:
            raise ValueError(f"axis must be in 0..{self.ndim - 1}, got axis={axis!r}")
        axis = index
        if is_bool(direction) or direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got direction={direction!r}")
        nodes = np.asarray(node)
        self._check_nodes(nodes)
        coordinate = np.unravel_index(nodes, self.shape)[axis]
        stride = math.prod(self.shape[axis + 1:])
        target = coordinate + direction
        result = np.where((target >= 0) & (target < self.shape[axis]),
                          nodes + direction * stride, -1)
        return int(result) if result.ndim == 0 else result

    def edges(self):
        """Undirected edges as an (E, 2) array of node pairs ``(i, i^{d+})``, axis by axis."""
        nodes = np.arange(self.num_nodes).reshape(self.shape)
        pairs = []
        for axis in range(self.ndim):
            low = [slice(None)] * self.ndim
            high = [slice(None)] * self.ndim
            low[axis], high[axis] = slice(None, -1), slice(1, None)
            pairs.append(np.stack([nodes[tuple(low)].ravel(), nodes[tuple(high)].ravel()],
                                  axis=1))
        return np.concatenate(pairs) if pairs else np.empty((0, 2), dtype=int)

    def directed_edges(self):
        """Yield ``(axis, direction, source_nodes, target_nodes)`` for every edge direction.

        ``source -> target`` is ``i -> i^{d+}`` for direction +1 and ``i -> i^{d-}`` for -1;
        the source arrays are C-ordered views of the sub-box where the neighbour exists.
        """
        nodes = np.arange(self.num_nodes).reshape(self.shape)
        for axis in range(self.ndim):
            low = [slice(None)] * self.ndim
            high = [slice(None)] * self.ndim
            low[axis], high[axis] = slice(None, -1), slice(1, None)
            yield axis, +1, nodes[tuple(low)], nodes[tuple(high)]
            yield axis, -1, nodes[tuple(high)], nodes[tuple(low)]

    def to_networkx(self):
        """The lattice as a ``networkx.Graph`` with node attribute ``reference`` (bool)."""
        try:
            import networkx as nx
        except ImportError as exc:
            raise ImportError("Lattice.to_networkx needs networkx: pip install networkx") \
                from exc
        graph = nx.Graph()
        mask = self.reference_mask.ravel()
        graph.add_nodes_from((int(i), {'reference': bool(mask[i])})
                             for i in range(self.num_nodes))
        graph.add_edges_from(map(tuple, self.edges().tolist()))
        return graph

    def _check_nodes(self, nodes):
        if nodes.size and (nodes.min() < 0 or nodes.max() >= self.num_nodes):
            raise ValueError(f"node numbers must be in 0..{self.num_nodes - 1}")

    def _references_text(self):
        if self._explicit is not None:
            return f"{self._explicit.size} reference nodes"
        return ', '.join(self.faces) if self.faces else 'no references'

    def __repr__(self):
        shape = ' x '.join(map(str, self.shape))
        return f"<Lattice {shape}: N={self.N} vehicles, references {self._references_text()}>"

    def __eq__(self, other):
        return (isinstance(other, Lattice) and self.shape == other.shape
                and np.array_equal(self.reference_mask, other.reference_mask))

    def __hash__(self):
        return hash((self.shape, self.faces))

    def _repr_html_(self):
        return lattice_html(self)


class InformationGraph:
    """A general undirected information graph with a set of reference vehicles.

    For information graphs that are not lattices.  There are no axes, so direction-dependent
    gains (the paper's mistuning) are unavailable; gains are given per edge instead
    (:class:`lattice_control.GraphGains`).

    Parameters
    ----------
    graph : networkx.Graph
        Any undirected graph (an object with ``nodes``, ``edges`` and ``is_directed()``).
        Node order is ``list(graph.nodes)``; the node numbers of lattice_control are the
        positions in that list.
    references : node label, iterable of node labels, or None
        Node labels of `graph` that are reference vehicles (a single label that is a string
        or a number is one reference); ``None`` or ``[]`` for none.  Booleans are refused
        unless the graph's labels are booleans (``True == 1`` would pick node 1).

    Examples
    --------
    >>> import networkx as nx
    >>> import lattice_control as lc
    >>> g = lc.InformationGraph(nx.cycle_graph(5), references=[0])
    >>> g.N, g.vehicle_nodes.tolist()
    (4, [1, 2, 3, 4])
    """

    ndim = None
    faces = None
    face_sides = None

    def __init__(self, graph, references):
        for attribute in ('nodes', 'edges'):
            if not hasattr(graph, attribute):
                raise TypeError(
                    f"graph must be a networkx graph, got {type(graph).__name__}")
        if hasattr(graph, 'is_directed') and graph.is_directed():
            raise ValueError("graph must be undirected (information graphs are undirected); "
                             "got a directed graph")
        self.labels = list(graph.nodes)
        position = {label: k for k, label in enumerate(self.labels)}
        self.num_nodes = len(self.labels)
        if references is None:
            references = ()
        if isinstance(references, (str, numbers.Number, np.generic)):
            references = [references]
        try:
            references = list(references)
        except TypeError:
            raise TypeError("references must be a node label or an iterable of node labels, "
                            f"got {type(references).__name__} {references!r}") from None
        boolean_labels = any(is_bool(label) for label in self.labels)
        mask = np.zeros(self.num_nodes, dtype=bool)
        for label in references:
            if is_bool(label) and not boolean_labels:
                raise TypeError(f"references must be node labels, got the boolean {label!r}")
            try:
                known = label in position
            except TypeError:
                raise TypeError(f"references must be node labels (hashable), got "
                                f"{label!r}") from None
            if not known:
                raise ValueError(f"reference {label!r} is not a node of the graph")
            mask[position[label]] = True
        self.reference_mask = mask
        self.reference_nodes = np.flatnonzero(mask)
        self.vehicle_nodes = np.flatnonzero(~mask)
        self.N = int(self.vehicle_nodes.size)
        if self.N == 0:
            raise ValueError("references cover every node of the graph: there are no vehicles")
        self.vehicle_index = np.full(self.num_nodes, -1, dtype=np.int64)
        self.vehicle_index[self.vehicle_nodes] = np.arange(self.N)
        pairs = [(position[u], position[v]) for u, v in graph.edges() if u != v]
        self._edges = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        self.graph = graph

    def edges(self):
        """Undirected edges as an (E, 2) array of node numbers."""
        return self._edges

    def index_of(self, label):
        """Node number of a node label."""
        return self.labels.index(label)

    def __repr__(self):
        return (f"<InformationGraph: {self.num_nodes} nodes, {len(self._edges)} edges, "
                f"N={self.N} vehicles, {self.reference_nodes.size} references>")

    def _repr_html_(self):
        return lattice_html(self)
