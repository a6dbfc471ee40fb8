"""Vehicle and controller models beyond the paper's: the one description every analysis reads.

The paper's closed loop is ``p'' = -L p - diag(b) p' + w``.  The follow-up literature changes
the controller and the vehicle, and every such model is, in the Laplace domain,

    M(s) P(s) = n(s) W(s),
    M(s) = diag(tau s^3 + s^2) + E_f(s) [ s diag(b) + E_r(s) (L_p + s L_v) ],
    n(s) = diag(tau s + 1),

with ``L_p`` the grounded Laplacian of the position gains ``k_(i,j)``, ``L_v`` that of the
relative velocity gains ``b_(i,j)`` (``velocity='relative'`` or ``'mixed'``; zero for the
paper's absolute damping), ``b`` the absolute damping (zero for ``'relative'``), ``tau`` the
actuator lags (``tau a' + a = u``, the disturbance on the acceleration ``p'' = a + w``; zero:
no lag), and a uniform delay ``h``: ``E_r = e^{-s h}, E_f = 1`` when it acts on the relative
measurements (``delay_on='relative'``), ``E_r = 1, E_f = e^{-s h}`` on the whole feedback.
``G_we(s) = M(s)^{-1} n(s)``.

Time domain (no delay): states ``[p; v]`` or, with lag, ``[p; v; a]``:

    p' = v,   v' = a + w,   tau a' = u - a,   u = -(L_p p + (L_v + diag(b)) v)

(without lag ``v' = u + w``).  A delay is replaced, for a ``StateSpace``, by a Pade
approximation of order ``r`` (python-control's :func:`control.pade`) on every vehicle's
delayed signal ``y_i`` (``y = L_p p + L_v v`` for the relative measurements, ``y = L_p p +
(L_v + diag(b)) v`` for the whole feedback): ``r`` more states per vehicle, ``d0[i] ..
d{r-1}[i]``.

Structured modes
----------------
When ``L_v = beta L_p + c I`` (the velocity gains are ``beta`` times the position gains,
up to a constant on the diagonal), the damping and the lag are uniform, every eigenvector
of ``L_p`` decouples the loop: each eigenvalue ``lambda`` of ``L_p`` gives the scalar
(quasi-)polynomial

    chi(s, lambda) = tau s^3 + s^2 + E_f(s) [ b s + E_r(s) (lambda (1 + beta s) + c s) ]

and the modal transfer ``(tau s + 1) / chi(s, lambda)`` (:class:`ModalModel`).  RPRV (Hao
and Barooah) with velocity gains mistuned exactly like the position gains stays structured;
velocity gains mistuned differently do not (``L_v`` and ``L_p`` then do not commute), nor do
non-uniform damping or lags.
"""

import dataclasses
import numbers

import numpy as np
import scipy.sparse as sp

from ._validation import is_bool

__all__ = []

VELOCITY_KINDS = ('absolute', 'relative', 'mixed')
DELAY_TARGETS = ('relative', 'feedback')


def model_text(formation):
    """The model options for ``repr``: '' for the paper's model."""
    parts = []
    if formation.velocity != 'absolute':
        parameters = formation.velocity_gains.parameters
        kind = parameters.get('kind')
        if kind in ('symmetric', 'mistuned'):
            text = f"{kind}(b={parameters['k0']:g}"
            if kind == 'mistuned':
                text += f", eps={parameters['eps']:g}, axis={parameters.get('axis', 0)}"
            text += ')'
        else:
            text = formation.velocity_gains.description
        parts.append(f"velocity {formation.velocity} {text}")
    if formation.lag is not None:
        tau = formation.uniform_lag
        parts.append(f"lag tau={tau:g}" if tau is not None else "lag per vehicle")
    if formation.delay is not None:
        parts.append(f"delay h={formation.delay:g} on {formation.delay_on}")
    return ''.join(', ' + part for part in parts)


# -- assembled operators ----------------------------------------------------------------------
def velocity_matrix(formation):
    """``L_v + diag(b)``: the velocity feedback (sparse N x N)."""
    damping = sp.diags_array(formation.damping)
    if formation.velocity_laplacian is None:
        return sp.csr_array(damping)
    return sp.csr_array(formation.velocity_laplacian + damping)


def stiffness(formation, s):
    """``M(s)`` of the module docstring, sparse N x N complex (CSC), at one complex `s`."""
    s = complex(s)
    N = formation.N
    tau = formation.lag_times
    inertia = s * s * (np.ones(N) if tau is None else 1.0 + tau * s)
    relative = formation.laplacian.astype(complex)
    if formation.velocity_laplacian is not None:
        relative = relative + s * formation.velocity_laplacian
    absolute = sp.diags_array(s * formation.damping.astype(complex))
    delayed = 1.0 if formation.delay is None else np.exp(-s * formation.delay)
    if formation.delay_on == 'relative':
        feedback = absolute + delayed * relative
    else:
        feedback = delayed * (absolute + relative)
    return sp.csc_array(sp.diags_array(inertia) + feedback)


