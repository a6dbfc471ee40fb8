"""Time responses of formations: initial-condition, disturbance-step and forced responses.

:func:`initial_response`, :func:`step_response` and :func:`forced_response` take python-control
0.10.2's arguments and keyword names (``timepts (or T)``, ``initial_state (or X0)``,
``inputs (or U)``, ``return_states (or return_x)``, ``input_indices (or input)``,
``output_indices (or output)``, ``timepts_num (or T_num)``) and return
``control.TimeResponseData`` (signals x time), so ``.plot()`` and ``.to_pandas()`` work.  They
accept a :class:`~lattice_control.Formation`, a ``StateSpace`` built by this package (the
formation and the model options are recovered by :mod:`lattice_control._resolve`), or any other
python-control system (handed to python-control unchanged).

Signals are those of :mod:`lattice_control.statesp`: states ``p[i]`` then ``v[i]`` (``p[i,c]``
then ``v[i,c]`` per spatial coordinate ``c`` when ``spatial_dim > 1``), inputs ``w[i]`` (the
disturbance on vehicle ``i``'s acceleration) and outputs ``e[i]`` (position errors), followed by
``edot[i]`` with velocity outputs.

Vehicle and controller models
-----------------------------
Every model of :mod:`lattice_control._dynamics` is simulated.  Where its modes decouple
(:func:`lattice_control._dynamics.modal_model`: a separable lattice, uniform damping and
lag, relative velocity gains ``beta`` times the position gains up to a constant), the
responses are solved mode by mode (``'structured'``, which ``'auto'`` takes); otherwise the
relative or mixed velocity feedback and the actuator lag are simulated exactly from their
sparse ``A = formation.state_matrix()`` with ``'dense'`` or ``'sparse'`` (``'auto'`` chooses
as :func:`lattice_control._propagate._general_solver` says).  Their states are ``p[i]``,
``v[i]`` and ``a[i]``, named as by :func:`lattice_control.formation_to_ss`.  A delay has no
finite state space: by default (``'auto'``, ``'dense'``, ``'sparse'``) the response is that of
the Pade approximation of order ``pade_order`` (default
:data:`lattice_control.DEFAULT_PADE_ORDER`) of every delayed measurement, with states
``d0[i] .. d{r-1}[i]`` (zero at ``t = 0`` unless given: a zero history before ``t = 0``), and
the response carries ``pade_order`` and ``pade_error`` (:func:`pade_error`: ``||G_exact -
G_pade||_inf``, which bounds the energy of the error of the position errors for a
disturbance of unit energy), and warns when that error exceeds :data:`PADE_WARN_RELATIVE`
of ``||G_exact||_inf``.  With ``method='structured'`` a delay formation whose modes decouple
is solved exactly instead, each mode's delay equation by the method of steps
(:mod:`lattice_control._delaysteps`: the delayed measurements are zero before ``t = 0``,
the meaning of the Pade states starting at zero; states ``p``, ``v`` (``a``) only; the
times must be an array whose step and ``h`` are commensurate); its response has
``pade_order = pade_error = None``, and the difference of a Pade response from it is the
Pade error in time.  A ``StateSpace`` already built with a Pade order
(``formation_to_ss(formation, pade_order=r)``) is simulated as the python-control system it
is, by python-control.

Methods (``method=``)
---------------------
============================  ===================================================================
``'structured'``              Exact modal solution where the modes decouple, by per-axis matrix
(alias ``'modal'``)           products on the lattice-shaped array (no N x N matrix): the paper's
                              model and relative/mixed velocity feedback by each mode's exact
                              2 x 2 exponential, a lag by its 3 x 3 one
                              (:class:`lattice_control._propagate._ModalSolver`,
                              :class:`~lattice_control._propagate._LagModalSolver`), a delay
                              exactly by the method of steps
                              (:class:`lattice_control._delaysteps._DelayModalSolver`).
``'sparse'``                  Any formation: the sparse ``A`` advanced by python-control's exact
                              discretization, applied as a truncated Taylor series (Al-Mohy and
                              Higham 2011; :class:`lattice_control._propagate._SparseSolver`); a
                              delay through its Pade state space.
``'dense'``                   python-control's ``forced_response`` on the dense ``StateSpace``;
                              the reference (a delay through its Pade state space).
``'auto'``                    ``'structured'`` where it applies (a delay: its Pade state space),
                              else ``'dense'`` for at most :data:`DENSE_AUTO_STATES` states per
                              coordinate when the formation is well conditioned (condition number
                              at most :data:`DENSE_AUTO_MAX_CONDITION`), else ``'sparse'`` (why
                              accuracy decides: :func:`lattice_control._propagate._solver`).
============================  ===================================================================

Checks
------
Before any work, a request estimated to need more than :data:`MAX_MEMORY_FRACTION` of the
available memory is refused (:class:`ResponseTooLargeError`), and one estimated to take more
than :data:`LONG_RUN_SECONDS` (:data:`DEFAULT_GRID_SECONDS` on a time grid the user did not
choose) warns (:class:`LongRunWarning`); long runs show a tqdm bar in interactive sessions
(``progress=``).  After the simulation the result must be finite and, where a rigorous
growth bound of the exact solution is known (the paper's model with a diagonally
symmetrizable ``L``: :class:`~lattice_control._propagate._GrowthBound`; small formations of
the general solvers otherwise: the Kreiss-type
:class:`~lattice_control._propagate._EigenBound`), within it up to the relative error `tol`
(:class:`ResponseBoundError` otherwise).

Times must be equally spaced (as in python-control); every method samples the same exact
solution.  Only the requested outputs (and, when asked for, the states) are stored, in time
chunks, so N = 10^6 vehicles with 100 chosen outputs never creates an N x len(timepts) array.

The dense work of a response (python-control's exponentials and steps for ``'dense'``, the
eigendecompositions behind the bounds and default times, SuperLU's kernels in the sparse
steps, the modal per-axis products of small axes) runs with one BLAS thread
(:mod:`lattice_control._threads`): these are many small or mid-sized LAPACK calls, which
every extra BLAS thread slows down on a machine shared with other work.  Per-axis products
of at least :data:`lattice_control._threads.LARGE_PRODUCT` multiply-adds keep every thread.
"""

import math
import numbers
import os
import warnings

import control as ct
import numpy as np

from . import _dynamics, _limits, _pade, _spectral
from ._display import FormationResponse
from ._progress import check_progress, progress_bar
# The solvers and their tuning live in _propagate; the names are read here by the dispatch
# below (and by the tests, as timeresp._solver etc.).
from ._axisproducts import _Gather, _ttm  # noqa: F401
from ._propagate import (DENSE_AUTO_MAX_CONDITION, MODAL_MAX_CONDITION, _BOUND_RTOL,  # noqa: F401
                         _METHODS, _DenseSolver, _EigenBound, _GrowthBound, _ModalSolver,
                         _SparseSolver, _separable_smallest_eigenvalue, _solver)
from ._resolve import resolve
from ._threads import small_dense_loop
from ._validation import (as_real_array, check_keywords, check_method, check_tol,
                          pop_alias, vehicle_subset)
from .exceptions import (LongRunWarning, MethodNotApplicableError, ResponseBoundError,
                         ResponseTooLargeError)
from .formation import Formation
from .statesp import DEFAULT_PADE_ORDER

__all__ = ['initial_response', 'step_response', 'forced_response', 'random_initial_state',
           'physical_positions', 'decay_horizon', 'MODAL_MAX_CONDITION', 'DENSE_AUTO_STATES',
           'DENSE_AUTO_MAX_CONDITION', 'MAX_MEMORY_FRACTION', 'LONG_RUN_SECONDS',
           'DEFAULT_GRID_SECONDS', 'PADE_WARN_RELATIVE', 'PadeError',
           'pade_error']


# DENSE_AUTO_STATES: 'auto' hands formations with at most this many states per spatial
# coordinate, which the structured method cannot take, to python-control (dense expm) when
# they are well conditioned, and the others to 'sparse'.  Read from _limits (the one place
# of every size limit), like the other size cut-offs of this module.
__getattr__ = _limits.forward(__name__, {'DENSE_AUTO_STATES': 'DENSE_AUTO_STATES'})

#: Largest fraction (dimensionless) of the memory available when a response is requested
#: (``MemAvailable`` of ``/proc/meminfo`` where it exists, else the physical memory from
#: ``os.sysconf``) that its estimated arrays may take, in bytes; larger requests are refused
#: before any work, since the operating system would otherwise kill the process or swap for
#: hours.  Three quarters leave room for the interpreter and the rest of the session.
MAX_MEMORY_FRACTION = 0.75

#: Estimated run time in seconds above which a response warns with :class:`LongRunWarning`
#: (an estimate from operation counts at an optimistic speed, so it fires only for runs that
#: are certainly long).
LONG_RUN_SECONDS = 60.0

#: The same for a time grid the user did not choose (no `timepts` array and no
#: `timepts_num`): python-control's rule gives up to 5000 times over ``log(1000) / sigma``,
#: which for a large, slowly decaying formation is minutes of work nobody asked for.
DEFAULT_GRID_SECONDS = 10.0

