"""Drawing shared by the plots and the displays: axes, ``ControlPlot`` results, error traces.

:mod:`lattice_control.plotting` builds its plots on these, and the ``plot`` of the package's
time responses (:class:`lattice_control._display.FormationResponse`) draws
:func:`error_plot` for many outputs, so the drawing sits below both.  matplotlib is imported
only when something is drawn.
"""

import control as ct
import numpy as np

__all__ = []


def _axes(ax):
    import matplotlib.pyplot as plt
    if ax is None:
        figure, ax = plt.subplots()
    return ax.figure, ax


def _control_plot(lines, ax, legend=None):
    array = np.empty((1, 1), dtype=object)
    array[0, 0] = list(lines)
    axes = np.array([[ax]], dtype=object)
    return ct.ControlPlot(array, axes, ax.figure, legend)


def error_plot(response, *, outputs=None, max_traces=50, ax=None):
    """Position-error traces ``p~_i(t)`` of a time response, or their envelope.

    Parameters
    ----------
    response : control.TimeResponseData
        A response whose outputs are position errors (``e[i]``).
    outputs : sequence of int, optional
        Which outputs to draw (default all).
    max_traces : int, optional
        With more outputs than this, draw the min-max envelope and the first few traces.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import numpy as np, control as ct
    >>> import lattice_control as lc, lattice_control.plotting as lcp
    >>> sys = lc.formation_ss(4, k0=1.0, b0=1.0)
    >>> resp = ct.initial_response(sys, np.linspace(0, 5, 50), np.ones(6))
    >>> len(lcp.error_plot(resp).lines[0, 0])
    3
    """
    figure, ax = _axes(ax)
    time = np.asarray(response.time)
    data = np.asarray(response.outputs).reshape(-1, time.size)
    labels = list(response.output_labels) if response.output_labels is not None else \
        [f"y[{i}]" for i in range(data.shape[0])]
    what = 'vehicles'
    traces = getattr(response, 'ntraces', 0)
    if traces and data.shape[0] == len(labels) * traces:
        # A response with several traces (a step from each input): rows are output-major.
        names = response.trace_labels or [f"trace {j}" for j in range(traces)]
        labels = [f"{label}, {name}" for label in labels for name in names]
        what = 'traces'
    chosen = list(range(data.shape[0])) if outputs is None else list(outputs)
    lines = []
    if len(chosen) <= max_traces:
        for i in chosen:
            lines += ax.plot(time, data[i], lw=1.0, label=labels[i])
    else:
        band = data[chosen]
        ax.fill_between(time, band.min(axis=0), band.max(axis=0), color='C0', alpha=0.25,
                        label=f"envelope of {len(chosen)} {what}")
        for i in chosen[:5]:
            lines += ax.plot(time, data[i], lw=1.0, label=labels[i])
    ax.set_xlabel('time $t$')
    if any(labels[i].startswith('edot[') for i in chosen):
        ax.set_ylabel('errors $\\tilde p_i(t)$ and $\\dot{\\tilde p}_i(t)$')
    else:
        ax.set_ylabel('$\\tilde p_i(t) = p_i(t) - p_i^*(t)$')
    legend = ax.legend(fontsize='small', ncol=2) if len(lines) <= 10 else None
    return _control_plot(lines, ax, legend)
