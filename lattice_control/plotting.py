"""Plots of lattice_control results (matplotlib).

Every function draws into a given ``ax`` (or a new figure), returns a ``control.ControlPlot``
holding the lines, axes and figure, and never calls pyplot's ``show``.  Computation modules do
not import this one; these functions take the arrays and results the analyses return.
"""

import control as ct
import numpy as np

from . import _limits
from ._drawing import _axes, _control_plot, error_plot
from ._resolve import resolve
from .fitting import fitted_slope
from .formation import Formation
from .lattice import Lattice
from .stability import least_stable_eigenvalues

# Documented, imported and pickled from this public module (defined in its core).
error_plot.__module__ = __name__

__all__ = ['margin_plot', 'eigenvalue_plot', 'error_plot', 'hinf_plot', 'lattice_plot',
           'mode_plot']


def margin_plot(N, margin, *, formula=None, formula_label='formula', label='computed',
                tail=None, ax=None, **kwargs):
    """Stability margin against N on log-log axes, with a formula overlaid.

    Parameters
    ----------
    N, margin : array_like
        Sizes and margins (for example from :func:`lattice_control.stability_margin`).
    formula : array_like or callable, optional
        Values of an asymptotic formula at `N`, or a function of `N` giving them.
    formula_label, label : str
        Legend entries; each gets the fitted log-log slope appended.
    tail : int, optional
        Fit the slope to the last `tail` points only (the asymptotic regime).
    ax : matplotlib.axes.Axes, optional
    **kwargs
        Passed to ``ax.loglog`` for the computed points.

    Returns
    -------
    control.ControlPlot

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import numpy as np
    >>> import lattice_control.plotting as lcp
    >>> N = np.array([25, 100, 400])
    >>> cplt = lcp.margin_plot(N, 0.1 / N, formula=lambda n: 0.1 / n)
    >>> len(cplt.lines[0, 0]), cplt.axes[0, 0].get_xlabel()
    (2, 'number of vehicles $N$')
    """
    figure, ax = _axes(ax)
    N = np.asarray(N, dtype=float)
    margin = np.asarray(margin, dtype=float)
    lines = ax.loglog(N, margin, 'o', label=f"{label} (slope {fitted_slope(N, margin, tail):.2f})",
                      **kwargs)
    if formula is not None:
        values = np.asarray(formula(N) if callable(formula) else formula, dtype=float)
        # The formula takes its series' colour, so that each pair reads as one.
        lines += ax.loglog(N, values, '-', color=lines[0].get_color(),
                           label=f"{formula_label} (slope {fitted_slope(N, values, tail):.2f})")
    ax.set_xlabel('number of vehicles $N$')
    ax.set_ylabel('stability margin $S$')
    ax.grid(True, which='both', alpha=0.3)
    return _control_plot(lines, ax, ax.legend())


def hinf_plot(N, norms, *, label='$\\|G_{we}\\|_\\infty$', ax=None, **kwargs):
    """H-infinity norm of ``G_we`` against N (log-log), one series per call.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import lattice_control.plotting as lcp
    >>> cplt = lcp.hinf_plot([25, 100], [3.0, 9.0], label='1D')
    >>> cplt.axes[0, 0].get_ylabel()
    '$\\\\|G_{we}\\\\|_\\\\infty$'
    """
    figure, ax = _axes(ax)
    lines = ax.loglog(np.asarray(N, dtype=float), np.asarray(norms, dtype=float), 'o-',
                      label=label, **kwargs)
    ax.set_xlabel('number of vehicles $N$')
    ax.set_ylabel('$\\|G_{we}\\|_\\infty$')
    ax.grid(True, which='both', alpha=0.3)
    return _control_plot(lines, ax, ax.legend())


# EIGENVALUE_PLOT_ALL_STATES: formations and systems with at most this many states have all
# their eigenvalues drawn by eigenvalue_plot, larger ones their `count` rightmost; read from
# _limits (the one place of every size limit).
__getattr__ = _limits.forward(__name__, {'EIGENVALUE_PLOT_ALL_STATES':
                                         'EIGENVALUE_PLOT_ALL_STATES'})


