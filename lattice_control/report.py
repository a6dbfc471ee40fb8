"""The Markdown report of ``lattice-control reproduce`` (formatting only, no numerics).

Figures and equations are named as the paper numbers them (``Fig. 4``, ``eq. (7)``; the
table is :data:`lattice_control.paper.FIGURE_NUMBERS`).
"""

import datetime
import math
import pathlib
import platform
import subprocess

from ._version import __version__
from .paper import EQUATION_NUMBERS, FIGURE_NUMBERS

__all__ = ['study_markdown', 'report_markdown', 'environment_info']

#: One sentence under each study's figure: what is drawn (see :mod:`lattice_control.figures`).
CAPTIONS = {
    'aspect_ratio': "The exact margin of the state-space model (SSM) for the three lattice "
                    "shapes against N on log-log axes, with Theorem 1 beside each.",
    'eigenvalue_comparison': "The least stable closed-loop eigenvalues in the complex plane, "
                             "from the state-space model (SSM) and from the PDE model.",
    'margin_trend': "The exact margin (SSM), the PDE model's margin and Corollary 1 against N "
                    "on log-log axes, for square lattices with symmetric gains.",
    'mistuning': "Left: nominal and mistuned margins (SSM and PDE) at a fixed eps, with "
                 "Corollary 2; right: the exact derivative dS/deps at eps = 0 with Theorem 2's "
                 "2/(b0 (n1-1)).",
    'simulation': "Position errors p~_i(t) of the first ten vehicles of each formation after "
                  "the same random initial condition; each row is one of the paper's two "
                  "figures, its two panels on one time axis.",
    'perturbation': "Left: the exact first-order gain dS/deps at eps = 0 of Theorem 2's design "
                    "with the Lemma's (discrete and PDE lambda), and of the profile k~1^m = "
                    "2 x1 with Theorem 3; right: the relative differences of the Lemma's PDE "
                    "margin and of Theorem 3 from the exact values, both O(1/n1).",
    'disturbance': "Left: ||G_we||_inf of the same N vehicles on a 1-D and on a square 2-D "
                   "lattice (symmetric gains); right: the 2-D lattice with symmetric and with "
                   "mistuned gains at the caption's two mistuning amounts, eps = 0.0001 "
                   "(its stated value) and eps = 0.001 (its \"+-10 %\"), and at eps = k0/2.",
    'boundary': "Left: the ratios over Assumption 2 of the all-Dirichlet margin (symmetric "
                "gains) and dS/deps (mistuned), approaching the paper's 8 and 4, and of the "
                "margins with 2 Dirichlet and 2 Neumann faces (adjacent and opposite); right: "
                "the all-Dirichlet margin with 2 pi^2 k0/(b0 N), and the mistuned one at a "
                "fixed eps with its corollary. The cases are the paper's "
                f"Fig. {FIGURE_NUMBERS['bc']}(b) and (c).",
    'bounded_margin': "Left: the exact margin of 1-D platoons and square 2-D lattices with "
                      "Theorem 2's gains at a fixed eps, with its size-independent limit; "
                      "right: ||G_we||_inf on a log scale against the vehicles along x1, "
                      "with the predicted growth rate and a sub-threshold eps for contrast.",
    'coherence_relative': "The exact per-vehicle variance ||G_we||_2^2/N with relative velocity "
                          "feedback only (velocity gains bv/k0 times the position gains), "
                          "D = 1, 2, 3, with the exponents (4 - D)/D = 3, 1, 1/3 (dotted).",
    'coherence': "Left: the exact per-vehicle variance ||G_we||_2^2/N for D = 1, 2, 3 "
                 "(log-log), with the 2-D log N law and the 3-D limit; right: the same "
                 "relative to its value at the largest N.",
    'higher_order': "The exact margin of lagged vehicles (absolute damping b0 and relative "
                    "velocity gains bv0) against the side n of (n,)*D lattices, D = 1, 2, 3: it "
                    "changes sign at the critical side where lambda_max(L_p) reaches "
                    "b0/(tau - beta) (dotted).",
    'delay_margin': "Left: the delay margin against N for D = 1, 2, 3 with absolute and "
                    "relative velocity feedback, with its N -> infinity limits; right: its "
                    "distance to the limit, O(1/n^2).",
    'predecessor': "Left: predecessor following, ||G||_inf from the disturbance of the vehicle "
                   "next to the leader to the last vehicle's error (siso) and the full "
                   "||G_we||_inf, 1-D and (n + 1) x width lattices, on a log scale against n, "
                   "with rho^n / k0 and a gain k0 <= b0^2/2 for contrast; right: bidirectional "
                   "control at the same gains, log-log, with the last vehicle's own transfer.",
    'large_scale': "Left: exact margins of square 2-D (symmetric and mistuned) and cubic 3-D "
                   "lattices up to N ~ 10^9; right: the H2 norm squared per vehicle against "
                   "N in 1-D, 2-D and 3-D.",
}

