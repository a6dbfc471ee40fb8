"""The closed-loop formation as a sparse structured model.

A :class:`Formation` pairs an information graph with its gains and assembles, only when
asked, the grounded Laplacian ``L`` (N x N, ``scipy.sparse``) of eq. (closedloop-wholeplatoon):
``L[i, i]`` is the sum of vehicle ``i``'s gains to all its neighbours (reference vehicles
included) and ``L[i, j] = -k_(i,j)`` for real neighbours ``j``.  With the state
``[p~; v~]`` (all positions, then all velocities, in vehicle order) the closed loop is

    A = [[0, I], [-L, -diag(b)]],   B = [0; I],   C = [I, 0],   D = 0,

with the disturbance ``w_i`` on each vehicle's acceleration and the output ``e = p~``.

When the references are lattice faces and each direction's gains depend only on the
coordinate along that direction, ``L`` is the Kronecker sum of one tridiagonal operator per
axis (:meth:`Formation.axis_operators`); the structured analyses use that and never build an
N-sized array.
"""

from ._formation import AxisOperator, Formation, velocity_gain
from ._validation import check_axis, check_eps, check_gain
from .gains import mistuned_gains, symmetric_gains
from .lattice import Lattice

# Documented, imported and pickled from this public module (defined in its core).
Formation.__module__ = AxisOperator.__module__ = __name__

__all__ = ['Formation', 'AxisOperator', 'lattice_formation']


def lattice_formation(shape, *, k0, b0, eps=0.0, references='x1+', axis=0,
                      velocity='absolute', bv0=None, eps_v=0.0, lag=None, delay=None,
                      delay_on='relative'):
    """A lattice formation with the paper's symmetric (``eps = 0``) or mistuned gains.

    Parameters
    ----------
    shape : int or sequence of int
    k0, b0 : float
        Nominal proportional and velocity gains, in :data:`lattice_control.GAIN_RANGE`.
        ``b0`` is the absolute damping ``b_i`` with ``velocity='absolute'`` or ``'mixed'``,
        and the relative velocity gain ``b_(i,j)`` with ``velocity='relative'``.
    eps : float, optional
        Mistuning of Theorem 2 along `axis` (``0 <= eps <= k0``); 0 gives symmetric gains,
        ``k0`` a one-directional axis (no vehicle looks behind along `axis`).
    references : see :class:`Lattice`
    axis : int, optional
        The mistuned axis (checked even when ``eps = 0``).
    velocity : {'absolute', 'relative', 'mixed'}, optional
        The velocity feedback (see :class:`Formation`).
    bv0 : float, optional
        The relative velocity gain of ``velocity='mixed'`` (required there, refused
        otherwise).
    eps_v : float, optional
        Mistuning of the relative velocity gains along `axis` (``b_(i,j) = bv +- eps_v``,
        ``0 <= eps_v < bv``).
    lag, delay, delay_on : optional
        Actuator lag and delay (see :class:`Formation`).

    Returns
    -------
    Formation

    Examples
    --------
    A million vehicles cost nothing until an N-sized operator is asked for:

    >>> import lattice_control as lc
    >>> lc.lattice_formation((1001, 1000), k0=0.01, b0=0.5, eps=0.001)
    <Formation 1001 x 1000 lattice, N=1000000 vehicles, references x1+, gains mistuned(k0=0.01, b0=0.5, eps=0.001, axis=0)>

    Relative velocity feedback with an actuator lag:

    >>> lc.lattice_formation(10, k0=1.0, b0=0.5, velocity='relative', lag=0.1)
    <Formation 10 lattice, N=9 vehicles, references x1+, gains symmetric(k0=1, b0=0.5), velocity relative symmetric(b=0.5), lag tau=0.1>
    """
    lattice = Lattice(shape, references=references)
    k0, b0 = check_gain('k0', k0), check_gain('b0', b0)
    eps = check_eps(k0, eps, directed=True)
    axis = check_axis(axis, lattice)
    bv = velocity_gain(velocity, b0, bv0)
    if eps == 0:
        gains = symmetric_gains(lattice, k0, b0)
    else:
        gains = mistuned_gains(lattice, k0, b0, eps, axis=axis)
    velocity_gains = None
    if velocity != 'absolute':
        eps_v = check_eps(bv, eps_v)
        velocity_gains = (symmetric_gains(lattice, bv, bv) if eps_v == 0
                          else mistuned_gains(lattice, bv, bv, eps_v, axis=axis))
    elif eps_v:
        raise ValueError("eps_v mistunes relative velocity gains: it needs "
                         "velocity='relative' or 'mixed'")
    return Formation(lattice, gains, velocity=velocity, velocity_gains=velocity_gains, lag=lag,
                     delay=delay, delay_on=delay_on)
