"""The PDE (continuum) model of a lattice formation and its eigenvalues.

The model (eq. PDE of the paper) on the unit cell ``[0, 1]^D``::

    (d^2/dt^2 + b(x) d/dt) p = sum_d [ k_d^{f-b}(x) / (n_d - 1)       dp/dx_d
                                     + k_d^{f+b}(x) / (2 (n_d - 1)^2) d^2p/dx_d^2 ]

with ``k_d^{f+-b} = k_d^f +- k_d^b`` (eq. f+b-etc), the continuous gain profiles of eq.
gain_approx (vehicle ``i`` sits at ``x_d = i_d / (n_d - 1)``).  Boundary conditions per face:
Dirichlet ``p = 0`` on a face holding reference vehicles, Neumann ``dp/dx_d = 0`` on the
others (eq. BC, generalised to any set of reference faces).  An axis with ``n_d = 1`` has no
derivative terms.

Eigenvalues: ``p = exp(s t) phi(x)`` gives ``s^2 phi + s b phi = L phi``.

Methods (:func:`pde_eigenvalues`)
    structured (the closed form; alias ``'closed_form'``)
        For symmetric constant gains ``k_d^f = k_d^b = k_d`` and constant ``b0``:
        ``lambda_l = sum_d k_d omega_{d,l_d}^2 / (n_d - 1)^2`` (eq. lamda-symmetric,
        generalised; ``omega`` the frequencies of the basis, ``_galerkin.axis_basis``)
        and ``s^+-`` of ``s^2 + b0 s + lambda_l = 0`` (eqs. s-quad, eigenvalue).
    Galerkin
        Tensor products of a per-axis Fourier basis that satisfies the boundary conditions
        (``_galerkin.axis_basis``), the operator projected with composite Gauss-Legendre
        quadrature, and the ``2B x 2B`` companion eigenproblem (see
        :func:`pde_eigenvalues`, Notes).

The PDE is an approximation of the formation: for the low modes its eigenvalues differ from
the state-space ones by a relative ``O(1/n)`` (the Lemma: ``O(1/n1^3)`` absolute for the
symmetric margin, ``O(1/n1^2) + O(eps^2)`` mistuned).  See :func:`pde_eigenvalues` for the
Galerkin's convergence in the number of basis functions.
"""

import math
import numbers

import numpy as np
import scipy.interpolate as interpolate

from . import _galerkin, _separable
from ._dynamics import model_text
from ._resolve import resolve
from ._validation import check_keywords, check_method, check_tol, per_axis
from .exceptions import MethodNotApplicableError
from .formation import Formation
from .lattice import Lattice

__all__ = ['PDEModel', 'pde_eigenvalues']

_KINDS = ('neumann', 'dirichlet')
# Default number of basis functions: about this many in total, split evenly over the axes.
_DEFAULT_TOTAL_BASIS = 256


def _as_profile(name, value):
    if callable(value):
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a callable of (x_1, ..., x_D) or a positive number, "
                        f"got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {name}={value!r}")
    return value


