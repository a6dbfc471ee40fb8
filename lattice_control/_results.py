"""Result objects that behave like the numbers they carry.

An analysis returns its number together with how it was found (the method, the eigenvalue or
frequency where it is attained, whether it is certified).  A control engineer uses the number
first — ``margin > 0``, ``2 * margin``, ``f"{margin:.3g}"``, ``np.log(norm)`` — so every scalar
result *is* a ``float`` (a frozen subclass: arithmetic returns plain floats, the attributes stay
on the result), and a result that python-control returns as a tuple (``ct.linfnorm``'s
``(gpeak, fpeak)``) is a tuple whose arithmetic, comparisons and conversions act on its first
entry, never as tuple repetition or concatenation.
"""

import numbers

import numpy as np

__all__ = []


def _rebuild(cls, value, attributes):
    return cls(value, **attributes)


class ScalarResult(float):
    """A float carrying the attributes named in ``_fields`` (frozen).

    Subclasses declare ``__slots__ = _fields`` and a ``__repr__``; ``value`` is the number as
    a plain ``float``.
    """

    __slots__ = ()
    _fields = ()

    def __new__(cls, value, **attributes):
        unknown = set(attributes) - set(cls._fields)
        if unknown:
            raise TypeError(f"unrecognized keyword(s): {', '.join(sorted(unknown))}")
        self = super().__new__(cls, value)
        for name in cls._fields:
            object.__setattr__(self, name, attributes.get(name))
        return self

    @property
    def value(self):
        """The number as a plain ``float``."""
        return float(self)

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable; cannot set {name!r}")

    def __delattr__(self, name):
        raise AttributeError(f"{type(self).__name__} is immutable; cannot delete {name!r}")

    def __reduce__(self):
        return (_rebuild, (type(self), float(self),
                           {name: getattr(self, name) for name in self._fields}))

    def __str__(self):
        return repr(self)

    def __format__(self, spec):
        # An empty spec (plain f"{result}") shows the whole result; any other formats the number.
        return repr(self) if not spec else format(float(self), spec)


def _number(other):
    """The number behind `other` for arithmetic with a tuple result (NotImplemented if none)."""
    if isinstance(other, PeakResult):
        return other[0]
    if isinstance(other, (numbers.Real, np.ndarray, np.generic)) and not isinstance(other, bool):
        return other
    return NotImplemented


def _binary(operator, reflected=False):
    def method(self, other):
        other = _number(other)
        if other is NotImplemented:
            return NotImplemented
        return operator(other, self[0]) if reflected else operator(self[0], other)
    return method


class PeakResult(tuple):
    """A ``(value, location)`` tuple that acts as its value in arithmetic and comparisons.

    ``gain, frequency = result`` unpacks as python-control's ``linfnorm``; ``float(result)``,
    ``result > 1``, ``2 * result``, ``f"{result:.3g}"`` and ``np.asarray(result)`` use the
    value.  ``len`` and iteration stay a tuple's, so ``result * 2`` is ``2 * value``, not a
    repeated tuple.
    """

    __slots__ = ()

    def __setattr__(self, name, value):
        raise AttributeError(f"{type(self).__name__} is immutable; cannot set {name!r}")

    def __delattr__(self, name):
        raise AttributeError(f"{type(self).__name__} is immutable; cannot delete {name!r}")

    def __float__(self):
        return float(self[0])

    @property
    def value(self):
        """The number as a plain ``float``."""
        return float(self[0])

    def __array__(self, dtype=None, copy=None):
        return np.asarray(float(self[0]), dtype=dtype)

    def __format__(self, spec):
        return repr(self) if not spec else format(float(self[0]), spec)

    def __bool__(self):
        return bool(self[0])

    def __hash__(self):
        return hash(float(self[0]))

    def __eq__(self, other):
        other = _number(other)
        return NotImplemented if other is NotImplemented else self[0] == other

    def __ne__(self, other):
        other = _number(other)
        return NotImplemented if other is NotImplemented else self[0] != other

    def __neg__(self):
        return -self[0]

    def __pos__(self):
        return +self[0]

    def __abs__(self):
        return abs(self[0])

    def __round__(self, ndigits=None):
        return round(self[0], ndigits)


for _name, _operator in {
        'lt': lambda a, b: a < b, 'le': lambda a, b: a <= b,
        'gt': lambda a, b: a > b, 'ge': lambda a, b: a >= b,
        'add': lambda a, b: a + b, 'sub': lambda a, b: a - b, 'mul': lambda a, b: a * b,
        'truediv': lambda a, b: a / b, 'floordiv': lambda a, b: a // b,
        'mod': lambda a, b: a % b, 'pow': lambda a, b: a ** b}.items():
    setattr(PeakResult, f'__{_name}__', _binary(_operator))
    if _name in ('add', 'sub', 'mul', 'truediv', 'floordiv', 'mod', 'pow'):
        setattr(PeakResult, f'__r{_name}__', _binary(_operator, reflected=True))
del _name, _operator
