"""The dense python-control ``StateSpace`` of a formation, its signal labels and its identity.

:func:`formation_to_ss` assembles the dense ``A, B, C, D`` (the signal names and orderings
are documented in :mod:`lattice_control.statesp`, which re-exports
:class:`FormationStateSpace` and :class:`FormationModel`), names the signals
(:func:`signal_labels`, for these systems and for the time responses alike) and attaches the
:class:`FormationModel` that :func:`package_model` recognises by the identity of the
read-only matrices, never by hashing them.  The Formation's ``to_ss`` and the resolver call
it, so it sits below both.
"""

import collections
import dataclasses

import control as ct
import numpy as np

from . import _dynamics, _limits
from ._display import system_html, system_text
from ._validation import check_flag, check_integer, vehicle_subset
from .exceptions import FormationTooLargeError

__all__ = []


def label(prefix, vehicle, coordinate, spatial_dim):
    """``'w[3]'``, or ``'w[3,1]'`` when ``spatial_dim > 1``."""
    suffix = '' if spatial_dim == 1 else f",{coordinate}"
    return f"{prefix}[{vehicle}{suffix}]"


def signal_labels(N, inputs, outputs, velocity, spatial_dim, state_kinds=('p', 'v')):
    """``(states, inputs, outputs)`` labels of a formation model, in ``StateSpace`` order.

    Coordinate by coordinate: ``p`` of every vehicle then ``v`` (then the further state
    `state_kinds` of the model: ``a``, ``d0``, ...); ``w`` of the disturbed
    vehicles `inputs`; ``e`` of the observed vehicles `outputs`, then ``edot`` with
    `velocity`.
    """
    states, input_names, output_names = [], [], []
    kinds = ('e', 'edot') if velocity else ('e',)
    # Python ints format twice as fast as numpy integers.
    inputs, outputs = np.asarray(inputs).tolist(), np.asarray(outputs).tolist()
    for c in range(spatial_dim):
        # The suffix of label(), formed once per coordinate (N may be thousands).
        suffix = '' if spatial_dim == 1 else f",{c}"
        states += [f"{kind}[{i}{suffix}]" for kind in state_kinds for i in range(N)]
        input_names += [f"w[{i}{suffix}]" for i in inputs]
        output_names += [f"{kind}[{i}{suffix}]" for kind in kinds for i in outputs]
    return states, input_names, output_names


def package_model(sys):
    """The ``FormationModel`` of a package-built ``StateSpace``, or None.

    A package system holds, still read-only, exactly the matrix objects it was built with
    (``statesp._freeze``); rebinding ``sys.A`` or re-enabling writes makes it foreign.  Two
    identity tests per matrix, instead of hashing them (1.4 s at 8192 states).
    """
    model = getattr(sys, '_lattice_control_model', None)
    if model is None:
        return None
    built = model._matrices
    if len(built) != 4:
        return None
    for current, original in zip((sys.A, sys.B, sys.C, sys.D), built):
        if current is not original or original.flags.writeable:
            return None
    return model