class PDEModel:
    """The continuous description of a formation: lattice shape, boundaries and gain profiles.

    Parameters
    ----------
    lattice : Lattice or int or sequence of int
        The lattice (its shape ``n_d`` sets the PDE coefficients, its reference faces the
        Dirichlet faces), or a shape combined with `references`.
    forward, backward : callable, float, or sequence of D of these
        ``k_d^f(x)`` and ``k_d^b(x)``: callables ``f(x_1, ..., x_D)`` on ``[0, 1]^D``
        evaluated with broadcastable arrays (the convention of
        :func:`lattice_control.profile_gains`), or constants.  One value (not in a list)
        serves every axis.
    damping : callable or float
        ``b(x)``.
    references : str or sequence of str, optional
        Only with a shape: the reference (Dirichlet) faces, as in
        :class:`lattice_control.Lattice`; default ``'x1+'`` (Assumption 2).
    description : str, optional
        Shown in the repr.

    Attributes
    ----------
    lattice : Lattice
    shape : tuple of int
    ndim : int
    boundary : tuple of (str, str)
        Per axis, the boundary type at ``x_d = 0`` and at ``x_d = 1``, each ``'neumann'``
        or ``'dirichlet'``.
    forward, backward : tuple
        One profile (callable or float) per axis.
    damping : callable or float

    Examples
    --------
    Assumption 2 on a 26 x 25 lattice with symmetric gains:

    >>> import lattice_control as lc
    >>> model = lc.PDEModel((26, 25), forward=0.01, backward=0.01, damping=0.05)
    >>> model.boundary
    (('neumann', 'dirichlet'), ('neumann', 'neumann'))
    >>> model
    <PDEModel 26 x 25, x1: neumann/dirichlet, x2: neumann/neumann, gains custom>
    """

    def __init__(self, lattice, forward, backward, damping, *, references=None,
                 description=None):
        if isinstance(lattice, Lattice):
            if references is not None:
                raise TypeError("references must not be given with a Lattice (it has its "
                                f"own); got references={references!r}")
        else:
            lattice = Lattice(lattice, references='x1+' if references is None
                              else references)
        if lattice.face_sides is None:
            raise ValueError("the PDE model needs references on whole lattice faces "
                             "(Dirichlet faces); these references are an explicit set of "
                             "nodes")
        self.lattice = lattice
        self.shape = lattice.shape
        self.ndim = lattice.ndim
        self.boundary = tuple((_KINDS[low], _KINDS[high]) for low, high in lattice.face_sides)
        D = self.ndim
        self.forward = tuple(_as_profile(f"forward[{d}]", f)
                             for d, f in enumerate(per_axis('forward', forward, D)))
        self.backward = tuple(_as_profile(f"backward[{d}]", f)
                              for d, f in enumerate(per_axis('backward', backward, D)))
        self.damping = _as_profile('damping', damping)
        self.description = description or 'custom'

    @classmethod
    def from_formation(cls, formation):
        """The PDE model of a lattice `formation` (eq. gain_approx read backwards).

        Gains made by the factories keep their exact profiles: symmetric and
        :func:`~lattice_control.mistuned_gains` give constants,
        :func:`~lattice_control.dirichlet_mistuned_gains` the Heaviside steps and
        :func:`~lattice_control.profile_gains` its own callables.  Other gains, known only
        at the nodes, become their piecewise-(multi)linear interpolants.

        Parameters
        ----------
        formation : Formation
            On a :class:`~lattice_control.Lattice` with reference faces.

        Returns
        -------
        PDEModel

        Examples
        --------
        >>> import lattice_control as lc
        >>> f = lc.lattice_formation((11, 10), k0=0.01, b0=0.5, eps=0.001)
        >>> m = lc.PDEModel.from_formation(f)
        >>> m.forward, m.backward
        ((0.011, 0.01), (0.009000000000000001, 0.01))
        """
        if not isinstance(formation, Formation):
            raise TypeError(f"formation must be a lattice_control.Formation, got "
                            f"{type(formation).__name__}")
        if not formation.is_lattice:
            raise ValueError("the PDE model needs a lattice information graph; this "
                             "formation is on a general InformationGraph")
        if not formation.is_classic:
            raise MethodNotApplicableError(
                "the PDE model is the continuum limit of the paper's model (absolute "
                f"damping, no lag, no delay); this formation has{model_text(formation)[1:]}: "
                "use lattice_control.stability_margin and the time responses of the "
                "Formation itself")
        lattice, gains = formation.lattice, formation.gains
        if lattice.face_sides is None:
            raise ValueError("the PDE model needs references on whole lattice faces; this "
                             "formation's references are an explicit set of nodes")
        if formation.is_directed:
            # With k^b = 0 the modes decay like exp(-(n - 1) x): one e-fold per vehicle,
            # where the second-order continuum expansion is no longer an approximation.
            raise MethodNotApplicableError(
                "the PDE model needs modes that vary slowly from vehicle to vehicle, but this "
                "formation has a zero gain in one direction of some edge: a one-directional "
                "axis' modes decay like exp(-(n - 1) x), and the PDE's least eigenvalue "
                "k^{f-b}^2 / (2 k^{f+b}) is half the lattice's (k0 / 2 for predecessor "
                "following, whose exact value is k0); use lattice_control.stability_margin "
                "(method='structured') for the exact margin")
        p = gains.parameters
        kind = p.get('kind')
        D = lattice.ndim
        if kind == 'symmetric':
            forward = backward = p['k0']
            damping = p['b0']
        elif kind == 'mistuned':
            forward = [p['k0']] * D
            backward = [p['k0']] * D
            forward[p['axis']] = p['k0'] + p['eps']
            backward[p['axis']] = p['k0'] - p['eps']
            damping = p['b0']
        elif kind == 'dirichlet_mistuned':
            k0, eps = p['k0'], p['eps']
            # eq. of the all-Dirichlet mistuned corollary: k0 +- 2 eps (H(x_d - 1/2) - 1/2).
            forward = [_heaviside_profile(d, k0, +2.0 * eps) for d in range(D)]
            backward = [_heaviside_profile(d, k0, -2.0 * eps) for d in range(D)]
            damping = p['b0']
        elif kind == 'profile':
            forward, backward, damping = p['forward'], p['backward'], p['damping']
        else:
            shape = lattice.shape
            forward = [_node_interpolant(a, shape) for a in gains.forward]
            backward = [_node_interpolant(a, shape) for a in gains.backward]
            damping = _node_interpolant(gains.damping, shape)
        return cls(lattice, forward, backward, damping, description=gains.description)

    def _symmetric_constants(self, points):
        """``(k_d per axis, b0)`` when the gains are symmetric constants, else None.

        Callables are sampled at `points` (per axis; the Galerkin quadrature nodes): a
        profile constant there gives exactly the closed form's Galerkin matrices.
        """
        probe = [np.asarray(x).reshape([-1 if e == d else 1 for e in range(self.ndim)])
                 for d, x in enumerate(points)]
        shape = tuple(len(x) for x in points)

        def constant(name, profile):
            if not callable(profile):
                return profile
            values = _galerkin.evaluate(name, profile, probe, shape)
            first = values.reshape(-1)[0]
            return float(first) if np.all(values == first) else None

        gains = []
        for d in range(self.ndim):
            kf = constant(f"forward[{d}]", self.forward[d])
            kb = constant(f"backward[{d}]", self.backward[d])
            if kf is None or kb is None or (kf != kb and self.shape[d] > 1):
                return None
            gains.append(kf)
        b0 = constant('damping', self.damping)
        return None if b0 is None else (tuple(gains), b0)

    def __repr__(self):
        shape = ' x '.join(map(str, self.shape))
        sides = ', '.join(f"x{d + 1}: {low}/{high}"
                          for d, (low, high) in enumerate(self.boundary))
        return f"<PDEModel {shape}, {sides}, gains {self.description}>"


