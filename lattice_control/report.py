"""The Markdown report of ``lattice-control reproduce`` (formatting only, no numerics)."""

import math

__all__ = ['study_markdown', 'report_markdown']


def _number(value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'n/a'
    if isinstance(value, float) and math.isinf(value):
        return 'inf'
    return f"{value:.4g}"


def study_markdown(study, figure_name=None):
    """One study's section: figure, comparison table, fitted slopes and notes."""
    lines = [f"## {study.title}", '']
    parameters = ', '.join(f"{key} = {value}" for key, value in study.parameters.items()
                           if key != 'N')
    if parameters:
        lines += [f"Parameters: {parameters}.", '']
    if 'N' in study.parameters:
        lines += [f"Sizes N: {', '.join(map(str, study.parameters['N']))}.", '']
    if figure_name:
        lines += [f"![{study.title}]({figure_name}.png)", '']
    if study.comparisons:
        lines += ['| result | formula | formula value | computed | relative difference | note |',
                  '|---|---|---|---|---|---|']
        for row in study.comparisons:
            lines.append(f"| {row.quantity} | {row.formula} | {_number(row.predicted)} | "
                         f"{_number(row.computed)} | {_number(row.relative_difference)} | "
                         f"{row.note} |")
        lines.append('')
    if study.slopes:
        lines += ['| series | fitted slope of log S vs log N | expected |', '|---|---|---|']
        for name, (slope, expected) in study.slopes.items():
            lines.append(f"| {name} | {slope:.3f} | {_number(expected)} |")
        lines.append('')
    lines += [f"- {note}" for note in study.notes]
    lines.append('')
    return '\n'.join(lines)


def report_markdown(studies, figure_names, *, preset, elapsed, version):
    """The whole report."""
    header = [
        '# Stability margin scaling laws, recomputed by lattice_control', '',
        f"lattice_control {version}, preset `{preset}`, {elapsed:.1f} s.", '',
        'Each table sets an asymptotic formula of Hao, Barooah and Mehta beside the exact '
        'value computed by the package; the relative difference is (formula - computed) / '
        'computed. The formulas hold as n1 -> infinity (and eps -> 0 for mistuning): where '
        'they depart from the exact values the notes say why.', '',
        '![Fig. kopt-mistuned](kopt_mistuned.png)', '']
    body = [study_markdown(study, figure_names.get(study.key)) for study in studies]
    return '\n'.join(header + body)
