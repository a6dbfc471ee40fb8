"""The closed-loop formation as a sparse structured model (:class:`Formation`).

The model itself (its Laplacian, damping, axis operators and the options of the follow-up
models) is documented in :mod:`lattice_control.formation`, which re-exports
:class:`Formation` and :class:`AxisOperator` beside the builder :func:`lattice_formation`.
Every analysis reads a Formation, so it sits in the core, below them all.
"""

import functools
import numbers
import warnings
from collections import namedtuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from . import _dynamics, _spectral
from ._display import formation_html
from ._dynamics import DELAY_TARGETS, VELOCITY_KINDS
from ._gains import Gains, GraphGains, _as_lattice_array, _compress, symmetric_gains
from ._lattice import InformationGraph, Lattice
from ._statespace import formation_to_ss
from ._validation import as_real_array, check_choice, check_gain, is_bool

__all__ = []


class AxisOperator(namedtuple('AxisOperator', ['lower', 'diagonal', 'upper', 'ground'])):
    """One axis' grounded 1-D operator: a tridiagonal matrix of the vehicles on that axis.

    ``diagonal[a]`` is the sum of the two gains along the axis at vehicle position ``a``
    (including those to reference neighbours), ``upper[a] = -k_(a, a+1)`` and
    ``lower[a] = -k_(a+1, a)``.  ``ground[a] >= 0`` is the part of ``diagonal[a]`` owed to
    reference neighbours (the row sum), kept separately because accurate eigenvalue
    algorithms for such M-matrices need it free of cancellation.
    """

    __slots__ = ()

    @property
    def size(self):
        return len(self.diagonal)

    def to_sparse(self):
        """The operator as a ``scipy.sparse.csr_array``."""
        return sp.diags_array([self.lower, self.diagonal, self.upper], offsets=[-1, 0, 1],
                              shape=(self.size, self.size), format='csr')

    def toarray(self):
        """The operator as a dense ndarray."""
        return self.to_sparse().toarray()