def _heaviside_profile(axis, k0, amplitude):
    def profile(*x):
        return k0 + amplitude * (np.heaviside(x[axis] - 0.5, 0.5) - 0.5)
    return profile


def _node_interpolant(array, shape):
    """Multilinear interpolant over ``[0, 1]^D`` of a compact node array (see gains.py)."""
    array = np.asarray(array, dtype=float)
    if array.size == 1:
        return float(array.reshape(-1)[0])
    axes = [d for d, size in enumerate(array.shape) if size > 1]
    points = tuple(np.linspace(0.0, 1.0, shape[d]) for d in axes)
    values = array.reshape([array.shape[d] for d in axes])
    interpolant = interpolate.RegularGridInterpolator(points, values, method='linear')

    def profile(*x):
        coords = np.broadcast_arrays(*[np.clip(x[d], 0.0, 1.0) for d in axes])
        flat = np.stack([c.reshape(-1) for c in coords], axis=-1)
        return interpolant(flat).reshape(coords[0].shape)
    return profile


# -- the eigenvalue solver -----------------------------------------------------------------
_METHODS = ('auto', 'structured', 'galerkin')


def _as_model(system):
    """The PDE model of `system`: itself, or that of the formation it resolves to."""
    if isinstance(system, PDEModel):
        return system
    model = resolve(system, name='system', expected="a PDEModel, a Formation or a "
                    "StateSpace built by lattice_control")
    if model.foreign:
        raise TypeError("pde_eigenvalues needs a formation: this StateSpace was not built "
                        "by lattice_control (or was modified), so it has no lattice")
    return PDEModel.from_formation(model.formation)


def _basis_sizes(nbasis, model):
    D = model.ndim
    active = [d for d in range(D) if model.shape[d] > 1]
    if nbasis is None:
        per_axis = max(2, round(_DEFAULT_TOTAL_BASIS ** (1.0 / max(len(active), 1))))
        sizes = [per_axis] * D
    else:
        sizes = list(nbasis) if isinstance(nbasis, (list, tuple)) else [nbasis] * D
        if len(sizes) != D:
            raise ValueError(f"nbasis given per axis must have one entry for each of the {D} "
                             f"axes, got {len(sizes)}")
        for size in sizes:
            if isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 1:
                raise ValueError(f"nbasis must be a positive integer or a sequence of them, "
                                 f"got nbasis={nbasis!r}")
    # An axis with a single node carries only the constant mode.
    return [int(s) if model.shape[d] > 1 else 1 for d, s in enumerate(sizes)]


