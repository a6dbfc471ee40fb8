import json
import re
import subprocess
import sys

import numpy as np
import pytest

import lattice_control as lc
import lattice_control.paper as lp
from lattice_control.cli import main


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_margin_and_hinf_print_what_the_library_computes(capsys):
    record = _json(capsys, ['margin', '11x10', '--k0', '0.01', '--b0', '0.5', '--eps',
                            '0.001', '--json'])
    formation = lc.lattice_formation((11, 10), k0=0.01, b0=0.5, eps=0.001)
    assert record['N'] == 100
    assert record['margin'] == lc.stability_margin(formation).margin
    record = _json(capsys, ['hinf', '6x5', '--b0', '0.05', '--h2', '--json'])
    formation = lc.lattice_formation((6, 5), k0=0.01, b0=0.05)
    assert record['hinf'] == pytest.approx(float(lc.hinfnorm(formation)[0]), rel=1e-12)
    assert record['h2'] == pytest.approx(float(lc.h2norm(formation)), rel=1e-12)


def test_simulate_and_sweep(capsys, tmp_path):
    csv = tmp_path / 'errors.csv'
    record = _json(capsys, ['simulate', '6x5', '--points', '51', '--final-time', '100',
                            '--csv', str(csv), '--json'])
    assert record['final_time'] == 100 and csv.exists()
    assert 0 < record['max_initial_error'] <= 0.01
    rows = _json(capsys, ['sweep', 'margin', '--shapes', '6x5', '11x10', '--b0', '0.5',
                          '--eps', '0', '0.001', '--serial', '--json'])
    assert [(tuple(r['shape']), r['eps']) for r in rows] == [
        ((6, 5), 0.0), ((6, 5), 0.001), ((11, 10), 0.0), ((11, 10), 0.001)]
    expected = lc.stability_margin(lc.lattice_formation((11, 10), k0=0.01, b0=0.5,
                                                        eps=0.001)).margin
    assert rows[-1]['margin'] == expected


@pytest.mark.parametrize('argv, pattern', [
    (['margin', '26x0'], r'shape entries must be >= 1'),
    (['margin', 'axb'], r'shape must look like 26x25'),
    (['margin', '6x5', '--method', 'magic'], r"Unknown value 'magic' for method"),
    (['margin', '6x5', '--eps', '0.5'], r'eps must be in \[0, k0\)'),
    (['margin', '6x5', '--references', 'x9+'], r"Unknown face 'x9\+'"),
    (['frobnicate'], r'invalid choice'),
    ([], r'required'),
])
def test_bad_options_give_one_line_and_nonzero_exit(capsys, argv, pattern):
    assert main(argv) != 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and re.search(pattern, lines[0]), captured.err
    assert 'Traceback' not in captured.err


def test_reproduce_writes_figures_and_a_report_of_library_numbers(tmp_path, capsys):
    out = tmp_path / 'report'
    assert main(['reproduce', '--out', str(out), '--preset', 'tiny', '--quiet']) == 0
    names = ['kopt_mistuned', *lp.STUDIES]
    for name in names:
        assert (out / f'{name}.png').stat().st_size > 0
        assert (out / f'{name}.svg').stat().st_size > 0
    text = (out / 'report.md').read_text()
    for name in lp.STUDIES:
        assert f'({name}.png)' in text
    # The Theorem 1 row of the square case carries the library's numbers.
    study = lp.aspect_ratio_study(lp.TINY['aspect_sides'])
    row = [r for r in study.comparisons if 'square' in r.quantity][0]
    assert f"| {row.quantity} | {row.formula} | {row.predicted:.4g} | {row.computed:.4g} |" \
        in text
    slope = study.slopes['square'][0]
    assert f"| square | {slope:.3f} |" in text
    # An existing report is not overwritten without --force.
    assert main(['reproduce', '--out', str(out), '--preset', 'tiny', '--quiet',
                 '--only', 'boundary']) == 2
    assert 'use --force' in capsys.readouterr().err
    assert main(['reproduce', '--out', str(out), '--preset', 'tiny', '--quiet', '--force',
                 '--only', 'boundary']) == 0


def test_python_dash_m_runs_the_command():
    done = subprocess.run([sys.executable, '-m', 'lattice_control', 'margin', '6x5', '--json'],
                          capture_output=True, text=True, check=True)
    assert json.loads(done.stdout)['N'] == 25