def numerator(formation, s):
    """``n(s) = tau s + 1`` per vehicle (ones without lag), shape (N,)."""
    tau = formation.lag_times
    return np.ones(formation.N, dtype=complex) if tau is None else 1.0 + tau * complex(s)


def state_kinds(formation, pade_order=None):
    """The state prefixes in order: ``('p', 'v')``, ``+ ('a',)``, ``+ ('d0', ...)``."""
    kinds = ['p', 'v']
    if formation.lag is not None:
        kinds.append('a')
    if formation.delay is not None and pade_order is not None:
        kinds += [f"d{k}" for k in range(pade_order)]
    return tuple(kinds)


def check_pade_order(formation, pade_order):
    """`pade_order` checked against `formation` (needed exactly when it has a delay)."""
    if formation.delay is None:
        if pade_order is not None:
            raise ValueError("pade_order applies to a formation with a delay; this one has "
                             "none")
        return None
    if pade_order is None:
        raise ValueError(
            f"a delay (h={formation.delay:g}) has no finite state space: give pade_order "
            "(for example pade_order=4) for a Pade approximation of every delayed "
            "measurement, or analyse the Formation itself, whose frequency-domain analyses "
            "are exact")
    if is_bool(pade_order) or not isinstance(pade_order, numbers.Integral) or pade_order < 1:
        raise ValueError(f"pade_order must be an integer >= 1, got pade_order={pade_order!r}")
    return int(pade_order)


def pade_blocks(delay, order):
    """``(A_d, B_d, C_d, D_d)`` of the order-`order` Pade approximation of ``e^{-s h}``."""
    import control as ct
    num, den = ct.pade(delay, order)
    realization = ct.ss(ct.tf(num, den))
    return (np.asarray(realization.A, dtype=float), np.asarray(realization.B, dtype=float),
            np.asarray(realization.C, dtype=float), np.asarray(realization.D, dtype=float))


def state_matrix(formation, pade_order=None):
    """The sparse closed-loop ``A`` of one coordinate, states ordered as :func:`state_kinds`."""
    pade_order = check_pade_order(formation, pade_order)
    N = formation.N
    eye = sp.identity(N, format='csr')
    position = formation.laplacian
    velocity_rel = (formation.velocity_laplacian if formation.velocity_laplacian is not None
                    else sp.csr_array((N, N)))
    damping = sp.diags_array(formation.damping)
    tau = formation.lag_times
    kinds = state_kinds(formation, pade_order)
    n_blocks = len(kinds)
    blocks = [[None] * n_blocks for _ in range(n_blocks)]
    blocks[0][1] = eye
    # The control u = -(K_p p + K_v v) - (delayed part); with lag it drives a, else v'.
    if formation.delay is None:
        undelayed_p, undelayed_v = position, velocity_rel + damping
        delayed_p = delayed_v = None
    elif formation.delay_on == 'relative':
        undelayed_p, undelayed_v = None, damping
        delayed_p, delayed_v = position, velocity_rel
    else:
        undelayed_p = undelayed_v = None
        delayed_p, delayed_v = position, velocity_rel + damping
    control_row = 2 if tau is not None else 1
    scale = sp.diags_array(1.0 / tau) if tau is not None else eye
    if tau is not None:
        blocks[1][2] = eye
        blocks[2][2] = -scale
    if undelayed_p is not None:
        blocks[control_row][0] = -(scale @ undelayed_p)
    blocks[control_row][1] = -(scale @ undelayed_v) if undelayed_v is not None else None
    if pade_order is not None:
        Ad, Bd, Cd, Dd = pade_blocks(formation.delay, pade_order)
        first = n_blocks - pade_order
        # z' = A_d z + B_d y and the delayed signal C_d z + D_d y, with y = delayed_p p + delayed_v v.
        for k in range(pade_order):
            for j in range(pade_order):
                if Ad[k, j] != 0:
                    blocks[first + k][first + j] = Ad[k, j] * eye
            blocks[first + k][0] = Bd[k, 0] * delayed_p
            blocks[first + k][1] = Bd[k, 0] * delayed_v if delayed_v.nnz else None
            if Cd[0, k] != 0:
                blocks[control_row][first + k] = -Cd[0, k] * scale
        d = Dd[0, 0]
        if d != 0:
            for column, part in ((0, delayed_p), (1, delayed_v)):
                extra = -d * (scale @ part)
                blocks[control_row][column] = extra if blocks[control_row][column] is None \
                    else blocks[control_row][column] + extra
    # Empty rows and columns still need a block for block_array's shapes.
    for k in range(n_blocks):
        if blocks[k][k] is None:
            blocks[k][k] = sp.csr_array((N, N))
    return sp.block_array(blocks, format='csr')


