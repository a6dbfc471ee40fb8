"""Argument validation shared by every lattice_control module.

Each check raises :class:`ValueError` or :class:`TypeError` with a message that names the
argument, what was expected and what was received.  The conventions, the same for every
builder:

- Numbers: a real number of any Python or numpy type; ``bool`` and ``numpy.bool_`` are not
  numbers here (``True`` for a gain or a lattice size is almost always a mistake).
- Integers (lattice sizes, axes, node and vehicle numbers, counts): any Python or numpy
  number with an integral value, so ``4``, ``np.int64(4)``, ``4.0`` and ``np.float64(4.0)``
  are all 4; ``4.5``, ``nan``, ``inf`` and booleans are rejected with a TypeError.
- Flags: ``True``/``False`` or ``numpy.bool_``; anything else is a TypeError (a string such
  as ``'no'`` would otherwise be truthy).
- Gains and damping: finite, > 0 and inside :data:`GAIN_RANGE`.  A per-edge gain may also be
  exactly 0 (the edge is not looked along: a one-directional or predecessor-following
  formation); damping may not.
"""

import numbers
import operator

import numpy as np

__all__ = []

#: The valid range ``[low, high]`` of every proportional gain ``k_(i,j)`` and damping ``b_i``.
#:
#: The analyses form products and squares of two gains (``k_f k_b`` in the symmetrised 1-D
#: operators, ``b^2 - 4 lambda`` in the modal roots, ``lambda^2`` in norms); with both
#: factors in ``[1e-150, 1e150]`` these stay in ``[1e-300, 1e300]``, normal float64 numbers
#: (no overflow to inf, no underflow to subnormals or 0).  Wider values silently lose
#: accuracy or raise deep inside scipy, so they are refused up front.
GAIN_RANGE = (1e-150, 1e150)


def is_bool(value):
    """True for Python and numpy booleans."""
    return isinstance(value, (bool, np.bool_))


def integral_value(value):
    """`value` as an int when it is a non-boolean number with an integral value, else None.

    Accepts Python and numpy integers, integral floats of any real type (``5.0``,
    ``np.float64(4.0)``) and 0-d numeric arrays holding one of those.
    """
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype != object:
        value = value[()]
    if is_bool(value):
        return None
    if isinstance(value, (numbers.Integral, np.integer)):
        return operator.index(value)
    if isinstance(value, (numbers.Real, np.floating)):
        value = float(value)
        if np.isfinite(value) and value.is_integer():
            return int(value)
    return None


def check_shape(shape):
    """Return `shape` as a tuple of ints >= 1, or raise naming the offending entries."""
    if integral_value(shape) is not None:
        shape = (shape,)
    if isinstance(shape, np.ndarray) and shape.ndim == 0:
        raise TypeError(f"shape must be an int or a sequence of ints, got {shape!r}")
    try:
        entries = tuple(shape)
    except TypeError:
        raise TypeError(
            f"shape must be an int or a sequence of ints, got {shape!r}") from None
    if len(entries) == 0:
        raise ValueError("shape must have at least one entry (a 1-D lattice), got ()")
    result = []
    for entry in entries:
        value = integral_value(entry)
        if value is None:
            raise TypeError(
                f"shape entries must be integers, got {entry!r} in shape={entries!r}")
        if value < 1:
            raise ValueError(
                f"shape entries must be >= 1, got {value} in shape={entries!r}")
        result.append(value)
    return tuple(result)


def check_integer(name, value, minimum=None):
    """Return `value` as an int (see :func:`integral_value`), at least `minimum` if given."""
    result = integral_value(value)
    expected = "an integer" if minimum is None else f"an integer >= {minimum}"
    if result is None:
        raise TypeError(f"{name} must be {expected}, got {name}={value!r}")
    if minimum is not None and result < minimum:
        raise ValueError(f"{name} must be {expected}, got {name}={value!r}")
    return result


