"""The paper's closed-form stability margins, and exact discrete spectra for symmetric gains.

Two kinds of formula live here.

Asymptotic formulas of the paper (each cites its equation label in the ``.tex``)
    :func:`theorem1_margin` (eq. less_stable_eigenvalue), :func:`corollary1_margin`
    (eq. stability-margin-symmetric-square), :func:`theorem2_margin`
    (eq. stability-margin-mistuned), :func:`corollary2_margin`
    (eq. stability-margin-asymmetric-square), :func:`dirichlet_symmetric_margin` and
    :func:`dirichlet_mistuned_margin` (the two all-Dirichlet corollaries of Sec. "Other
    boundary conditions"), :func:`lemma_least_eigenvalue` / :func:`lemma_margin` (the Lemma,
    eqs. least_eigenvalue_discrete1 and least_eigenvalue_continuous) and
    :func:`theorem3_eigenvalue` (eq. less_stable_eig_mistuning_D, any mistuning profile).
    They are derived from the PDE model and are asymptotic: in ``n_1 -> infinity`` and, for
    the mistuned ones, ``eps -> 0``.  Each docstring states its regime and how far it is from
    the exact discrete margin; where they disagree with exact numerics, the numerics are
    right.
Laws of the follow-up literature at fixed asymmetry (``n_1 -> infinity``, ``eps`` fixed)
    :func:`asymmetric_margin_limit` (the size-independent margin of constant mistuning,
    Hao and Barooah, arXiv 1108.1844) and :func:`hinf_growth_rate` (the exponential growth
    of ``||G_we||_inf``, Herman, Martinec, Hurak and Sebek, arXiv 1409.4605).
Predecessor following (one-directional lattices, ``eps = k0``)
    :func:`predecessor_margin` (exact and size-independent), :func:`predecessor_hinfnorm`
    (exact, below the resonance threshold ``k0 <= b0^2 / 2``) and
    :func:`predecessor_hinf_growth_rate` (the geometric growth of ``||G_we||_inf`` per
    vehicle above it).
Exact discrete closed forms for symmetric gains
    :func:`symmetric_axis_eigenvalues`, :func:`symmetric_laplacian_eigenvalues`,
    :func:`symmetric_laplacian_eigenvalue_min` and :func:`symmetric_margin_exact`, valid for
    every size, every ``D`` and every set of reference faces.

The *stability margin* here is the paper's Definition 1, ``S = |Re s|`` of the least stable
closed-loop eigenvalue.  It is unrelated to :func:`control.stability_margins` (gain and phase
margins of a loop transfer function).  Every closed-loop pair solves ``s^2 + b0 s + lambda =
0`` (eq. s-quad) for an eigenvalue ``lambda`` of the grounded Laplacian; the less stable root
is formed without cancellation (:func:`lattice_control._spectral.closed_loop_roots`), so
margins of ``1e-12`` keep all their digits.

The paper's formulas (all but :func:`theorem3_eigenvalue`) accept numpy arrays for their
size and gain arguments and broadcast; scalar input gives a Python float.
"""

import math
import numbers
import warnings

import numpy as np
import scipy.integrate as si
from scipy.optimize import minimize_scalar

from ._spectral import closed_loop_roots, margin_from_eigenvalue, uniform_axis_eigenvalues
from ._validation import check_positive_scalar, check_shape
from .lattice import Lattice

__all__ = ['theorem1_margin', 'corollary1_margin', 'theorem2_margin', 'corollary2_margin',
           'dirichlet_symmetric_margin', 'dirichlet_mistuned_margin',
           'asymmetric_margin_limit', 'hinf_growth_rate',
           'predecessor_margin', 'predecessor_hinfnorm', 'predecessor_hinf_growth_rate',
           'lemma_least_eigenvalue', 'lemma_margin', 'theorem3_eigenvalue',
           'symmetric_axis_eigenvalues', 'symmetric_laplacian_eigenvalues',
           'symmetric_laplacian_eigenvalue_min', 'symmetric_margin_exact']


