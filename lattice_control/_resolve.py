"""What is analysed: one resolver from what a user passes to the model every analysis uses.

The analyses accept a :class:`~lattice_control.Formation` (every vehicle disturbed and
observed, unless the call names subsets), a ``StateSpace`` built by the package
(:class:`~lattice_control.FormationStateSpace`: its formation and model options, recognised
by the identity of its read-only matrices, never by hashing them), or a python-control
system the package did not build (a *foreign* system, analysed through its matrices).
:func:`resolve` turns any of them into a :class:`Model` in O(1) work: nothing of size N is
built for a Formation (N may be 10^9), and the dense ``StateSpace`` is made only when an
analysis asks for it (:meth:`Model.state_space`).

The signal names come from one place, :mod:`lattice_control._statespace` (``signal_labels``
and ``label``), for :func:`formation_to_ss` and for the time responses (the labels of a
:class:`Model`) alike: states ``p[i]`` then ``v[i]``, inputs ``w[i]``, outputs ``e[i]``
followed by ``edot[i]``, with ``spatial_dim > 1`` one block per coordinate ``c`` labelled
``p[i,c]``, ``w[i,c]``, ...
"""

import numbers

import control as ct
import numpy as np

from ._dynamics import model_text, state_kinds
from ._formation import Formation
from ._statespace import formation_to_ss, label, package_model
from ._validation import check_flag, vehicle_subset
from .exceptions import MethodNotApplicableError

__all__ = []


class Model:
    """A resolved system: a formation with its model options, or a foreign system.

    Attributes
    ----------
    sys : object
        What was passed.
    formation : Formation or None
        None for a foreign system.
    N : int or None
        Vehicles of the formation.
    inputs, outputs : ndarray of int or None
        Disturbed and observed vehicles; None for all of them (no N-sized array).
    velocity : bool
        Velocity outputs ``edot[i]`` after the position outputs.
    spatial_dim : int
    name : str
    dt : 0, True, None or float
        python-control's timebase (0 for continuous time).
    """

    def __init__(self, sys, formation=None, inputs=None, outputs=None, velocity=False,
                 spatial_dim=1, name=None, dt=0):
        self.sys = sys
        self.formation = formation
        self.N = None if formation is None else formation.N
        self.inputs = inputs
        self.outputs = outputs
        self.velocity = bool(velocity)
        self.spatial_dim = int(spatial_dim)
        self.name = name
        self.dt = dt
        self.rng = None
        # The Pade order a time response simulates a delay formation with (None: exact).
        self.pade_order = None
        self._ss = sys if isinstance(sys, ct.StateSpace) else None
        self._tables = None

    def __repr__(self):
        if self.foreign:
            return f"<resolved foreign system {type(self.sys).__name__}>"
        return (f"<resolved {self.formation!r}: {self.ninputs} inputs, {self.noutputs} "
                f"outputs, velocity_outputs={self.velocity}, spatial_dim={self.spatial_dim}>")

    # -- what it is ------------------------------------------------------------------------
    @property
    def foreign(self):
        """True for a system the package did not build (no formation is known)."""
        return self.formation is None

    @property
    def continuous(self):
        return self.dt == 0

    @property
    def full_inputs(self):
        return self.inputs is None

    @property
    def full_outputs(self):
        return self.outputs is None

    @property
    def disturbance_vehicles(self):
        """Disturbed vehicles as an array (built on first use)."""
        return np.arange(self.N) if self.inputs is None else self.inputs

    @property
    def output_vehicles(self):
        """Observed vehicles as an array (built on first use)."""
        return np.arange(self.N) if self.outputs is None else self.outputs

    def vehicles(self):
        """``(disturbed, observed)`` vehicle numbers."""
        return self.disturbance_vehicles, self.output_vehicles

    @property
    def n_inputs_per_coordinate(self):
        return self.N if self.inputs is None else self.inputs.size

    @property
    def n_outputs_per_coordinate(self):
        return self.N if self.outputs is None else self.outputs.size

    @property
    def empty(self):
        """No disturbance or no output: every transfer is 0."""
        return self.n_inputs_per_coordinate == 0 or self.n_outputs_per_coordinate == 0

    @property
    def state_kinds(self):
        """The formation's state prefixes (``('p', 'v')`` for the paper's model)."""
        return state_kinds(self.formation, self.pade_order)

    @property
    def nstates(self):
        """States of the model (a delay formation's without Pade states unless
        :attr:`pade_order` is set)."""
        if self.foreign:
            return self.state_space().nstates
        return len(self.state_kinds) * self.N * self.spatial_dim

    @property
    def ninputs(self):
        if self.foreign:
            return self.sys.ninputs
        return self.n_inputs_per_coordinate * self.spatial_dim

    @property
    def noutputs(self):
        if self.foreign:
            return self.sys.noutputs
        return self.n_outputs_per_coordinate * (2 if self.velocity else 1) * self.spatial_dim

    # -- signals ---------------------------------------------------------------------------
    def _output_tables(self):
        """Per output row: its coordinate, kind (0 for ``e``, 1 for ``edot``) and vehicle."""
        if self._tables is None:
            outputs = self.output_vehicles
            kinds = np.repeat(np.arange(2 if self.velocity else 1), outputs.size)
            self._tables = (np.repeat(np.arange(self.spatial_dim), kinds.size),
                            np.tile(kinds, self.spatial_dim),
                            np.tile(outputs, (2 if self.velocity else 1) * self.spatial_dim))
        return self._tables

    @property
    def out_coord(self):
        return self._output_tables()[0]

    @property
    def out_kind(self):
        return self._output_tables()[1]

    @property
    def out_vehicle(self):
        return self._output_tables()[2]

    @property
    def state_labels(self):
        if self.foreign:
            return list(self.state_space().state_labels)
        return [label(kind, i, c, self.spatial_dim) for c in range(self.spatial_dim)
                for kind in self.state_kinds for i in range(self.N)]

    @property
    def input_labels(self):
        if self.foreign:
            return list(self.sys.input_labels)
        return [label('w', i, c, self.spatial_dim) for c in range(self.spatial_dim)
                for i in self.disturbance_vehicles]

    def output_label(self, row):
        """The label of output `row` (``e[i]``, ``edot[i]``, ``e[i,c]``, ...)."""
        if self.foreign:
            return self.sys.output_labels[row]
        coord, kind, vehicle = (table[row] for table in self._output_tables())
        return label(('e', 'edot')[kind], vehicle, coord, self.spatial_dim)

    @property
    def output_labels(self):
        return [self.output_label(row) for row in range(self.noutputs)]

    # -- the dense model -------------------------------------------------------------------
    def state_space(self):
        """The python-control ``StateSpace`` (made on first use for a formation)."""
        if self._ss is None:
            if self.foreign:
                self._ss = ct.ss(self.sys)
            else:
                self._ss = formation_to_ss(
                    self.formation, velocity_outputs=self.velocity,
                    disturbance_vehicles=self.inputs, output_vehicles=self.outputs,
                    spatial_dim=self.spatial_dim, pade_order=self.pade_order)
        return self._ss