# -- the structured (modal) case --------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ModalModel:
    """The scalar modal problem of a structured formation (see the module docstring).

    Attributes
    ----------
    b : float
        Absolute damping (0 without).
    beta, c : float
        ``L_v = beta L_p + c I`` (both 0 without relative velocity feedback).
    tau : float
        Actuator lag (0 without).
    delay : float
        ``h`` (0 without).
    delay_on : str
    """

    b: float
    beta: float = 0.0
    c: float = 0.0
    tau: float = 0.0
    delay: float = 0.0
    delay_on: str = 'relative'

    @property
    def has_delay(self):
        return self.delay > 0

    @property
    def degree(self):
        return 3 if self.tau > 0 else 2

    def _factors(self, s):
        if not self.has_delay:
            return 1.0, 1.0
        e = np.exp(-s * self.delay)
        return (1.0, e) if self.delay_on == 'relative' else (e, 1.0)

    def value(self, s, lam):
        """``chi(s, lambda)``, elementwise (broadcasting)."""
        s = np.asarray(s, dtype=complex)
        outer, inner = self._factors(s)
        return (self.tau * s ** 3 + s * s
                + outer * (self.b * s + inner * (lam * (1.0 + self.beta * s) + self.c * s)))

    def derivative(self, s, lam):
        """``d chi / d s``, elementwise."""
        s = np.asarray(s, dtype=complex)
        outer, inner = self._factors(s)
        h = self.delay
        relative = lam * (1.0 + self.beta * s) + self.c * s
        d_relative = lam * self.beta + self.c
        inertia = 3 * self.tau * s * s + 2 * s
        if self.delay_on == 'relative':
            return inertia + self.b + inner * (d_relative - h * relative)
        feedback = self.b * s + relative
        return inertia + outer * (self.b + d_relative - h * feedback)

    def numerator(self, s):
        """``n(s) = tau s + 1``."""
        return 1.0 + self.tau * np.asarray(s, dtype=complex)

    def transfer(self, s, lam):
        """The modal transfer ``n(s) / chi(s, lambda)``."""
        return self.numerator(s) / self.value(s, lam)

    def coefficients(self, lam):
        """Polynomial coefficients of ``chi(., lambda)``, highest first, shape
        ``lam.shape + (degree + 1,)`` (no delay only)."""
        if self.has_delay:
            raise ValueError("a delayed mode is a quasi-polynomial, not a polynomial")
        lam = np.asarray(lam, dtype=complex)
        one = np.ones_like(lam)
        linear = self.b + self.c + self.beta * lam
        columns = [one, linear, lam] if self.tau == 0 else [self.tau * one, one, linear, lam]
        return np.stack(columns, axis=-1)

    def roots(self, lam):
        """All roots of ``chi(., lambda)`` for each `lambda`, shape ``lam.shape + (degree,)``.

        Eigenvalues of the companion matrices, batched (no delay only).
        """
        coefficients = self.coefficients(lam)
        monic = coefficients[..., 1:] / coefficients[..., :1]
        degree = monic.shape[-1]
        companion = np.zeros(monic.shape[:-1] + (degree, degree), dtype=complex)
        companion[..., 0, :] = -monic
        if degree > 1:
            index = np.arange(degree - 1)
            companion[..., index + 1, index] = 1.0
        return np.linalg.eigvals(companion)


def modal_model(formation):
    """The :class:`ModalModel` of `formation` when its modes decouple, else None.

    Needs a separable position Laplacian, uniform absolute damping and lag, and velocity
    axis operators equal to ``beta`` times the position ones up to a constant diagonal
    (one ``beta`` for every axis).
    """
    if not formation.is_separable or formation.uniform_damping is None:
        return None
    if formation.lag is not None and formation.uniform_lag is None:
        return None
    tau = formation.uniform_lag or 0.0
    delay = formation.delay or 0.0
    beta = c = 0.0
    if formation._velocity_part is not None:
        if not formation._velocity_part.is_separable:
            return None
        ratio = _proportional_axes(formation.axis_operators(),
                                   formation._velocity_part.axis_operators())
        if ratio is None:
            return None
        beta, c = ratio
    return ModalModel(b=float(formation.uniform_damping), beta=beta, c=c, tau=tau,
                      delay=delay, delay_on=formation.delay_on)


def _proportional_axes(position_ops, velocity_ops):
    """``(beta, c)`` with every velocity axis operator ``beta L_d + c_d I`` (``c = sum c_d``),
    or None.  Compared to a few ulps: the factories build both from the same arrays."""
    betas = []
    for p_op, v_op in zip(position_ops, velocity_ops):
        p_off = np.concatenate([p_op.upper, p_op.lower])
        v_off = np.concatenate([v_op.upper, v_op.lower])
        if p_off.size == 0:
            continue        # one vehicle along this axis: only its diagonal matters
        if np.any((p_off == 0) != (v_off == 0)):
            return None
        used = p_off != 0
        if not used.any():
            continue
        ratios = v_off[used] / p_off[used]
        betas.append(ratios)
    beta = float(betas[0][0]) if betas else 0.0
    if betas and not np.allclose(np.concatenate(betas), beta, rtol=1e-13, atol=0):
        return None
    c = 0.0
    for p_op, v_op in zip(position_ops, velocity_ops):
        shift = np.asarray(v_op.diagonal) - beta * np.asarray(p_op.diagonal)
        scale = max(float(np.max(np.abs(v_op.diagonal))), 1e-300)
        if np.ptp(shift) > 1e-13 * scale:
            return None
        c += float(shift[0])
    if abs(c) <= 1e-13 * max(scale, 1e-300):
        c = 0.0
    return beta, c