# -- argument handling -------------------------------------------------------------------
def _real_array(name, value):
    if isinstance(value, bool) or isinstance(value, np.bool_):
        raise TypeError(f"{name} must be a real number or array, got {value!r}")
    try:
        array = np.asarray(value)
    except Exception:  # pragma: no cover - numpy raises many types here
        raise TypeError(f"{name} must be a real number or array, got {value!r}") from None
    if array.dtype == bool or not np.issubdtype(array.dtype, np.number) \
            or np.iscomplexobj(array):
        raise TypeError(f"{name} must be a real number or array, got {value!r}")
    array = array.astype(float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {name}={value!r}")
    return array


def _positive(name, value):
    array = _real_array(name, value)
    if np.any(array <= 0):
        raise ValueError(f"{name} must be positive, got {name}={value!r}")
    return array


def _size(name, value, minimum):
    array = _real_array(name, value)
    if np.any(array < minimum):
        raise ValueError(f"{name} must be >= {minimum}, got {name}={value!r}")
    return array


def _eps(eps, k0):
    eps = _real_array('eps', eps)
    if np.any(eps < 0) or np.any(eps >= k0):
        raise ValueError(f"eps must satisfy 0 <= eps < k0 (the paper's eps in [0, k0)), got "
                         f"eps={eps.tolist()!r} with k0={np.asarray(k0).tolist()!r}")
    return eps


def _dimension(D):
    if isinstance(D, bool) or not isinstance(D, numbers.Integral) or D < 1:
        raise ValueError(f"D must be a positive integer (the lattice dimension), got D={D!r}")
    return int(D)


def _variant(variant):
    if variant not in ('paper', 'half'):
        raise ValueError(f"Unknown value {variant!r} for variant; valid options are "
                         "'paper' (n1 - 1, as printed) and 'half' (n1 - 1/2)")
    return 1.0 if variant == 'paper' else 0.5


def _out(array):
    return float(array) if np.ndim(array) == 0 else array


# -- Theorems 1 and 2 and their corollaries ----------------------------------------------
def theorem1_margin(n1, k0, b0, *, variant='paper'):
    """Theorem 1 (eq. less_stable_eigenvalue): ``S = pi^2 k0 / (4 b0 (n1 - 1)^2)``.

    Parameters
    ----------
    n1 : float or array_like
        Nodes along ``x1`` (the axis normal to the reference face), ``n1 >= 2``.
    k0, b0 : float or array_like
        Symmetric proportional and damping gains, positive.
    variant : {'paper', 'half'}, optional
        ``'paper'`` evaluates the formula as printed; ``'half'`` replaces ``n1 - 1`` by
        ``n1 - 1/2``, which matches the discrete model to ``O(1/n1^4)``.

    Returns
    -------
    float or ndarray

    Notes
    -----
    Regime: Assumptions 1-2 (references on the face ``x1+`` only), symmetric gains,
    ``n1 -> infinity`` with ``n1 >> 1 + pi sqrt(k0) / b0`` (overdamped least stable pair).
    The other ``n_d`` do not enter: the least stable mode is constant along them.

    The paper's ``+O(1/n1^4)`` is the error of the PDE's own expansion of ``s^+``.  Against
    the discrete (state-space) model the error is ``O(1/n1^3)``: the discrete least
    eigenvalue is ``4 k0 sin^2(pi / (2 (2 n1 - 1))) = pi^2 k0 / (4 (n1 - 1/2)^2) + O(1/n1^4)``
    (the Lemma), so the relative error of the printed formula is about ``-1/(n1 - 1)``
    (it overestimates the margin by ``1/(n1 - 1)``, e.g. 4 % at ``n1 = 26``).  With
    ``variant='half'`` the error drops to ``O(1/n1^4)``.  The exact value for any size is
    :func:`symmetric_margin_exact`.

    Examples
    --------
    Against the exact margin of a 1-D platoon with 100 vehicles:

    >>> import lattice_control as lc
    >>> exact = lc.symmetric_margin_exact(lc.Lattice(101), k0=0.01, b0=0.5)
    >>> paper = lc.theorem1_margin(101, k0=0.01, b0=0.5)
    >>> half = lc.theorem1_margin(101, k0=0.01, b0=0.5, variant='half')
    >>> print(f"{(exact - paper) / paper:.4f} {(exact - half) / half:.1e}")
    -0.0099 -1.1e-05
    """
    shift = _variant(variant)
    n1 = _size('n1', n1, 2)
    k0 = _positive('k0', k0)
    b0 = _positive('b0', b0)
    return _out(np.pi ** 2 * k0 / (4.0 * b0 * (n1 - shift) ** 2))


def corollary1_margin(N, D, k0, b0, *, variant='paper'):
    """Corollary 1 (eq. stability-margin-symmetric-square): ``S = pi^2 k0 / (4 b0 N^(2/D))``.

    Theorem 1 with ``n1 - 1 = n2 = ... = nD = N^(1/D)`` (a square information graph under
    Assumption 2).

    Parameters
    ----------
    N : float or array_like
        Number of vehicles, ``N >= 1``.
    D : int
        Lattice dimension.
    k0, b0 : float or array_like
    variant : {'paper', 'half'}, optional
        ``'half'`` uses ``N^(1/D) + 1/2`` for ``N^(1/D)`` (see :func:`theorem1_margin`).

    Returns
    -------
    float or ndarray

    Notes
    -----
    Regime: ``N -> infinity``; the relative error against the discrete model is about
    ``-1/N^(1/D)`` (``O(1/N^(3/D))`` absolutely), not the printed ``O(1/N^(4/D))``, for the
    reason given in :func:`theorem1_margin`.

    Examples
    --------
    The 2-D square lattice with N = 625 vehicles (26 x 25 nodes):

    >>> import lattice_control as lc
    >>> exact = lc.symmetric_margin_exact((26, 25), k0=0.01, b0=0.5)
    >>> formula = lc.corollary1_margin(625, 2, k0=0.01, b0=0.5)
    >>> print(f"{formula:.4e} {exact:.4e}")
    7.8957e-05 7.5878e-05
    """
    shift = _variant(variant)
    N = _size('N', N, 1)
    D = _dimension(D)
    k0 = _positive('k0', k0)
    b0 = _positive('b0', b0)
    side = N ** (1.0 / D) + (1.0 - shift)
    return _out(np.pi ** 2 * k0 / (4.0 * b0 * side ** 2))


def theorem2_margin(n1, k0, b0, eps):
    """Theorem 2: mistuned margin ``2 eps / (b0 (n1 - 1))`` (eq. stability-margin-mistuned).

    The margin of the mistuned design ``k_(i,i^{1+}) = k0 + eps``, ``k_(i,i^{1-}) = k0 - eps``
    (eq. optimal-mistuned-gains, :func:`lattice_control.mistuned_gains`).

    Parameters
    ----------
    n1 : float or array_like
        Nodes along ``x1``, ``n1 >= 2``.
    k0, b0 : float or array_like
        Nominal gains.
    eps : float or array_like
        Mistuning, ``0 <= eps < k0``.

    Returns
    -------
    float or ndarray

    Notes
    -----
    Regime: first order in ``eps -> 0`` *and* ``n1 -> infinity``.  The printed formula drops
    the symmetric part ``pi^2 k0 / (4 b0 (n1 - 1)^2)`` (inside the paper's ``O(1/n1^2)``);
    add :func:`theorem1_margin` for the Lemma's two-term PDE value.  The derivative
    ``dS/d eps`` at ``eps = 0`` is ``2 / (b0 (n1 - 1))`` with relative error about
    ``-1/(2 (n1 - 1))`` against the discrete model.

    The two limits do not commute.  At a fixed ``eps`` the exact margin does not decay like
    ``1/n1``: it levels off near ``eps^2 / (k0 b0)`` (the size-independent margin of the
    follow-up arXiv:1108.1844; exactly ``-s^+`` of ``lambda = 2 k0 - 2 sqrt(k0^2 - eps^2)`` as
    ``n1 -> infinity``).  The formula therefore holds only while ``eps n1 / k0`` is small.
    For ``k0 = 0.01``, ``b0 = 0.5``, ``eps = 0.1 k0`` the exact 1-D margin is about
    ``2.0e-4`` from ``n1 - 1 = 200`` on, where this formula predicts ``2e-5``.

    Examples
    --------
    The exact 1-D margin from the symmetrized eq. grounded_laplacian: its derivative in eps
    matches the formula, its value at ``eps = 0.1 k0`` does not (the level-off):

    >>> import numpy as np, scipy.linalg as la
    >>> import lattice_control as lc
    >>> def margin(n1, eps, k0=0.01, b0=0.5):
    ...     d = np.full(n1 - 1, 2 * k0)
    ...     d[0] = k0 + eps
    ...     off = np.full(n1 - 2, -np.sqrt((k0 + eps) * (k0 - eps)))
    ...     lam = la.eigh_tridiagonal(d, off, eigvals_only=True, select='i',
    ...                               select_range=(0, 0))[0]
    ...     return 2 * lam / (b0 + np.sqrt(b0 ** 2 - 4 * lam))
    >>> slope = (margin(201, 1e-8) - margin(201, 0.0)) / 1e-8
    >>> print(f"{slope:.5f} {lc.theorem2_margin(201, 0.01, 0.5, 1e-8) / 1e-8:.5f}")
    0.01995 0.02000
    >>> print(f"{margin(201, 0.001):.2e} {lc.theorem2_margin(201, 0.01, 0.5, 0.001):.2e}")
    2.05e-04 2.00e-05
    """
    n1 = _size('n1', n1, 2)
    k0 = _positive('k0', k0)
    b0 = _positive('b0', b0)
    eps = _eps(eps, k0)
    return _out(2.0 * eps / (b0 * (n1 - 1.0)))


def corollary2_margin(N, D, k0, b0, eps):
    """Corollary 2 (eq. stability-margin-asymmetric-square): ``S = 2 eps / (b0 N^(1/D))``.

    Theorem 2 with ``n1 - 1 = N^(1/D)``.

    Parameters
    ----------
    N : float or array_like
        Number of vehicles.
    D : int
    k0, b0, eps : float or array_like
        ``0 <= eps < k0``.

    Returns
    -------
    float or ndarray

    Notes
    -----
    Same regime as :func:`theorem2_margin`: first order in ``eps``, ``N -> infinity``, and
    only while ``eps N^(1/D) / k0`` is small; the symmetric part
    ``pi^2 k0 / (4 b0 N^(2/D))`` is dropped.

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.corollary2_margin(10000, 2, k0=0.01, b0=0.5, eps=0.001)
    4e-05
    """
    N = _size('N', N, 1)
    D = _dimension(D)
    k0 = _positive('k0', k0)
    b0 = _positive('b0', b0)
    eps = _eps(eps, k0)
    return _out(2.0 * eps / (b0 * N ** (1.0 / D)))


def dirichlet_symmetric_margin(N, k0, b0):
    """All-Dirichlet 2-D corollary: ``2 pi^2 k0 / (b0 N)``, references on all four faces.

    The first corollary of the paper's Sec. "Other boundary conditions" (from Corollary 1 of
    Hao, Barooah and Mehta, DSCC 2009): ``N`` vehicles on a ``(sqrt(N) + 2) x (sqrt(N) + 2)``
    lattice whose boundary nodes are all reference vehicles
    (``Lattice(..., references='all')``).

    Parameters
    ----------
    N : float or array_like
        Number of vehicles.
    k0, b0 : float or array_like

    Returns
    -------
    float or ndarray

    Notes
    -----
    Regime: ``N -> infinity``.  The PDE's least eigenvalue is ``2 pi^2 k0 / (sqrt(N) + 1)^2``
    (its length unit is ``n - 1 = sqrt(N) + 1`` spacings), so against the exact discrete margin
    the formula lies above it by about ``2/sqrt(N)`` relative (``O(1/N^(3/2))`` absolute), not by
    the printed ``O(1/N^2)``.  Against Corollary 1 (``D = 2``) it is 8 times larger: that
    factor is the limit ``N -> infinity`` of the exact ratio, which approaches it like
    ``8 (1 - 1/sqrt(N))``.

    Examples
    --------
    >>> import lattice_control as lc
    >>> m = 200
    >>> exact = lc.symmetric_margin_exact(lc.Lattice((m + 2, m + 2), references='all'),
    ...                                   k0=0.01, b0=0.5)
    >>> formula = lc.dirichlet_symmetric_margin(m * m, k0=0.01, b0=0.5)
    >>> print(f"{(exact - formula) / formula * m:.3f}")
    -1.985
    """
    N = _size('N', N, 1)
    k0 = _positive('k0', k0)
    b0 = _positive('b0', b0)
    return _out(2.0 * np.pi ** 2 * k0 / (b0 * N))


def dirichlet_mistuned_margin(N, k0, b0, eps):
    """All-Dirichlet 2-D mistuned corollary: ``8 eps / (b0 sqrt(N))``.

    The second corollary of Sec. "Other boundary conditions" (from Corollary 2 of Hao,
    Barooah and Mehta, DSCC 2009): the lattice of :func:`dirichlet_symmetric_margin` with
    the gains of :func:`lattice_control.dirichlet_mistuned_gains` (``k0 +- eps``, pointing
    toward the nearer reference face along each axis).

    Parameters
    ----------
    N : float or array_like
    k0, b0, eps : float or array_like
        ``0 <= eps < k0``.

    Returns
    -------
    float or ndarray

    Notes
    -----
    Regime: first order in ``eps -> 0`` and ``N -> infinity``, only while
    ``eps sqrt(N) / k0`` is small (as for :func:`theorem2_margin`); the symmetric part is
    dropped.  Each axis contributes ``4 eps / (n - 1)`` to the PDE eigenvalue
    (``n - 1 = sqrt(N) + 1``), so ``dS/d eps`` of the exact margin is
    ``8 / (b0 sqrt(N))`` with relative error about ``-1/sqrt(N)``.  It is 4 times
    Corollary 2 at ``D = 2``.

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.dirichlet_mistuned_margin(10000, 0.01, 0.5, 0.001) / lc.corollary2_margin(
    ...     10000, 2, 0.01, 0.5, 0.001)
    4.0
    """
    N = _size('N', N, 1)
    k0 = _positive('k0', k0)
    b0 = _positive('b0', b0)
    eps = _eps(eps, k0)
    return _out(8.0 * eps / (b0 * np.sqrt(N)))


# -- the Lemma ---------------------------------------------------------------------------
def lemma_least_eigenvalue(n1, k0, eps=0.0, *, model='discrete'):
    """The Lemma's least eigenvalue of ``L`` (1-D, Assumption 2, gains ``k0 +- eps``).

    Parameters
    ----------
    n1 : float or array_like
        Nodes along ``x1``, ``n1 >= 2``.
    k0 : float or array_like
    eps : float or array_like, optional
        Theorem 2 mistuning, ``0 <= eps < k0``.
    model : {'discrete', 'pde'}, optional
        ``'discrete'``: eq. least_eigenvalue_discrete1,
        ``4 k0 sin^2(pi / (2 (2 n1 - 1))) + eps 2 (1 + cos(pi / (2 n1 - 1))) / (2 n1 - 1)``.
        ``'pde'``: eq. least_eigenvalue_continuous,
        ``pi^2 k0 / (4 (n1 - 1)^2) + 2 eps / (n1 - 1)``.

    Returns
    -------
    float or ndarray

    Notes
    -----
    ``'discrete'`` is exact at ``eps = 0`` for every ``n1`` (Yueh's closed form) and exact to
    first order in ``eps``: its ``eps`` coefficient is ``v_0^2 / |v|^2`` for the symmetric
    eigenvector ``v``.  The remainder is ``O(eps^2)`` with a coefficient near ``0.6 / k0``
    while ``eps n1 / k0`` is small (it grows with ``n1`` at fixed ``eps``; see
    :func:`theorem2_margin` for the level-off).  ``'pde'`` differs from ``'discrete'`` by
    ``-pi^2 k0 / (4 (n1 - 1)^3) - eps / (n1 - 1)^2 + ...``: the Lemma's ``O(1/n1^3)``
    (symmetric) and ``O(1/n1^2)`` (mistuned) approximation errors.  For ``D > 1`` under
    Assumption 2 the least eigenvalue is the same (the other axes contribute 0).

    Examples
    --------
    Exact at eps = 0 against dense numerics:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> L = lc.lattice_formation(30, k0=0.01, b0=0.5).laplacian.toarray()
    >>> bool(np.isclose(np.linalg.eigvalsh(L)[0], lc.lemma_least_eigenvalue(30, 0.01),
    ...                 rtol=1e-12, atol=0))
    True
    """
    if model not in ('discrete', 'pde'):
        raise ValueError(f"Unknown value {model!r} for model; valid options are 'discrete' "
                         "(eq. least_eigenvalue_discrete1) and 'pde' "
                         "(eq. least_eigenvalue_continuous)")
    n1 = _size('n1', n1, 2)
    k0 = _positive('k0', k0)
    eps = _eps(eps, k0)
    if model == 'pde':
        return _out(np.pi ** 2 * k0 / (4.0 * (n1 - 1.0) ** 2) + 2.0 * eps / (n1 - 1.0))
    theta = np.pi / (2.0 * n1 - 1.0)
    return _out(4.0 * k0 * np.sin(theta / 2.0) ** 2
                + eps * 2.0 * (1.0 + np.cos(theta)) / (2.0 * n1 - 1.0))


def lemma_margin(n1, k0, b0, eps=0.0, *, model='discrete'):
    """The margin ``-Re s^+`` of ``s^2 + b0 s + lambda = 0`` for the Lemma's ``lambda``.

    Parameters
    ----------
    n1, k0, eps, model
        As in :func:`lemma_least_eigenvalue`.
    b0 : float or array_like
        Damping gain.

    Returns
    -------
    float or ndarray

    Notes
    -----
    With ``model='discrete'`` and ``eps = 0`` this is the exact symmetric margin of any
    lattice under Assumption 2 (equal to :func:`symmetric_margin_exact`); for ``eps > 0`` it
    is first order in ``eps`` (see :func:`lemma_least_eigenvalue`).  ``model='pde'`` gives
    the Lemma's PDE margin, i.e. Theorem 1 plus Theorem 2 before their ``1/n1``
    expansions.  The root is ``s^+ = -2 lambda / (b0 + sqrt(b0^2 - 4 lambda))`` when real
    and ``-b0/2`` otherwise.

    Examples
    --------
    >>> import lattice_control as lc
    >>> f'{lc.lemma_margin(11, 0.01, 0.5):.6e}'
    '4.471669e-04'
    >>> f"{lc.symmetric_margin_exact(lc.Lattice((11, 3)), 0.01, 0.5):.6e}"
    '4.471669e-04'
    """
    b0 = _positive('b0', b0)
    lam = np.asarray(lemma_least_eigenvalue(n1, k0, eps, model=model))
    return _out(margin_from_eigenvalue(lam, b0))


# -- Theorem 3 -----------------------------------------------------------------------------
def _profile_integral(name, profile, weight, D, order):
    """``int over [0,1]^D of profile(x) weight(x1) dx``; the x1 integral adaptive."""
    if not callable(profile):
        value = _real_array(name, profile)
        if value.ndim != 0:
            raise TypeError(f"{name} must be a callable of (x_1, ..., x_D) or a number, got "
                            f"an array of shape {value.shape}")
        return float(value) * si.quad(weight, 0.0, 1.0, epsabs=0, epsrel=1e-13)[0]
    # The other coordinates by composite Gauss-Legendre on [0, 1/2] and [1/2, 1] (exact for
    # profiles that are piecewise polynomials of degree < 2 order with a break at 1/2, such
    # as the paper's Heaviside designs); x1 by adaptive quadrature with 1/2 as a breakpoint.
    nodes, weights = np.polynomial.legendre.leggauss(order)
    nodes = np.concatenate([(nodes + 1) / 4, (nodes + 3) / 4])
    weights = np.concatenate([weights, weights]) / 4
    others = [nodes.reshape([-1 if e == d else 1 for e in range(D)]) for d in range(1, D)]
    other_weights = np.ones([1] * D)
    for d in range(1, D):
        other_weights = other_weights * weights.reshape([-1 if e == d else 1
                                                         for e in range(D)])
    grid_shape = (1,) + (2 * order,) * (D - 1)

    def average(x1):
        x = np.full([1] * D, x1)
        try:
            values = np.asarray(profile(x, *others), dtype=float)
            values = np.broadcast_to(values, grid_shape)
        except Exception as exc:
            raise TypeError(f"{name} must accept the {D} coordinates x_1..x_D as arrays and "
                            f"return values broadcastable to them; calling it raised "
                            f"{exc!r}") from exc
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name} returned non-finite values at x1={x1!r}")
        return float(np.sum(values * other_weights)) * weight(x1)

    return si.quad(average, 0.0, 1.0, points=[0.5], limit=200, epsabs=0, epsrel=1e-12)[0]