def _check_model(formation, models, analysis):
    """Refuse a formation whose vehicle or controller model `analysis` does not handle."""
    handled = formation.is_classic if models is None else models(formation)
    if not handled:
        raise MethodNotApplicableError(
            f"{analysis} does not handle this formation's model ({model_text(formation)[2:]}); "
            "convert it with lattice_control.formation_to_ss(formation) (pade_order=... for a "
            "delay) and use python-control's functions on that StateSpace, or the analyses "
            "that take these models (stability_margin, delay_margin, hinfnorm, h2norm and the "
            "time responses)")


def resolve(sys, *, name='sys', systems=(ct.StateSpace,),
            expected='a lattice_control.Formation or a control.StateSpace',
            disturbance_vehicles=None, velocity_outputs=None, spatial_dim=None,
            models=None, analysis='this analysis'):
    """The :class:`Model` of `sys`.

    Parameters
    ----------
    sys : Formation, control.StateSpace or another python-control system
    name : str
        The argument's name in messages.
    systems : tuple of type
        The python-control classes the analysis accepts as foreign systems (a package-built
        ``StateSpace`` is always accepted).
    expected : str
        What `name` must be, for the TypeError.
    disturbance_vehicles, velocity_outputs, spatial_dim : optional
        Model options for a Formation (None: all vehicles disturbed, no velocity outputs,
        one coordinate); a package ``StateSpace`` fixes them, so giving them is a TypeError,
        and so is giving them with a foreign system.
    models : callable, optional
        ``models(formation)`` is True for the vehicle and controller models (see
        :mod:`lattice_control._dynamics`) the analysis handles; None: the paper's model only
        (:attr:`Formation.is_classic`).  Any other is refused before any work.
    analysis : str
        What the analysis is called, for that refusal.

    Raises
    ------
    TypeError
        For an object that is none of these, or options that do not apply.
    ValueError
        For invalid options.
    MethodNotApplicableError
        For a formation whose model the analysis does not handle (see `models`).
    """
    options = {'disturbance_vehicles': disturbance_vehicles,
               'velocity_outputs': velocity_outputs, 'spatial_dim': spatial_dim}
    if isinstance(sys, Formation):
        _check_model(sys, models, analysis)
        N = sys.N
        Ds = 1 if spatial_dim is None else spatial_dim
        if isinstance(Ds, (bool, np.bool_)) or not isinstance(Ds, numbers.Integral) or Ds < 1:
            raise ValueError(f"spatial_dim must be an integer >= 1, got spatial_dim={Ds!r}")
        velocity = False if velocity_outputs is None else \
            check_flag('velocity_outputs', velocity_outputs)
        inputs = None if disturbance_vehicles is None else \
            vehicle_subset('disturbance_vehicles', disturbance_vehicles, N)
        return Model(sys, sys, inputs, None, velocity, int(Ds), 'formation')
    given = [key for key, value in options.items() if value is not None]
    model = package_model(sys)
    if model is not None and model.pade_order is not None:
        # A Pade approximation of a delay formation: analysed as what it is, its matrices.
        model = None
    if model is not None:
        _check_model(model.formation, models, analysis)
        if given:
            raise TypeError(
                f"{', '.join(given)} cannot be given with a StateSpace: its model fixes them; "
                "build it with lattice_control.formation_to_ss(formation, ...) instead")
        return Model(sys, model.formation,
                     None if model._full_inputs else model.disturbance_vehicles,
                     None if model._full_outputs else model.output_vehicles,
                     model.velocity_outputs, model.spatial_dim, sys.name, sys.dt)
    if not isinstance(sys, tuple(systems)):
        raise TypeError(f"{name} must be {expected}, got {type(sys).__name__}")
    if given:
        raise TypeError(f"{', '.join(given)} need a lattice_control Formation or a StateSpace "
                        f"built by lattice_control, got the system {sys.name!r}")
    return Model(sys, None, name=getattr(sys, 'name', None), dt=getattr(sys, 'dt', 0))
