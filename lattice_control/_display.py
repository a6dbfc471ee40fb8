"""Short text and HTML displays of lattice_control objects (Jupyter's ``_repr_html_``).

Everything here is cheap: nothing assembles an N-sized operator, and the lattice thumbnail is
a small hand-written SVG drawn only for lattices of at most :data:`THUMBNAIL_MAX_NODES` nodes
(no matplotlib import, whatever the size).  The displays of :class:`Lattice`,
:class:`Gains`, :class:`Formation` and of package-built ``StateSpace`` systems call these
functions; so does the ``plot`` of :class:`FormationResponse`, the time responses of the
package, which draws the envelope view of
:func:`lattice_control.plotting.error_plot` (drawn by :mod:`lattice_control._drawing`) for many
outputs.
"""

import html
import math
import numbers
import re

import control as ct

from . import _limits
from ._drawing import error_plot
from ._dynamics import model_text, state_kinds

__all__ = []

# THUMBNAIL_MAX_NODES (lattices drawn as a thumbnail, reference nodes included),
# THUMBNAIL_MAX_SIDE (nodes along one axis) and PANEL_MAX_OUTPUTS (responses that keep
# python-control's one panel per output) are read from _limits.
__getattr__ = _limits.forward(__name__, {name: name for name in (
    'THUMBNAIL_MAX_NODES', 'THUMBNAIL_MAX_SIDE', 'PANEL_MAX_OUTPUTS')})

_LABEL = re.compile(r'^(?P<prefix>[^\[\]]*)\[(?P<index>\d+)(?P<rest>(,[^\]]*)?)\]$')


def signal_pattern(labels, max_runs=6):
    """Compress signal labels into runs: ``['w[0]', .., 'w[624]']`` becomes ``'w[0..624]'``.

    A run is a stretch of labels ``prefix[i rest]`` with the same prefix and rest and
    consecutive ``i``; labels of any other form stay as they are.  At most `max_runs` runs
    are shown, then a count of the remaining signals.

    Examples
    --------
    >>> from lattice_control._display import signal_pattern
    >>> signal_pattern([f"p[{i},0]" for i in range(4)] + ['v[0,0]', 'v[2,0]'])
    'p[0..3,0], v[0,0], v[2,0]'
    >>> signal_pattern([f"u{i}" for i in range(9)], max_runs=3)
    'u0, u1, ... (7 more)'
    """
    runs = []
    for label in labels:
        match = _LABEL.match(str(label))
        if match is None:
            runs.append([str(label), None, None, None, 1])
            continue
        prefix, index, rest = match['prefix'], int(match['index']), match['rest']
        last = runs[-1] if runs else None
        if last is not None and last[1] == prefix and last[3] == rest \
                and last[2] + last[4] == index:
            last[4] += 1
        else:
            runs.append([str(label), prefix, index, rest, 1])
    texts = []
    for label, prefix, first, rest, count in runs:
        if count == 1:
            texts.append(label)
        elif count == 2:
            texts += [f"{prefix}[{first}{rest}]", f"{prefix}[{first + 1}{rest}]"]
        else:
            texts.append(f"{prefix}[{first}..{first + count - 1}{rest}]")
    if len(texts) > max_runs:
        shown = max(max_runs - 1, 1)
        hidden = sum(run[4] for run in runs) - _count(texts[:shown])
        texts = texts[:shown] + [f"... ({hidden} more)"]
    return ', '.join(texts)


def _count(texts):
    total = 0
    for text in texts:
        match = re.match(r'^[^\[\]]*\[(\d+)\.\.(\d+)', text)
        total += int(match[2]) - int(match[1]) + 1 if match else 1
    return total


def _number(value):
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return f"{float(value):.6g}"
    return None


def html_table(title, rows, figure=''):
    """A small two-column HTML table, with an optional drawing beside it.

    `rows` are ``(name, value)`` pairs of plain text (escaped here); `figure` is trusted
    HTML/SVG.
    """
    body = ''.join(
        f"<tr><th style='text-align:left;padding-right:1em'>{html.escape(str(name))}</th>"
        f"<td style='text-align:left'>{html.escape(str(value))}</td></tr>"
        for name, value in rows)
    table = (f"<table><thead><tr><th colspan='2' style='text-align:left'>{html.escape(title)}"
             f"</th></tr></thead><tbody>{body}</tbody></table>")
    if not figure:
        return f"<div>{table}</div>"
    return (f"<div style='display:flex;align-items:flex-start;gap:1.5em'>{table}"
            f"<div>{figure}</div></div>")


