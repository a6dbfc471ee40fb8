"""Figures of the paper, drawn from the studies of :mod:`lattice_control.paper`.

:func:`study_figure` turns one :class:`lattice_control.paper.Study` into a matplotlib figure
with the plotting functions of :mod:`lattice_control.plotting`; it computes nothing.
"""

import numpy as np

from .formation import Formation
from .gains import mistuned_gains
from .lattice import Lattice
from .plotting import (eigenvalue_plot, error_plot, hinf_plot, lattice_plot, margin_plot,
                       mode_plot)

__all__ = ['study_figure', 'kopt_mistuned_figure', 'mode_figure']


def _figure(columns=1, width=6.0):
    import matplotlib.pyplot as plt
    figure, axes = plt.subplots(1, columns, figsize=(width * columns, 4.5), squeeze=False)
    return figure, axes[0]


def _aspect_ratio(study):
    figure, (ax,) = _figure()
    N = study.series['N']
    for index, name in enumerate(['n1 - 1 = 5', 'n1 - 1 = N/5', 'square']):
        margin_plot(N, study.series[name], formula=study.series[name + ' (Theorem 1)'],
                    label=f"{name} (SSM)", formula_label=f"{name} (Theorem 1)", tail=3, ax=ax,
                    color=f"C{index}")
    return figure


def _eigenvalues(study):
    figure, (ax,) = _figure()
    eigenvalue_plot(study.series['state space'], reference=study.series['PDE'],
                    labels=('SSM', 'PDE'), ax=ax)
    ax.set_title(f"{study.parameters['shape'][0]} x {study.parameters['shape'][1]} lattice, "
                 f"k0={study.parameters['k0']}, b0={study.parameters['b0']}")
    return figure


def _margin_trend(study):
    figure, (ax,) = _figure()
    N = study.series['N']
    margin_plot(N, study.series['state space'], formula=study.series['Corollary 1'],
                label='SSM', formula_label='Corollary 1', tail=3, ax=ax)
    ax.loglog(N, study.series['PDE'], 's', mfc='none', label='PDE')
    ax.legend()
    return figure


def _mistuning(study):
    figure, (ax, bx) = _figure(2)
    N = study.series['N']
    margin_plot(N, study.series['nominal'], label='nominal SSM', tail=3, ax=ax, color='C0')
    ax.loglog(N, study.series['nominal PDE'], 's', mfc='none', color='C0', label='nominal PDE')
    margin_plot(N, study.series['mistuned'], formula=study.series['Corollary 2'],
                label='mistuned SSM', formula_label='Corollary 2', tail=3, ax=ax, color='C1')
    ax.loglog(N, study.series['mistuned PDE'], 's', mfc='none', color='C1',
              label='mistuned PDE')
    ax.legend(fontsize='small')
    ax.set_title(f"eps = {study.parameters['eps']}")
    margin_plot(N, study.series['derivative'], formula=study.series['Theorem 2 derivative'],
                label='dS/deps at eps=0 (exact)', formula_label='Theorem 2: 2/(b0 (n1-1))',
                ax=bx)
    bx.set_ylabel('$dS/d\\varepsilon$')
    return figure


def _simulation(study):
    import matplotlib.pyplot as plt
    # One row per figure of the paper; the two panels of a figure share its time axis.
    pairs = study.parameters.get('time axes') or [[name] for name in study.series]
    columns = max(len(pair) for pair in pairs)
    figure, grid = plt.subplots(len(pairs), columns, figsize=(5.0 * columns, 3.6 * len(pairs)),
                                squeeze=False, sharex='row')
    for row, pair in zip(grid, pairs):
        for ax, name in zip(row, pair):
            response = study.series[name]
            error_plot(response, outputs=range(min(10, response.noutputs)), ax=ax)
            ax.set_title(name)
            if ax.get_legend() is not None:
                ax.get_legend().remove()
    return figure


