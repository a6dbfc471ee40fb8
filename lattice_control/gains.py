"""Control gains: per-edge proportional gains ``k_(i,j)`` and velocity damping ``b_i``.

On a lattice (:class:`Gains`) the gain vehicle ``i`` applies to its neighbour ``i^{d+}`` is
``forward[d]`` at node ``i`` and to ``i^{d-}`` is ``backward[d]`` at node ``i`` (the paper's
``k_{(i,i^{d+})}`` and ``k_{(i,i^{d-})}``, eq. gain_approx); ``damping`` at node ``i`` is
``b_i``.  One gain per edge direction serves every spatial coordinate (Assumption 1).

Each array is stored in its most compact broadcastable shape: a gain that depends only on
``i_d`` is kept as a ``(1, .., n_d, .., 1)`` array and a constant as ``(1, .., 1)``.  That is
what lets a 10^9-vehicle formation with per-axis profiles exist without any N-sized array,
and what the structured (Kronecker-sum) analyses test for.  Entries that name no edge
(``forward[d]`` on the face ``i_d = n_d - 1``, ``backward[d]`` on ``i_d = 0``, either along
an axis of length 1) are kept as given but play no part: neither in the checks nor in
deciding whether the gains are separable.

Valid values
------------
Every gain that names an edge, and every damping ``b_i``, must be finite and in
:data:`GAIN_RANGE` (``[1e-150, 1e150]``), where squares and products of two gains stay
normal float64 numbers; booleans are refused wherever a number is expected.  An edge gain
may also be exactly 0: the vehicle does not look along that edge.  Zero gains make the
formation *directed* (one-directional along an axis, predecessor-following): ``L`` is then
reducible and, typically, not diagonalizable; a vehicle is grounded only when a path of
positive gains leads from it to a reference (:attr:`Formation.is_grounded`).
"""

import numbers

import numpy as np

from . import _gain_arrays
from ._gaindesign import GainDesign
from ._gains import Gains, GraphGains, _check_lattice, symmetric_gains
from ._validation import GAIN_RANGE, check_axis, check_eps, check_gain, is_bool, per_axis
from .lattice import InformationGraph, Lattice

# Documented, imported and pickled from this public module (defined in its core).
Gains.__module__ = GraphGains.__module__ = symmetric_gains.__module__ = __name__

__all__ = ['Gains', 'GraphGains', 'symmetric_gains', 'mistuned_gains',
           'dirichlet_mistuned_gains', 'predecessor_gains', 'profile_gains', 'transfer_gains',
           'GAIN_RANGE']


def mistuned_gains(lattice, k0, b0, eps, axis=0):
    """The paper's mistuned design (Theorem 2, eq. optimal-mistuned-gains).

    ``k_(i,i^{a+}) = k0 + eps`` and ``k_(i,i^{a-}) = k0 - eps`` along `axis` ``a`` (the
    paper's ``x1`` is ``axis=0``); every other gain is ``k0`` and ``b_i = b0``.  Theorem 2
    shows this design is optimal only as ``eps -> 0`` and ``n_d -> infinity``.

    Parameters
    ----------
    lattice : Lattice
    k0, b0 : float
        Nominal gains.
    eps : float
        Amount of mistuning, ``0 <= eps <= k0``, with ``k0 +- eps`` in :data:`GAIN_RANGE`.
        ``eps = k0`` gives ``k_(i,i^{a-}) = 0``: no vehicle looks behind along `axis` (a
        one-directional lattice; see :func:`predecessor_gains`).
    axis : int, optional
        The mistuned axis, 0-based.

    Examples
    --------
    >>> import lattice_control as lc
    >>> g = lc.mistuned_gains(lc.Lattice((3, 3)), k0=0.01, b0=0.5, eps=0.001)
    >>> float(g.forward[0].item()), float(g.backward[0].item()), float(g.forward[1].item())
    (0.011, 0.009000000000000001, 0.01)
    """
    if isinstance(lattice, InformationGraph):
        raise ValueError("mistuned_gains needs lattice axes: direction-dependent gains are "
                         "unavailable for a general InformationGraph; give per-edge gains "
                         "with GraphGains instead")
    _check_lattice(lattice, 'mistuned_gains')
    k0 = check_gain('k0', k0)
    b0 = check_gain('b0', b0)
    eps = check_eps(k0, eps, directed=True)
    axis = check_axis(axis, lattice)
    forward = [k0] * lattice.ndim
    backward = [k0] * lattice.ndim
    forward[axis], backward[axis] = k0 + eps, k0 - eps
    return Gains(lattice, forward, backward, b0,
                 description=f"mistuned(k0={k0:g}, b0={b0:g}, eps={eps:g}, axis={axis})",
                 parameters={'kind': 'mistuned', 'k0': k0, 'b0': b0, 'eps': eps,
                             'axis': axis})


