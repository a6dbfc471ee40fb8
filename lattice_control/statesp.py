"""Formations as python-control ``StateSpace`` systems (dense, for moderate N).

Signal names and ordering
-------------------------
For spatial dimension ``D_s = 1`` the states are ``p[0] .. p[N-1], v[0] .. v[N-1]`` (the
paper's ``[p~; v~]``), the inputs are the disturbances ``w[i]`` on the vehicles'
accelerations, and the outputs are the position errors ``e[i]`` (``e = p~``), optionally
followed by the velocity errors ``edot[i]``.  ``i`` is the vehicle number (C order over the
lattice with reference nodes skipped; see :mod:`lattice_control.lattice`).

For ``D_s > 1`` (Remark 1) the model is ``D_s`` independent copies, coordinate by
coordinate: states ``p[i,c]`` for every vehicle, then ``v[i,c]``, for ``c = 0`` first, then
``c = 1``, ...; likewise ``w[i,c]``, ``e[i,c]``.  The matrices are block diagonal.  The
names are made in one place, :func:`lattice_control._resolve.signal_labels`, for these
systems and for the time responses alike.

The follow-up models (:mod:`lattice_control._dynamics`) add, after ``v[i]``, the actuator
states ``a[i]`` (``velocity`` of any kind with ``lag``), then the Pade states ``d0[i] ..
d{r-1}[i]`` of a delay (``pade_order=r``); inputs and outputs are named as above.

``StateSpace`` stores dense matrices, so :func:`formation_to_ss` refuses models with more
than :data:`DENSE_MAX_STATES` states; use the sparse operators of
:class:`lattice_control.Formation` (``laplacian``, ``state_matrix()``) beyond that.
"""

import collections
import dataclasses

import control as ct
import numpy as np

from . import _limits
from ._resolve import package_model, signal_labels
from ._validation import check_flag, check_integer, check_keywords, vehicle_subset
from .exceptions import FormationTooLargeError
from .formation import Formation, lattice_formation

__all__ = ['DENSE_MAX_STATES', 'DEFAULT_PADE_ORDER', 'FormationModel', 'FormationStateSpace',
           'formation_to_ss', 'formation_ss', 'formation_model']

#: The Pade order of a delay where the one-liner :func:`formation_ss` and the time responses
#: are given none (``pade_order`` more states per vehicle; the error it makes is
#: :func:`lattice_control.pade_error`).
DEFAULT_PADE_ORDER = 6

# DENSE_MAX_STATES, the largest state dimension converted to a dense StateSpace (8192
# states: a 512 MB A), is read from _limits (the one place of every size limit) on lookup.
__getattr__ = _limits.forward(__name__, {'DENSE_MAX_STATES': 'DENSE_MAX_STATES'})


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
        from ._display import system_text
        return system_text(self, formation_model(self))

    def _repr_html_(self):
        from ._display import system_html
        return system_html(self, formation_model(self))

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

    formation: Formation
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
    """Convert a formation to a python-control ``StateSpace`` with disturbance inputs.

    Parameters
    ----------
    formation : Formation
    velocity_outputs : bool, optional
        Also output the velocity errors ``edot[i]`` after the position errors
        (``True``/``False`` or a ``numpy.bool_``; anything else is a TypeError).
    disturbance_vehicles : int or sequence of int, optional
        Vehicles with a disturbance input ``w[i]`` (default: all).
    output_vehicles : int or sequence of int, optional
        Vehicles whose errors are outputs (default: all).
    spatial_dim : int, optional
        ``D_s``: the number of independent spatial coordinates (Remark 1).
    name : str, optional
        System name (default ``'formation 26x25'`` from the lattice shape, with
        `` (2)``, `` (3)``, ... appended to later systems of the same shape).
    max_states : int, optional
        Refuse to build more states than this (default, None: :data:`DENSE_MAX_STATES`).
    pade_order : int, optional
        For a formation with a delay (required there, refused otherwise): the order of the
        Pade approximation of ``e^{-s h}`` on every vehicle's delayed signal, ``pade_order``
        more states per vehicle (``d0[i]``, ...).  The system is then an approximation:
        the analyses treat it as any python-control system (through its matrices), while
        the Formation itself is analysed exactly.

    Integer arguments accept integral values of any numeric type (``2.0``,
    ``np.int64(2)``), but not booleans.

    Returns
    -------
    FormationStateSpace
        A ``control.StateSpace`` with a short display: ``A = [[0, I], [-L, -diag(b)]]``,
        ``B = [0; I]``, ``C = [I, 0]``, ``D = 0`` (restricted to the chosen vehicles), with
        the signal names of the module docstring.  For the other models ``A`` is
        ``formation.state_matrix(pade_order=...)`` (states ``p``, ``v``, then ``a`` with an
        actuator lag, then ``d0 .. d{r-1}`` for a delay; see
        :mod:`lattice_control._dynamics`), the disturbance still enters ``v'`` and the
        outputs are still ``e = p`` (and ``edot = v``).

    Raises
    ------
    FormationTooLargeError
        When ``2 N D_s > max_states``; the message names the sparse path.

    Examples
    --------
    >>> import control as ct
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((3, 3), k0=0.01, b0=0.05)
    >>> sys = f.to_ss()
    >>> sys.nstates, sys.input_labels[:2], sys.output_labels[-1]
    (12, ['w[0]', 'w[1]'], 'e[5]')
    """
    if not isinstance(formation, Formation):
        raise TypeError(f"formation must be a lattice_control.Formation, got "
                        f"{type(formation).__name__}")
    spatial_dim = check_integer('spatial_dim', spatial_dim, minimum=1)
    max_states = _limits.DENSE_MAX_STATES if max_states is None else \
        check_integer('max_states', max_states, minimum=0)
    velocity_outputs = check_flag('velocity_outputs', velocity_outputs)
    if name is not None and not isinstance(name, str):
        raise TypeError(f"name must be a string or None, got name={name!r}")
    from . import _dynamics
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