class Formation:
    """A vehicle formation: information graph plus gains, assembled lazily.

    Creating a Formation costs nothing that grows with N (for lattices with face references
    and compact gains); ``laplacian``, ``damping`` and the state-space model are built on
    first use and cached.

    Parameters
    ----------
    graph : Lattice or InformationGraph
    gains : Gains or GraphGains
        Gains defined on the same graph: the relative position gains ``k_(i,j)`` and the
        absolute velocity damping ``b_i``.
    velocity : {'absolute', 'relative', 'mixed'}, optional
        The velocity feedback: ``'absolute'`` (the paper's, ``-b_i v_i``), ``'relative'``
        (per-edge relative velocity gains ``b_(i,j)`` alone; ``gains.damping`` is not used)
        or ``'mixed'`` (both).  See :mod:`lattice_control._dynamics` for the closed loop.
    velocity_gains : Gains, GraphGains or float, optional
        The relative velocity gains ``b_(i,j)`` (required by ``'relative'`` and
        ``'mixed'``): a gains object on the same graph, of which only the edge gains are
        used, or one positive value for every edge.
    lag : float or array_like, optional
        Actuator time constants ``tau_i > 0`` (``tau a' + a = u``; states ``[p; v; a]``),
        one value or one per node (shaped like the lattice, or ``(num_nodes,)`` for a
        graph).  None: no lag.
    delay : float, optional
        A uniform delay ``h >= 0`` (None or 0: none).
    delay_on : {'relative', 'feedback'}, optional
        What the delay acts on: the relative measurements (default) or the whole feedback,
        absolute damping included.

    Attributes
    ----------
    N : int
        Number of real vehicles.
    lattice : Lattice or InformationGraph
        The information graph (named ``lattice`` because it usually is one).
    velocity, velocity_gains, lag, delay, delay_on
        The model options (``lag`` in its compact broadcastable shape, ``delay`` None when
        there is none).

    Warns
    -----
    UserWarning
        When some group of vehicles sees no reference vehicle: the formation is then not
        asymptotically stable (``L`` has a zero eigenvalue); see :attr:`is_grounded`.

    Examples
    --------
    The 1-D mistuned grounded Laplacian of the paper's eq. (grounded_laplacian):

    >>> import lattice_control as lc
    >>> lat = lc.Lattice(4)
    >>> f = lc.Formation(lat, lc.mistuned_gains(lat, k0=1.0, b0=0.5, eps=0.25))
    >>> f.laplacian.toarray()
    array([[ 1.25, -1.25,  0.  ],
           [-0.75,  2.  , -1.25],
           [ 0.  , -0.75,  2.  ]])
    >>> f
    <Formation 4 lattice, N=3 vehicles, references x1+, gains mistuned(k0=1, b0=0.5, eps=0.25, axis=0)>
    """

    def __init__(self, graph, gains, *, velocity='absolute', velocity_gains=None, lag=None,
                 delay=None, delay_on='relative'):
        if not isinstance(graph, (Lattice, InformationGraph)):
            raise TypeError("graph must be a lattice_control.Lattice or InformationGraph, "
                            f"got {type(graph).__name__}")
        if isinstance(graph, Lattice):
            if not isinstance(gains, Gains):
                raise TypeError(f"gains for a Lattice must be a Gains object, got "
                                f"{type(gains).__name__}")
            if gains.lattice is not graph and gains.lattice != graph:
                raise ValueError(f"gains were made for {gains.lattice!r}, not for {graph!r}")
        else:
            if not isinstance(gains, GraphGains):
                raise TypeError(f"gains for an InformationGraph must be a GraphGains object, "
                                f"got {type(gains).__name__}")
            if gains.graph is not graph:
                raise ValueError("gains were made for a different InformationGraph")
        self.lattice = graph
        self.gains = gains
        self.N = graph.N
        (self.velocity, self.velocity_gains, self._velocity_part, self.lag, self.delay,
         self.delay_on) = check_model(self, velocity, velocity_gains, lag, delay, delay_on)
        if not self.is_grounded:
            warnings.warn(
                "some vehicles are connected to no reference vehicle: the formation is not "
                "asymptotically stable (L has a zero eigenvalue); stability margin 0 and "
                "H-infinity norm inf", UserWarning, stacklevel=2)

    # -- structure ---------------------------------------------------------------------
    @property
    def is_lattice(self):
        return isinstance(self.lattice, Lattice)

    @property
    def is_classic(self):
        """True for the paper's model: absolute velocity damping, no lag, no delay."""
        return self.velocity == 'absolute' and self.lag is None and self.delay is None

    @property
    def velocity_laplacian(self):
        """The grounded Laplacian ``L_v`` of the relative velocity gains, or None."""
        return None if self._velocity_part is None else self._velocity_part.laplacian

    @property
    def velocity_axis_operators(self):
        """The 1-D operators whose Kronecker sum is ``L_v`` (see :meth:`axis_operators`)."""
        if self._velocity_part is None:
            return None
        return self._velocity_part.axis_operators()

    @functools.cached_property
    def lag_times(self):
        """The actuator time constants ``tau_i`` of the vehicles, shape (N,), or None."""
        if self.lag is None:
            return None
        return self._per_vehicle(self.lag)

    @functools.cached_property
    def uniform_lag(self):
        """The common ``tau`` when every vehicle has the same one, else None (also no lag)."""
        if self.lag is None:
            return None
        if self.lag.size == 1:
            return float(self.lag.reshape(-1)[0])
        values = self.lag_times
        return float(values[0]) if np.all(values == values[0]) else None

    def _per_vehicle(self, compact):
        """A compact per-node array (lattice-broadcastable or per node) on the vehicles."""
        if compact.size == 1:
            return np.full(self.N, float(compact.reshape(-1)[0]))
        if self.is_lattice:
            return np.broadcast_to(compact, self.lattice.shape).reshape(-1)[
                self.lattice.vehicle_nodes].copy()
        return np.asarray(compact).reshape(-1)[self.lattice.vehicle_nodes].copy()

    @property
    def is_separable(self):
        """True when ``L`` is a Kronecker sum of 1-D operators (:mod:`lattice_control.formation`).

        Gain entries that name no edge play no part (:attr:`Gains.is_separable`).
        """
        return (self.is_lattice and self.lattice.face_sides is not None
                and self.gains.is_separable)

    @functools.cached_property
    def uniform_damping(self):
        """The common damping ``b0`` if every vehicle has the same ``b_i``, else None.

        The damping of reference vehicles enters no equation and is not compared.  With
        relative velocity feedback alone (``velocity='relative'``) it is 0.
        """
        if self.velocity == 'relative':
            return 0.0
        common = self.gains.uniform_damping
        if common is not None or not self.is_lattice:
            return common
        damping = self.gains.damping
        if self.lattice.face_sides is not None:
            # The vehicles are a box: compare on the compact array, never an N-sized one.
            window = tuple(slice(first, stop) if size > 1 else slice(None)
                           for (first, stop), size in zip(self.lattice.vehicle_box,
                                                          damping.shape))
            values = damping[window]
        else:
            values = self.damping
        first = values.reshape(-1)[0]
        return float(first) if np.all(values == first) else None

    @functools.cached_property
    def is_directed(self):
        """True when some edge gain is 0: a one-directional (directed) formation."""
        return self.gains.is_directed

    @functools.cached_property
    def is_grounded(self):
        """True when a path of positive gains leads from every vehicle to a reference vehicle.

        Only then is ``L`` nonsingular and the closed loop asymptotically stable.  With all
        gains positive this is: every connected group of vehicles has a reference neighbour.
        With zero gains (:attr:`is_directed`) the path must follow the direction in which
        vehicles look; on a separable lattice a vehicle is grounded exactly when some axis
        grounds its coordinate along that axis, so every vehicle is grounded when one axis
        operator grounds all its positions (checked per axis).
        """
        if self.is_lattice and not self.is_directed:
            # A lattice is connected, so every group of vehicles borders some reference
            # vehicle as soon as there is one.
            return self.lattice.N < self.lattice.num_nodes
        if self.is_separable:
            return any(bool(_spectral.grounded_vehicles(op.to_sparse(), op.ground).all())
                       for op in self.axis_operators())
        if self.is_directed:
            return bool(_spectral.grounded_vehicles(self.laplacian, self.ground_weights).all())
        ground = self.ground_weights
        adjacency = self.laplacian.copy()
        adjacency.setdiag(0)
        count, labels = connected_components(adjacency, directed=False)
        touched = np.zeros(count, dtype=bool)
        touched[labels[ground > 0]] = True
        return bool(touched.all())

    def axis_operators(self):
        """The 1-D grounded operators ``L_d`` whose Kronecker sum is ``L``.

        ``L = sum_d I ⊗ .. ⊗ L_d ⊗ .. ⊗ I`` over the vehicle box, in C order (the last axis
        varies fastest).  Only for separable formations (:attr:`is_separable`).

        Returns
        -------
        list of AxisOperator

        Examples
        --------
        >>> import lattice_control as lc
        >>> f = lc.Formation(lc.Lattice((3, 2)), lc.symmetric_gains(lc.Lattice((3, 2)), 1, 1))
        >>> [op.toarray().tolist() for op in f.axis_operators()]
        [[[1.0, -1.0], [-1.0, 2.0]], [[1.0, -1.0], [-1.0, 1.0]]]
        """
        if not self.is_separable:
            raise ValueError(
                "axis_operators needs a separable formation: a lattice with reference faces "
                "whose gains along each axis depend only on that axis' coordinate; use "
                "formation.laplacian for the general sparse operator")
        operators = []
        for axis, (first, stop) in enumerate(self.lattice.vehicle_box):
            n = self.lattice.shape[axis]
            forward, backward = self.gains.axis_profile(axis)
            positions = np.arange(first, stop)
            diagonal = (np.where(positions < n - 1, forward[positions], 0.0)
                        + np.where(positions > 0, backward[positions], 0.0))
            upper = -forward[positions[:-1]]
            lower = -backward[positions[1:]]
            ground = np.zeros(positions.size)
            if stop < n:
                ground[-1] += forward[stop - 1]
            if first > 0:
                ground[0] += backward[first]
            operators.append(AxisOperator(lower, diagonal, upper, ground))
        return operators

    # -- assembled operators -------------------------------------------------------------
    def _directed_gains(self):
        """Arrays (source node, target node, gain) over every directed edge."""
        if not self.is_lattice:
            return self.gains.source, self.gains.target, self.gains.values
        sources, targets, values = [], [], []
        for axis, direction, source, target in self.lattice.directed_edges():
            array = self.gains.forward[axis] if direction > 0 else self.gains.backward[axis]
            index = [slice(None)] * self.lattice.ndim
            if array.shape[axis] > 1:
                index[axis] = slice(None, -1) if direction > 0 else slice(1, None)
            sources.append(source.ravel())
            targets.append(target.ravel())
            values.append(np.broadcast_to(array[tuple(index)], source.shape).ravel())
        return np.concatenate(sources), np.concatenate(targets), np.concatenate(values)

    def _assemble_box(self):
        """Assemble L band by band when the vehicles form a box (references on faces)."""
        lattice, gains = self.lattice, self.gains
        box = lattice.vehicle_box
        sizes = tuple(stop - first for first, stop in box)
        window = tuple(slice(first, stop) for first, stop in box)
        diagonal = np.zeros(sizes)
        ground = np.zeros(sizes)
        offsets, bands = [], []
        for axis, (first, stop) in enumerate(box):
            n, m = lattice.shape[axis], sizes[axis]
            stride = int(np.prod(sizes[axis + 1:]))
            shape = [1] * lattice.ndim
            shape[axis] = m
            position = np.arange(first, stop).reshape(shape)
            forward = np.broadcast_to(gains.forward[axis], lattice.shape)[window]
            backward = np.broadcast_to(gains.backward[axis], lattice.shape)[window]
            has_forward, has_backward = position < n - 1, position > 0
            diagonal += np.where(has_forward, forward, 0.0) + np.where(has_backward, backward,
                                                                        0.0)
            # A neighbour outside the box (but inside the lattice) is a reference vehicle.
            ground += (np.where(has_forward & (position == stop - 1), forward, 0.0)
                       + np.where(has_backward & (position == first), backward, 0.0))
            if m > 1:
                inside_up = np.broadcast_to(position < stop - 1, sizes)
                inside_down = np.broadcast_to(position > first, sizes)
                offsets += [stride, -stride]
                bands += [np.where(inside_up, -forward, 0.0).ravel()[:self.N - stride],
                          np.where(inside_down, -backward, 0.0).ravel()[stride:]]
        laplacian = sp.diags_array([diagonal.ravel()] + bands, offsets=[0] + offsets,
                                   shape=(self.N, self.N), format='csr')
        laplacian.eliminate_zeros()
        return laplacian, ground.ravel()

    @functools.cached_property
    def _assembled(self):
        if self.is_lattice and self.lattice.face_sides is not None:
            return self._assemble_box()
        vehicle = self.lattice.vehicle_index
        source, target, value = self._directed_gains()
        row = vehicle[source]
        keep = row >= 0
        row, col, value = row[keep], vehicle[target[keep]], value[keep]
        diagonal = np.bincount(row, weights=value, minlength=self.N)
        grounded = col < 0
        ground = np.bincount(row[grounded], weights=value[grounded], minlength=self.N)
        real = ~grounded
        rows = np.concatenate([np.arange(self.N), row[real]])
        cols = np.concatenate([np.arange(self.N), col[real]])
        vals = np.concatenate([diagonal, -value[real]])
        laplacian = sp.csr_array((vals, (rows, cols)), shape=(self.N, self.N))
        laplacian.sum_duplicates()
        return laplacian, ground

    @property
    def laplacian(self):
        """The grounded Laplacian ``L`` (N x N ``scipy.sparse.csr_array``, vehicle order)."""
        return self._assembled[0]

    @property
    def ground_weights(self):
        """Per vehicle, the sum of its gains to reference neighbours (its row sum of L)."""
        return self._assembled[1]

    @functools.cached_property
    def damping(self):
        """The absolute damping gains ``b_i`` of the vehicles, shape (N,).

        Zero with relative velocity feedback alone (``velocity='relative'``).
        """
        if self.velocity == 'relative':
            return np.zeros(self.N)
        if self.is_lattice:
            full = self.gains.damping
            if full.size == 1:
                return np.full(self.N, float(full.reshape(-1)[0]))
            return np.broadcast_to(full, self.lattice.shape).reshape(-1)[
                self.lattice.vehicle_nodes].copy()
        return self.gains.damping[self.lattice.vehicle_nodes].copy()

    def state_matrix(self, *, pade_order=None):
        """The sparse closed-loop matrix ``A = [[0, I], [-L, -diag(b)]]`` (2N x 2N CSR).

        For the other models (:attr:`is_classic` False) the state matrix of
        :mod:`lattice_control._dynamics`: ``[p; v]``, ``[p; v; a]`` with actuator lag, and
        ``pade_order`` Pade states per vehicle for a delay (which needs `pade_order`).
        """
        if not self.is_classic:
            return _dynamics.state_matrix(self, pade_order)
        if pade_order is not None:
            raise ValueError("pade_order applies to a formation with a delay; this one has "
                             "none")
        identity = sp.identity(self.N, format='csr')
        return sp.block_array([[None, identity], [-self.laplacian, sp.diags_array(-self.damping)]],
                              format='csr')

    def to_ss(self, **kwargs):
        """The formation as a python-control ``StateSpace``; see :func:`formation_to_ss`."""
        return formation_to_ss(self, **kwargs)

    # python-control's block-diagram functions call these (``ct.feedback(formation, K)`` calls
    # ``formation.feedback(K)``, ``ct.series`` multiplies): they work on the dense
    # StateSpace, which refuses above DENSE_MAX_STATES and names the sparse path.
    def feedback(self, other=1, sign=-1, **kwargs):
        """Feedback interconnection with `other`, as ``control.feedback(self.to_ss(), ...)``."""
        return self.to_ss().feedback(other, sign, **kwargs)

    def poles(self):
        """All closed-loop poles (dense); :func:`stability_margin` gives the rightmost ones."""
        return self.to_ss().poles()

    def __mul__(self, other):
        return self.to_ss() * other

    def __rmul__(self, other):
        return other * self.to_ss()

    def __add__(self, other):
        return self.to_ss() + other

    def __radd__(self, other):
        return other + self.to_ss()

    def __sub__(self, other):
        return self.to_ss() - other

    def __rsub__(self, other):
        return other - self.to_ss()

    def __neg__(self):
        return -self.to_ss()

    def __repr__(self):
        if self.is_lattice:
            shape = ' x '.join(map(str, self.lattice.shape))
            where = f"{shape} lattice, N={self.N} vehicles, references " \
                    f"{self.lattice._references_text()}"
        else:
            where = f"graph of {self.lattice.num_nodes} nodes, N={self.N} vehicles"
        model = _dynamics.model_text(self)
        return f"<Formation {where}, gains {self.gains.description}{model}>"

    def _repr_html_(self):
        return formation_html(self)