def check_flag(name, value):
    """Return `value` as a bool; only ``True``/``False`` (Python or numpy) are flags."""
    if not is_bool(value):
        raise TypeError(f"{name} must be True or False, got {name}={value!r}")
    return bool(value)


def as_index_array(name, values, what="integers"):
    """Return `values` (an integer or a 1-D sequence of them) as a 1-D int64 array.

    Integral floats are accepted (the integer rule of the module docstring); booleans,
    strings, non-integral or non-finite numbers and nested sequences raise TypeError.
    """
    single = integral_value(values)
    if single is not None:
        return np.array([single], dtype=np.int64)
    try:
        array = np.asarray(values)
    except (TypeError, ValueError):
        array = None
    if array is None or array.ndim != 1 or not (
            array.size == 0 or np.issubdtype(array.dtype, np.integer)
            or np.issubdtype(array.dtype, np.floating)):
        raise TypeError(f"{name} must be a 1-D sequence of {what}, got {values!r}")
    if not isinstance(values, np.ndarray) and any(is_bool(entry) for entry in values):
        # [True, 2] converts to integers silently; look at the entries.
        raise TypeError(f"{name} must be a 1-D sequence of {what}, not booleans, got "
                        f"{values!r}")
    if array.size == 0:
        return np.zeros(0, dtype=np.int64)
    if np.issubdtype(array.dtype, np.floating):
        if not (np.all(np.isfinite(array)) and np.all(array == np.round(array))):
            raise TypeError(f"{name} must be a 1-D sequence of {what}, got {values!r}")
    if np.abs(array).max() >= 2.0**62:
        raise ValueError(f"{name} must be {what}, got {values!r}: too large for any node")
    return array.astype(np.int64)


def check_positive_scalar(name, value):
    """Return `value` as a float after checking it is real, finite and > 0."""
    if is_bool(value) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a positive real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be positive and finite, got {name}={value!r}")
    return value


def _range_text():
    low, high = GAIN_RANGE
    return f"[{low:g}, {high:g}]"


def check_gain(name, value):
    """Return a gain or damping value as a float: real, finite, > 0 and in :data:`GAIN_RANGE`."""
    value = check_positive_scalar(name, value)
    low, high = GAIN_RANGE
    if not low <= value <= high:
        raise ValueError(f"{name} must be in the valid gain range {_range_text()}, got "
                         f"{name}={value!r} (see lattice_control.GAIN_RANGE)")
    return value


def check_positive_array(name, values):
    """Raise unless every entry of `values` is finite and > 0 (`values` may be empty)."""
    values = np.asarray(values)
    if values.size == 0:
        return
    bad = ~np.isfinite(values) | (values <= 0)
    if bad.any():
        first = values[bad].ravel()[0]
        raise ValueError(
            f"{name} must be positive and finite everywhere it is used; "
            f"found {int(bad.sum())} bad entr{'y' if bad.sum() == 1 else 'ies'}, "
            f"for example {first!r}")


def check_gain_array(name, values):
    """Raise unless every entry of `values` is finite, > 0 and in :data:`GAIN_RANGE`."""
    check_positive_array(name, values)
    values = np.asarray(values)
    if values.size == 0:
        return
    low, high = GAIN_RANGE
    bad = (values < low) | (values > high)
    if bad.any():
        count = int(bad.sum())
        raise ValueError(
            f"{name} must be in the valid gain range {_range_text()} everywhere it is "
            f"used; found {count} entr{'y' if count == 1 else 'ies'} outside it, for "
            f"example {float(values[bad].ravel()[0])!r} (see lattice_control.GAIN_RANGE)")


def check_edge_gain_array(name, values):
    """Raise unless every entry of `values` is 0 or a gain (finite, > 0, in :data:`GAIN_RANGE`).

    A zero edge gain means the vehicle does not look along that edge (directed lattices).
    """
    values = np.asarray(values)
    if values.size == 0:
        return
    bad = ~np.isfinite(values) | (values < 0)
    if bad.any():
        count = int(bad.sum())
        raise ValueError(
            f"{name} must be positive and finite everywhere it is used, or exactly 0 (an "
            f"edge not looked along); found {count} bad entr{'y' if count == 1 else 'ies'}, "
            f"for example {values[bad].ravel()[0]!r}")
    check_gain_array(name, values[values != 0])