def dirichlet_mistuned_gains(lattice, k0, b0, eps):
    """The all-Dirichlet mistuned design (the paper's last corollary), for any D.

    Along every axis ``d``: ``k_(i,i^{d+}) = k0 + 2 eps (H(x_d - 1/2) - 1/2)`` and
    ``k_(i,i^{d-}) = k0 - 2 eps (H(x_d - 1/2) - 1/2)`` with ``x_d = i_d/(n_d - 1)`` and the
    Heaviside step ``H`` (``H(0) = 0.5``): gains point away from the centre, toward the
    nearer reference face.  Meant for lattices with every face a reference face
    (``references="all"``); asymptotic in ``eps -> 0`` and ``n_d -> infinity``.  ``eps = k0``
    is allowed: every vehicle off the centre then looks only toward the nearer face.

    Examples
    --------
    >>> import lattice_control as lc
    >>> g = lc.dirichlet_mistuned_gains(lc.Lattice((5,), references='all'), 1.0, 1.0, 0.1)
    >>> g.forward[0].ravel().round(3).tolist()
    [0.9, 0.9, 1.0, 1.1, 1.1]
    """
    if isinstance(lattice, InformationGraph):
        raise ValueError("dirichlet_mistuned_gains needs lattice axes: direction-dependent "
                         "gains are unavailable for a general InformationGraph")
    _check_lattice(lattice, 'dirichlet_mistuned_gains')
    k0 = check_gain('k0', k0)
    b0 = check_gain('b0', b0)
    eps = check_eps(k0, eps, directed=True)
    shift = [2.0 * eps * (np.heaviside(x - 0.5, 0.5) - 0.5) for x in lattice.grid()]
    return Gains(lattice, [k0 + s for s in shift], [k0 - s for s in shift], b0,
                 description=f"dirichlet_mistuned(k0={k0:g}, b0={b0:g}, eps={eps:g})",
                 parameters={'kind': 'dirichlet_mistuned', 'k0': k0, 'b0': b0, 'eps': eps})


