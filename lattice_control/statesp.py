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
names are made in one place, :func:`lattice_control._statespace.signal_labels`, for these
systems and for the time responses alike.

The follow-up models (:mod:`lattice_control._dynamics`) add, after ``v[i]``, the actuator
states ``a[i]`` (``velocity`` of any kind with ``lag``), then the Pade states ``d0[i] ..
d{r-1}[i]`` of a delay (``pade_order=r``); inputs and outputs are named as above.

``StateSpace`` stores dense matrices, so :func:`formation_to_ss` refuses models with more
than :data:`DENSE_MAX_STATES` states; use the sparse operators of
:class:`lattice_control.Formation` (``laplacian``, ``state_matrix()``) beyond that.
"""

import numpy as np

from . import _limits, _statespace
from ._statespace import FormationModel, FormationStateSpace, package_model
from ._validation import check_keywords
from .formation import Formation, lattice_formation

# Documented, imported and pickled from this public module (defined in its core).
FormationModel.__module__ = FormationStateSpace.__module__ = __name__

__all__ = ['DENSE_MAX_STATES', 'DEFAULT_PADE_ORDER', 'FormationModel', 'FormationStateSpace',
           'formation_to_ss', 'formation_ss', 'formation_model']

#: The Pade order of a delay where the one-liner :func:`formation_ss` and the time responses
#: are given none (``pade_order`` more states per vehicle; the error it makes is
#: :func:`lattice_control.pade_error`).
DEFAULT_PADE_ORDER = 6

# DENSE_MAX_STATES, the largest state dimension converted to a dense StateSpace (8192
# states: a 512 MB A), is read from _limits (the one place of every size limit) on lookup.
__getattr__ = _limits.forward(__name__, {'DENSE_MAX_STATES': 'DENSE_MAX_STATES'})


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
    return _statespace.formation_to_ss(
        formation, velocity_outputs=velocity_outputs, disturbance_vehicles=disturbance_vehicles,
        output_vehicles=output_vehicles, spatial_dim=spatial_dim, name=name,
        max_states=max_states, pade_order=pade_order)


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