def _disturbance(study):
    figure, (ax, bx) = _figure(2)
    N = study.series['N']
    hinf_plot(N, study.series['1D symmetric'], label='1D information graph', ax=ax)
    hinf_plot(N, study.series['2D symmetric'], label='2D information graph', ax=ax)
    hinf_plot(N, study.series['2D symmetric'], label='symmetric', ax=bx)
    eps = study.parameters['eps']
    hinf_plot(N, study.series['2D mistuned'], label=f"mistuned, eps = {eps:g}", ax=bx)
    percent = [name for name in study.series if name.endswith('%)')]
    for name in percent:
        hinf_plot(N, study.series[name], label=name.replace('2D ', ''), ax=bx)
    hinf_plot(N, study.series['2D mistuned, eps = k0/2'], label='mistuned, eps = k0/2', ax=bx)
    return figure


def _boundary(study):
    figure, (ax, bx) = _figure(2)
    N = study.series['N']
    ax.semilogx(N, study.series['symmetric factor'], 'o-', label='symmetric: S ratio')
    ax.semilogx(N, study.series['mistuned factor'], 's-', label='mistuned: dS/deps ratio')
    ax.axhline(8.0, color='C0', ls=':', label='paper: 8')
    ax.axhline(4.0, color='C1', ls=':', label='paper: 4')
    ax.set_xlabel('number of vehicles $N$')
    ax.set_ylabel('all-Dirichlet / Assumption 2')
    if 'adjacent factor' in study.series:
        ax.semilogx(N, study.series['adjacent factor'], '^-', color='C2',
                    label='2 Dirichlet adjacent: S ratio')
        ax.semilogx(N, study.series['opposite factor'], 'v-', color='C3',
                    label='2 Dirichlet opposite: S ratio')
        ax.axhline(2.0, color='C2', ls=':', label='PDE: 2')
    ax.legend(fontsize='small')
    margin_plot(N, study.series['all-Dirichlet'], formula=2 * np.pi**2 * study.parameters['k0']
                / (study.parameters['b0'] * N), label='all-Dirichlet SSM',
                formula_label='2 pi^2 k0/(b0 N)', ax=bx, color='C0')
    if 'all-Dirichlet mistuned' in study.series:
        margin_plot(N, study.series['all-Dirichlet mistuned'],
                    formula=study.series['all-Dirichlet mistuned (corollary)'],
                    label=f"all-Dirichlet mistuned, eps = {study.parameters['fixed eps']:g}",
                    formula_label='corollary', ax=bx, color='C1')
    bx.legend(fontsize='small')
    return figure


def _perturbation(study):
    figure, (ax, bx) = _figure(2)
    N = study.series['N']
    margin_plot(N, study.series['dS/deps exact'], formula=study.series['dS/deps Lemma (PDE)'],
                label='Theorem 2 design, exact', formula_label='Lemma (PDE lambda)', ax=ax,
                color='C0')
    ax.loglog(N, study.series['dS/deps Lemma (discrete)'], 'x', color='C0',
              label='Lemma (discrete lambda)')
    margin_plot(N, study.series['profile dS/deps exact'],
                formula=study.series['profile dS/deps Theorem 3'],
                label='profile k~1^m = 2 x1, exact', formula_label='Theorem 3', ax=ax,
                color='C1')
    ax.set_ylabel('$dS/d\\varepsilon$ at $\\varepsilon = 0$')
    ax.legend(fontsize='small')
    for name, color in [('S Lemma (PDE)', 'C2'), ('profile dS/deps Theorem 3', 'C1')]:
        exact = study.series['S exact' if name.startswith('S ') else 'profile dS/deps exact']
        bx.loglog(N, np.abs(study.series[name] / exact - 1), 'o-', color=color,
                  label=f"{name.replace('profile dS/deps ', '')}: |formula / exact - 1|")
    bx.set_xlabel('number of vehicles $N$')
    bx.set_ylabel('relative difference')
    bx.grid(True, which='both', alpha=0.3)
    bx.legend(fontsize='small')
    return figure