def formation_model(sys):
    """The :class:`FormationModel` behind a package-built ``StateSpace``, or None.

    None for any other system, and for a package-built one whose matrices were replaced
    after it was built (its structure can then no longer be trusted).  The matrices of a
    package-built system are read-only, so they cannot be changed in place.

    Examples
    --------
    >>> import control as ct
    >>> import lattice_control as lc
    >>> sys = lc.formation_ss((4, 3), k0=1.0, b0=0.5)
    >>> lc.formation_model(sys).formation.N
    9
    >>> lc.formation_model(ct.feedback(sys[0, 0], 1)) is None
    True
    """
    if isinstance(sys, Formation):
        N = sys.N
        return FormationModel(sys, np.arange(N), np.arange(N), False, 1, (), True, True)
    return package_model(sys)


def formation_ss(shape, *, k0, b0, eps=0.0, references='x1+', axis=0, velocity='absolute',
                 bv0=None, eps_v=0.0, lag=None, delay=None, delay_on='relative',
                 pade_order=None, **kwargs):
    """One-liner: a lattice formation with symmetric or mistuned gains as a ``StateSpace``.

    Parameters
    ----------
    shape : int or sequence of int
    k0, b0 : float
        Nominal gains.
    eps : float, optional
        Theorem 2 mistuning along `axis` (0 for symmetric gains).
    references : see :class:`lattice_control.Lattice`
    axis : int, optional
    velocity, bv0, eps_v, lag, delay, delay_on : optional
        The vehicle and controller model, as in :func:`lattice_control.lattice_formation`
        (default: the paper's).
    pade_order : int, optional
        With a `delay`: the order of its Pade approximation (default 6, the default of the
        time responses; see :func:`formation_to_ss`).  Refused without a delay.
    **kwargs
        Options of :func:`formation_to_ss` (``velocity_outputs``, ``disturbance_vehicles``,
        ``output_vehicles``, ``spatial_dim``, ``name``, ``max_states``).

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> sys = lc.formation_ss(5, k0=0.01, b0=0.5)        # a 4-vehicle platoon
    >>> float(np.max(np.linalg.eigvals(sys.A).real)) < 0
    True

    Relative velocity feedback with an actuator lag (states ``p, v, a``), and a delay on
    the relative measurements (six Pade states per vehicle):

    >>> lc.formation_ss(5, k0=1.0, b0=0.5, velocity='relative', lag=0.1).state_labels[8:10]
    ['a[0]', 'a[1]']
    >>> lc.formation_ss(5, k0=1.0, b0=0.5, delay=0.2).nstates
    32
    """
    allowed = {'velocity_outputs', 'disturbance_vehicles', 'output_vehicles', 'spatial_dim',
               'name', 'max_states'}
    check_keywords({key: value for key, value in kwargs.items() if key not in allowed})
    formation = lattice_formation(shape, k0=k0, b0=b0, eps=eps, references=references,
                                  axis=axis, velocity=velocity, bv0=bv0, eps_v=eps_v, lag=lag,
                                  delay=delay, delay_on=delay_on)
    if formation.delay is not None and pade_order is None:
        pade_order = DEFAULT_PADE_ORDER
    return formation_to_ss(formation, pade_order=pade_order, **kwargs)