# -- the options of a Formation -----------------------------------------------------------
def check_model(formation, velocity, velocity_gains, lag, delay, delay_on):
    """The checked model options of `formation`:
    ``(velocity, velocity_gains, velocity_part, lag, delay, delay_on)``.

    ``velocity_part`` is a classic :class:`Formation` on the velocity gains (its Laplacian is
    ``L_v``), or None.
    """
    velocity = check_choice('velocity', velocity, VELOCITY_KINDS)
    delay_on = check_choice('delay_on', delay_on, DELAY_TARGETS)
    graph = formation.lattice
    part = None
    if velocity == 'absolute':
        if velocity_gains is not None:
            raise ValueError("velocity_gains are relative velocity gains: give "
                             "velocity='relative' or 'mixed' with them")
    else:
        if velocity_gains is None:
            raise ValueError(f"velocity={velocity!r} needs velocity_gains, the relative "
                             "velocity gains b_(i,j) (a gains object or one value)")
        if isinstance(velocity_gains, (Gains, GraphGains)):
            owner = getattr(velocity_gains, 'lattice', None) or velocity_gains.graph
            if owner is not graph and owner != graph:
                raise ValueError("velocity_gains were made for a different graph than "
                                 "the formation's")
        elif isinstance(velocity_gains, numbers.Real) and not is_bool(velocity_gains):
            value = float(velocity_gains)
            velocity_gains = symmetric_gains(graph, value, value)
        else:
            raise TypeError("velocity_gains must be a Gains or GraphGains object or a "
                            f"positive number, got {type(velocity_gains).__name__}")
        with warnings.catch_warnings():
            # Grounding is the position Laplacian's matter, warned about there.
            warnings.simplefilter('ignore', UserWarning)
            part = Formation(graph, velocity_gains)
    if lag is not None:
        lag = _compact_lag(lag, formation)
    if delay is not None:
        if is_bool(delay) or not isinstance(delay, numbers.Real):
            raise TypeError(f"delay must be a real number >= 0 or None, got {delay!r}")
        delay = float(delay)
        if not np.isfinite(delay) or delay < 0:
            raise ValueError(f"delay must be finite and >= 0, got delay={delay!r}")
        if delay == 0:
            delay = None
    return velocity, velocity_gains, part, lag, delay, delay_on


