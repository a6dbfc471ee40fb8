"""Galerkin discretisation of the PDE model of a lattice formation (the numerics of
:mod:`lattice_control.pde`, which documents the model, the basis and the convergence).

Per axis, an orthonormal Fourier basis that satisfies the boundary conditions, composite
Gauss-Legendre quadrature, the projected operator (as a Kronecker sum when each direction's
coefficients depend on its own coordinate), the closed form for symmetric constant gains,
and the mode shapes at the lattice nodes.
"""

import math
import warnings

import numpy as np
import scipy.linalg as la

from ._spectral import closed_loop_roots

__all__ = []


# -- basis and quadrature -----------------------------------------------------------------
def axis_frequencies(boundary, nb):
    low, high = boundary
    l = np.arange(1, nb + 1)
    if low == high:
        return (l - 1) * np.pi if low == 'neumann' else l * np.pi
    return (2 * l - 1) * np.pi / 2


def axis_basis(boundary, nb, x):
    """Orthonormal basis on [0, 1] at points `x`: values, first and second derivatives.

    A Fourier basis that satisfies the axis' boundary conditions (Dirichlet ``p = 0`` on a
    face holding reference vehicles, Neumann ``dp/dx_d = 0`` on the others); tensor products
    over the axes are orthonormal on ``[0, 1]^D``, so the Galerkin mass matrix is the
    identity.  With uniform damping ``C = b0 I`` exactly, and the pairs are the roots of
    ``s^2 + b0 s + mu = 0`` for the ``B`` eigenvalues ``mu`` of ``K``.

    Basis per axis (boundary type at ``x_d = 0`` / ``x_d = 1``), ``l = 1, 2, ...``:

    ======================  ================================  =========================
    boundary                basis                             ``omega_l``
    ======================  ================================  =========================
    Neumann / Neumann       ``cos((l - 1) pi x)``             ``(l - 1) pi``
    Neumann / Dirichlet     ``cos((2l - 1) pi x / 2)``        ``(2l - 1) pi / 2``
    Dirichlet / Neumann     ``sin((2l - 1) pi x / 2)``        ``(2l - 1) pi / 2``
    Dirichlet / Dirichlet   ``sin(l pi x)``                   ``l pi``
    ======================  ================================  =========================
    """
    omega = axis_frequencies(boundary, nb)
    t = np.multiply.outer(x, omega)
    if boundary[0] == 'neumann':
        norm = np.where(omega == 0, 1.0, np.sqrt(2.0))
        value, slope = norm * np.cos(t), -norm * omega * np.sin(t)
    else:
        norm = np.sqrt(2.0)
        value, slope = norm * np.sin(t), norm * omega * np.cos(t)
    return value, slope, -omega ** 2 * value


def panel_quadrature(points, breakpoints):
    nodes, weights = np.polynomial.legendre.leggauss(points)
    edges = np.concatenate([[0.0], breakpoints, [1.0]])
    x = np.concatenate([a + (b - a) * (nodes + 1) / 2 for a, b in zip(edges[:-1], edges[1:])])
    w = np.concatenate([weights * (b - a) / 2 for a, b in zip(edges[:-1], edges[1:])])
    return x, w


def tensor_matrix(coefficient, tests, trials):
    """``A[i, j] = sum_q coefficient[q] prod_d tests[d][q_d, i_d] trials[d][q_d, j_d]``.

    Contracted one axis at a time (last first), so the cost is
    ``prod(q) nb_D^2 + ... + q_1 B^2`` instead of ``prod(q) B^2``.
    """
    D = len(tests)
    result = coefficient
    for e in reversed(range(D)):
        pair = tests[e][:, :, None] * trials[e][:, None, :]
        result = np.tensordot(result, pair, axes=([e], [0]))
    order = [2 * (D - 1 - e) for e in range(D)] + [2 * (D - 1 - e) + 1 for e in range(D)]
    B = math.prod(t.shape[1] for t in tests)
    return result.transpose(order).reshape(B, B)


def evaluate(name, profile, grid, shape):
    if not callable(profile):
        return np.full(shape, profile)
    try:
        values = np.broadcast_to(np.asarray(profile(*grid), dtype=float), shape)
    except Exception as exc:
        raise TypeError(f"{name} profile must accept the {len(grid)} coordinates x_1..x_D as "
                        f"arrays and return values broadcastable to them; calling it raised "
                        f"{exc!r}") from exc
    bad = ~np.isfinite(values) | (values <= 0)
    if bad.any():
        raise ValueError(f"{name} profile must be positive and finite on [0, 1]^D; found "
                         f"{values[bad].ravel()[0]!r} at {int(bad.sum())} quadrature points")
    return values