def pde_eigenvalues(system, *, method='auto', tol=1e-10, nbasis=None, k=None,
                    return_modes=False, quadrature=None, breakpoints=(0.5,), **kwargs):
    """Eigenvalues of the PDE model of a formation, least stable first.

    Parameters
    ----------
    system : PDEModel, Formation, or StateSpace
        A continuous description, or a lattice formation (converted with
        :meth:`PDEModel.from_formation`), or a ``StateSpace`` built by lattice_control.
    nbasis : int or sequence of int, optional
        Basis functions per axis (one entry per axis, or one for all); default about
        ``256^(1/D)`` per axis.  Axes with ``n_d = 1`` always get 1 (the constant).
    method : {'auto', 'structured', 'galerkin'}, optional
        ``'structured'`` (the closed form; ``'closed_form'`` is its former name, an alias)
        needs symmetric constant gains (``k_d^f = k_d^b`` constant per axis, constant
        damping); ``'auto'`` uses it then and the Galerkin method otherwise.  Both return
        the modes of the same index set ``l_d < nbasis_d``.
    tol : float, optional
        Relative accuracy requested, in ``(0, 1)`` (default ``1e-10``).  Both methods are
        direct (the closed form, and dense eigenvalues of the projected operator, each to
        rounding), so `tol` changes no value: the Galerkin discretisation error is set by
        `nbasis` (see Notes), and the method warns where the basis under-resolves the
        transport term.
    k : int, optional
        Return only the `k` least stable eigenvalues (default all ``2 B``).
    return_modes : bool, optional
        Also return the mode shapes ``phi(x)`` at the lattice nodes
        ``x_d = i_d / (n_d - 1)`` (reference nodes included).
    quadrature : int, optional
        Gauss-Legendre nodes per panel and axis for the Galerkin integrals (default
        ``nbasis_d + 16``; raise it for rough gain profiles).
    breakpoints : sequence of float, optional
        Panel boundaries in ``(0, 1)``, the same on every axis; put jumps of the gain
        profiles here (the default ``(0.5,)`` is the jump of the all-Dirichlet mistuned
        design).

    Returns
    -------
    eigenvalues : ndarray of complex, shape (k,) or (2 B,)
        Sorted by real part, descending (ties: smaller ``|imag|`` first, then positive
        imaginary part first): the first is the least stable, and ``-eigenvalues[0].real``
        is the PDE's stability margin.
    modes : ndarray of complex, shape (len(eigenvalues),) + lattice shape
        Only with `return_modes`; each normalised to largest modulus 1 (real and positive
        there).

    Notes
    -----
    Galerkin: with the orthonormal basis ``phi_j`` of the module docstring the mass matrix is
    the identity, ``C_ij = <phi_i, b phi_j>`` and ``K_ij = -<phi_i, L phi_j>`` using the
    basis' exact derivatives (no integration by parts is needed: every basis function
    satisfies the boundary conditions).  When direction ``d``'s coefficients depend on
    ``x_d`` alone (separable gains: symmetric, Theorem 2, the Dirichlet design, per-axis
    profiles) and the damping is uniform, ``K`` is exactly the Kronecker sum of 1-D
    Galerkin matrices, and the solver diagonalises those instead of the ``B x B`` matrix.
    For symmetric constant gains ``K`` is diagonal and the Galerkin eigenvalues equal the
    closed form to rounding.

    Convergence in the number of basis functions.  For mistuned profiles the exact
    eigenfunctions do not extend smoothly past the boundary the way the cosine/sine basis
    does, so convergence is algebraic.  Measured on the least stable eigenvalue (1-D,
    ``k0 = 0.01``, ``b0 = 0.5``, ``eps = 0.001``, ``n1 = 21``), relative error against the
    analytic PDE solution for Theorem 2's gains: 3.3e-4, 4.4e-5, 5.6e-6, 7.0e-7 at
    ``nbasis`` = 8, 16, 32, 64, i.e. ``nbasis^-3``.  The profile ``k~^m = x1``, a
    non-uniform damping ``b0 (1 + x1 / 2)`` and the Heaviside design of the all-Dirichlet
    corollary (jump on a panel boundary) converge at the same rate (against a 512-function
    reference).

    Limits.  The first-derivative (transport) term confines the mistuned modes: for
    Theorem 2's gains the least stable one goes like ``exp(-r x1)``, ``r = eps (n1 - 1) /
    k0``.  The basis needs ``nbasis`` above about ``6 r`` (fewer give errors above 1e-4 and
    spurious complex eigenvalues; a warning says so), and the projected operator is
    non-normal by about ``exp(r)``, so beyond ``r ~ 20`` the Galerkin eigenvalues are not
    reliable in double precision (warned too).  The formation itself is just as
    non-normal there; lattice_control's exact margins symmetrize it first.

    The PDE approximates the formation: for the low modes the relative difference to the
    state-space eigenvalues is ``O(1/n)`` (about ``1/(n1 - 1)`` along the reference axis
    and ``2/n_d`` along Neumann-Neumann axes), i.e. the Lemma's ``O(1/n1^3)`` absolute on
    the symmetric margin and ``O(1/n1^2) + O(eps^2)`` on the mistuned one.

    Examples
    --------
    The margin of the PDE against dense eig of the state space, symmetric and mistuned
    (the Lemma: relative differences ``~1/(n1 - 1)`` and ``~1/(2 (n1 - 1))`` here):

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> for eps in (0.0, 0.001):
    ...     f = lc.lattice_formation((21, 20), k0=0.01, b0=0.5, eps=eps)
    ...     pde = -lc.pde_eigenvalues(f, nbasis=(32, 2), k=1)[0].real
    ...     ssm = -np.linalg.eigvals(f.to_ss().A).real.max()
    ...     print(f"{pde:.4e} {ssm:.4e} {pde / ssm - 1:.3f}")
    1.2340e-04 1.1740e-04 0.051
    4.6238e-04 4.5105e-04 0.025

    The Galerkin method reproduces the closed form for symmetric gains:

    >>> f = lc.lattice_formation((26, 25), k0=0.01, b0=0.05)
    >>> closed = lc.pde_eigenvalues(f, nbasis=8, method='structured')
    >>> galerkin = lc.pde_eigenvalues(f, nbasis=8, method='galerkin')
    >>> bool(np.allclose(closed, galerkin, rtol=1e-10, atol=1e-14))
    True
    """
    check_keywords(kwargs)
    requested, method = method, check_method(method, _METHODS)
    check_tol(tol)
    model = _as_model(system)
    sizes = _basis_sizes(nbasis, model)
    B = math.prod(sizes)
    if k is not None:
        if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 1 <= k <= 2 * B:
            raise ValueError(f"k must be an integer in 1..{2 * B} (twice the {B} basis "
                             f"functions), got k={k!r}")
    try:
        points = [float(p) for p in breakpoints]
    except (TypeError, ValueError):
        raise TypeError(f"breakpoints must be a sequence of numbers, got "
                        f"breakpoints={breakpoints!r}") from None
    if any(not 0 < p < 1 for p in points) or points != sorted(set(points)):
        raise ValueError(f"breakpoints must be increasing distinct numbers in (0, 1), got "
                         f"breakpoints={tuple(points)!r}")
    if quadrature is not None and (isinstance(quadrature, bool)
                                   or not isinstance(quadrature, numbers.Integral)
                                   or quadrature < 1):
        raise ValueError(f"quadrature must be a positive integer, got "
                         f"quadrature={quadrature!r}")
    breakpoints = np.asarray(points, dtype=float)
    symmetric = model._symmetric_constants(
        [entry[0] for entry in _galerkin.axis_setup(model, sizes, quadrature, breakpoints)])
    if method == 'structured' and symmetric is None:
        raise ValueError(f"method={requested!r} needs symmetric constant gains (forward == "
                         "backward constant on every axis, constant damping); use "
                         "method='galerkin' for these profiles")
    if method == 'structured' or (method == 'auto' and symmetric is not None):
        eigenvalues, vectors = _galerkin.closed_form(model, sizes, symmetric)
    else:
        eigenvalues, vectors = _galerkin.galerkin(model, sizes, quadrature, breakpoints,
                                                  vectors=return_modes)
    order = _separable.rightmost_order(eigenvalues)[:k]
    eigenvalues = eigenvalues[order]
    if not return_modes:
        return eigenvalues
    return eigenvalues, _galerkin.modes(model, sizes, vectors(order))