# -- lattices, gains, formations ---------------------------------------------------------
def _shape_text(shape, separator=' x '):
    return separator.join(map(str, shape))


def lattice_edge_count(lattice):
    """The number of lattice edges, from the shape alone (no edge array is built)."""
    return sum((n - 1) * math.prod(lattice.shape) // n for n in lattice.shape)


def lattice_rows(lattice):
    """Table rows describing a Lattice or an InformationGraph."""
    if getattr(lattice, 'shape', None) is None:
        return [('nodes', lattice.num_nodes), ('edges', len(lattice.edges())),
                ('vehicles N', lattice.N), ('reference vehicles', lattice.reference_nodes.size)]
    return [('shape', f"{_shape_text(lattice.shape)} (D = {lattice.ndim})"),
            ('nodes', lattice.num_nodes), ('edges', lattice_edge_count(lattice)),
            ('vehicles N', lattice.N),
            ('reference vehicles', f"{lattice.num_nodes - lattice.N} "
                                   f"({lattice._references_text()})")]


def gains_rows(gains):
    """Table rows describing Gains or GraphGains: the design and its numeric parameters."""
    parameters = dict(gains.parameters)
    rows = [('gains', parameters.pop('kind', gains.description))]
    for name, value in parameters.items():
        # A profile design's forward/backward/damping parameters are functions.
        text = None if name in ('forward', 'backward', 'damping') else _number(value)
        if text is not None:
            rows.append((name, text))
    damping = gains.uniform_damping
    rows.append(('damping b', 'varies by vehicle' if damping is None else _number(damping)))
    rows.append(('separable', 'yes' if gains.is_separable else 'no'))
    return rows


def _direction_colours(formation):
    """Per directed edge of a 2-D or 1-D lattice formation, an SVG colour of its gain."""
    gains = formation.gains
    lattice = formation.lattice
    values = {}
    for axis in range(lattice.ndim):
        for direction, which in ((+1, 'forward'), (-1, 'backward')):
            values[axis, direction] = gains.full(which, axis).ravel()
    every = [v for array in values.values() for v in array.tolist()]
    every.sort()
    median = every[len(every) // 2]
    spread = max(max(abs(v - median) for v in every), 1e-300)

    def colour(value):
        # Blue below the median gain, red above (as lattice_plot's coolwarm arrows).
        t = max(-1.0, min(1.0, (value - median) / spread))
        hot, cold = (214, 40, 40), (40, 40, 214)
        end = hot if t >= 0 else cold
        return 'rgb({},{},{})'.format(*(int(round(170 + abs(t) * (e - 170))) for e in end))

    return values, colour


def lattice_svg(lattice, formation=None, size=160):
    """A small SVG drawing of a 1-D or 2-D lattice, or '' when it would not help.

    Vehicles are open circles, reference vehicles filled red; with a `formation`, a short
    tick from each vehicle toward each neighbour is coloured by its gain (blue below the
    median, red above), as in :func:`lattice_control.plotting.lattice_plot`.
    """
    shape = getattr(lattice, 'shape', None)
    if shape is None or len(shape) > 2 or lattice.num_nodes > _limits.THUMBNAIL_MAX_NODES \
            or max(shape) > _limits.THUMBNAIL_MAX_SIDE:
        return ''
    n1 = shape[0]
    n2 = shape[1] if len(shape) == 2 else 1
    step = min(size / max(n1, n2, 2), 24.0)
    radius = max(min(step / 4, 6.0), 1.5)
    margin = radius + 2
    width, height = 2 * margin + step * (n1 - 1), 2 * margin + step * (n2 - 1)

    def point(node):
        i1, i2 = (node // n2, node % n2) if len(shape) == 2 else (node, 0)
        # x1 to the right, x2 upward, as in lattice_plot.
        return margin + step * i1, height - margin - step * i2

    parts = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{width:.0f}' "
             f"height='{height:.0f}' viewBox='0 0 {width:.1f} {height:.1f}'>"]
    # One path per colour keeps the drawing small: 'M x y L x y' per segment.
    segments = {}
    for i, j in lattice.edges().tolist():
        (x1, y1), (x2, y2) = point(i), point(j)
        segments.setdefault(('#bbb', 1), []).append(f"M{x1:.1f} {y1:.1f}L{x2:.1f} {y2:.1f}")
    if formation is not None and getattr(formation.gains, 'full', None) is not None:
        values, colour = _direction_colours(formation)
        for (axis, direction), gain in values.items():
            for node in lattice.vehicle_nodes.tolist():
                target = lattice.neighbors(node, axis, direction)
                if target < 0:
                    continue
                (x1, y1), (x2, y2) = point(node), point(target)
                segments.setdefault((colour(gain[node]), 2), []).append(
                    f"M{x1:.1f} {y1:.1f}L{x1 + 0.4 * (x2 - x1):.1f} {y1 + 0.4 * (y2 - y1):.1f}")
    for (stroke, thickness), pieces in segments.items():
        parts.append(f"<path d='{''.join(pieces)}' stroke='{stroke}' "
                     f"stroke-width='{thickness}' fill='none'/>")
    mask = lattice.reference_mask.ravel().tolist()
    for node, reference in enumerate(mask):
        x, y = point(node)
        fill, stroke = ('#d62728', '#d62728') if reference else ('white', 'black')
        parts.append(f"<circle cx='{x:.1f}' cy='{y:.1f}' r='{radius:.1f}' fill='{fill}' "
                     f"stroke='{stroke}' stroke-width='1'/>")
    parts.append("</svg>")
    return ''.join(parts)


def lattice_html(lattice):
    """The HTML display of a Lattice or an InformationGraph."""
    title = 'Lattice' if getattr(lattice, 'shape', None) is not None else 'InformationGraph'
    return html_table(title, lattice_rows(lattice), lattice_svg(lattice))


def gains_html(gains):
    """The HTML display of Gains or GraphGains."""
    graph = getattr(gains, 'lattice', None) or gains.graph
    where = (f"on a {_shape_text(graph.shape)} lattice" if getattr(graph, 'shape', None)
             else f"on a graph of {graph.num_nodes} nodes")
    return html_table(f"{type(gains).__name__} {where}", gains_rows(gains))


def formation_text(formation):
    """One line: the graph, vehicles, references and gains of a formation."""
    lattice = formation.lattice
    if getattr(lattice, 'shape', None) is not None:
        where = (f"{_shape_text(lattice.shape)} lattice, N={formation.N} vehicles, "
                 f"references {lattice._references_text()}")
    else:
        where = f"graph of {lattice.num_nodes} nodes, N={formation.N} vehicles"
    return f"{where}, gains {formation.gains.description}{model_text(formation)}"


def formation_html(formation):
    """The HTML display of a Formation (nothing N-sized is assembled)."""
    rows = lattice_rows(formation.lattice) + gains_rows(formation.gains)
    if not formation.is_classic:
        rows.append(('model', model_text(formation).lstrip(', ')))
    states = len(state_kinds(formation)) * formation.N
    rows.append(('states (dense StateSpace)', states if formation.delay is None else
                 f"{states} + pade_order x {formation.N} (Pade states of the delay)"))
    return html_table('Formation', rows, lattice_svg(formation.lattice, formation))


# -- package-built StateSpace systems ------------------------------------------------------
def _model_text(model):
    text = formation_text(model.formation)
    N = model.formation.N
    if len(model.disturbance_vehicles) != N:
        text += f", disturbances on {len(model.disturbance_vehicles)} of {N} vehicles"
    if len(model.output_vehicles) != N:
        text += f", outputs of {len(model.output_vehicles)} of {N} vehicles"
    if model.spatial_dim != 1:
        text += f", spatial_dim={model.spatial_dim}"
    if getattr(model, 'pade_order', None) is not None:
        text += f", Pade order {model.pade_order}"
    return text


def _time_text(sys):
    if sys.dt == 0:
        return ''
    return f", dt={sys.dt}"


def system_text(sys, model):
    """A short ``repr`` of a package-built StateSpace (python-control's lists every signal)."""
    text = (f"<{type(sys).__name__} {sys.name}: {sys.nstates} states "
            f"[{signal_pattern(sys.state_labels)}], {sys.ninputs} inputs "
            f"[{signal_pattern(sys.input_labels)}] -> {sys.noutputs} outputs "
            f"[{signal_pattern(sys.output_labels)}]{_time_text(sys)}")
    if model is not None:
        text += f"; {_model_text(model)}"
    return text + ">"


def system_html(sys, model):
    """The HTML display of a package-built StateSpace."""
    rows = [('states', f"{sys.nstates}: {signal_pattern(sys.state_labels)}"),
            ('inputs', f"{sys.ninputs}: {signal_pattern(sys.input_labels)}"),
            ('outputs', f"{sys.noutputs}: {signal_pattern(sys.output_labels)}"),
            ('time', 'continuous' if sys.dt == 0 else f"discrete, dt = {sys.dt}")]
    if model is not None:
        formation = model.formation
        rows += lattice_rows(formation.lattice) + gains_rows(formation.gains)
        if not formation.is_classic:
            rows.append(('vehicle model', model_text(formation).lstrip(', ')))
        extra = _model_text(model)[len(formation_text(formation)):].lstrip(', ')
        if extra:
            rows.append(('model', extra))
    rows.append(('matrices', 'print(sys) lists A, B, C, D'))
    return html_table(f"{type(sys).__name__} {sys.name}", rows)


# -- time responses ------------------------------------------------------------------------
_ENVELOPE_OPTIONS = {'ax', 'outputs', 'max_traces'}


class FormationResponse(ct.TimeResponseData):
    """A ``control.TimeResponseData`` whose ``plot`` suits formations of many vehicles.

    Identical to python-control's response in every attribute and method except ``plot``:
    with more than :data:`PANEL_MAX_OUTPUTS` outputs (and no python-control plot options
    given) it draws the envelope view of :func:`lattice_control.plotting.error_plot` in one
    panel instead of one cramped panel per output.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use('Agg')
    >>> import numpy as np, control as ct
    >>> from lattice_control._display import FormationResponse
    >>> t = np.linspace(0, 1, 11)
    >>> response = FormationResponse(t, np.outer(np.arange(1, 9), t), issiso=False,
    ...                              output_labels=[f"e[{i}]" for i in range(8)])
    >>> response.plot().axes.shape                    # one panel: the envelope of 8 vehicles
    (1, 1)
    >>> response.plot(envelope=False).axes.shape     # python-control's: one per output
    (8, 1)
    """

    #: The Pade order a delay formation was simulated with (None: the response is exact).
    pade_order = None
    #: ``lattice_control.PadeError`` of that approximation (None without a delay).
    pade_error = None

    def plot(self, *args, envelope=None, **kwargs):
        """Plot the response: the envelope view for many outputs, else python-control's.

        Parameters
        ----------
        *args, **kwargs
            python-control's ``time_response_plot`` arguments, or, for the envelope view,
            the keywords ``ax``, ``outputs`` and ``max_traces`` of
            :func:`lattice_control.plotting.error_plot`.
        envelope : bool, optional
            True for the envelope view, False for python-control's plot (one panel per
            output).  By default the envelope view is used when the response has more than
            :data:`PANEL_MAX_OUTPUTS` outputs and only envelope keywords are given.

        Returns
        -------
        control.ControlPlot
        """
        if envelope is None:
            envelope = (not args and set(kwargs) <= _ENVELOPE_OPTIONS
                        and self.noutputs > _limits.PANEL_MAX_OUTPUTS)
        if not envelope:
            return super().plot(*args, **kwargs)
        unknown = sorted(set(kwargs) - _ENVELOPE_OPTIONS)
        if args or unknown:
            raise TypeError(
                "the envelope view (envelope=True) takes only the keywords ax, outputs and "
                f"max_traces; got {len(args)} positional argument(s) and keyword(s) "
                f"{unknown}; use envelope=False for python-control's plot options")
        kwargs.setdefault('max_traces', _limits.PANEL_MAX_OUTPUTS - 1)
        return error_plot(self, **kwargs)