# Below this estimate (seconds) no progress bar is drawn by default: it would only flicker.
_PROGRESS_SECONDS = 1.0
# Memory assumed where the platform reports none (bytes).
_ASSUMED_MEMORY = 2 ** 34
# Multiply-adds per second assumed by the run-time estimate: faster than sparse products and
# elementwise updates run on one core, so the estimate is a lower bound.
_OPERATIONS_PER_SECOND = 2e9
_BOUND_FLOOR = 1e-250


#: A response of a delay formation warns when the H-infinity norm of ``G_exact - G_pade``
#: exceeds this fraction of the H-infinity norm of ``G_exact``.
PADE_WARN_RELATIVE = 1e-3


# ---------------------------------------------------------------------------------------------
# What is simulated: a formation and its model options
# ---------------------------------------------------------------------------------------------
def _every_model(formation):
    """Time responses handle every vehicle and controller model (delays by Pade)."""
    return True


def _model(sysdata, disturbance_vehicles=None, velocity_outputs=None, spatial_dim=None,
           pade_order=None, exact_delay=False):
    """The resolved model of `sysdata` (:mod:`lattice_control._resolve`), or None when it is
    a python-control system the package did not build (simulated by python-control).

    A formation with a delay is simulated as its Pade approximation of order `pade_order`
    (default :data:`DEFAULT_PADE_ORDER`), whose states the model then has, unless
    `exact_delay` (``method='structured'``): the delay equation itself, with the states
    ``p``, ``v`` (and ``a``) alone."""
    model = resolve(sysdata, name='sysdata', systems=(ct.InputOutputSystem,),
                    expected='a lattice_control.Formation or a python-control system',
                    disturbance_vehicles=disturbance_vehicles,
                    velocity_outputs=velocity_outputs, spatial_dim=spatial_dim,
                    models=_every_model, analysis='time responses')
    if model.foreign:
        return None
    formation = model.formation
    if formation.delay is not None and exact_delay:
        if pade_order is not None:
            raise ValueError(
                f"pade_order chooses the Pade state space of the delay, but method='structured' "
                f"solves the delay equation exactly: give one or the other, got "
                f"pade_order={pade_order!r}")
        model.pade_order = None
        model.exact_delay = True
        return model
    if formation.delay is not None and pade_order is None:
        pade_order = DEFAULT_PADE_ORDER
    model.pade_order = _dynamics.check_pade_order(formation, pade_order)
    return model


def _index_list(name, value, count):
    """`value` (an int or a sequence of ints) as an index array into 0..count-1."""
    array = np.asarray(value)
    if array.ndim > 1 or not (np.issubdtype(array.dtype, np.integer) or array.size == 0):
        raise TypeError(f"{name} must be an int or a sequence of ints, got {value!r}")
    array = array.reshape(-1).astype(np.int64)
    if array.size and (array.min() < -count or array.max() >= count):
        bad = array[(array < -count) | (array >= count)][0]
        raise ValueError(f"{name} must index the {count} available signals, got {int(bad)}")
    return np.where(array < 0, array + count, array)


def _select_outputs(model, output_indices, output_vehicles):
    """Rows of the model's outputs to return, and whether a single int index was given."""
    if output_indices is not None and output_vehicles is not None:
        raise TypeError("give output_indices or output_vehicles, not both")
    if output_vehicles is not None:
        vehicles = vehicle_subset('output_vehicles', output_vehicles, model.N)
        position = np.full(model.N, -1, dtype=np.int64)
        position[model.output_vehicles] = np.arange(model.n_outputs_per_coordinate)
        if np.any(position[vehicles] < 0):
            bad = int(vehicles[position[vehicles] < 0][0])
            raise ValueError(f"output_vehicles must be vehicles with outputs in this model, "
                             f"got vehicle {bad}")
        kinds = 2 if model.velocity else 1
        rows = [(c * kinds + kind) * model.n_outputs_per_coordinate + position[vehicles]
                for c in range(model.spatial_dim) for kind in range(kinds)]
        return np.concatenate(rows), False
    if output_indices is None:
        return np.arange(model.noutputs), False
    single = isinstance(output_indices, numbers.Integral)
    return _index_list('output_indices', output_indices, model.noutputs), single


# ---------------------------------------------------------------------------------------------
# Argument processing shared by the three responses
# ---------------------------------------------------------------------------------------------
def _time_vector(timepts, transpose, name='timepts'):
    """`timepts` as an equally spaced 1-D float array."""
    T = as_real_array(name, timepts)
    if transpose and T.ndim == 2 and T.shape[1] == 1:
        T = T.T
    if T.ndim == 2 and T.shape[0] == 1:
        T = T[0]
    if T.ndim != 1 or T.size < 1:
        raise ValueError(f"{name} must be a 1-D array of times, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        bad = int(np.flatnonzero(~np.isfinite(T))[0])
        raise ValueError(f"{name} must be finite times, got {name}[{bad}]={float(T[bad])!r}")
    if T.size > 1:
        dt = (T[-1] - T[0]) / (T.size - 1)
        if not dt > 0 or not np.allclose(np.diff(T), dt):
            raise ValueError(f"{name} must be increasing and equally spaced (as in "
                             "python-control), got unequal or non-increasing steps")
    return T


@small_dense_loop
def _default_timepts(model, tfinal, num, is_step):
    """python-control's default time vector, or its rule from bounds for large formations.

    Up to ``_limits.TIME_DEFAULT_DENSE_STATES`` states this is exactly python-control's choice
    (from a dense eigendecomposition).  Beyond, ``tfinal = log(1000) / sigma`` with ``sigma`` the
    decay rate of the slowest mode (python-control's rule for a decaying mode), and a step
    ``2 pi / (25 omega_max)`` (25 points per period of the fastest mode, bounded by
    Gershgorin), with python-control's clipping of the number of points to [100, 5000].
    """
    if model.nstates <= _limits.TIME_DEFAULT_DENSE_STATES:
        from control.timeresp import _default_time_vector
        return _default_time_vector(model.state_space(), N=num, tfinal=tfinal, is_step=is_step)
    formation = model.formation
    if not formation.is_classic:
        return _general_default_timepts(model, tfinal, num)
    damping = formation.damping
    if tfinal is None:
        sigma = _slowest_decay_rate(formation)
        if not sigma > 0:
            raise ValueError("timepts is required: this formation has a mode that does not "
                             "decay (it is not grounded), so no final time follows from it")
        tfinal = math.log(1000.0) / sigma
    if num is None:
        diagonal = formation.laplacian.diagonal()
        omega = max(math.sqrt(2.0 * float(diagonal.max())), float(damping.max()), 1e-300)
        num = int(np.clip(np.ceil(tfinal * 25 * omega / (2 * math.pi)) + 1, 100, 5000))
    return np.linspace(0.0, float(tfinal), int(num))


def _general_default_timepts(model, tfinal, num):
    """python-control's rule for a large formation of another model, from its sparse ``A``:
    the slowest decay rate (ARPACK near 0) and a step from the bound ``||A||_inf`` on the
    fastest mode."""
    import scipy.sparse.linalg as spla
    A = model.formation.state_matrix(pade_order=model.pade_order).tocsc()
    if tfinal is None:
        try:
            value = spla.eigs(A, k=1, sigma=0.0, return_eigenvectors=False)[0]
            sigma = float(-value.real)
        except (RuntimeError, spla.ArpackNoConvergence):
            sigma = 0.0
        if not sigma > 0:
            raise ValueError("timepts is required: this formation has a mode that does not "
                             "decay, so no final time follows from it")
        tfinal = math.log(1000.0) / sigma
    if num is None:
        omega = max(float(abs(A).sum(axis=1).max()), 1e-300)
        num = int(np.clip(np.ceil(tfinal * 25 * omega / (2 * math.pi)) + 1, 100, 5000))
    return np.linspace(0.0, float(tfinal), int(num))


def _slowest_decay_rate(formation):
    """Decay rate ``-Re(s)`` of the least stable closed-loop root (estimated if not modal)."""
    b0 = formation.uniform_damping
    if formation.is_separable and b0 is not None:
        if not formation.is_grounded:
            return 0.0
        lam = _separable_smallest_eigenvalue(formation)
        return float(_spectral.margin_from_eigenvalue(lam, b0))
    import scipy.sparse.linalg as spla
    try:
        value = spla.eigs(formation.state_matrix().tocsc(), k=1, sigma=0.0,
                          return_eigenvectors=False)[0]
    except (RuntimeError, spla.ArpackNoConvergence):  # singular A: an ungrounded formation
        return 0.0
    return float(-value.real)


def _final_time(timepts):
    """A final time given as a number: finite and > 0."""
    value = float(as_real_array('timepts', timepts))
    if not (math.isfinite(value) and value > 0):
        raise ValueError("timepts must be an array of times or a final time that is finite "
                         f"and > 0, got timepts={value!r}")
    return value


def _time_count(timepts_num):
    """`timepts_num` as an int >= 1 (integral floats accepted), or None."""
    if timepts_num is None:
        return None
    value = timepts_num
    if isinstance(value, numbers.Real) and not isinstance(value, (bool, numbers.Integral)) \
            and float(value).is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"timepts_num must be an integer >= 1 (the number of times), got "
                        f"timepts_num={timepts_num!r}")
    if value < 1:
        raise ValueError(f"timepts_num must be an integer >= 1 (the number of times), got "
                         f"timepts_num={timepts_num!r}")
    return int(value)