def _eigenvalues(name, data, count):
    """The eigenvalues to draw: given values, or those of a formation or an LTI system."""
    if isinstance(data, ct.LTI) and not isinstance(data, ct.StateSpace):
        data = ct.ss(data)
    if isinstance(data, (Formation, ct.StateSpace)):
        # A delay has infinitely many eigenvalues: it is refused here (its least stable
        # ones come from least_stable_eigenvalues with a count).
        model = resolve(data, models=lambda formation: formation.delay is None,
                        analysis='eigenvalue_plot')
        # A package system's A is spatial_dim copies of its formation's: one copy's states.
        states = model.nstates if model.foreign else len(model.state_kinds) * model.N
        if count is None:
            count = states if states <= _limits.EIGENVALUE_PLOT_ALL_STATES else 200
        return least_stable_eigenvalues(data, min(count, states))
    try:
        values = np.asarray(data, dtype=complex)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of complex numbers, a "
                        "lattice_control.Formation or a python-control system, got "
                        f"{type(data).__name__}") from None
    return values


def eigenvalue_plot(eigenvalues, *, reference=None, labels=('state space', 'PDE'), ax=None,
                    count=None):
    """Closed-loop eigenvalues in the complex plane, optionally against a second set.

    Parameters
    ----------
    eigenvalues : array_like of complex, Formation or control.StateSpace
        The eigenvalues, or a formation or system whose closed-loop eigenvalues to draw
        (computed by :func:`lattice_control.least_stable_eigenvalues`; a transfer function
        is converted with ``ct.ss``).
    reference : array_like of complex, Formation or control.StateSpace, optional
        A second set, for example the PDE's (Fig. Eig_comparison).
    labels : pair of str
    count : int, optional
        For a formation or system: draw its `count` rightmost eigenvalues (default all of
        them up to :data:`EIGENVALUE_PLOT_ALL_STATES` states, else the 200 rightmost).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import lattice_control as lc, lattice_control.plotting as lcp
    >>> cplt = lcp.eigenvalue_plot([-1 + 1j, -1 - 1j], reference=[-1.01 + 1j])
    >>> len(cplt.lines[0, 0])
    2
    >>> f = lc.lattice_formation((4, 3), k0=1.0, b0=0.5)        # 2 N = 18 eigenvalues
    >>> lcp.eigenvalue_plot(f).lines[0, 0][0].get_xdata().size
    18
    """
    figure, ax = _axes(ax)
    values = _eigenvalues('eigenvalues', eigenvalues, count)
    lines = ax.plot(values.real, values.imag, 'o', mfc='none', label=labels[0])
    if reference is not None:
        other = _eigenvalues('reference', reference, count)
        lines += ax.plot(other.real, other.imag, 'x', label=labels[1])
    ax.axvline(0.0, color='0.6', lw=0.8)
    ax.set_xlabel('real part')
    ax.set_ylabel('imaginary part')
    return _control_plot(lines, ax, ax.legend())