def _compact_lag(lag, formation):
    graph = formation.lattice
    if formation.is_lattice:
        array = _as_lattice_array('lag', lag, graph)
    else:
        array = as_real_array('lag', lag, allow_bool=False)
        if array.ndim == 0:
            array = array.reshape(1)
        elif array.shape != (graph.num_nodes,):
            raise ValueError(f"lag must be one value or one per node, shape "
                             f"({graph.num_nodes},), got shape {array.shape}")
        array = _compress(array)
    used = array if array.size == 1 else formation._per_vehicle(array)
    if np.any(~np.isfinite(used)) or np.any(used <= 0):
        raise ValueError("lag must be positive and finite for every vehicle (None for no "
                         f"lag), got for example {float(np.ravel(used)[~(np.ravel(used) > 0) | ~np.isfinite(np.ravel(used))][0])!r}")
    return array


def velocity_gain(velocity, b0, bv0):
    """The relative velocity gain of a lattice model: `bv0` (checked) for ``'mixed'``, else
    `b0` (the relative gain of ``'relative'``; unused for ``'absolute'``)."""
    if velocity not in VELOCITY_KINDS:
        raise ValueError(f"velocity must be 'absolute', 'relative' or 'mixed', got "
                         f"velocity={velocity!r}")
    if velocity == 'mixed':
        if bv0 is None:
            raise ValueError("velocity='mixed' needs bv0, the relative velocity gain")
        return check_gain('bv0', bv0)
    if bv0 is not None:
        raise ValueError(f"bv0 applies to velocity='mixed' only (with "
                         f"velocity={velocity!r}, b0 is the "
                         f"{'relative velocity gain' if velocity == 'relative' else 'absolute damping'})")
    return b0