def _bounded_margin(study):
    figure, (ax, bx) = _figure(2)
    n1 = study.series['n1']
    rate = study.laws[0].predicted
    for index, D in enumerate(('1D', '2D')):
        color = f"C{index}"
        bx.semilogy(n1 - 1, study.series[f'hinf {D}'], 'o' if D == '1D' else 's', color=color,
                    mfc='none' if D == '2D' else None,
                    label=f"{D}: fitted rate {study.laws[index].fitted:.4f}")
        ax.plot(n1 - 1, study.series[f'margin {D}'], 'o-' if D == '1D' else 's--', color=color,
                mfc='none' if D == '2D' else None, label=f"{D} margin (exact)")
    good = np.isfinite(study.series['hinf 1D'])
    anchor = np.flatnonzero(good)[-1]
    bx.semilogy(n1 - 1, study.series['hinf 1D'][anchor] * np.exp(rate * (n1 - n1[anchor])), '-',
                color='C3', label=f"predicted rate {rate:.4f}")
    bx.semilogy(n1 - 1, study.series['hinf 1D, eps below'], '^-', color='C2',
                label=f"1D, eps = {study.parameters['eps below']:g} (below threshold)")
    ax.plot(n1 - 1, study.series['margin limit'], ':', color='k',
            label='asymmetric_margin_limit')
    ax.set_ylim(0, 1.2 * float(np.nanmax(study.series['margin 1D'])))
    ax.set_ylabel('stability margin $S$')
    bx.set_ylabel('$\\|G_{we}\\|_\\infty$')
    for axis in (ax, bx):
        axis.set_xlabel('vehicles along $x_1$, $n_1 - 1$ ($= N$ in 1-D, $\\sqrt{N}$ in 2-D)')
        axis.grid(True, which='both', alpha=0.3)
        axis.legend(fontsize='small')
    ax.set_title(f"eps = {study.parameters['eps']:g}", fontsize='small')
    return figure


def _coherence(study):
    figure, (ax, bx) = _figure(2)
    for index, D in enumerate((1, 2, 3)):
        N, V = study.series[f'N, {D}D'], study.series[f'V, {D}D']
        ax.loglog(N, V, 'o-', color=f"C{index}", label=f"{D}D")
        if D > 1:
            # Linear V against log N: the 2-D law is a straight line, the 3-D one a plateau.
            bx.semilogx(N, V, 'o', color=f"C{index}", label=f"{D}D (exact)")
    N2, N3 = study.series['N, 2D'], study.series['N, 3D']
    law = study.laws[1]
    bx.semilogx(N2, study.series['V, 2D'][-1] + law.predicted * np.log(N2 / N2[-1]), '-',
                color='C1', label='2D: slope 1/(8 pi k0 b0) in log N')
    bx.semilogx(N3, study.series['V, 3D limit'], '-', color='C2', label='3D: W/(4 k0 b0)')
    ax.set_ylabel('$\\|G_{we}\\|_2^2 / N$')
    bx.set_ylabel('$\\|G_{we}\\|_2^2 / N$ (linear scale)')
    for axis in (ax, bx):
        axis.set_xlabel('number of vehicles $N$')
        axis.grid(True, which='both', alpha=0.3)
        axis.legend(fontsize='small')
    return figure


def _coherence_relative(study):
    figure, (ax,) = _figure()
    for index, D in enumerate((1, 2, 3)):
        N, V = study.series[f'N, {D}D'], study.series[f'V, {D}D']
        ax.loglog(N, V, 'o-', color=f"C{index}", label=f"{D}D (exact)")
        exponent = (4 - D) / D
        ax.loglog(N, V[-1] * (N / N[-1]) ** exponent, ':', color=f"C{index}",
                  label=f"{D}D: N^{exponent:.3g}")
    ax.set_xlabel('number of vehicles $N$')
    ax.set_ylabel('$\\|G_{we}\\|_2^2 / N$')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize='small')
    return figure


