"""The package's exceptions and warnings, each a subclass of the built-in a user already catches.

As in python-control (``ControlDimension(ValueError)``), ``except ValueError`` still catches
a refused request and ``except RuntimeError`` an eigen-solver that did not converge.

=============================  ======================  =========================================
name                           base                    raised (or warned) when
=============================  ======================  =========================================
:class:`FormationTooLargeError` ``ValueError``          a dense model would exceed
                                                       :data:`~lattice_control.DENSE_MAX_STATES`
:class:`MethodNotApplicableError` ``ValueError``        a requested ``method`` cannot treat the
                                                       system (the message names one that can)
:class:`ResponseTooLargeError`  ``ValueError``          a time response would not fit in memory
:class:`ResponseBoundError`     ``ArithmeticError``     a computed response violates a bound the
                                                       exact one satisfies (accuracy was lost)
:class:`MarginNoConvergence`    ``ArpackNoConvergence`` the sparse eigen-search did not converge
                                (a ``RuntimeError``)    (carries the partial result)
:class:`LongRunWarning`         ``UserWarning``         a request is estimated to run long
=============================  ======================  =========================================
"""

import numpy as np
import scipy.sparse.linalg as spla

__all__ = ['FormationTooLargeError', 'MethodNotApplicableError', 'ResponseTooLargeError',
           'ResponseBoundError', 'MarginNoConvergence', 'LongRunWarning']


class FormationTooLargeError(ValueError):
    """A dense conversion would exceed :data:`~lattice_control.DENSE_MAX_STATES` states."""


class MethodNotApplicableError(ValueError):
    """The requested ``method`` cannot treat this system; the message names one that can."""


class ResponseTooLargeError(ValueError):
    """A response would need more memory than ``MAX_MEMORY_FRACTION`` allows.

    Raised before any work; the message gives the estimate, the limit and the ways to ask
    for less (fewer outputs with `output_indices` or `output_vehicles`, fewer times).
    """


class ResponseBoundError(ArithmeticError):
    """A computed response violates a bound that the exact solution satisfies.

    The method lost accuracy (or produced non-finite values); the message gives the time,
    the computed norm, the bound and the method to use instead.
    """


class MarginNoConvergence(spla.ArpackNoConvergence):
    """The sparse method could not deliver converged, complete eigenvalues.

    Raised when ARPACK does not converge after retries, when the shifts could not cover
    the part of the spectral enclosure where an unfound eigenvalue could still lie to the
    right of the ones found, or when a count of the eigenvalues right of the ``k``-th shows
    more than were found (for up to 1000 states these first fall back to dense ``eig``,
    refined and counted).  A subclass of
    :class:`scipy.sparse.linalg.ArpackNoConvergence` (itself a ``RuntimeError``).

    Attributes
    ----------
    eigenvalues : ndarray of complex
        Converged closed-loop eigenvalues found so far, rightmost first (a partial result:
        eigenvalues further right may be missing).
    eigenvectors : None
    """

    def __init__(self, msg, eigenvalues):
        super().__init__(msg, np.asarray(eigenvalues, dtype=complex), None)


class LongRunWarning(UserWarning):
    """A request is estimated to take longer than its module's long-run threshold."""