def _column_norms(Y):
    """``||Y[:, k]||_2`` for every column, overflow-safe and without a copy of `Y`."""
    norms = np.empty(Y.shape[1])
    step = max(1, 2 ** 20 // max(Y.shape[0], 1))
    for start in range(0, Y.shape[1], step):
        block = Y[:, start:start + step]
        scale = np.maximum(np.abs(block.max(axis=0, initial=0.0)),
                           np.abs(block.min(axis=0, initial=0.0)))
        scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
        with np.errstate(over='ignore', invalid='ignore'):
            norms[start:start + step] = scale * np.sqrt(((block / scale) ** 2).sum(axis=0))
    return norms


def _resolve_times(model, timepts, timepts_num, transpose, is_step, check=None):
    """The time vector; `check(count)` runs on the number of times before it is built."""
    num = _time_count(timepts_num)
    if getattr(model, 'exact_delay', False) and (timepts is None or np.ndim(timepts) == 0):
        raise ValueError(
            "method='structured' on a delay formation needs timepts as an array of equally "
            "spaced times whose step and the delay h are commensurate (h / step a ratio of "
            f"integers), got timepts={timepts!r}")
    if timepts is None or np.ndim(timepts) == 0:
        tfinal = None if timepts is None else _final_time(timepts)
        if check is not None and num is not None:
            check(num)
        T = _default_timepts(model, tfinal, num, is_step)
    else:
        T = _time_vector(timepts, transpose)
    if check is not None:
        check(T.size)
    return T


def _initial_state(model, initial_state, rng):
    """The full initial state (model state order) from a number, an array or ``'random'``."""
    if isinstance(initial_state, str):
        if initial_state != 'random':
            raise ValueError(f"Unknown value {initial_state!r} for initial_state; valid "
                             "options are a number, an array of the states, or 'random'")
        return _with_pade_states(model, _uniform_states(_physical_states(model),
                                                        np.random.default_rng(rng), 0.01))
    if rng is not None:
        raise ValueError("rng is used only with initial_state='random', got initial_state="
                         f"{initial_state!r}")
    x0 = as_real_array('initial_state', initial_state)
    physical = _physical_states(model)
    if x0.ndim == 0:
        return _with_pade_states(model, np.full(physical, float(x0)))
    if x0.shape in ((physical,), (physical, 1)) and physical != model.nstates:
        return _with_pade_states(model, x0.reshape(-1))
    if x0.shape not in ((model.nstates,), (model.nstates, 1)):
        extra = (f" or one per state without the Pade states ({physical})"
                 if physical != model.nstates else "")
        raise ValueError(f"initial_state must have one entry per state ({model.nstates})"
                         f"{extra}, got shape {x0.shape}")
    return x0.reshape(-1).copy()


def _physical_states(model):
    """States of the model without the Pade states of a delay (``p``, ``v``, ``a``)."""
    return len(_dynamics.state_kinds(model.formation)) * model.N * model.spatial_dim


def _with_pade_states(model, x0):
    """`x0` (states without Pade ones) with zero Pade states: a zero history of the
    delayed signals before ``t = 0``."""
    physical = _physical_states(model)
    if physical == model.nstates:
        return np.array(x0, dtype=float)
    per, full = physical // model.spatial_dim, model.nstates // model.spatial_dim
    out = np.zeros(model.nstates)
    for c in range(model.spatial_dim):
        out[full * c:full * c + per] = x0[per * c:per * (c + 1)]
    return out


def _uniform_states(nstates, generator, amplitude):
    return generator.uniform(-amplitude, amplitude, size=nstates)


def _inputs(model, inputs, T, transpose):
    """Inputs as a (ninputs, len(T)) array, or None when they are all zero."""
    U = as_real_array('inputs', inputs)
    n = T.size
    if U.ndim == 0:
        return None if U == 0 else np.full((model.ninputs, n), float(U))
    if transpose:
        U = U.T
    if U.ndim == 1 and model.ninputs == 1:
        U = U.reshape(1, -1)
    if U.shape != (model.ninputs, n):
        raise ValueError(f"inputs must have shape (ninputs, len(timepts)) = "
                         f"({model.ninputs}, {n}), got shape {U.shape}")
    return None if not np.any(U) else U


# ---------------------------------------------------------------------------------------------
# Requests: memory, run time, progress, and the check of the result
# ---------------------------------------------------------------------------------------------
def _available_memory():
    """Bytes of memory available now (Linux ``MemAvailable``, else physical, else assumed)."""
    try:
        with open('/proc/meminfo') as meminfo:
            for line in meminfo:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf('SC_PAGE_SIZE')) * int(os.sysconf('SC_PHYS_PAGES'))
    except (AttributeError, ValueError, OSError):
        return _ASSUMED_MEMORY


def _gib(nbytes):
    return f"{nbytes / 2 ** 30:.3g} GiB"