def check_edge_gain(name, value):
    """Return one edge gain as a float: 0 or a gain in :data:`GAIN_RANGE`."""
    if is_bool(value) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a nonnegative real number, got {value!r}")
    value = float(value)
    if value == 0:
        return 0.0
    if not np.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be positive and finite, or exactly 0 (an edge not "
                         f"looked along), got {name}={value!r}")
    return check_gain(name, value)


def as_real_array(name, values, *, allow_bool=True):
    """Return `values` as a float64 array, rejecting complex and non-numeric input.

    With ``allow_bool=False`` boolean entries are rejected too (where numbers are meant).
    """
    try:
        array = np.asarray(values)
    except Exception as exc:  # numpy raises several types (ragged lists: ValueError)
        raise TypeError(f"{name} must be array-like (a real number or a rectangular "
                        f"array of them), got {values!r}") from exc
    if not allow_bool and (array.dtype == bool or (
            not isinstance(values, np.ndarray) and array.dtype != object
            and any(is_bool(entry) for entry in np.asarray(values, dtype=object).ravel()))):
        # A list such as [True, 2.0] converts to floats silently; look at its entries.
        raise TypeError(f"{name} must be a real number or array of real numbers, not "
                        f"booleans, got {values!r}")
    if array.dtype == object or not (np.issubdtype(array.dtype, np.number)
                                     or array.dtype == bool):
        raise TypeError(f"{name} must be numeric, got dtype {array.dtype} from {values!r}")
    if np.iscomplexobj(array):
        raise TypeError(f"{name} must be real, got a complex array")
    with np.errstate(over='ignore'):
        return array.astype(float, copy=False)


def check_keywords(kwargs):
    """Raise python-control's TypeError for unrecognised keyword arguments.

    python-control 0.10.2's analyses raise ``TypeError("unrecognized keyword(s): ",
    str(kwargs))``; two arguments make its message print as a tuple, so the same words are
    given here as one message that lists the names: ``unrecognized keyword(s): bogus``.
    """
    if kwargs:
        raise TypeError(f"unrecognized keyword(s): {', '.join(map(str, kwargs))}")


def pop_alias(kwargs, name, alias, value, default=None):
    """Resolve python-control's keyword aliases (`timepts (or T)` and similar).

    Returns the value given under `name` or `alias`; raises TypeError if both are given.
    """
    if alias in kwargs:
        if value is not default:
            raise TypeError(f"got both {name!r} and its alias {alias!r}; give only one")
        return kwargs.pop(alias)
    return value


#: Former names of the structured methods (the exact per-mode solutions of separable
#: formations), accepted by every analysis whose methods include ``'structured'``.
METHOD_ALIASES = {'exact': 'structured', 'modal': 'structured', 'closed_form': 'structured'}


def check_method(method, valid):
    """`method` as its canonical name (aliases of :data:`METHOD_ALIASES` mapped), or raise.

    Raises scipy's "Unknown value" ValueError, naming the valid options and the aliases.
    """
    if isinstance(method, str) and 'structured' in valid:
        method = METHOD_ALIASES.get(method, method)
    if not isinstance(method, str) or method not in valid:
        aliases = [name for name in METHOD_ALIASES if 'structured' in valid]
        extra = (f" (or {', '.join(map(repr, aliases))} for 'structured')"
                 if aliases else '')
        raise ValueError(f"Unknown value {method!r} for method; valid options are "
                         f"{', '.join(map(repr, valid))}{extra}")
    return method