def theorem3_eigenvalue(shape, k0, b0, eps, km1=0.0, ks1=0.0, *, order=24):
    """Theorem 3: least stable eigenvalue for mistuning profiles (eq. less_stable_eig_mistuning_D).

    The gains are ``k_d^f = k0 + eps k~_d^f(x)`` and ``k_d^b = k0 + eps k~_d^b(x)``
    (eq. kf-kf-tilde) with ``k~_1^m = k~_1^f - k~_1^b`` and ``k~_1^s = k~_1^f + k~_1^b``
    (eq. ks-km-def), and::

        s_min = s_min^(0)
                - eps pi / (2 b0 (n1 - 1))      * int_[0,1]^D k~_1^m(x) sin(pi x1) dx
                - eps pi^2 / (4 b0 (n1 - 1)^2)  * int_[0,1]^D k~_1^s(x) cos^2(pi x1 / 2) dx

    where ``s_min^(0) = s^+`` of the PDE's symmetric ``lambda = pi^2 k0 / (4 (n1 - 1)^2)``.

    Parameters
    ----------
    shape : int or sequence of int
        ``n1`` or the lattice shape ``(n_1, ..., n_D)``; only ``n1`` and ``D`` matter.
    k0, b0 : float
        Nominal gains.
    eps : float
        Mistuning amount, ``eps >= 0``.
    km1, ks1 : callable or float, optional
        ``k~_1^m(x)`` and ``k~_1^s(x)`` on ``[0, 1]^D``, called as ``f(x_1, ..., x_D)`` with
        broadcastable arrays (the convention of :func:`lattice_control.profile_gains`), or
        constants.  Default 0.
    order : int, optional
        Gauss-Legendre nodes per half-interval for the coordinates ``x_2..x_D``.

    Returns
    -------
    float
        ``s_min`` (negative); the margin is ``-s_min``.

    Warns
    -----
    UserWarning
        When the unperturbed least stable pair is underdamped (``b0^2 < 4 lambda``): the
        formula's ``b0 + 2 s^(0) ~ b0`` step then fails.

    Notes
    -----
    Regime: first order in ``eps -> 0`` and ``n_d -> infinity``, Assumption 2 boundary
    conditions (eq. BC).  The integrals run over the whole cell: the theorem prints
    ``dx_1`` because its profiles depend on ``x1`` only, but the appendix (eq. eig_pert at
    ``l = (1, 0, ..., 0)``, normalisation ``M = 1/2``) integrates over ``[0, 1]^D``, so a
    profile that varies along ``x_2..x_D`` enters through its average over them.  The
    profiles ``k~_d`` of the other axes do not enter at first order.  The step
    ``b0 + 2 s^(0) ~ b0`` costs a relative ``O(1/n1^2)``; the PDE-vs-discrete error of the
    ``eps`` coefficient is a relative ``O(1/n1)``.

    The ``x1`` integral is adaptive (``scipy.integrate.quad``, breakpoint at ``1/2``), so
    profiles with jumps in ``x1`` are fine.

    Examples
    --------
    The Theorem 2 design (``k~^m = 2``) recovers ``-2 eps / (b0 (n1 - 1))`` plus the
    symmetric part:

    >>> import lattice_control as lc
    >>> s = lc.theorem3_eigenvalue((101, 100), 0.01, 0.5, 1e-4, km1=2.0)
    >>> s0 = lc.theorem3_eigenvalue((101, 100), 0.01, 0.5, 0.0)
    >>> print(f"{(s - s0) / 1e-4:.6f} {-2 / (0.5 * 100):.6f}")
    -0.040000 -0.040000

    And a profile ``k~_1^m = x1`` against the exact eigenvalues of the formation (central
    difference in eps):

    >>> import numpy as np
    >>> def least(eps, n1=201, k0=0.01, b0=0.5):
    ...     lat = lc.Lattice(n1)
    ...     g = lc.profile_gains(lat, forward=lambda x: k0 + eps * x / 2,
    ...                          backward=lambda x: k0 - eps * x / 2, damping=b0)
    ...     lam = np.linalg.eigvals(lc.Formation(lat, g).laplacian.toarray()).real.min()
    ...     return -2 * lam / (b0 + np.sqrt(b0 ** 2 - 4 * lam))
    >>> exact = (least(1e-5) - least(-1e-5)) / 2e-5
    >>> formula = (lc.theorem3_eigenvalue(201, 0.01, 0.5, 1e-5, km1=lambda x: x)
    ...            - lc.theorem3_eigenvalue(201, 0.01, 0.5, 0.0)) / 1e-5
    >>> print(f"{exact:.5f} {formula:.5f}")
    -0.00497 -0.00500
    """
    shape = check_shape(shape)
    n1, D = shape[0], len(shape)
    if n1 < 2:
        raise ValueError(f"shape[0] = n1 must be >= 2 (a Dirichlet face at x1 = 1 and "
                         f"vehicles before it), got shape={shape!r}")
    k0 = check_positive_scalar('k0', k0)
    b0 = check_positive_scalar('b0', b0)
    if isinstance(eps, bool) or not isinstance(eps, numbers.Real) or not eps >= 0 \
            or not math.isfinite(eps):
        raise ValueError(f"eps must be a finite real number >= 0, got eps={eps!r}")
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 1:
        raise ValueError(f"order must be a positive integer, got order={order!r}")
    lam0 = np.pi ** 2 * k0 / (4.0 * (n1 - 1) ** 2)
    if b0 ** 2 < 4 * lam0:
        warnings.warn(
            f"the unperturbed least stable pair is underdamped (b0^2 = {b0 ** 2:g} < "
            f"4 lambda = {4 * lam0:g}): Theorem 3 assumes n1 >> 1 + pi sqrt(k0) / b0",
            UserWarning, stacklevel=2)
    s0 = float(closed_loop_roots(lam0, b0)[0].real)
    im = _profile_integral('km1', km1, lambda x: np.sin(np.pi * x), D, int(order))
    is_ = _profile_integral('ks1', ks1, lambda x: np.cos(np.pi * x / 2) ** 2, D, int(order))
    return (s0 - eps * np.pi / (2 * b0 * (n1 - 1)) * im
            - eps * np.pi ** 2 / (4 * b0 * (n1 - 1) ** 2) * is_)