def _higher_order(study):
    figure, (ax,) = _figure()
    for index, D in enumerate((1, 2, 3)):
        ax.plot(study.series[f'n, {D}D'], study.series[f'margin, {D}D'], 'o-',
                color=f"C{index}", label=f"{D}D")
        critical = study.parameters['critical n'].get(D)
        if critical is not None:
            ax.axvline(critical, color=f"C{index}", linestyle=':', alpha=0.7)
    ax.axhline(0.0, color='k', linewidth=0.8)
    ax.set_xlabel('side $n$ of the $(n,)^D$ lattice')
    ax.set_ylabel('stability margin $S$')
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize='small')
    return figure


def _delay_margin(study):
    figure, (ax, bx) = _figure(2)
    for index, D in enumerate((1, 2, 3)):
        N = study.series[f'N, {D}D']
        for kind, style in (('absolute', 'o-'), ('relative', 's--')):
            h = study.series[f'h {kind}, {D}D']
            limit = study.series[f'h {kind} limit, {D}D']
            ax.semilogx(N, h, style, color=f"C{index}", label=f"{D}D {kind}")
            ax.semilogx(N, limit, ':', color=f"C{index}")
            bx.loglog(N, h - limit, style, color=f"C{index}", label=f"{D}D {kind}")
    ax.set_ylabel('delay margin $h$')
    bx.set_ylabel('$h - h_\\infty$')
    for axis in (ax, bx):
        axis.set_xlabel('number of vehicles $N$')
        axis.grid(True, which='both', alpha=0.3)
        axis.legend(fontsize='x-small')
    return figure


def _log10(values):
    """log10 of a positive series (nan where it is not); a log axis cannot span 1e300."""
    values = np.asarray(values, dtype=float)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(values > 0, np.log10(values), np.nan)


def _predecessor(study):
    figure, (ax, bx) = _figure(2)
    n = study.series['n']
    for name, marker, color in [('siso 1D', 'o-', 'C0'), ('siso 2D', 's--', 'C0'),
                                ('full 1D', 'o-', 'C1'), ('full 2D', 's--', 'C1')]:
        ax.plot(n, _log10(study.series[f'predecessor {name}']), marker, color=color,
                mfc='none' if '2D' in name else None, label=f"predecessor, {name}")
        bx.loglog(n, study.series[f'bidirectional {name}'], marker, color=color,
                  mfc='none' if '2D' in name else None, label=f"bidirectional, {name}")
    rate = study.laws[0].predicted
    ax.plot(n, _log10(study.series['predecessor siso closed form']), ':', color='k',
            label=f"rho^n / k0 (rate log rho = {rate:.4f})")
    ax.plot(n, _log10(study.series['predecessor full 1D, k0 below']), '^-', color='C2',
            label=f"full 1D, k0 = {study.parameters['k0 below']:g} (rate 0)")
    ax.plot(n, _log10(study.series['predecessor siso 1D, k0 below']), 'v-', color='C2',
            mfc='none', label=f"siso 1D, k0 = {study.parameters['k0 below']:g}")
    bx.loglog(n, study.series['bidirectional last-last 1D'], '^-', color='C2',
              label='bidirectional, last to last 1D')
    full = study.series['bidirectional full 1D']
    bx.loglog(n, full[-1] * (n / n[-1]) ** 2, ':', color='k', label='slope 2')
    ax.set_title('predecessor following (log10 against n)', fontsize='small')
    bx.set_title('bidirectional (log-log)', fontsize='small')
    ax.set_ylabel('$\\log_{10} \\|G\\|_\\infty$ (siso: first to last vehicle)')
    bx.set_ylabel('$\\|G\\|_\\infty$ (siso: first to last vehicle)')
    for axis in (ax, bx):
        axis.set_xlabel('vehicles along $x_1$, $n$')
        axis.grid(True, which='both', alpha=0.3)
        axis.legend(fontsize='x-small')
    return figure