def _check_request(model, n, rows, keep, solver=None, h=0.0, traces=1, forced=False,
                   input_rows=0, default_grid=False):
    """Refuse a request whose memory estimate is too large; warn when it will run long.

    Called with the number of times `n` before the time vector exists, and again with the
    solver (its work arrays and operation count) before the simulation.
    """
    nrows = rows.size
    result = nrows * traces * n + input_rows * traces * n
    if keep:
        result += model.nstates * traces * n
    # One coordinate's solver rows (and states) exist beside the result while it is filled,
    # and control.TimeResponseData copies the result.
    transient = nrows * n + (model.nstates // model.spatial_dim * n if keep else 0)
    work = 0 if solver is None else solver.work_bytes(n, nrows, forced)
    needed = 8 * (2 * result + transient) + work
    available = _available_memory()
    limit = MAX_MEMORY_FRACTION * available
    if needed <= limit:
        _warn_long_run(model, n, nrows, solver, h, traces, forced, default_grid)
        return needed
    per_time = 8 * 3 * (nrows * traces + (model.nstates * traces if keep else 0))
    raise ResponseTooLargeError(
        f"this response needs about {_gib(needed)} ({nrows} outputs"
        + (f" x {traces} traces" if traces > 1 else "")
        + (f" and {model.nstates} states" if keep else "")
        + f" x {n} times: {_gib(8 * result)} for the result, and work arrays), more than "
        f"MAX_MEMORY_FRACTION = {MAX_MEMORY_FRACTION:g} of the {_gib(available)} available "
        f"({_gib(limit)}). Ask for less: fewer outputs with output_indices= or "
        "output_vehicles=, or fewer times (timepts or timepts_num; about "
        f"{max(1, int(limit // max(per_time, 1)))} times fit at these outputs)"
        + (", return_states=False" if keep else "")
        + (", fewer traces with input_indices=" if traces > 1 else ""))


def _estimated_seconds(model, n, nrows, solver, h, traces=1, forced=False):
    """A lower bound on the run time of a response (operation counts at an optimistic speed)."""
    coordinates = model.spatial_dim * traces
    return coordinates * solver.operations(n, h, nrows, forced) / _OPERATIONS_PER_SECOND


def _warn_long_run(model, n, nrows, solver, h, traces, forced, default_grid=False):
    if solver is None:
        return
    seconds = _estimated_seconds(model, n, nrows, solver, h, traces, forced)
    limit = DEFAULT_GRID_SECONDS if default_grid else LONG_RUN_SECONDS
    if seconds > limit:
        advice = {'sparse': "fewer or shorter time steps (the sparse method takes about "
                            "||h A||_1 matrix products per step of length h)",
                  'structured': "fewer times or fewer outputs",
                  'dense': "method='sparse' or 'structured'"}[solver.name]
        grid = (f" on the default time grid up to t={h * (n - 1):.3g} (python-control's rule "
                "for the slowest mode)" if default_grid else "")
        name = 'DEFAULT_GRID_SECONDS' if default_grid else 'LONG_RUN_SECONDS'
        choose = "choose timepts or timepts_num, or " if default_grid else ""
        warnings.warn(
            f"this response is estimated to take at least {seconds:.3g} s ({n} times, N="
            f"{model.N} vehicles, method={solver.name!r}{grid}), more than {name} = "
            f"{limit:g}; {choose}consider {advice}", LongRunWarning, stacklevel=4)


def _response_bar(model, solver, T, nrows, progress, title, traces=1, forced=False):
    """The progress bar of one response: ``spatial_dim * traces * len(T)`` times in all."""
    if progress is None and _estimated_seconds(model, T.size, nrows, solver, _step(T), traces,
                                               forced) < _PROGRESS_SECONDS:
        progress = False
    return progress_bar(model.spatial_dim * traces * T.size, title, progress, unit='time')


def _check_response(solver, T, x0, U, disturbance, outputs, states):
    """Raise unless one coordinate's response is finite and within the growth bound."""
    data = outputs if states is None else (states,)
    if not any(part.size for part in data):
        return
    norms = np.zeros(T.size)
    for part in data:
        if part.size:
            norms = np.hypot(norms, _column_norms(part))
    finite = np.isfinite(norms)
    alternative = ("; use method='sparse', whose componentwise-accurate steps keep "
                   "ill-conditioned formations accurate" if solver.name != 'sparse' else
                   "; no method is more accurate for this formation (use fewer or shorter "
                   "time steps)")
    if not np.all(finite):
        k = int(np.flatnonzero(~finite)[0])
        raise ResponseBoundError(
            f"method={solver.name!r} produced non-finite values at t={T[k]:.6g}"
            + alternative)
    bound = solver.bound
    if bound is None:
        return
    log_bound = bound.log_bound(T, x0, U, disturbance)
    scale = float(np.linalg.norm(x0))
    if U is not None:
        scale += float(np.abs(U).max())
    with np.errstate(divide='ignore'):
        log_norms = np.log(norms)
        allowed = np.logaddexp(log_bound + math.log1p(getattr(solver, 'tol', _BOUND_RTOL)),
                               math.log(_BOUND_FLOOR) + math.log(scale) if scale > 0
                               else -np.inf)
    excess = log_norms - allowed
    if np.any(excess > 0):
        k = int(np.argmax(excess))
        raise ResponseBoundError(
            f"method={solver.name!r} returned ||x(t)||_2 >= {norms[k]:.3g} at t={T[k]:.6g}, "
            f"but the exact response is at most {math.exp(min(log_bound[k], 709.0)):.3g} "
            f"there (bound exp({log_bound[k]:.4g}) from {bound.description}, condition "
            f"number exp({bound.log_condition:.4g})): the computation lost accuracy"
            + alternative)


def _simulate(model, solver, T, x0, U, rows, keep_states, tick=None):
    """Outputs `rows` (and all states if `keep_states`) for full-model x0 and inputs U.

    `tick(count)` is called as times are finished (``T.size`` per coordinate).
    """
    Ds, nd = model.spatial_dim, model.n_inputs_per_coordinate
    n1 = model.nstates // Ds                # states of one coordinate
    Y = X = None
    for c in range(Ds):
        x0c = x0[n1 * c:n1 * (c + 1)]
        Uc = None if U is None else U[nd * c:nd * (c + 1)]
        if Uc is not None and not np.any(Uc):
            Uc = None
        mine = model.out_coord[rows] == c
        if (not np.any(x0c) and Uc is None) or (not np.any(mine) and not keep_states):
            if tick is not None:
                tick(T.size)             # at rest, or nothing of it is asked for
            continue
        kinds, vehicles = model.out_kind[rows[mine]], model.out_vehicle[rows[mine]]
        pos_v, pos_at = np.unique(vehicles[kinds == 0], return_inverse=True)
        vel_v, vel_at = np.unique(vehicles[kinds == 1], return_inverse=True)
        Yp, Yv, Xc = solver.solve(T, x0c, Uc, model.disturbance_vehicles, pos_v, vel_v,
                                  keep_states, tick)
        _check_response(solver, T, x0c, Uc, model.disturbance_vehicles, (Yp, Yv), Xc)
        if Ds == 1 and not vel_v.size and np.array_equal(pos_at.reshape(-1),
                                                         np.arange(rows.size)):
            return Yp, Xc                # the rows are the solver's, in order: no copies
        if Y is None:
            Y = np.zeros((rows.size, T.size))
        where = np.flatnonzero(mine)
        Y[where[kinds == 0]] = Yp[pos_at.reshape(-1)]
        Y[where[kinds == 1]] = Yv[vel_at.reshape(-1)]
        if keep_states:
            if X is None:
                X = np.zeros((model.nstates, T.size))
            X[n1 * c:n1 * (c + 1)] = Xc
    if Y is None:
        Y = np.zeros((rows.size, T.size))
    if keep_states and X is None:
        X = np.zeros((model.nstates, T.size))
    return Y, X


def _step(T):
    return float(T[1] - T[0]) if T.size > 1 else 0.0


def _is_default_grid(timepts, timepts_num):
    """Whether the package chooses the times (no array of times and no number of them)."""
    return (timepts is None or np.ndim(timepts) == 0) and timepts_num is None


def _states(X, Y):
    """States for TimeResponseData: an empty (0, ...) array when they were not kept.

    python-control's ``resp.states`` fails on None; an empty array keeps it, ``to_pandas``
    and ``plot`` working.
    """
    return np.zeros((0,) + Y.shape[1:]) if X is None else X


def _keep_states(model, return_states, subset):
    """Store states when asked, or (as python-control does) for dense-sized full models."""
    return bool(return_states) or (not subset and model.nstates <= _limits.DENSE_MAX_STATES)


# ---------------------------------------------------------------------------------------------
# The cost of the Pade approximation of a delay
# ---------------------------------------------------------------------------------------------
class PadeError(tuple):
    """``(error, relative, frequency, how)``: what the Pade approximation of a delay costs.

    Attributes
    ----------
    error : float
        ``||G_exact - G_pade||_inf``, the H-infinity norm of the difference of the position
        transfers ``G_we = M(s)^{-1} n(s)`` with the exact delay and with its Pade
        approximation (all disturbances to all position errors).
    relative : float
        `error` over ``||G_exact||_inf``.
    frequency : float
        Where the difference peaks (rad/s).
    how : str
        ``'modes'`` (largest over the modes of a symmetric formation: ``max_w max_lambda
        |n/chi - n/chi_pade|``, which is the H-infinity norm there), ``'dense'`` (largest
        singular value of the N x N difference on the frequency grid).
    """

    __slots__ = ()

    def __new__(cls, error, relative, frequency, how):
        return super().__new__(cls, (float(error), float(relative), float(frequency), how))

    error = property(lambda self: self[0])
    relative = property(lambda self: self[1])
    frequency = property(lambda self: self[2])
    how = property(lambda self: self[3])

    def __repr__(self):
        return (f"PadeError(error={self.error:.3g}, relative={self.relative:.3g}, "
                f"frequency={self.frequency:.4g}, how={self.how!r})")


def pade_error(formation, pade_order=None):
    """The H-infinity norm of ``G_exact - G_pade`` of a formation with a delay.

    What a time response of a delay formation costs: it simulates the Pade approximation of
    order `pade_order` of ``e^{-s h}`` on every delayed measurement
    (:func:`lattice_control.formation_to_ss`), whose position transfer ``G_pade`` differs
    from the exact ``G_we`` (:mod:`lattice_control._dynamics`).  For zero initial states (a
    zero history) and any disturbance ``w`` of finite energy, the position errors of the
    two differ by at most ``error * ||w||_2`` in energy: ``||e_exact - e_pade||_2 <=
    ||G_exact - G_pade||_inf ||w||_2``, on every subset of the vehicles' inputs and
    outputs.  (A step or an initial condition is not of finite energy: the bound speaks of
    the transfer, and the responses then differ by the same order, not within it.)  The
    bound needs both loops stable (:func:`lattice_control.stability_margin` > 0); for an
    unstable formation the number is the peak of the difference on the imaginary axis and
    bounds nothing.

    Parameters
    ----------
    formation : Formation
        A formation with a delay.
    pade_order : int, optional
        Default :data:`DEFAULT_PADE_ORDER`.

    Returns
    -------
    PadeError
        ``(error, relative, frequency, how)``.

    Notes
    -----
    Both transfers are evaluated on a logarithmic frequency grid (80 points per decade,
    from ``1e-3`` below the slowest mode and ``1/h`` to ``1e3`` above the fastest), and the
    largest is refined between its neighbours: a sampled maximum, a lower estimate of the
    supremum to the grid's resolution.  A symmetric formation whose modes decouple
    (:func:`lattice_control._dynamics.modal_model`) is computed mode by mode,
    ``max_w max_lambda |n/chi - n/chi_pade|``, over its exact spectrum
    (:func:`lattice_control._modal.spectrum_maximum`: any N); other formations of at most
    48 vehicles from the largest singular value of the dense N x N difference.

    Examples
    --------
    The error falls fast with the order (one vehicle behind its leader, ``chi = s^2 + b s +
    k e^{-s h}``), and the reported norm is that of the scalar difference, evaluated here
    on a fine grid:

    >>> import numpy as np
    >>> import control as ct
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation(2, k0=1.0, b0=1.5, delay=0.3)
    >>> [f"{lc.pade_error(f, r).error:.1e}" for r in (1, 2, 4)]
    ['1.6e-03', '1.8e-05', '1.2e-06']
    >>> w = np.geomspace(1e-3, 1e3, 200001); s = 1j * w
    >>> num, den = ct.pade(0.3, 2)
    >>> R = np.polyval(num, s) / np.polyval(den, s)
    >>> ref = np.abs(1 / (s * s + 1.5 * s + np.exp(-0.3 * s)) - 1 / (s * s + 1.5 * s + R)).max()
    >>> bool(abs(lc.pade_error(f, 2).error - ref) < 1e-6 * ref)
    True
    """
    if not isinstance(formation, Formation):
        raise TypeError(f"formation must be a lattice_control.Formation, got "
                        f"{type(formation).__name__}")
    if formation.delay is None:
        raise ValueError("pade_error needs a formation with a delay (delay=h > 0); this one "
                         "has none, and its state space is exact")
    order = _dynamics.check_pade_order(
        formation, DEFAULT_PADE_ORDER if pade_order is None else pade_order)
    delay = formation.delay
    modal = _dynamics.modal_model(formation)
    if modal is not None and (_pade._symmetric_axes(formation)
                              or formation.N > _limits.TIME_PADE_DENSE_VEHICLES):
        return PadeError(*_pade._modal_pade_error(formation, modal, delay, order))
    if formation.N > _limits.TIME_PADE_DENSE_VEHICLES:
        raise MethodNotApplicableError(
            f"the Pade error of a formation whose modes do not decouple is computed densely, "
            f"up to {_limits.TIME_PADE_DENSE_VEHICLES} vehicles; this one has N={formation.N}. Use "
            "uniform damping and lag and velocity gains proportional to the position gains "
            "(structured modes), or a smaller formation")
    return PadeError(*_pade._dense_pade_error(formation, delay, order))


def _attach_pade_error(response, model):
    """Store the Pade order and error of a delay formation's response (and warn if large)."""
    if model.pade_order is None:
        return response
    try:
        error = pade_error(model.formation, model.pade_order)
    except MethodNotApplicableError:
        error = None
    response.pade_order = model.pade_order
    response.pade_error = error
    if error is not None and error.relative > PADE_WARN_RELATIVE:
        warnings.warn(
            f"the Pade approximation of order {model.pade_order} of the delay "
            f"h={model.formation.delay:g} changes the formation's transfer by "
            f"||G_exact - G_pade||_inf = {error.error:.3g} ({error.relative:.3g} of "
            f"||G_exact||_inf, at w={error.frequency:.3g} rad/s): increase pade_order",
            UserWarning, stacklevel=3)
    return response


# ---------------------------------------------------------------------------------------------
# Public functions
# ---------------------------------------------------------------------------------------------
def random_initial_state(sysdata, rng=None, amplitude=0.01, *, spatial_dim=None):
    """The paper's random initial condition: every position and velocity error uniform.

    Section "Simulations" draws each vehicle's initial position and velocity error from the
    uniform distribution on ``[-0.01, 0.01]``.  The draw is one call
    ``np.random.default_rng(rng).uniform(-amplitude, amplitude, nstates)`` in state order
    (all ``p[i]``, then all ``v[i]``, coordinate by coordinate), so a seed reproduces it.
    With an actuator lag the states ``a[i]`` after ``v[i]`` are drawn too; the Pade states
    of a delay are not states of the formation and are not drawn (the time responses start
    them at zero).

    Parameters
    ----------
    sysdata : Formation or control.StateSpace
        A formation (with `spatial_dim` coordinates) or any state-space system (every state
        is drawn).
    rng : None, int or numpy.random.Generator, optional
        Seed or generator, passed to ``np.random.default_rng``.
    amplitude : float, optional
        Half-width of the interval (default 0.01, the paper's).
    spatial_dim : int, optional
        Only for a Formation: the number of spatial coordinates (default 1).

    Returns
    -------
    ndarray, shape (nstates,)

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((6, 5), k0=0.01, b0=0.05)
    >>> x0 = lc.random_initial_state(f, rng=1234)
    >>> x0.shape, bool(np.abs(x0).max() <= 0.01)
    ((50,), True)
    >>> bool(np.array_equal(x0, lc.random_initial_state(f.to_ss(), rng=1234)))
    True
    """
    amplitude = float(amplitude)
    if not (np.isfinite(amplitude) and amplitude >= 0):
        raise ValueError(f"amplitude must be finite and >= 0, got amplitude={amplitude!r}")
    model = resolve(sysdata, name='sysdata',
                    expected='a lattice_control.Formation or a StateSpace',
                    spatial_dim=spatial_dim, models=_every_model,
                    analysis='random_initial_state')
    return _uniform_states(model.nstates, np.random.default_rng(rng), amplitude)


def _foreign_initial_state(sys, initial_state, rng):
    if isinstance(initial_state, str) and initial_state == 'random':
        return _uniform_states(sys.nstates, np.random.default_rng(rng), 0.01)
    if rng is not None:
        raise ValueError("rng is used only with initial_state='random'")
    return initial_state


def _check_foreign(sysdata, requested, method, **given):
    """Refuse what only a formation has (named options, methods other than python-control's)."""
    names = [name for name, value in given.items() if value is not None]
    if names:
        raise TypeError(f"{', '.join(names)} need a lattice_control Formation or a StateSpace "
                        f"built by lattice_control, got the system {sysdata.name!r}")
    if method not in ('auto', 'dense'):
        raise ValueError(f"method={requested!r} needs a formation; python-control "
                         "systems use method='auto' or 'dense'")


def initial_response(sysdata, timepts=None, initial_state=0, output_indices=None,
                     timepts_num=None, params=None, transpose=False, return_states=False,
                     squeeze=None, *, output_vehicles=None, method='auto', tol=1e-6,
                     rng=None, velocity_outputs=None, spatial_dim=None, progress=None,
                     pade_order=None, **kwargs):
    """Initial-condition response of a formation (python-control's ``initial_response``).

    Parameters
    ----------
    sysdata : Formation, control.StateSpace, or list of these
        A formation (model options below), a ``StateSpace`` built by
        :func:`formation_to_ss` (options recovered from it), or any python-control system
        (passed to ``control.initial_response``).
    timepts (or T) : array_like or float, optional
        Equally spaced times, or the final time.  By default python-control's choice (for
        large formations its rule applied to bounds of the spectrum; see Notes).
    initial_state (or X0) : array_like, float or 'random', optional
        Initial state in state order (``p`` then ``v``), a number for every state, or
        ``'random'`` for the paper's draw (:func:`random_initial_state`, seeded by `rng`).
    output_indices (or output) : int or sequence of int, optional
        Outputs to return (indices into the model's outputs).
    timepts_num (or T_num) : int, optional
        Number of times when `timepts` is not an array.
    params : dict, optional
        Stored in the response (linear models have no parameters).
    transpose : bool, optional
        Time first, as in python-control.
    return_states (or return_x) : bool, optional
        Also store all states (else only for formations of at most ``DENSE_MAX_STATES`` states
        without an output subset, as python-control does) and return them when the result is
        unpacked as a tuple.
    squeeze : bool, optional
        As in python-control.
    output_vehicles : sequence of int, optional
        Return only these vehicles' outputs (every coordinate; ``e`` then ``edot``);
        alternative to `output_indices` for large formations.
    method : {'auto', 'structured', 'sparse', 'dense'}, optional
        See the module docstring (``'modal'`` is an alias of ``'structured'``; for a delay
        formation whose modes decouple, ``'structured'`` solves the delay exactly and
        `timepts` must be an array whose step and the delay are commensurate).
    tol : float, optional
        Relative error, in ``(0, 1)``, accepted beyond the rigorous growth bound of the exact
        response when the result is checked (default ``1e-6``; see the module docstring).
        Every method samples the exact solution to rounding (the sparse Taylor steps use
        Al-Mohy and Higham's parameters for double precision), so `tol` changes the check,
        not the computation.
    rng : None, int or numpy.random.Generator, optional
        Seed for ``initial_state='random'``.
    velocity_outputs, spatial_dim : optional
        Model options of :func:`formation_to_ss`, for a Formation only.
    progress : None, bool or callable, optional
        A tqdm bar over the times (a widget in Jupyter): None (default) shows it in
        interactive sessions for runs estimated to take more than a second, True always,
        False never; a callable is called as ``progress(done, total)`` (times finished, over
        all spatial coordinates and traces) instead.
    pade_order : int, optional
        For a formation with a delay only: the order of the Pade approximation simulated
        (default :data:`lattice_control.DEFAULT_PADE_ORDER`; see the module docstring).
        `initial_state` may then give every state or only ``p``, ``v`` (and ``a``), the
        Pade states starting at zero.

    Returns
    -------
    control.TimeResponseData
        With ``pade_order`` and ``pade_error`` (:class:`PadeError`) for a delay formation
        (None otherwise).

    Raises
    ------
    TypeError
        For an unrecognized keyword (python-control's ``unrecognized keyword(s)``), or an
        option and its alias both given.
    ValueError
        For an unknown `method`, a `tol` outside ``(0, 1)``, invalid times (a final time that
        is not finite and > 0, `timepts_num` < 1, unequal steps);
        :class:`MethodNotApplicableError` when `method` cannot treat the formation;
        :class:`ResponseTooLargeError` before any work when the request needs more than
        :data:`MAX_MEMORY_FRACTION` of the available memory.
    ResponseBoundError
        When the computed response is not finite or violates the growth bound of the exact
        response (see the module docstring); the message names the method to use instead.

    Warns
    -----
    LongRunWarning
        Before any work, when the run is estimated to take more than
        :data:`LONG_RUN_SECONDS`, or more than :data:`DEFAULT_GRID_SECONDS` on a default time
        grid (no `timepts` array and no `timepts_num`); the message gives the estimate and
        what to ask for instead.

    Notes
    -----
    The paper's figures simulate ``N = 25`` and ``N = 225`` vehicles with ``k0 = 0.01`` and
    ``b0 = 0.05`` from the random initial condition over a few thousand seconds.

    Examples
    --------
    One vehicle tied to its leader with critical damping ``b = 2 sqrt(k)`` has the closed form
    ``p(t) = (p0 + (v0 + a p0) t) exp(-a t)``, ``a = b / 2``:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> lat = lc.Lattice(2)
    >>> one = lc.Formation(lat, lc.Gains(lat, 0.25, 0.25, 1.0))   # k = 0.25, b = 1
    >>> t = np.linspace(0, 20, 41)
    >>> resp = lc.initial_response(one, t, [1.0, 0.0])
    >>> bool(np.allclose(resp.outputs, (1 + 0.5 * t) * np.exp(-0.5 * t), rtol=1e-13))
    True

    The modal solution of the paper's 16 x 15 formation equals python-control's:

    >>> import numpy as np
    >>> import control as ct
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((16, 15), k0=0.01, b0=0.05, eps=0.001)
    >>> t = np.linspace(0, 2000, 201)
    >>> resp = lc.initial_response(f, t, initial_state='random', rng=1234)
    >>> ref = ct.initial_response(f.to_ss(), t, lc.random_initial_state(f, rng=1234))
    >>> bool(np.allclose(resp.outputs, ref.outputs, rtol=0, atol=1e-12))
    True
    >>> resp.output_labels[:2], resp.states.shape
    (['e[0]', 'e[1]'], (450, 201))

    Chosen outputs of a million vehicles:

    >>> big = lc.lattice_formation((1001, 1000), k0=0.01, b0=0.05)
    >>> x0 = np.zeros(2 * big.N); x0[0] = 0.01
    >>> lc.initial_response(big, [0, 1, 2], x0, output_vehicles=[0, 1]).outputs.shape
    (2, 3)

    Relative velocity feedback with an actuator lag, against the exponential of the ``A``
    assembled from its Laplacian (``p' = v``, ``v' = a``, ``tau a' = -L (p + b v) - a``):

    >>> import scipy.linalg as sla
    >>> f = lc.lattice_formation(4, k0=1.0, b0=0.5, velocity='relative', lag=0.2)
    >>> L, I, Z = f.laplacian.toarray(), np.eye(3), np.zeros((3, 3))
    >>> A = np.block([[Z, I, Z], [Z, Z, I], [-L / 0.2, -0.5 * L / 0.2, -I / 0.2]])
    >>> x0 = np.r_[1.0, 0, 0, 0, 0, 0, 0, 0, 0]
    >>> resp = lc.initial_response(f, [0, 1, 2], x0, return_states=True)
    >>> bool(np.allclose(resp.states[:, 2], sla.expm(2 * A) @ x0, rtol=0, atol=1e-12))
    True
    >>> resp.state_labels[6:]
    ['a[0]', 'a[1]', 'a[2]']

    A delay is simulated through its Pade approximation, whose cost comes with the result:

    >>> d = lc.lattice_formation(4, k0=1.0, b0=1.0, delay=0.1)
    >>> resp = lc.step_response(d, np.linspace(0, 10, 101))
    >>> resp.pade_order, resp.pade_error.relative < 1e-6
    (6, True)
    """
    T_ = pop_alias(kwargs, 'timepts', 'T', timepts)
    X0 = pop_alias(kwargs, 'initial_state', 'X0', initial_state, 0)
    output = pop_alias(kwargs, 'output_indices', 'output', output_indices)
    return_x = pop_alias(kwargs, 'return_states', 'return_x', return_states, False)
    T_num = pop_alias(kwargs, 'timepts_num', 'T_num', timepts_num)
    check_keywords(kwargs)
    check_progress(progress)
    requested, method = method, check_method(method, _METHODS)
    tol = check_tol(tol)
    if isinstance(sysdata, (list, tuple)):
        return ct.TimeResponseList([initial_response(
            sys, T_, X0, output, T_num, params, transpose, return_x, squeeze,
            output_vehicles=output_vehicles, method=method, tol=tol, rng=rng,
            velocity_outputs=velocity_outputs, spatial_dim=spatial_dim, progress=progress,
            pade_order=pade_order) for sys in sysdata])
    model = _model(sysdata, None, velocity_outputs, spatial_dim, pade_order,
                   exact_delay=method == 'structured')
    if model is None:
        _check_foreign(sysdata, requested, method, output_vehicles=output_vehicles,
                       pade_order=pade_order)
        return ct.initial_response(sysdata, T_, _foreign_initial_state(sysdata, X0, rng),
                                   output, T_num, params, transpose, return_x, squeeze)
    rows, single = _select_outputs(model, output, output_vehicles)
    keep = _keep_states(model, return_x, output is not None or output_vehicles is not None)
    T = _resolve_times(model, T_, T_num, transpose, is_step=False,
                       check=lambda n: _check_request(model, n, rows, keep))
    x0 = _initial_state(model, X0, rng)
    solver = _solver(model, method, tol)
    _check_request(model, T.size, rows, keep, solver, _step(T),
                   default_grid=_is_default_grid(T_, T_num))
    with _response_bar(model, solver, T, rows.size, progress, 'initial response') as bar:
        Y, X = _simulate(model, solver, T, x0, None, rows, keep, bar.update)
    issiso = single or (model.noutputs == 1 and model.ninputs == 1)
    return _attach_pade_error(FormationResponse(
        T, Y, _states(X, Y), None, params=params, issiso=issiso,
        output_labels=[model.output_label(r) for r in rows], input_labels=None,
        state_labels=model.state_labels if keep else None, sysname=model.name,
        title="Initial response for " + model.name, trace_types=['initial'],
        transpose=transpose, return_x=return_x, squeeze=squeeze), model)


def forced_response(sysdata, timepts=None, inputs=0., initial_state=0., transpose=False,
                    params=None, interpolate=False, return_states=None, squeeze=None, *,
                    output_indices=None, output_vehicles=None, method='auto', tol=1e-6,
                    rng=None, disturbance_vehicles=None, velocity_outputs=None,
                    spatial_dim=None, progress=None, pade_order=None, **kwargs):
    """Response to disturbances ``w(t)`` on chosen vehicles (python-control's ``forced_response``).

    The disturbances are linear between the given times (python-control's first-order hold),
    and every method computes the exact response of that input.

    Parameters
    ----------
    sysdata : Formation, control.StateSpace, or list of these
        As in :func:`initial_response`.
    timepts (or T) : array_like
        Equally spaced times (required).
    inputs (or U) : array_like or float, optional
        ``w`` with shape (ninputs, len(timepts)): one row per disturbed vehicle (and
        coordinate), in the order of the model's input labels ``w[i]``; a number applies to
        every input at all times.
    initial_state (or X0) : array_like, float or 'random', optional
        As in :func:`initial_response`.
    transpose, params, squeeze : optional
        As in python-control.
    interpolate : bool, optional
        Accepted for python-control compatibility (no effect in continuous time).
    return_states (or return_x) : bool, optional
        As in :func:`initial_response`.
    output_indices : int or sequence of int, optional
        Outputs to return (an addition to python-control's signature).
    output_vehicles : sequence of int, optional
        Return only these vehicles' outputs.
    method : {'auto', 'structured', 'sparse', 'dense'}, optional
        As in :func:`initial_response`.
    tol : float, optional
        As in :func:`initial_response`.
    rng : optional
        Seed for ``initial_state='random'``.
    disturbance_vehicles, velocity_outputs, spatial_dim : optional
        Model options of :func:`formation_to_ss`, for a Formation only:
        `disturbance_vehicles` chooses the vehicles whose ``w_i`` are inputs.
    progress : None, bool or callable, optional
        As in :func:`initial_response`.

    Returns
    -------
    control.TimeResponseData

    Raises
    ------
    ValueError, ResponseBoundError
        As in :func:`initial_response`.

    Warns
    -----
    LongRunWarning
        As in :func:`initial_response`.

    Examples
    --------
    A sinusoidal disturbance on vehicle 0 of a 2-D formation, against python-control:

    >>> import numpy as np
    >>> import control as ct
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((5, 4), k0=1.0, b0=0.5)
    >>> t = np.linspace(0, 20, 401)
    >>> w = np.sin(t)[None, :]
    >>> resp = lc.forced_response(f, t, w, disturbance_vehicles=[0], method='structured')
    >>> ref = ct.forced_response(f.to_ss(disturbance_vehicles=[0]), t, w)
    >>> bool(np.allclose(resp.outputs, ref.outputs, rtol=0, atol=1e-10))
    True
    >>> resp.input_labels
    ['w[0]']
    """
    T_ = pop_alias(kwargs, 'timepts', 'T', timepts)
    U_ = pop_alias(kwargs, 'inputs', 'U', inputs, 0.)
    X0 = pop_alias(kwargs, 'initial_state', 'X0', initial_state, 0.)
    return_x = pop_alias(kwargs, 'return_states', 'return_x', return_states)
    check_keywords(kwargs)
    check_progress(progress)
    requested, method = method, check_method(method, _METHODS)
    tol = check_tol(tol)
    if isinstance(sysdata, (list, tuple)):
        return ct.TimeResponseList([forced_response(
            sys, T_, U_, X0, transpose, params, interpolate, return_x, squeeze,
            output_indices=output_indices, output_vehicles=output_vehicles, method=method,
            tol=tol, rng=rng, disturbance_vehicles=disturbance_vehicles,
            velocity_outputs=velocity_outputs, spatial_dim=spatial_dim, progress=progress,
            pade_order=pade_order) for sys in sysdata])
    model = _model(sysdata, disturbance_vehicles, velocity_outputs, spatial_dim, pade_order,
                   exact_delay=method == 'structured')
    if model is None:
        _check_foreign(sysdata, requested, method, output_vehicles=output_vehicles,
                       pade_order=pade_order)
        response = ct.forced_response(sysdata, T_, U_, _foreign_initial_state(sysdata, X0, rng),
                                      transpose, params, interpolate, return_x, squeeze)
        if output_indices is None:
            return response
        rows = _index_list('output_indices', output_indices, sysdata.noutputs)
        return ct.TimeResponseData(
            response.t, response.y[rows], response.x, response.u, params=params,
            issiso=isinstance(output_indices, numbers.Integral) and sysdata.ninputs == 1,
            output_labels=[sysdata.output_labels[r] for r in rows],
            input_labels=sysdata.input_labels, state_labels=sysdata.state_labels,
            sysname=sysdata.name, title=response.title, trace_types=['forced'],
            transpose=transpose, return_x=response.return_x, squeeze=squeeze)
    if T_ is None:
        raise ValueError("timepts is required for a continuous-time forced response (as in "
                         "python-control)")
    T = _time_vector(T_, transpose)
    rows, single = _select_outputs(model, output_indices, output_vehicles)
    keep = _keep_states(model, return_x,
                        output_indices is not None or output_vehicles is not None)
    # The returned inputs: the caller's array, or one built from a number.
    _check_request(model, T.size, rows, keep, input_rows=model.ninputs)
    U = _inputs(model, U_, T, transpose)
    x0 = _initial_state(model, X0, rng)
    solver = _solver(model, method, tol)
    _check_request(model, T.size, rows, keep, solver, _step(T), forced=U is not None,
                   input_rows=model.ninputs)
    with _response_bar(model, solver, T, rows.size, progress, 'forced response',
                       forced=U is not None) as bar:
        Y, X = _simulate(model, solver, T, x0, U, rows, keep, bar.update)
    inputs_out = np.zeros((model.ninputs, T.size)) if U is None else U
    issiso = (single and model.ninputs == 1) or (model.noutputs == 1 and model.ninputs == 1)
    return _attach_pade_error(FormationResponse(
        T, Y, _states(X, Y), inputs_out, params=params, issiso=issiso,
        output_labels=[model.output_label(r) for r in rows], input_labels=model.input_labels,
        state_labels=model.state_labels if keep else None, sysname=model.name,
        plot_inputs=True, title="Forced response for " + model.name, trace_types=['forced'],
        transpose=transpose, return_x=bool(return_x), squeeze=squeeze), model)


def step_response(sysdata, timepts=None, initial_state=0., input_indices=None,
                  output_indices=None, timepts_num=None, transpose=False, return_states=False,
                  squeeze=None, params=None, *, vehicles=None, output_vehicles=None,
                  method='auto', tol=1e-6, rng=None, disturbance_vehicles=None,
                  velocity_outputs=None, spatial_dim=None, progress=None, pade_order=None,
                  **kwargs):
    """Response to unit step disturbances (python-control's ``step_response``, and one more).

    Two meanings of "a disturbance step on chosen vehicles":

    * python-control's (default, or with `input_indices`): one trace per input; trace ``j``
      steps input ``j`` alone (``w_j = 1``, every other ``w = 0``).  Outputs are
      (noutputs, ntraces, len(timepts)).
    * ``vehicles=[...]``: one trace in which ``w_i = 1`` on all listed vehicles at once (in
      every spatial coordinate) and 0 elsewhere, e.g. a gust hitting part of the formation.
      The result is shaped like a forced response: outputs (noutputs, len(timepts)) and the
      applied inputs in ``resp.inputs``.

    Parameters
    ----------
    sysdata : Formation, control.StateSpace, or list of these
    timepts (or T) : array_like or float, optional
        As in :func:`initial_response`.
    initial_state (or X0) : array_like, float or 'random', optional
    input_indices (or input) : int or sequence of int, optional
        Inputs to step, one trace each (python-control accepts a single int).
    output_indices (or output) : int or sequence of int, optional
    timepts_num (or T_num) : int, optional
    transpose, return_states (or return_x), squeeze, params : optional
        As in python-control.
    vehicles : sequence of int, optional
        Step all these vehicles' disturbances together (must be disturbance vehicles of the
        model); excludes `input_indices`.
    output_vehicles, method, tol, rng : optional
        As in :func:`forced_response`.
    disturbance_vehicles, velocity_outputs, spatial_dim : optional
        As in :func:`forced_response`.
    progress : None, bool or callable, optional
        As in :func:`initial_response` (one bar over all traces).

    Returns
    -------
    control.TimeResponseData

    Raises
    ------
    ValueError, ResponseBoundError
        As in :func:`initial_response`.

    Warns
    -----
    LongRunWarning
        As in :func:`initial_response`.

    Examples
    --------
    python-control's per-input traces, and a simultaneous step on two vehicles (the sum of
    their traces, by linearity):

    >>> import numpy as np
    >>> import control as ct
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((4, 3), k0=1.0, b0=1.0)
    >>> t = np.linspace(0, 30, 301)
    >>> each = lc.step_response(f, t)
    >>> ref = ct.step_response(f.to_ss(), t)
    >>> bool(np.allclose(each.outputs, ref.outputs, rtol=0, atol=1e-10))
    True
    >>> both = lc.step_response(f, t, vehicles=[0, 4])
    >>> both.outputs.shape
    (9, 301)
    >>> bool(np.allclose(both.outputs, each.outputs[:, 0] + each.outputs[:, 4], atol=1e-10))
    True
    """
    T_ = pop_alias(kwargs, 'timepts', 'T', timepts)
    X0 = pop_alias(kwargs, 'initial_state', 'X0', initial_state, 0.)
    inputs_sel = pop_alias(kwargs, 'input_indices', 'input', input_indices)
    output = pop_alias(kwargs, 'output_indices', 'output', output_indices)
    return_x = pop_alias(kwargs, 'return_states', 'return_x', return_states, False)
    T_num = pop_alias(kwargs, 'timepts_num', 'T_num', timepts_num)
    check_keywords(kwargs)
    check_progress(progress)
    requested, method = method, check_method(method, _METHODS)
    tol = check_tol(tol)
    if isinstance(sysdata, (list, tuple)):
        return ct.TimeResponseList([step_response(
            sys, T_, X0, inputs_sel, output, T_num, transpose, return_x, squeeze, params,
            vehicles=vehicles, output_vehicles=output_vehicles, method=method, tol=tol,
            rng=rng, disturbance_vehicles=disturbance_vehicles, velocity_outputs=velocity_outputs,
            spatial_dim=spatial_dim, progress=progress, pade_order=pade_order)
            for sys in sysdata])
    model = _model(sysdata, disturbance_vehicles, velocity_outputs, spatial_dim, pade_order,
                   exact_delay=method == 'structured')
    if model is None:
        _check_foreign(sysdata, requested, method, output_vehicles=output_vehicles,
                       vehicles=vehicles, pade_order=pade_order)
        return ct.step_response(sysdata, T_, _foreign_initial_state(sysdata, X0, rng),
                                inputs_sel, output, T_num, transpose, return_x, squeeze,
                                params)
    if vehicles is not None and inputs_sel is not None:
        raise TypeError("give vehicles or input_indices, not both")
    rows, single_out = _select_outputs(model, output, output_vehicles)
    subset = output is not None or output_vehicles is not None
    keep = _keep_states(model, return_x, subset)
    single_in = isinstance(inputs_sel, numbers.Integral)
    if vehicles is None:
        traces = np.arange(model.ninputs) if inputs_sel is None else \
            _index_list('input_indices', inputs_sel, model.ninputs)
        ntraces, input_rows = traces.size, (traces.size if single_in else model.ninputs) + \
            model.ninputs
    else:
        ntraces, input_rows = 1, model.ninputs

    def check(n, solver=None, h=0.0):
        _check_request(model, n, rows, keep, solver, h, traces=ntraces, forced=True,
                       input_rows=input_rows, default_grid=_is_default_grid(T_, T_num))

    T = _resolve_times(model, T_, T_num, transpose, is_step=True, check=check)
    x0 = _initial_state(model, X0, rng)
    if vehicles is None:
        size = rows.size * traces.size * T.size
        if size > _limits.STEP_MAX_TRACE_VALUES:
            raise ValueError(
                f"step_response would return {rows.size} outputs x {traces.size} traces x "
                f"{T.size} times = {size:.3g} values; choose input_indices, output_vehicles, "
                "or vehicles=[...] for one simultaneous step")
    solver = _solver(model, method, tol)
    check(T.size, solver, _step(T))
    labels = [model.output_label(r) for r in rows]
    nd = model.n_inputs_per_coordinate
    if vehicles is not None:
        chosen = vehicle_subset('vehicles', vehicles, model.N)
        where = np.full(model.N, -1, dtype=np.int64)
        where[model.disturbance_vehicles] = np.arange(nd)
        if np.any(where[chosen] < 0):
            bad = int(chosen[where[chosen] < 0][0])
            raise ValueError(f"vehicles must be disturbance vehicles of the model, got "
                             f"vehicle {bad}")
        U = np.zeros((model.ninputs, T.size))
        for c in range(model.spatial_dim):
            U[nd * c + where[chosen]] = 1.0
        with _response_bar(model, solver, T, rows.size, progress, 'step response',
                           forced=True) as bar:
            Y, X = _simulate(model, solver, T, x0, U, rows, keep, bar.update)
        return _attach_pade_error(FormationResponse(
            T, Y, _states(X, Y), U, params=params, issiso=False, output_labels=labels,
            input_labels=model.input_labels, state_labels=model.state_labels if keep else None,
            sysname=model.name, plot_inputs=False, title="Step response for " + model.name,
            trace_types=['step'], transpose=transpose, return_x=return_x, squeeze=squeeze),
            model)
    Y = np.empty((rows.size, traces.size, T.size))
    X = np.empty((model.nstates, traces.size, T.size)) if keep else None
    U_out = np.zeros((traces.size if single_in else model.ninputs, traces.size, T.size))
    with _response_bar(model, solver, T, rows.size, progress, 'step response',
                       traces=traces.size, forced=True) as bar:
        for j, i in enumerate(traces):
            U = np.zeros((model.ninputs, T.size))
            U[i] = 1.0
            Yj, Xj = _simulate(model, solver, T, x0, U, rows, keep, bar.update)
            Y[:, j] = Yj
            if keep:
                X[:, j] = Xj
            U_out[:, j] = U[traces] if single_in else U
    issiso = (model.ninputs == 1 and model.noutputs == 1) or (
        inputs_sel is not None and output is not None and single_in and single_out)
    input_labels = model.input_labels
    if single_in:
        input_labels = [input_labels[i] for i in traces]
    return _attach_pade_error(FormationResponse(
        T, Y, _states(X, Y), U_out, issiso=issiso, output_labels=labels, input_labels=input_labels,
        state_labels=model.state_labels if keep else None, title="Step response for "
        + model.name, transpose=transpose, return_x=return_x, squeeze=squeeze,
        sysname=model.name, params=params,
        trace_labels=[f"From {model.input_labels[i]}" for i in traces],
        trace_types=['step'] * traces.size, plot_inputs=False), model)


def decay_horizon(margin, *, time_constants=8.0, max_time=math.inf, no_decay=1000.0):
    """A simulation span that shows the slowest mode decay: ``time_constants / margin``.

    The one rule of the command line's ``simulate`` and of the paper's response figures.

    Parameters
    ----------
    margin : float
        The stability margin ``S`` (1/s), e.g. ``stability_margin(formation).margin``.
    time_constants : float, optional
        How many time constants ``1/S`` to span (default 8: the slowest mode decays to
        ``exp(-8)``, 3e-4, of its start).
    max_time : float, optional
        Upper bound of the span (seconds).
    no_decay : float, optional
        The span when nothing decays (``margin <= 0``), at most `max_time`.

    Returns
    -------
    float

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.decay_horizon(0.004), lc.decay_horizon(1e-6, max_time=4000.0), lc.decay_horizon(0.0)
    (2000.0, 4000.0, 1000.0)
    """
    margin = float(margin)
    span = time_constants / margin if margin > 0 else no_decay
    return float(min(span, max_time))


def physical_positions(response, formation, *, spacing=1.0, velocity=0.0, origin=0.0,
                       desired=None):
    """Physical positions ``p_i(t) = p_i*(t) + p~_i(t)`` of the vehicles in a response.

    The response's position errors ``e[i]`` (``e[i,c]``) are ``p~_i = p_i - p_i*``.  The
    desired trajectories are those of a constant-velocity formation (the paper's Section
    "Problem statement"): ``p_i*(t) = origin + Delta_i + v* t``, where ``Delta_i`` is vehicle
    ``i``'s desired offset.  By default ``Delta_i = spacing * (i_1, .., i_D)``, the vehicle's
    integer lattice coordinates (the paper's drawing ``x_d = i_d / (n_d - 1)`` scaled so that
    neighbours are `spacing` apart): coordinate ``c`` of the motion uses lattice axis ``c``,
    and is 0 for ``c >= D``.  Give `desired` for any other geometry (e.g. a 1-D platoon whose
    information graph is 2-D, the paper's Fig. 2).

    Parameters
    ----------
    response : control.TimeResponseData
        A response with outputs labelled ``e[i]`` or ``e[i,c]`` (from this module or from
        python-control on a StateSpace built by lattice_control).
    formation : Formation
    spacing : float or sequence of float, optional
        Desired gap between lattice neighbours, per spatial coordinate or for all.
    velocity : float or sequence of float, optional
        The desired velocity ``v*`` (per coordinate or for all).
    origin : float or sequence of float, optional
        Desired position of the lattice node ``(0, .., 0)`` at ``t = 0``.
    desired : array_like, optional
        ``Delta_i`` per vehicle: shape (N,) or (N, spatial_dim); replaces `spacing`.

    Returns
    -------
    ndarray
        Shape (number of ``e`` outputs, len(time)) (a middle trace axis for multi-trace
        responses), rows in the order of the response's ``e`` outputs.

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation(6, k0=0.01, b0=0.05)       # 5 vehicles and a leader
    >>> resp = lc.initial_response(f, np.linspace(0, 100, 11), 'random', rng=1234)
    >>> p = lc.physical_positions(resp, f, spacing=10.0, velocity=2.0)
    >>> p.shape
    (5, 11)
    >>> bool(np.allclose(p - resp.outputs, 10.0 * np.arange(5)[:, None] + 2.0 * resp.time))
    True
    """
    if not isinstance(response, ct.TimeResponseData):
        raise TypeError(f"response must be a control.TimeResponseData, got "
                        f"{type(response).__name__}")
    if not isinstance(formation, Formation):
        raise TypeError(f"formation must be a lattice_control.Formation, got "
                        f"{type(formation).__name__}")
    labels = response.output_labels or []
    rows, vehicles, coords = [], [], []
    for row, label in enumerate(labels):
        if label.startswith('e[') and label.endswith(']'):
            parts = label[2:-1].split(',')
            try:
                numbers_ = [int(p) for p in parts]
            except ValueError:
                continue
            rows.append(row)
            vehicles.append(numbers_[0])
            coords.append(numbers_[1] if len(numbers_) > 1 else 0)
    if not rows:
        raise ValueError("response has no position-error outputs labelled 'e[i]' or 'e[i,c]'; "
                         f"got output labels {labels[:5]!r}")
    vehicles, coords = np.array(vehicles), np.array(coords)
    if vehicles.max() >= formation.N:
        raise ValueError(f"response has outputs of vehicle {int(vehicles.max())}, but the "
                         f"formation has N={formation.N} vehicles")
    Ds = int(coords.max()) + 1

    def per_coordinate(name, value):
        array = as_real_array(name, value)
        if array.ndim == 0:
            return np.full(Ds, float(array))
        if array.shape != (Ds,):
            raise ValueError(f"{name} must be a number or one per spatial coordinate ({Ds}), "
                             f"got shape {array.shape}")
        return array

    velocity_c = per_coordinate('velocity', velocity)
    origin_c = per_coordinate('origin', origin)
    if desired is not None:
        offsets = as_real_array('desired', desired)
        if offsets.ndim == 1:
            offsets = offsets[:, None]
        if offsets.shape[0] != formation.N or offsets.shape[1] < Ds:
            raise ValueError(f"desired must have shape (N,) or (N, spatial_dim) = "
                             f"({formation.N}, {Ds}), got shape {np.shape(desired)}")
        delta = offsets[vehicles, coords]
    else:
        if not formation.is_lattice:
            raise ValueError("desired is required for a formation on a general information "
                             "graph (it has no lattice coordinates)")
        spacing_c = per_coordinate('spacing', spacing)
        lattice = formation.lattice
        grid = lattice.coordinates(lattice.vehicle_nodes[vehicles])
        delta = np.where(coords < lattice.ndim,
                         grid[np.arange(vehicles.size), np.minimum(coords, lattice.ndim - 1)],
                         0) * spacing_c[coords]
    errors = np.asarray(response.y)[rows]
    star = (origin_c[coords] + delta)[:, None] + velocity_c[coords][:, None] * response.t
    if errors.ndim == 3:
        star = star[:, None, :]
    return star + errors