def lattice_plot(formation_or_lattice, *, arrows=True, ax=None):
    """Draw a 1-D or 2-D lattice: vehicles, reference vehicles and gain arrows.

    With a :class:`lattice_control.Formation`, each edge direction gets an arrow coloured by
    its gain relative to the median gain (Fig. kopt-mistuned: larger toward ``x1+``).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import lattice_control as lc, lattice_control.plotting as lcp
    >>> f = lc.Formation(lat := lc.Lattice((3, 3)), lc.mistuned_gains(lat, 0.01, 0.5, 0.001))
    >>> cplt = lcp.lattice_plot(f)
    >>> cplt.axes[0, 0].get_xlabel()
    '$x_1$'
    """
    formation = formation_or_lattice if isinstance(formation_or_lattice, Formation) else None
    lattice = formation.lattice if formation is not None else formation_or_lattice
    if not isinstance(lattice, Lattice) or lattice.ndim > 2:
        raise ValueError("lattice_plot draws 1-D and 2-D lattices only, got "
                         f"{lattice!r}")
    figure, ax = _axes(ax)
    position = lattice.positions()
    if lattice.ndim == 1:
        position = np.column_stack([position[:, 0], np.zeros(len(position))])
    lines = []
    for i, j in lattice.edges():
        lines += ax.plot(position[[i, j], 0], position[[i, j], 1], '-', color='0.7', lw=1,
                         zorder=1)
    mask = lattice.reference_mask.ravel()
    vehicles = ax.scatter(position[~mask, 0], position[~mask, 1], s=60, facecolors='white',
                          edgecolors='k', zorder=3, label='vehicle')
    references = ax.scatter(position[mask, 0], position[mask, 1], s=60, color='C3', zorder=3,
                            label='reference vehicle')
    if formation is not None and arrows:
        import matplotlib.pyplot as plt
        gains = formation.gains
        values = []
        for axis in range(lattice.ndim):
            values.append(gains.full('forward', axis).ravel())
            values.append(gains.full('backward', axis).ravel())
        scale = float(np.median(np.concatenate(values)))
        colormap = plt.get_cmap('coolwarm')
        spread = max(float(np.max(np.abs(np.concatenate(values) - scale))), 1e-300)
        for axis in range(lattice.ndim):
            for direction, which in ((+1, 'forward'), (-1, 'backward')):
                k = gains.full(which, axis).ravel()
                for node in lattice.vehicle_nodes:
                    target = lattice.neighbors(int(node), axis, direction)
                    if target < 0:
                        continue
                    start, stop = position[node], position[target]
                    ax.annotate('', xy=start + 0.35 * (stop - start), xytext=start,
                                arrowprops={'arrowstyle': '->', 'lw': 1.5, 'color': colormap(
                                    0.5 + 0.5 * (k[node] - scale) / spread)}, zorder=2)
    ax.set_xlabel('$x_1$')
    ax.set_ylabel('$x_2$' if lattice.ndim == 2 else '')
    ax.set_aspect('equal', adjustable='datalim')
    # The legend sits inside the axes, in head room above the drawing, so that a plain
    # savefig (no bbox_inches='tight') keeps it and it never covers a vehicle.
    low, high = float(position[:, 1].min()), float(position[:, 1].max())
    span = max(high - low, float(np.ptp(position[:, 0])), 1.0)
    ax.update_datalim([(float(position[0, 0]), high + 0.3 * span)])
    ax.autoscale_view()
    legend = ax.legend(handles=[vehicles, references], loc='upper center', ncol=2,
                       fontsize='small')
    return _control_plot(lines, ax, legend)


def mode_plot(values, lattice, *, ax=None, cmap='viridis', label='mode shape'):
    """A field on a 2-D lattice (mode shape or snapshot of ``p~``) as a heat map.

    Parameters
    ----------
    values : array_like
        Either shaped like the lattice, or one value per vehicle (length N); reference nodes
        are left blank.
    lattice : Lattice

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import numpy as np, lattice_control as lc, lattice_control.plotting as lcp
    >>> lat = lc.Lattice((4, 3))
    >>> cplt = lcp.mode_plot(np.arange(lat.N), lat)
    >>> cplt.axes[0, 0].get_title()
    'mode shape'
    """
    values = np.asarray(values)
    if lattice.ndim != 2:
        raise ValueError(f"mode_plot needs a 2-D lattice, got {lattice.ndim}-D")
    if values.shape == (lattice.N,):
        field = np.full(lattice.num_nodes, np.nan)
        field[lattice.vehicle_nodes] = values.real
        values = field.reshape(lattice.shape)
    if values.shape != lattice.shape:
        raise ValueError(f"values must be shaped like the lattice {lattice.shape} or have one "
                         f"entry per vehicle ({lattice.N}), got shape {values.shape}")
    figure, ax = _axes(ax)
    image = ax.imshow(np.ma.masked_invalid(values.real).T, origin='lower', cmap=cmap,
                      extent=(-0.5, lattice.shape[0] - 0.5, -0.5, lattice.shape[1] - 0.5),
                      aspect='auto')
    figure.colorbar(image, ax=ax)
    ax.set_xlabel('$i_1$')
    ax.set_ylabel('$i_2$')
    ax.set_title(label)
    return _control_plot([image], ax)