# -- laws of the follow-up literature at fixed eps ---------------------------------------
def asymmetric_margin_limit(k0, b0, eps):
    """Size-independent margin of constant mistuning at fixed ``eps`` (``n1 -> infinity``).

    With Theorem 2's gains ``k0 +- eps`` held fixed as the formation grows, the least
    eigenvalue of the 1-D grounded operator tends to the bottom of the symmetrized Toeplitz
    band, ``lambda_inf = 2 k0 - 2 sqrt(k0^2 - eps^2) = 2 eps^2 / (k0 + sqrt(k0^2 - eps^2))``
    (no boundary mode lies below it), and the margin to ``-Re s+`` of
    ``s^2 + b0 s + lambda_inf = 0``, ``~ eps^2 / (k0 b0)`` for ``eps << k0`` and
    ``lambda_inf << b0^2``: the size-independent margin of Hao and Barooah (arXiv
    1108.1844).  It holds for any ``D`` with the paper's Assumption 2 (the other axes are
    Neumann-Neumann and add 0 to ``lambda_min``).  Theorem 2's ``2 eps / (b0 (n1 - 1))`` is the
    opposite regime, ``eps n1 / k0 << 1``.

    Parameters
    ----------
    k0, b0 : float
    eps : float or array_like
        ``0 <= eps < k0``.

    Returns
    -------
    float or ndarray

    Examples
    --------
    Against the exact margin of a long mistuned platoon (which approaches the limit from
    above):

    >>> import lattice_control as lc
    >>> limit = lc.asymmetric_margin_limit(0.01, 0.5, 0.001)
    >>> print(f"{limit:.4e} {0.001 ** 2 / (0.01 * 0.5):.4e}")
    2.0058e-04 2.0000e-04
    >>> S = lc.stability_margin(lc.lattice_formation(2001, k0=0.01, b0=0.5, eps=0.001)).margin
    >>> bool(limit < S < 1.01 * limit)
    True
    """
    k0 = check_positive_scalar('k0', k0)
    b0 = check_positive_scalar('b0', b0)
    eps = _eps(eps, k0)
    lam = 2 * eps ** 2 / (k0 + np.sqrt(k0 * k0 - eps ** 2))
    return _out(margin_from_eigenvalue(lam, b0))