class FormationStateSpace(ct.StateSpace):
    """The ``control.StateSpace`` that :func:`formation_to_ss` returns: a short display.

    A ``control.StateSpace`` in every respect (matrices, signals, python-control's functions
    and operators) except its displays: ``repr(sys)`` is one line (size, signal patterns such
    as ``w[0..624]``, the formation's parameters) instead of python-control's loadable
    listing of every matrix and signal, and Jupyter shows a small table (``_repr_html_``).
    ``print(sys)`` (``str``) is python-control's, with the matrices; so is ``repr`` when a
    ``repr_format`` is set on the system itself (``sys.repr_format = 'eval'``).  It also
    pickles (python-control 0.10.2's ``StateSpace`` does not).  Systems that python-control
    derives from it (``ct.feedback``, ``ct.interconnect``, ``ct.c2d``, ``sys[i, j]``,
    ``ct.ss(sys)``) are plain ``StateSpace`` objects.

    Examples
    --------
    >>> import control as ct
    >>> import lattice_control as lc
    >>> sys = lc.formation_ss((26, 25), k0=0.01, b0=0.05, eps=0.001, name='f')
    >>> sys
    <FormationStateSpace f: 1250 states [p[0..624], v[0..624]], 625 inputs [w[0..624]]
    -> 625 outputs [e[0..624]]; 26 x 25 lattice, N=625 vehicles, references x1+,
    gains mistuned(k0=0.01, b0=0.05, eps=0.001, axis=0)>
    >>> len(repr(sys)) < 250 < 20000 < len(repr(ct.ss(sys)))   # a plain copy lists it all
    True
    """

    def __repr__(self):
        if self._repr_format is not None:
            return super().__repr__()
        return system_text(self, package_model(self))

    def _repr_html_(self):
        return system_html(self, package_model(self))

    def __getstate__(self):
        # python-control's update and output functions are closures over self, which
        # pickle cannot store; they are rebuilt from the matrices on loading.
        state = self.__dict__.copy()
        state.pop('updfcn', None)
        state.pop('outfcn', None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        if getattr(self, '_lattice_control_model', None) is not None:
            # Unpickled arrays are writeable copies, shared with the model (pickle's memo).
            _freeze(self)
        self.updfcn = lambda t, x, u, params: \
            self.A @ np.atleast_1d(x) + self.B @ np.atleast_1d(u)
        self.outfcn = lambda t, x, u, params: \
            self.C @ np.atleast_1d(x) + self.D @ np.atleast_1d(u)


_names_issued = collections.Counter()


def _default_name(formation):
    """``'formation 26x25'``, then ``'formation 26x25 (2)'``, ...: distinct within a session.

    python-control warns when two systems of one ``ct.interconnect`` share a name.
    """
    lattice = formation.lattice
    shape = getattr(lattice, 'shape', None)
    base = (f"formation {'x'.join(map(str, shape))}" if shape is not None
            else f"formation graph {lattice.num_nodes}")
    _names_issued[base] += 1
    count = _names_issued[base]
    return base if count == 1 else f"{base} ({count})"


@dataclasses.dataclass(frozen=True, repr=False)
class FormationModel:
    """What a package-built ``StateSpace`` is: the formation and the model options.

    Attributes
    ----------
    formation : Formation
    disturbance_vehicles, output_vehicles : ndarray of int
        Vehicle numbers with a disturbance input, and with outputs.
    velocity_outputs : bool
    spatial_dim : int
    """

    formation: object
    disturbance_vehicles: np.ndarray
    output_vehicles: np.ndarray
    velocity_outputs: bool
    spatial_dim: int
    _matrices: tuple = ()
    # Whether every vehicle is disturbed / observed, decided once when the system is built.
    _full_inputs: bool = False
    _full_outputs: bool = False
    #: The Pade order of a delay formation's approximation (None: the model is exact).
    pade_order: object = None

    def __repr__(self):
        return (f"<FormationModel of {self.formation!r}: {len(self.disturbance_vehicles)} "
                f"disturbances, {len(self.output_vehicles)} outputs, "
                f"velocity_outputs={self.velocity_outputs}, spatial_dim={self.spatial_dim}>")


def _freeze(sys):
    """Make the matrices of `sys` read-only and return them (the identity of a package system).

    A package-built system is recognised by holding exactly these array objects, still
    read-only: rebinding ``sys.A`` or re-enabling writes makes it a foreign system, whose
    structure the package no longer assumes.  This costs nothing, unlike hashing the
    matrices (1.4 s at 8192 states).
    """
    matrices = (sys.A, sys.B, sys.C, sys.D)
    for matrix in matrices:
        matrix.setflags(write=False)
    return matrices


def formation_to_ss(formation, *, velocity_outputs=False, disturbance_vehicles=None,
                    output_vehicles=None, spatial_dim=1, name=None, max_states=None,
                    pade_order=None):
    """:func:`lattice_control.formation_to_ss` of a Formation (see there): every check but
    the type of `formation`, which the callers know (its own ``to_ss``, the resolver)."""
    spatial_dim = check_integer('spatial_dim', spatial_dim, minimum=1)
    max_states = _limits.DENSE_MAX_STATES if max_states is None else \
        check_integer('max_states', max_states, minimum=0)
    velocity_outputs = check_flag('velocity_outputs', velocity_outputs)
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a string or None, got name={name!r}")
    pade_order = _dynamics.check_pade_order(formation, pade_order)
    kinds = _dynamics.state_kinds(formation, pade_order)
    N = formation.N
    states = len(kinds) * N * spatial_dim
    if states > max_states:
        gigabytes = states ** 2 * 8 / 1e9
        raise FormationTooLargeError(
            f"a dense StateSpace of this formation has {states} states (N={N} vehicles, "
            f"spatial_dim={spatial_dim}), more than max_states={max_states}; its A matrix "
            f"alone would take {gigabytes:.3g} GB. Use the sparse model instead: "
            "formation.laplacian, formation.damping and formation.state_matrix(), and pass "
            "the Formation itself to the lattice_control analyses")
    inputs = vehicle_subset('disturbance_vehicles', disturbance_vehicles, N)
    outputs = vehicle_subset('output_vehicles', output_vehicles, N)
    if inputs.size == 0 and outputs.size * (2 if velocity_outputs else 1) * spatial_dim == 1:
        # python-control 0.10.2 reads the empty 1 x 0 D matrix as 0 x 0 and refuses it.
        raise ValueError(
            "disturbance_vehicles=[] with a single output is a system python-control cannot "
            "represent (a 1 x 0 D matrix); give disturbance_vehicles at least one vehicle")

    if formation.is_classic:
        laplacian = formation.laplacian.toarray()
        A1 = np.zeros((2 * N, 2 * N))
        A1[:N, N:] = np.eye(N)
        A1[N:, :N] = -laplacian
        A1[N:, N:] = -np.diag(formation.damping)
    else:
        A1 = formation.state_matrix(pade_order=pade_order).toarray()
    n1 = A1.shape[0]
    B1 = np.zeros((n1, inputs.size))
    B1[N + inputs, np.arange(inputs.size)] = 1.0
    rows = outputs.size * (2 if velocity_outputs else 1)
    C1 = np.zeros((rows, n1))
    C1[np.arange(outputs.size), outputs] = 1.0
    if velocity_outputs:
        C1[outputs.size + np.arange(outputs.size), N + outputs] = 1.0

    state_names, input_names, output_names = signal_labels(N, inputs, outputs,
                                                           velocity_outputs, spatial_dim,
                                                           kinds)
    if spatial_dim > 1:
        eye = np.eye(spatial_dim)
        A, B, C = np.kron(eye, A1), np.kron(eye, B1), np.kron(eye, C1)
    else:
        A, B, C = A1, B1, C1
    D = np.zeros((C.shape[0], B.shape[1]))
    sys = FormationStateSpace(A, B, C, D, states=state_names, inputs=input_names,
                              outputs=output_names,
                              name=_default_name(formation) if name is None else name)
    every = np.arange(N)
    model = FormationModel(formation, inputs, outputs, bool(velocity_outputs),
                           int(spatial_dim), _freeze(sys), np.array_equal(inputs, every),
                           np.array_equal(outputs, every), pade_order)
    sys._lattice_control_model = model
    return sys