def _large_scale(study):
    figure, (ax, bx) = _figure(2)
    margin_plot(study.series['N (2D)'], study.series['2D symmetric'], label='2D symmetric',
                ax=ax, color='C0')
    margin_plot(study.series['N (2D)'], study.series['2D mistuned'], label='2D mistuned',
                ax=ax, color='C1')
    margin_plot(study.series['N (3D)'], study.series['3D symmetric'], label='3D symmetric',
                ax=ax, color='C2')
    for D in (1, 2, 3):
        bx.loglog(study.series[f'N (H2, {D}D)'], study.series[f'H2^2/N, {D}D'], 'o-',
                  label=f"{D}D")
    bx.set_xlabel('number of vehicles $N$')
    bx.set_ylabel('$\\|G_{we}\\|_2^2 / N$')
    bx.legend()
    return figure


def _log_ticks(ax):
    """Label the decades of log axes only (minor labels such as 3x10^1 collide).

    An axis spanning less than a decade gets labels at 1, 2 and 5 times powers of ten.
    """
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator, NullFormatter
    for axis, scale, limits in [(ax.xaxis, ax.get_xscale(), ax.get_xlim()),
                                (ax.yaxis, ax.get_yscale(), ax.get_ylim())]:
        if scale != 'log':
            continue
        axis.set_minor_formatter(NullFormatter())
        low, high = sorted(limits)
        if np.floor(np.log10(high)) - np.ceil(np.log10(low)) < 1:
            axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(LogFormatterSciNotation(labelOnlyBase=False))


_DRAW = {'aspect_ratio': _aspect_ratio, 'eigenvalue_comparison': _eigenvalues,
         'margin_trend': _margin_trend, 'mistuning': _mistuning, 'perturbation': _perturbation,
         'simulation': _simulation,
         'disturbance': _disturbance, 'boundary': _boundary, 'large_scale': _large_scale,
         'bounded_margin': _bounded_margin, 'coherence': _coherence,
         'higher_order': _higher_order, 'delay_margin': _delay_margin,
         'predecessor': _predecessor, 'coherence_relative': _coherence_relative}


def study_figure(study):
    """The figure of one study (a ``matplotlib.figure.Figure``).

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import lattice_control.paper as lp
    >>> from lattice_control.figures import study_figure
    >>> figure = study_figure(lp.aspect_ratio_study([5, 10, 15]))
    >>> len(figure.axes[0].get_lines())
    6
    """
    try:
        draw = _DRAW[study.key]
    except KeyError:
        raise ValueError(f"Unknown study {study.key!r}; valid options are {sorted(_DRAW)}") \
            from None
    figure = draw(study)
    for ax in figure.axes:
        _log_ticks(ax)
    figure.suptitle(study.title, fontsize='medium')
    figure.tight_layout()
    return figure


def kopt_mistuned_figure(k0=0.01, b0=0.5, eps=0.001):
    """Fig. 5 (``fig:kopt-mistuned``): the 3 x 3 lattice with Theorem 2's gains drawn as arrows."""
    lattice = Lattice((3, 3))
    figure, (ax,) = _figure()
    lattice_plot(Formation(lattice, mistuned_gains(lattice, k0, b0, eps)), ax=ax)
    ax.set_title(f"Theorem 2 gains: k0 + eps toward x1+, k0 - eps toward x1- (eps={eps})",
                 fontsize="small")
    figure.tight_layout()
    return figure



def mode_figure(mode_shape, lattice, title='least stable mode'):
    """A mode shape (from ``stability_margin(..., mode_shape=True)``) as a heat map."""
    figure, (ax,) = _figure()
    mode_plot(np.real(mode_shape), lattice, ax=ax, label=title)
    return figure