def hinf_growth_rate(k0, b0, eps):
    """Exponential growth rate of ``||G_we||_inf`` along ``x1`` for Theorem 2's design.

    With the constant mistuning ``k0 +- eps`` (Assumption 2, uniform damping ``b0``), the
    transfer function at ``j w`` is ``(L - z)^{-1}`` with ``z = w^2 - j w b0``; in the block of
    modes constant along ``x2..xD`` (the worst one) ``L`` is the 1-D tridiagonal Toeplitz
    operator with symbol ``f(t) = 2 k0 - (k0 + eps) t - (k0 - eps) / t``, whose image of the unit
    circle is the ellipse ``2 k0 - 2 k0 cos(theta) - 2 j eps sin(theta)``.  For ``z`` inside it
    both roots of ``(k0 + eps) r^2 - (2 k0 - z) r + (k0 - eps) = 0`` lie inside the unit circle
    and the resolvent norm grows like ``rho(z)^(-n1)``, ``rho = max |r|`` (Reichel and
    Trefethen, "Eigenvalues and pseudo-eigenvalues of Toeplitz matrices", 1992).  The
    frequency curve enters the ellipse iff ``eps > b0 sqrt(k0) / 2``: then
    ``||G_we||_inf ~ C exp(rate * n1)`` with ``rate = max_w -log rho(w^2 - j w b0)``, the
    exponential growth of asymmetric platoons (Herman, Martinec, Hurak and Sebek, arXiv
    1409.4605); below the threshold the peak stays at DC and grows only polynomially.

    Parameters
    ----------
    k0, b0 : float
    eps : float
        ``0 <= eps < k0``.

    Returns
    -------
    rate : float
        Per node along ``x1`` (0 below the threshold).
    frequency : float
        The frequency ``w`` attaining it, where the peak of ``||G_we(j w)||`` settles as
        ``n1 -> infinity`` (0 below the threshold).

    Notes
    -----
    Asymptotic in ``n1 -> infinity`` at fixed ``eps``; the prefactor is not predicted.

    Examples
    --------
    The paper's H-infinity gains at ``eps = 0.5 k0``, against the growth of the exact norm
    between ``n1 = 81`` and ``161`` (a factor of about ``exp(17)``):

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> rate, w = lc.hinf_growth_rate(0.01, 0.05, 0.005)
    >>> print(f"{rate:.4f} {w:.4f}")
    0.2137 0.0898
    >>> g = [lc.hinfnorm(lc.lattice_formation(n, k0=0.01, b0=0.05, eps=0.005)).gain
    ...      for n in (81, 161)]
    >>> print(f"{np.log(g[1] / g[0]) / 80:.4f}")
    0.2137
    >>> lc.hinf_growth_rate(0.01, 0.05, 0.002)     # below b0 sqrt(k0) / 2 = 0.0025
    (0.0, 0.0)
    """
    k0 = check_positive_scalar('k0', k0)
    b0 = check_positive_scalar('b0', b0)
    if np.ndim(eps) != 0:
        raise TypeError(f"eps must be a real number, got {eps!r}")
    eps = float(_eps(eps, k0))
    if 4 * eps * eps <= k0 * b0 * b0:
        return 0.0, 0.0
    u, l = k0 + eps, k0 - eps

    def rho(w):
        c = 2 * k0 - (w * w - 1j * w * b0)
        root = np.sqrt(c * c - 4 * u * l)
        return np.maximum(np.abs(c + root), np.abs(c - root)) / (2 * u)

    # z is inside the ellipse only for w^2 < 4 k0; scan, then refine the best bracket.
    grid = np.linspace(0.0, 2 * math.sqrt(k0), 2001)[1:]
    values = rho(grid)
    i = int(np.argmin(values))
    low, high = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    best = minimize_scalar(lambda w: float(rho(w)), bounds=(low, high), method='bounded',
                           options={'xatol': 1e-12})
    w, value = (float(best.x), float(best.fun)) if best.fun < values[i] else \
        (float(grid[i]), float(values[i]))
    if value >= 1.0:
        return 0.0, 0.0
    return -math.log(value), w