def check_tol(tol, name='tol'):
    """`tol` as a float in ``(0, 1)`` (a relative accuracy), or raise naming it."""
    if isinstance(tol, (bool, np.bool_)) or not isinstance(tol, (numbers.Real, np.floating)) \
            or not 0 < tol < 1:
        raise ValueError(f"{name} must be a real number in (0, 1), got {name}={tol!r}")
    return float(tol)


def check_choice(name, value, valid):
    """`value` if it is one of the strings `valid`, else scipy's "Unknown value" ValueError."""
    if not isinstance(value, str) or value not in valid:
        raise ValueError(f"Unknown value {value!r} for {name}; valid options are "
                         f"{', '.join(map(repr, valid))}")
    return value


def per_axis(name, value, ndim):
    """Split `value` into one entry per axis: a list/tuple is per axis, anything else shared."""
    if isinstance(value, (list, tuple)):
        if len(value) != ndim:
            raise ValueError(f"{name} given per axis must have one entry for each of the "
                             f"{ndim} axes, got {len(value)}")
        return list(value)
    return [value] * ndim


def check_eps(k0, eps, *, positive=False, directed=False):
    """`eps` as a float in ``[0, k0)`` (``(0, k0)`` if `positive`) keeping ``k0 +- eps`` in
    :data:`GAIN_RANGE`: the paper's mistuning bound, written once.

    With `directed`, ``eps = k0`` is accepted too (``[0, k0]``): the gain ``k0 - eps`` is then
    exactly 0, a one-directional lattice along the mistuned axis.
    """
    if is_bool(eps) or not isinstance(eps, numbers.Real):
        raise TypeError(f"eps must be a real number, got {eps!r}")
    eps = float(eps)
    if positive and not (np.isfinite(eps) and 0 < eps < k0):
        raise ValueError(f"eps must be in (0, k0) = (0, {k0!r}), got eps={eps!r}")
    if directed and eps == k0:
        if 2.0 * k0 > GAIN_RANGE[1]:
            raise ValueError(
                f"eps = k0 must keep the gain k0 + eps = {2.0 * k0!r} in the valid gain "
                f"range [{GAIN_RANGE[0]:g}, {GAIN_RANGE[1]:g}]; got k0={k0!r}, eps={eps!r} "
                "(see lattice_control.GAIN_RANGE)")
        return eps
    if not (np.isfinite(eps) and 0 <= eps < k0):
        also = " or eps = k0 (a one-directional axis)" if directed else ""
        raise ValueError(f"eps must be in [0, k0) = [0, {k0!r}){also}, got eps={eps!r}")
    low, high = GAIN_RANGE
    if eps > 0 and not (k0 - eps >= low and k0 + eps <= high):
        raise ValueError(
            f"eps must keep the gains k0 - eps = {k0 - eps!r} and k0 + eps = {k0 + eps!r} in "
            f"the valid gain range [{low:g}, {high:g}]; got k0={k0!r}, eps={eps!r} (see "
            "lattice_control.GAIN_RANGE)")
    return eps


def check_axis(axis, lattice):
    """`axis` as an int naming one of the lattice's axes."""
    index = integral_value(axis)
    message = (f"axis must be an integer in 0..{lattice.ndim - 1} for a {lattice.ndim}-D "
               f"lattice, got axis={axis!r}")
    if index is None:
        raise TypeError(message)
    if not 0 <= index < lattice.ndim:
        raise ValueError(message)
    return index


def vehicle_subset(name, vehicles, N):
    """`vehicles` (None: all of ``0..N-1``) as distinct vehicle numbers, an int64 array."""
    if vehicles is None:
        return np.arange(N)
    array = as_index_array(name, vehicles, 'vehicle numbers')
    if array.size and (array.min() < 0 or array.max() >= N):
        bad = array[(array < 0) | (array >= N)][0]
        raise ValueError(f"{name} must be vehicle numbers in 0..{N - 1}, got {int(bad)}")
    if np.unique(array).size != array.size:
        raise ValueError(f"{name} must not repeat a vehicle, got {vehicles!r}")
    return array