def predecessor_gains(lattice, k0, b0, axis=0, *, direction=None):
    """Predecessor following along `axis`: each vehicle looks only toward the reference side.

    Along `axis` ``a`` every vehicle applies ``k0`` to the neighbour on the reference side and
    0 to the other one; every other axis keeps ``k0`` both ways, and ``b_i = b0``.  Which side
    is "toward the reference" follows from the reference faces across `axis`:

    - ``x{a+1}+`` only: the neighbour ``i^{a+}`` (``forward[a] = k0``, ``backward[a] = 0``),
      the platoon of a leader at ``i_a = n_a - 1``;
    - ``x{a+1}-`` only: the neighbour ``i^{a-}``;
    - both faces: toward the nearer face; a centre vehicle (odd ``n_a``) looks both ways with
      ``k0 / 2`` each, so that every vehicle's gain sum along `axis` is ``k0``.

    Along an axis without reference faces there is no reference side: give `direction`.
    With a direction that looks away from every reference the last vehicle of each line
    sees nobody along `axis`; unless other axes ground it, ``L`` is singular and the
    :class:`Formation` warns (no directed path of positive gains reaches a reference).

    The axis operator of a predecessor-following axis is triangular with ``k0`` on its
    diagonal: its only eigenvalue is ``k0`` (one Jordan block), so a 1-D platoon's margin
    does not depend on N (:func:`lattice_control.predecessor_margin`), while its
    H-infinity norm grows geometrically (:func:`lattice_control.predecessor_hinf_growth_rate`).

    Parameters
    ----------
    lattice : Lattice
    k0, b0 : float
        Proportional and damping gains, in :data:`GAIN_RANGE`.
    axis : int, optional
        The predecessor-following axis, 0-based.
    direction : {None, +1, -1}, optional
        The side looked at along `axis`: None (default) toward the reference faces, ``+1``
        the neighbour ``i^{a+}``, ``-1`` the neighbour ``i^{a-}``.

    Returns
    -------
    Gains

    Examples
    --------
    A 4-vehicle platoon led from ``x1+``: ``L`` is upper bidiagonal with ``k0`` on the diagonal.

    >>> import lattice_control as lc
    >>> lat = lc.Lattice(5)
    >>> lc.Formation(lat, lc.predecessor_gains(lat, k0=2.0, b0=1.0)).laplacian.toarray()
    array([[ 2., -2.,  0.,  0.],
           [ 0.,  2., -2.,  0.],
           [ 0.,  0.,  2., -2.],
           [ 0.,  0.,  0.,  2.]])
    >>> g = lc.predecessor_gains(lc.Lattice(5, references='all'), k0=2.0, b0=1.0)
    >>> g.forward[0].ravel().tolist(), g.backward[0].ravel().tolist()
    ([0.0, 0.0, 1.0, 2.0, 2.0], [2.0, 2.0, 1.0, 0.0, 0.0])
    """
    if isinstance(lattice, InformationGraph):
        raise ValueError("predecessor_gains needs lattice axes: direction-dependent gains are "
                         "unavailable for a general InformationGraph; give per-edge gains "
                         "(0 on the edges not looked along) with GraphGains instead")
    _check_lattice(lattice, 'predecessor_gains')
    k0 = check_gain('k0', k0)
    b0 = check_gain('b0', b0)
    axis = check_axis(axis, lattice)
    if direction is not None and (is_bool(direction) or direction not in (1, -1)):
        raise ValueError(f"direction must be None, +1 or -1, got direction={direction!r}")
    sides = lattice.face_sides[axis] if lattice.face_sides is not None else (False, False)
    if direction is None and not any(sides):
        raise ValueError(
            f"predecessor_gains has no reference side along axis {axis}: the references "
            f"{lattice._references_text()!r} include no face x{axis + 1}- or x{axis + 1}+; "
            "give direction=+1 or direction=-1")
    n = lattice.shape[axis]
    shape = [1] * lattice.ndim
    shape[axis] = n
    if direction is not None:
        ahead = np.full(n, 1.0 if direction > 0 else 0.0)
    elif sides == (False, True):
        ahead = np.ones(n)
    elif sides == (True, False):
        ahead = np.zeros(n)
    else:
        x = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1)
        ahead = np.heaviside(x - 0.5, 0.5)
    forward = [k0] * lattice.ndim
    backward = [k0] * lattice.ndim
    forward[axis] = (k0 * ahead).reshape(shape)
    backward[axis] = (k0 * (1.0 - ahead)).reshape(shape)
    looks = 'toward the references' if direction is None else f"direction={direction:+d}"
    return Gains(lattice, forward, backward, b0,
                 description=f"predecessor(k0={k0:g}, b0={b0:g}, axis={axis}, {looks})",
                 parameters={'kind': 'predecessor', 'k0': k0, 'b0': b0, 'axis': axis,
                             'direction': direction})


def profile_gains(lattice, forward, backward, damping):
    """Gains sampled from continuous profiles ``k_d^f(x)``, ``k_d^b(x)``, ``b(x)`` (eq. gain_approx).

    Parameters
    ----------
    lattice : Lattice
    forward, backward : callable, float, or sequence of D of these
        ``k_d^f`` and ``k_d^b``.  A callable is called as ``f(x_1, ..., x_D)`` with the open
        grid of :meth:`Lattice.grid` (so a profile of ``x_d`` alone stays one-dimensional
        and the formation stays separable); it must return values broadcastable to the
        lattice.  One callable (not in a list) serves every axis.
    damping : callable or float
        ``b(x)``.

    Examples
    --------
    A forward-backward asymmetry that grows along x1 (a Theorem 3 mistuning profile):

    >>> import lattice_control as lc
    >>> lat = lc.Lattice((11, 4))
    >>> g = lc.profile_gains(lat, forward=[lambda x1, x2: 1 + 0.1 * x1, 1.0],
    ...                      backward=[lambda x1, x2: 1 - 0.1 * x1, 1.0], damping=0.5)
    >>> g.is_separable, g.forward[0].shape
    (True, (11, 1))
    """
    _check_lattice(lattice, 'profile_gains')
    grid = lattice.grid()

    def sample(name, profile):
        if callable(profile):
            try:
                return profile(*grid)
            except Exception as exc:
                raise TypeError(f"{name} profile must accept the {lattice.ndim} coordinates "
                                f"x_1..x_D as arrays; calling it raised {exc!r}") from exc
        return profile

    D = lattice.ndim
    return Gains(
        lattice,
        [sample(f"forward[{d}]", f) for d, f in enumerate(per_axis('forward', forward, D))],
        [sample(f"backward[{d}]", f) for d, f in enumerate(per_axis('backward', backward,
                                                                      D))],
        sample('damping', damping), description='profile',
        parameters={'kind': 'profile', 'forward': forward, 'backward': backward,
                    'damping': damping})