# -- predecessor following ----------------------------------------------------------------
def predecessor_margin(k0, b0):
    """Exact stability margin of predecessor following, for every size.

    Regime: exact, every ``N``.  A platoon in which every vehicle looks only at its neighbour
    toward the reference with gain ``k0`` (:func:`~lattice_control.predecessor_gains`, or
    :func:`~lattice_control.mistuned_gains` with ``eps = k0``, whose forward gain is then
    ``2 k0``: pass that) has ``L = k0 (I - S)``, ``S`` the shift toward the leader: upper
    bidiagonal, so its only eigenvalue is its diagonal ``lambda = k0`` (one Jordan block of
    size ``N``).  Every closed-loop eigenvalue solves ``s^2 + b0 s + k0 = 0`` (eq. s-quad with
    ``lambda = k0``), hence

        S = b0/2 - sqrt(b0^2/4 - k0)   (k0 <= b0^2/4),    S = b0/2   (k0 > b0^2/4),

    independent of ``N``, unlike the ``1/N^2`` decay of symmetric gains (Theorem 1).  The
    same holds on a D-dimensional lattice whose only reference face is across the
    predecessor axis (``'x1+'``): the other axes are Neumann-Neumann and add 0 to
    ``lambda_min`` (the Kronecker-sum spectrum is the sums of the axis spectra whether or
    not the axes are diagonalizable).  Dense ``eig`` of ``A`` scatters the ``N``-fold
    eigenvalue on a circle of radius about ``eps_mach^(1/N)``; the package's structured
    and block methods give this value exactly.

    Parameters
    ----------
    k0, b0 : float or array_like
        Positive gain toward the predecessor and damping.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.predecessor_margin(0.01, 0.5)
    0.020871215252208
    >>> lat = lc.Lattice((1001, 20))
    >>> f = lc.Formation(lat, lc.predecessor_gains(lat, k0=0.01, b0=0.5))
    >>> float(lc.stability_margin(f)) == lc.predecessor_margin(0.01, 0.5)
    True
    """
    k0, b0 = np.broadcast_arrays(_positive('k0', k0), _positive('b0', b0))
    return _out(margin_from_eigenvalue(k0, b0))