def kronecker_vectors(factors, B):
    """Coefficient vectors of tensor-product eigenvectors, built only for the chosen ones.

    `factors[d]` holds axis d's eigenvectors as columns; eigenvalue index ``i`` of the pair
    list (``0 .. 2B-1``) belongs to combination ``i mod B`` in C order over the axes.
    """
    sizes = [f.shape[1] for f in factors]

    def vectors(indices):
        combos = np.unravel_index(np.asarray(indices) % B, sizes)
        columns = []
        for combo in zip(*combos):
            column = np.ones(1)
            for factor, j in zip(factors, combo):
                column = np.kron(column, factor[:, j])
            columns.append(column)
        return np.stack(columns, axis=1) if columns else np.zeros((B, 0))
    return vectors


def closed_form(model, sizes, symmetric):
    gains, b0 = symmetric
    lam = np.zeros(())
    for d, (n, nb) in enumerate(zip(model.shape, sizes)):
        if n == 1:
            axis = np.zeros(1)
        else:
            # eq. lamda-symmetric: k^{f+b} / (2 (n_d - 1)^2) = k_d / (n_d - 1)^2.
            axis = gains[d] * axis_frequencies(model.boundary[d], nb) ** 2 / (n - 1) ** 2
        lam = np.add.outer(lam, axis)
    lam = lam.ravel()
    s_plus, s_minus = closed_loop_roots(lam, b0)
    B = lam.size
    return (np.concatenate([s_plus, s_minus]),
            kronecker_vectors([np.eye(nb) for nb in sizes], B))


def axis_setup(model, sizes, quadrature, breakpoints):
    """Per axis: quadrature points and weights, basis values and derivatives there."""
    setup = []
    for d, (n, nb) in enumerate(zip(model.shape, sizes)):
        if n == 1:
            setup.append((np.zeros(1), np.ones(1), np.ones((1, 1)), np.zeros((1, 1)),
                          np.zeros((1, 1))))
        else:
            x, w = panel_quadrature(quadrature or nb + 16, breakpoints)
            setup.append((x, w) + axis_basis(model.boundary[d], nb, x))
    return setup


def only_along(array, axis):
    """The 1-D profile of `array` along `axis` if it is constant along the others, else None."""
    index = tuple(slice(None) if e == axis else slice(0, 1) for e in range(array.ndim))
    line = array[index]
    return line.reshape(-1) if np.array_equal(np.broadcast_to(line, array.shape), array) \
        else None


def galerkin(model, sizes, quadrature, breakpoints, structured=True, vectors=True):
    D = model.ndim
    setup = axis_setup(model, sizes, quadrature, breakpoints)
    points = [entry[0] for entry in setup]
    qshape = tuple(len(x) for x in points)
    grid = [x.reshape([-1 if e == d else 1 for e in range(D)]) for d, x in enumerate(points)]
    tests = [w[:, None] * psi for _, w, psi, _, _ in setup]
    values = [entry[2] for entry in setup]
    B = math.prod(sizes)
    # eq. PDE: k^{f-b}/(n_d - 1) d/dx_d + k^{f+b}/(2 (n_d - 1)^2) d^2/dx_d^2, per axis.
    terms = []
    for d, n in enumerate(model.shape):
        if n == 1:
            continue
        kf = evaluate(f"forward[{d}]", model.forward[d], grid, qshape)
        kb = evaluate(f"backward[{d}]", model.backward[d], grid, qshape)
        terms.append((d, (kf - kb) / (n - 1), (kf + kb) / (2.0 * (n - 1) ** 2)))
    check_transport(terms, setup, sizes)
    b = model.damping
    if callable(b):
        damping = evaluate('damping', b, grid, qshape)
        first = damping.reshape(-1)[0]
        b = float(first) if np.all(damping == first) else damping
    uniform = np.ndim(b) == 0
    lines = [(d, only_along(a1, d), only_along(a2, d)) for d, a1, a2 in terms]
    if structured and uniform and all(l1 is not None and l2 is not None
                                      for _, l1, l2 in lines):
        # Direction d's coefficients depend on x_d alone: with an orthonormal basis K is
        # the Kronecker sum of the 1-D Galerkin matrices, and its eigenpairs are sums and
        # Kronecker products of theirs.
        factors, mu = [], np.zeros(())
        by_axis = {d: (l1, l2) for d, l1, l2 in lines}
        for d in range(D):
            if d not in by_axis:
                factors.append(np.ones((1, 1)))
                mu = np.add.outer(mu, np.zeros(1))
                continue
            _, w, psi, dpsi, d2psi = setup[d]
            l1, l2 = by_axis[d]
            K_d = -(w[:, None] * psi).T @ (l1[:, None] * dpsi + l2[:, None] * d2psi)
            mu_d, V_d = la.eig(K_d)
            factors.append(V_d)
            mu = np.add.outer(mu, mu_d)
        s_plus, s_minus = closed_loop_roots(mu.ravel().astype(complex), float(b))
        return np.concatenate([s_plus, s_minus]), kronecker_vectors(factors, B)
    K = np.zeros((B, B))
    for d, a1, a2 in terms:
        for coefficient, derivative in ((a1, 3), (a2, 4)):
            if not np.any(coefficient):
                continue
            trials = [setup[e][derivative] if e == d else values[e] for e in range(D)]
            K -= tensor_matrix(coefficient, tests, trials)
    # Eigenvectors cost about twice the eigenvalues: only computed for return_modes.
    if uniform:
        mu, V = la.eig(K, right=True) if vectors else (la.eig(K, right=False), None)
        s_plus, s_minus = closed_loop_roots(mu.astype(complex), float(b))
        return (np.concatenate([s_plus, s_minus]),
                lambda indices: V[:, np.asarray(indices) % B])
    C = tensor_matrix(b, tests, values)
    companion = np.block([[np.zeros((B, B)), np.eye(B)], [-K, -C]])
    if not vectors:
        return la.eig(companion, right=False), None
    eigenvalues, V = la.eig(companion)
    return eigenvalues, lambda indices: V[:B, np.asarray(indices)]