def transfer_gains(gains, lattice):
    """Resample gains onto another lattice by interpolation in ``x_d = i_d / (n_d - 1)``.

    Each array (``forward[d]``, ``backward[d]``, ``damping``) is read as samples of a profile
    on ``[0, 1]^D`` at the paper's drawing ``x_d = i_d / (n_d - 1)`` (eq. gain_approx) and
    interpolated (multilinear, along each axis on which it varies) at the new lattice's
    nodes.  A profile design (``forward[d]`` a function of ``i_d`` alone) stays one, with
    compact ``(1, .., n_d, .., 1)`` arrays, so a design found at small N transfers to any N.
    Entries that name no edge of the source lattice (and reference vehicles' own gains) are
    first replaced by their nearest used neighbour.  Interpolation never leaves the range of
    the samples, so a design inside ``|k - k0| <= eps`` stays inside.

    Parameters
    ----------
    gains : Gains or GainDesign
        The design to resample (a GainDesign's ``gains``).
    lattice : Lattice or shape
        The target lattice, with the same dimension.

    Returns
    -------
    Gains

    Examples
    --------
    A linear profile is reproduced exactly on a finer lattice where the source has samples;
    beyond the last used forward gain (``x1 = 3/4``: the node at ``x1 = 1`` is a reference
    vehicle, whose gains are not part of the design) it is held constant:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> small = lc.profile_gains(lc.Lattice((5, 3)), forward=[lambda x1, x2: 1 + 0.2 * x1, 1.0],
    ...                          backward=1.0, damping=0.5)
    >>> big = lc.transfer_gains(small, lc.Lattice((41, 30)))
    >>> x1 = big.lattice.axis_positions(0)
    >>> forward = big.forward[0].ravel()
    >>> bool(np.allclose(forward[x1 <= 0.75], 1 + 0.2 * x1[x1 <= 0.75]))
    True
    >>> bool(np.allclose(forward[x1 > 0.75], 1.15))
    True
    >>> big.forward[0].shape, big.is_separable
    ((41, 1), True)
    """
    if isinstance(gains, GainDesign):
        gains = gains.gains
    if not isinstance(gains, Gains):
        raise TypeError(f"gains must be a lattice_control.Gains or GainDesign, got "
                        f"{type(gains).__name__}")
    if isinstance(lattice, Lattice):
        target = lattice
    else:
        target = Lattice(lattice, references=gains.lattice.faces or 'x1+') \
            if isinstance(lattice, (numbers.Integral, tuple, list)) \
            and not isinstance(lattice, bool) else None
        if target is None:
            raise TypeError(f"lattice must be a lattice_control.Lattice or a shape, got "
                            f"{type(lattice).__name__}")
    source = gains.lattice
    if target.ndim != source.ndim:
        raise ValueError(f"lattice must have the dimension of the gains' lattice "
                         f"({source.ndim}), got a {target.ndim}-D lattice {target!r}")
    forward_used, backward_used, vehicle = _gain_arrays.edge_masks(source)

    def resample(array, used):
        # Reduce the used mask to the compact shape of the array, fill, then interpolate.
        axes = tuple(e for e in range(source.ndim) if array.shape[e] == 1)
        compact_used = used.any(axis=axes, keepdims=True) if axes else used
        values = array.copy()
        if compact_used.any():
            values = values.ravel()[_gain_arrays.nearest_fill_index(compact_used)].reshape(array.shape)
        for e in range(source.ndim):
            if values.shape[e] == 1:
                continue
            x_old = np.linspace(0.0, 1.0, source.shape[e])
            x_new = target.axis_positions(e) if target.shape[e] > 1 else np.zeros(1)
            values = np.apply_along_axis(lambda v: np.interp(x_new, x_old, v), e, values)
        return values

    D = source.ndim
    forward = [resample(gains.forward[d], forward_used[d]) for d in range(D)]
    backward = [resample(gains.backward[d], backward_used[d]) for d in range(D)]
    damping = resample(gains.damping, vehicle)
    shape = ' x '.join(map(str, source.shape))
    return Gains(target, forward, backward, damping,
                 description=f"{gains.description} resampled from {shape}",
                 parameters={**gains.parameters, 'resampled_from': source.shape})