def predecessor_hinfnorm(n, k0, b0):
    """Exact H-infinity norm of a predecessor-following platoon below resonance.

    Regime: exact for every ``n``, where ``k0 <= b0^2 / 2``.  With ``z = k0 - w^2 + j w b0``
    the transfer from the disturbances to the position errors at ``j w`` is
    ``G = (z I - k0 S)^{-1} = sum_m k0^m S^m / z^(m+1)``: the entry ``m`` places from the
    diagonal is ``(1/z) (k0/z)^m``, a product of ``m`` identical factors ``k0 / z`` (each
    vehicle passes the error on through ``k0 / (s^2 + b0 s + k0)``).  Since
    ``|z|^2 = k0^2 + w^4 + (b0^2 - 2 k0) w^2 >= k0^2`` when ``k0 <= b0^2/2``, every entry is
    dominated by that of ``G(0) = U / k0`` (``U`` the upper triangular matrix of ones), and for
    entrywise ``|M| <= P`` with ``P >= 0``, ``||M||_2 <= || |M| ||_2 <= ||P||_2``: the peak is at
    ``w = 0``.  ``U^{-1} = I - S`` and ``(I - S)(I - S)^T`` is the tridiagonal ``(-1, 2, -1)``
    with last diagonal entry 1, whose eigenvalues are ``4 sin^2((2j - 1) pi / (2 (2n + 1)))``,
    so

        ||G_we||_inf = 1 / (2 k0 sin(pi / (2 (2 n + 1)))) ~ (2 n + 1) / (pi k0),

    linear growth in ``n``.  Above the threshold the peak leaves ``w = 0`` and the growth is
    geometric (:func:`predecessor_hinf_growth_rate`); no closed form is given there.

    Parameters
    ----------
    n : int or array_like
        Number of vehicles in the platoon (the length of the predecessor axis without its
        reference); the norm of a D-dimensional lattice with references ``'x1+'`` only.
    k0, b0 : float
        Gain toward the predecessor and damping, with ``k0 <= b0^2 / 2``.

    Returns
    -------
    float or ndarray

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> lat = lc.Lattice(31)
    >>> f = lc.Formation(lat, lc.predecessor_gains(lat, k0=0.1, b0=1.0))
    >>> gain = lc.hinfnorm(f).gain
    >>> bool(np.isclose(gain, lc.predecessor_hinfnorm(30, 0.1, 1.0), rtol=1e-12))
    True
    """
    n = _size('n', n, 1)
    k0 = float(_positive('k0', k0))
    b0 = float(_positive('b0', b0))
    if k0 > b0 * b0 / 2:
        raise ValueError(f"predecessor_hinfnorm is exact only for k0 <= b0^2/2 (the peak at "
                         f"w = 0); got k0={k0!r} > b0^2/2 = {b0 * b0 / 2!r}: use "
                         "lattice_control.hinfnorm (method='structured'), and "
                         "predecessor_hinf_growth_rate for the growth")
    return _out(1.0 / (2.0 * k0 * np.sin(np.pi / (2.0 * (2.0 * n + 1.0)))))


def predecessor_hinf_growth_rate(k0, b0):
    """Geometric growth rate of ``||G_we||_inf`` per vehicle under predecessor following.

    Regime: asymptotic, ``n -> infinity`` (the rate is exact; the prefactor is not
    predicted).  In the notation of :func:`predecessor_hinfnorm`, the entries of
    ``G(j w)`` have moduli ``r^m / |z|`` with ``r(w) = k0 / |k0 - w^2 + j b0 w|``, so the corner
    entry bounds ``||G(j w)||_2`` from below and the largest row sum from above:

        r^(n-1) / |z|  <=  ||G(j w)||_2  <=  (1 + r + ... + r^(n-1)) / |z|,

    within a factor ``n`` of each other: ``||G_we||_inf^(1/n) -> max_w r(w) = rho``.
    ``|z|^2 = (k0 - x)^2 + b0^2 x`` (``x = w^2``) is least at ``x = k0 - b0^2/2``, so for
    ``k0 > b0^2/2``

        rho = k0 / (b0 sqrt(k0 - b0^2/4)) > 1   at   w = sqrt(k0 - b0^2/2)

    (``rho^2 - 1 = (k0 - b0^2/2)^2 / (b0^2 (k0 - b0^2/4))``); for ``k0 <= b0^2/2`` the maximum is
    ``r(0) = 1`` and the growth is polynomial (linear: :func:`predecessor_hinfnorm`).  The
    limit ``eps -> k0`` of :func:`hinf_growth_rate` is this rate with gain ``2 k0``.

    Parameters
    ----------
    k0, b0 : float
        Gain toward the predecessor and damping.

    Returns
    -------
    rate : float
        ``log rho`` per vehicle (0 at and below the threshold).
    frequency : float
        The frequency ``w`` of the peak as ``n -> infinity`` (0 at and below the threshold).

    Examples
    --------
    The norm of 80 and 160 vehicles (``k0 = b0 = 1``): the logarithm of their ratio per
    vehicle is ``log(2 / sqrt(3))`` to four digits (the prefactor has settled by then):

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> rate, w = lc.predecessor_hinf_growth_rate(1.0, 1.0)
    >>> print(f"{rate:.6f} {w:.6f}")
    0.143841 0.707107
    >>> g = [lc.hinfnorm(lc.Formation(lc.Lattice(n + 1), lc.predecessor_gains(
    ...     lc.Lattice(n + 1), 1.0, 1.0))).gain for n in (80, 160)]
    >>> print(f"{np.log(g[1] / g[0]) / 80:.4f}")
    0.1438
    """
    k0 = float(check_positive_scalar('k0', k0))
    b0 = float(check_positive_scalar('b0', b0))
    if k0 <= b0 * b0 / 2:
        return 0.0, 0.0
    rho = k0 / (b0 * math.sqrt(k0 - b0 * b0 / 4))
    return math.log(rho), math.sqrt(k0 - b0 * b0 / 2)


# -- exact discrete spectra for symmetric gains -------------------------------------------
def _faces(faces):
    try:
        low, high = faces
    except (TypeError, ValueError):
        raise TypeError(f"faces must be a pair (low, high) of booleans telling whether the "
                        f"nodes i = 0 and i = n - 1 are references, got {faces!r}") from None
    for value in (low, high):
        if not isinstance(value, (bool, np.bool_)):
            raise TypeError(f"faces must be a pair of booleans, got {faces!r}")
    return bool(low), bool(high)