#: What the fitted slopes of a study's series are slopes of (default: the margin S).
SLOPE_QUANTITIES = {'disturbance': 'log ||G_we||_inf', 'bounded_margin': 'log ||G_we||_inf',
                    'perturbation': 'log dS/deps (and log of the relative error)'}


def _number(value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'n/a'
    if isinstance(value, float) and math.isinf(value):
        return 'inf'
    return f"{value:.4g}"


def _cell(text):
    """Table cell text: Markdown tables split at unescaped ``|``."""
    return str(text).replace('|', '\\|')


def _mistuning_layout(study):
    # Theorem 2 is a first-order law: its derivative is what must match, and does; the
    # fixed-eps margin departs by design.  Say the first, then the second.
    rows = sorted(study.comparisons, key=lambda row: not row.quantity.startswith('dS/deps'))
    return study.notes[:1], rows, study.notes[1:]


def _layout(study):
    """(paragraphs before the table, table rows, notes after it) for one study."""
    if study.key == 'mistuning':
        return _mistuning_layout(study)
    return [], study.comparisons, study.notes


def study_markdown(study, figure_name=None):
    """One study's section: figure, comparison table, fitted slopes and notes.

    Parameters
    ----------
    study : lattice_control.paper.Study
    figure_name : str, optional
        The figure's file name without suffix (``<figure_name>.png``); None for no figure.

    Returns
    -------
    str
    """
    lines = [f"## {study.title}", '']
    if getattr(study, 'source', ''):
        lines += [f"Source: {study.source}.", '']
    parameters = ', '.join(f"{key} = {value}" for key, value in study.parameters.items()
                           if key != 'N')
    if parameters:
        lines += [f"Parameters: {parameters}.", '']
    if 'N' in study.parameters:
        lines += [f"Sizes N: {', '.join(map(str, study.parameters['N']))}.", '']
    if figure_name:
        lines += [f"![{study.title}]({figure_name}.png)", '']
        lines += [CAPTIONS.get(study.key, 'The figure draws the series of the tables below.'),
                  '']
    lead, rows, notes = _layout(study)
    for paragraph in lead:
        lines += [paragraph, '']
    if rows:
        lines += ['| result | formula | formula value | computed | relative difference | note |',
                  '|---|---|---|---|---|---|']
        for row in rows:
            lines.append(f"| {_cell(row.quantity)} | {_cell(row.formula)} | "
                         f"{_number(row.predicted)} | {_number(row.computed)} | "
                         f"{_number(row.relative_difference)} | {_cell(row.note)} |")
        lines.append('')
    if study.slopes:
        quantity = _cell(SLOPE_QUANTITIES.get(study.key, 'log S'))
        expected = [value for _, value in study.slopes.values()
                    if not (isinstance(value, float) and math.isnan(value))]
        if expected:
            lines += [f"| series | fitted slope of {quantity} against log N | formula's slope |",
                      '|---|---|---|']
            for name, (slope, value) in study.slopes.items():
                lines.append(f"| {_cell(name)} | {slope:.3f} | {_number(value)} |")
        else:
            lines += ['The paper draws these curves without stating a scaling law; the fitted '
                      'slopes describe the computed trend.', '',
                      f"| series | fitted slope of {quantity} against log N |", '|---|---|']
            for name, (slope, _) in study.slopes.items():
                lines.append(f"| {_cell(name)} | {slope:.3f} |")
        lines.append('')
    lines += [f"- {note}" for note in notes]
    checks = getattr(study, 'checks', [])
    if checks:
        lines += ['', 'Independent checks:', '']
        lines += [f"- {check}" for check in checks]
    lines.append('')
    return '\n'.join(lines)


def _git_commit():
    """The commit of the checkout this package runs from, or None outside a git checkout."""
    package = pathlib.Path(__file__).resolve().parent
    try:
        def git(*args):
            return subprocess.run(['git', *args], cwd=package, capture_output=True,
                                  text=True, timeout=10, check=True).stdout.strip()
        top = pathlib.Path(git('rev-parse', '--show-toplevel')).resolve()
        # An installed copy inside some other repository is not that repository's code.
        if package.parent != top:
            return None
        commit = git('rev-parse', 'HEAD')
        changed = git('status', '--porcelain', '--untracked-files=no')
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    return commit + (' (with uncommitted changes)' if changed else '')


def environment_info():
    """What a report was computed with: date, versions and the git commit.

    Returns
    -------
    dict
        ``date`` (UTC), ``lattice_control``, ``python-control``, ``numpy``, ``scipy``,
        ``python`` versions and ``commit`` (``'unknown'`` outside a git checkout).

    Examples
    --------
    >>> from lattice_control.report import environment_info
    >>> sorted(environment_info())
    ['commit', 'date', 'lattice_control', 'numpy', 'python', 'python-control', 'scipy']
    """
    import numpy
    import scipy

    import control

    return {'date': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC'),
            'lattice_control': __version__, 'python-control': control.__version__,
            'numpy': numpy.__version__, 'scipy': scipy.__version__,
            'python': platform.python_version(), 'commit': _git_commit() or 'unknown'}


def report_markdown(studies, figure_names, *, preset, elapsed, version, environment=None):
    """The whole report.

    Parameters
    ----------
    studies : list of lattice_control.paper.Study
    figure_names : dict
        Study key -> figure file name without suffix.
    preset : str
        The size preset's name.
    elapsed : float
        Seconds the run took.
    version : str
        lattice_control's version.
    environment : dict, optional
        As returned by :func:`environment_info` (collected now if None).

    Returns
    -------
    str
    """
    info = environment_info() if environment is None else environment
    versions = ', '.join(f"{name} {info[name]}" for name in
                         ('python-control', 'numpy', 'scipy', 'python') if name in info)
    header = [
        '# Stability margin scaling laws, recomputed by lattice_control', '',
        f"- date: {info.get('date', 'unknown')}",
        f"- package: lattice_control {version}, preset `{preset}`, {elapsed:.1f} s",
        f"- with: {versions or 'unknown'}",
        f"- commit: {info.get('commit', 'unknown')}", '',
        'Each table sets an asymptotic formula of Hao, Barooah and Mehta beside the exact '
        'value computed by the package; the relative difference is (formula - computed) / '
        '|computed|, positive where the formula lies above the exact value (the sign the '
        'notes use). Figures and equations are numbered as in the paper. The formulas hold as '
        'n1 -> infinity (and eps -> 0 for mistuning): where they depart from the exact values '
        'the notes say why.', '']
    gains = [
        f"## Theorem 2's mistuned gains (Fig. {FIGURE_NUMBERS['kopt-mistuned']})", '',
        f"![Theorem 2's mistuned gains (Fig. {FIGURE_NUMBERS['kopt-mistuned']})]"
        '(kopt_mistuned.png)', '',
        "The 3 x 3 lattice with the gains of Theorem 2, "
        f"eq. ({EQUATION_NUMBERS['optimal-mistuned-gains']}): k0 + eps toward the x1+ "
        'neighbour, k0 - eps toward the x1- neighbour, k0 along x2.', '']
    body = []
    for study in studies:
        # The gains figure introduces the mistuning section, as in the paper.
        if study.key == 'mistuning':
            body += gains
            gains = []
        body.append(study_markdown(study, figure_names.get(study.key)))
    return '\n'.join(header + body + gains)