def check_transport(terms, setup, sizes):
    """Warn where the first-derivative (transport) terms defeat the Fourier Galerkin method.

    ``r = |k^{f-b}| (n_d - 1) / k^{f+b}`` is half the inverse length over which a mode varies
    along ``x_d`` (for Theorem 2's gains ``r = eps (n1 - 1) / k0``, the mode goes like
    ``exp(-r x1)``).  The basis needs ``nbasis_d`` above about ``6 r`` (measured: relative
    errors 3e-4, 1.5e-4 and 5e-3 at ``nbasis = 4 r`` for ``r = 2, 8, 16``), and the projected
    operator is non-normal by about ``exp(int r dx_d)`` (like the discrete mistuned ``L``),
    which double precision cannot survive much beyond ``exp(20)``.
    """
    transport = 0.0
    for d, a1, a2 in terms:
        ratio = np.abs(a1) / (2.0 * a2)
        line = ratio.max(axis=tuple(e for e in range(ratio.ndim) if e != d))
        transport += float(np.sum(setup[d][1] * line))
        if sizes[d] < 6.0 * line.max():
            warnings.warn(
                f"nbasis={sizes[d]} along x{d + 1} under-resolves the transport term: modes "
                f"vary like exp(-{line.max():.3g} x{d + 1}); use nbasis >= "
                f"{math.ceil(6 * line.max())} there (relative errors above 1e-4, growing "
                "quickly with the rate, and spurious complex eigenvalues are likely)",
                UserWarning, stacklevel=4)
    if transport > 20.0:
        warnings.warn(
            f"the PDE operator is strongly non-normal (transport integral {transport:.3g}, "
            f"non-normality about exp({transport:.3g})): the Galerkin eigenvalues are not "
            "reliable in double precision; this happens when eps (n1 - 1) / k0 exceeds about "
            "20, where the exact (symmetrized) state-space solvers still work", UserWarning,
            stacklevel=4)


def modes(model, sizes, coefficients):
    D = model.ndim
    at_nodes = []
    for d, (n, nb) in enumerate(zip(model.shape, sizes)):
        if n == 1:
            at_nodes.append(np.ones((1, 1)))
        else:
            at_nodes.append(axis_basis(model.boundary[d], nb, np.linspace(0, 1, n))[0])
    modes = coefficients.T.reshape((-1,) + tuple(sizes))
    for d in range(D):
        # Contract basis index d (at position 1 + d) with the node values of axis d.
        modes = np.moveaxis(np.tensordot(modes, at_nodes[d], axes=([1 + d], [1])), -1, 1 + d)
    flat = modes.reshape(modes.shape[0], -1).astype(complex)
    peak = flat[np.arange(flat.shape[0]), np.argmax(np.abs(flat), axis=1)]
    flat = flat / np.where(peak != 0, peak, 1.0)[:, None]
    return flat.reshape(modes.shape)
