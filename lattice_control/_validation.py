"""Argument validation shared by every lattice_control module.

Each check raises :class:`ValueError` or :class:`TypeError` with a message that names the
argument, what was expected and what was received.
"""

import numbers
import operator

import numpy as np

__all__ = []


def check_shape(shape):
    """Return `shape` as a tuple of ints >= 1, or raise naming the offending entries."""
    if isinstance(shape, numbers.Integral) and not isinstance(shape, bool):
        shape = (shape,)
    try:
        entries = tuple(shape)
    except TypeError:
        raise TypeError(
            f"shape must be an int or a sequence of ints, got {shape!r}") from None
    if len(entries) == 0:
        raise ValueError("shape must have at least one entry (a 1-D lattice), got ()")
    result = []
    for entry in entries:
        if isinstance(entry, bool) or not isinstance(entry, numbers.Integral):
            # Accept integral floats such as 5.0 only if they are exact integers.
            if isinstance(entry, numbers.Real) and float(entry).is_integer():
                entry = int(entry)
            else:
                raise TypeError(
                    f"shape entries must be integers, got {entry!r} in shape={entries!r}")
        entry = operator.index(entry)
        if entry < 1:
            raise ValueError(
                f"shape entries must be >= 1, got {entry} in shape={entries!r}")
        result.append(entry)
    return tuple(result)


def check_positive_scalar(name, value):
    """Return `value` as a float after checking it is real, finite and > 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a positive real number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be positive and finite, got {name}={value!r}")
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


def as_real_array(name, values):
    """Return `values` as a float64 array, rejecting complex and non-numeric input."""
    try:
        array = np.asarray(values)
    except Exception as exc:  # pragma: no cover - numpy raises many types here
        raise TypeError(f"{name} must be array-like, got {type(values).__name__}") from exc
    if array.dtype == object or not (np.issubdtype(array.dtype, np.number)
                                     or array.dtype == bool):
        raise TypeError(f"{name} must be numeric, got dtype {array.dtype} from {values!r}")
    if np.iscomplexobj(array):
        raise TypeError(f"{name} must be real, got a complex array")
    return array.astype(float, copy=False)


def check_keywords(kwargs):
    """Raise python-control's TypeError for unrecognised keyword arguments."""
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


def check_choice(name, value, valid):
    """`value` if it is one of the strings `valid`, else scipy's "Unknown value" ValueError."""
    if not isinstance(value, str) or value not in valid:
        raise ValueError(f"Unknown value {value!r} for {name}; valid options are "
                         f"{', '.join(map(repr, valid))}")
    return value