def symmetric_axis_eigenvalues(n, k0, faces=(False, True)):
    """Eigenvalues of one axis' grounded 1-D operator with symmetric gains, ascending.

    ``4 k0 sin^2(theta_j / 2)`` with ``theta_j`` set by the axis' boundary types, for the
    ``m`` vehicles on the axis:

    ============================  ==========  ===============================
    references on the axis        ``m``       ``theta_j``
    ============================  ==========  ===============================
    none (Neumann-Neumann)        ``n``       ``j pi / m``, ``j = 0..m-1``
    one end (Neumann-Dirichlet)   ``n - 1``   ``(2j - 1) pi / (2m + 1)``, ``j = 1..m``
    both ends (Dirichlet-D.)      ``n - 2``   ``j pi / (m + 1)``, ``j = 1..m``
    ============================  ==========  ===============================

    Parameters
    ----------
    n : int
        Nodes along the axis, reference nodes included.
    k0 : float
        The common gain.
    faces : (bool, bool), optional
        Whether the nodes ``i = 0`` and ``i = n - 1`` are reference vehicles (the entry of
        :attr:`lattice_control.Lattice.face_sides` for the axis); default ``(False, True)``,
        the ``x1`` axis under Assumption 2.

    Returns
    -------
    ndarray, shape (m,)

    Notes
    -----
    Exact for every ``n``.  The modes over the vehicles ``a = 0..m-1`` are
    ``cos((a + 1/2) theta_j)`` without references and with one reference end (mirror ``a``
    for a reference at ``i = 0``; it vanishes at the reference ``a = m``), and
    ``sin((a + 1) theta_j)`` with two.  The sine form computes even the tiny eigenvalues to
    full relative accuracy (no cancellation).

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((9, 7), k0=0.3, b0=1.0, references=['x1+', 'x2-', 'x2+'])
    >>> ops = f.axis_operators()
    >>> [bool(np.allclose(np.linalg.eigvalsh(op.toarray()),
    ...                   lc.symmetric_axis_eigenvalues(n, 0.3, faces), rtol=1e-13, atol=0))
    ...  for op, n, faces in zip(ops, (9, 7), f.lattice.face_sides)]
    [True, True]
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ValueError(f"n must be a positive integer (nodes on the axis), got n={n!r}")
    k0 = check_positive_scalar('k0', k0)
    low, high = _faces(faces)
    m = int(n) - low - high
    if m < 1:
        raise ValueError(f"an axis of n={n} nodes with references at both ends "
                         f"(faces={faces!r}) has no vehicles")
    return uniform_axis_eigenvalues(m, k0, low, high)


def _face_lattice(lattice, references):
    if isinstance(lattice, Lattice):
        if references is not None:
            raise TypeError("references must not be given with a Lattice (it has its own); "
                            f"got references={references!r}")
    else:
        try:
            lattice = Lattice(lattice, references='x1+' if references is None
                              else references)
        except TypeError as exc:
            raise TypeError(f"lattice must be a lattice_control.Lattice or a shape; "
                            f"{exc}") from None
    if lattice.face_sides is None:
        raise ValueError("the closed forms need references on whole lattice faces (the "
                         "grounded Laplacian is then a Kronecker sum); these references are "
                         "an explicit set of nodes")
    return lattice


def symmetric_laplacian_eigenvalues(lattice, k0, *, references=None):
    """All ``N`` eigenvalues of the grounded Laplacian with symmetric gains, ascending.

    ``L`` is the Kronecker sum of the axis operators, so its eigenvalues are the sums
    ``sum_d lambda_{d, j_d}`` of :func:`symmetric_axis_eigenvalues` (the discrete
    counterpart of eq. lamda-symmetric, for any set of reference faces).

    Parameters
    ----------
    lattice : Lattice or shape
        With references on faces.  A shape is combined with `references` (default
        ``'x1+'``).
    k0 : float
    references : optional
        Only with a shape; see :class:`lattice_control.Lattice`.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> lat = lc.Lattice((4, 5, 3), references=['x1+', 'x3-'])
    >>> L = lc.Formation(lat, lc.symmetric_gains(lat, 1.0, 1.0)).laplacian.toarray()
    >>> bool(np.allclose(np.linalg.eigvalsh(L), lc.symmetric_laplacian_eigenvalues(lat, 1.0),
    ...                  rtol=1e-12, atol=1e-14))
    True
    """
    lattice = _face_lattice(lattice, references)
    total = np.zeros(())
    for n, faces in zip(lattice.shape, lattice.face_sides):
        axis = symmetric_axis_eigenvalues(n, k0, faces)
        total = np.add.outer(total, axis)
    return np.sort(total.ravel())


def symmetric_laplacian_eigenvalue_min(lattice, k0, *, references=None):
    """The least eigenvalue of the grounded Laplacian with symmetric gains (exact).

    The sum over axes of each axis' least eigenvalue (0 on axes without references), i.e.
    ``4 k0 sin^2(pi / (2 (2 n1 - 1)))`` under Assumption 2 and
    ``2 * 4 k0 sin^2(pi / (2 (n - 1)))`` for the all-Dirichlet ``n x n`` square.

    Parameters
    ----------
    lattice : Lattice or shape
    k0 : float
    references : optional
        Only with a shape (default ``'x1+'``).

    Returns
    -------
    float
        0 for an ungrounded lattice (no references).

    Examples
    --------
    >>> import numpy as np
    >>> import lattice_control as lc
    >>> lat = lc.Lattice((12, 10), references='all')
    >>> L = lc.Formation(lat, lc.symmetric_gains(lat, 0.01, 0.5)).laplacian.toarray()
    >>> bool(np.isclose(np.linalg.eigvalsh(L)[0],
    ...                 lc.symmetric_laplacian_eigenvalue_min(lat, 0.01), rtol=1e-12, atol=0))
    True
    """
    lattice = _face_lattice(lattice, references)
    return float(sum(symmetric_axis_eigenvalues(n, k0, faces)[0]
                     for n, faces in zip(lattice.shape, lattice.face_sides)))


def symmetric_margin_exact(lattice, k0, b0, *, references=None):
    """The exact stability margin of a lattice formation with symmetric gains.

    ``S = -Re s^+`` for the least Laplacian eigenvalue ``lambda_min``
    (:func:`symmetric_laplacian_eigenvalue_min`) in ``s^2 + b0 s + lambda = 0``: since
    ``Re s^+`` increases as ``lambda`` decreases (to ``-b0/2`` once the pair is complex),
    the least stable pair is the one of ``lambda_min``.  ``s^+ = -2 lambda / (b0 +
    sqrt(b0^2 - 4 lambda))`` for real roots (no cancellation); ``S = b0/2`` when every pair
    is complex.

    Parameters
    ----------
    lattice : Lattice or shape
    k0, b0 : float
    references : optional
        Only with a shape (default ``'x1+'``).

    Returns
    -------
    float

    Warns
    -----
    UserWarning
        For a lattice without reference vehicles (margin 0).

    Examples
    --------
    Against dense eigenvalues of the state matrix:

    >>> import numpy as np
    >>> import lattice_control as lc
    >>> f = lc.lattice_formation((8, 6), k0=0.01, b0=0.5, references=['x1+', 'x2-'])
    >>> dense = -np.linalg.eigvals(f.state_matrix().toarray()).real.max()
    >>> exact = lc.symmetric_margin_exact(f.lattice, 0.01, 0.5)
    >>> bool(np.isclose(dense, exact, rtol=1e-10, atol=0))
    True
    """
    lattice = _face_lattice(lattice, references)
    b0 = check_positive_scalar('b0', b0)
    lam = symmetric_laplacian_eigenvalue_min(lattice, k0)
    if lam == 0:
        warnings.warn("the lattice has no reference vehicles: L is singular and the "
                      "stability margin is 0", UserWarning, stacklevel=2)
    return float(margin_from_eigenvalue(lam, b0))
