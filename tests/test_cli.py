import json
import math
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

import lattice_control as lc
import lattice_control.cli as cli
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


def test_default_horizon_is_eight_time_constants(capsys):
    # The library's rule (decay_horizon), not one of the command's own: 8 / S, at most 1e5.
    record = _json(capsys, ['simulate', '6x5', '--points', '11', '--json'])
    margin = lc.stability_margin(lc.lattice_formation((6, 5), k0=0.01, b0=0.05)).margin
    assert record['stability_margin'] == margin
    assert record['final_time'] == pytest.approx(min(8.0 / margin, 1e5), rel=1e-15)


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


# -- strict options --------------------------------------------------------------------------

@pytest.mark.parametrize('text', ['5x', 'x5', '5xx5', ',5', '5,', '5x,5', '5 x', 'x', '5x5x',
                                  '5x-5', '5.0x5'])
def test_malformed_shapes_are_rejected_like_argparse(capsys, text):
    assert main(['margin', text]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and re.search(r"shape must look like 26x25 or 26,25.*got "
                                         + re.escape(repr(text)), lines[0]), lines


@pytest.mark.parametrize('text, shape', [('26x25', (26, 25)), ('26,25', (26, 25)),
                                         ('26X25', (26, 25)), ('7', (7,)),
                                         ('4x3x2', (4, 3, 2))])
def test_well_formed_shapes(capsys, text, shape):
    record = _json(capsys, ['margin', text, '--json', '--quiet'])
    # Assumption 2: the n1 = 0 face holds the references, so N = (n1 - 1) n2 ... nD.
    assert record['N'] == (shape[0] - 1) * math.prod(shape[1:])
    assert tuple(record['parameters']['shape']) == shape


@pytest.mark.parametrize('argv, pattern', [
    (['margin', '6x5', '--axis', '2'], r'argument --axis: must be an integer in 0\.\.1 for the '
                                       r'2-D shape 6x5, got 2'),
    (['margin', '6x5', '--axis', '-1'], r'argument --axis: .* got -1'),
    (['hinf', '26', '--axis', '1', '--eps', '0.001'], r'argument --axis: .*0\.\.0 .* got 1'),
    (['simulate', '6x5', '--points', '1'], r"argument --points: must be an integer >= 2.*'1'"),
    (['simulate', '6x5', '--points', '0'], r"argument --points: .*'0'"),
    (['simulate', '6x5', '--points', 'many'], r"argument --points: .*'many'"),
    (['simulate', '6x5', '--final-time', '0'], r"argument --final-time: must be a positive"),
    (['simulate', '6x5', '--final-time', 'inf'], r"argument --final-time: must be a positive"),
    (['hinf', '6x5', '--method', 'fast'], r"Unknown value 'fast' for method; valid options "
                                          r"are 'auto', 'structured', 'sparse', 'slycot'"),
    (['sweep', 'margin', '--shapes', '6x5', '5xx5'], r"shape must look like 26x25"),
])
def test_inconsistent_options_exit_2_with_one_line(capsys, argv, pattern):
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and re.search(pattern, lines[0]), captured.err
    assert captured.out == ''


def test_axis_inside_the_shape_is_the_library_axis(capsys):
    record = _json(capsys, ['margin', '6x7', '--axis', '1', '--eps', '0.002', '--json'])
    formation = lc.lattice_formation((6, 7), k0=0.01, b0=0.05, eps=0.002, axis=1)
    assert record['margin'] == lc.stability_margin(formation).margin
    assert record['parameters']['axis'] == 1


# -- one default set, shown in --help and printed with every result ----------------------------

def test_defaults_are_the_readme_example(capsys):
    # The README's Python example and `lattice-control margin 26x25 --eps 0.001` are one
    # formation, so they print one margin.
    readme = pathlib.Path(__file__).resolve().parents[1] / 'README.md'
    if readme.exists():
        example = re.search(r"lattice_formation\(\(26, 25\), k0=([0-9.]+), b0=([0-9.]+), "
                            r"eps=([0-9.]+)\)", readme.read_text())
        assert example, 'README lost its Python example'
        k0, b0, eps = map(float, example.groups())
        assert (k0, b0) == (cli.DEFAULTS['k0'], cli.DEFAULTS['b0'])
        assert 'lattice-control margin 26x25 --eps 0.001' in readme.read_text()
    else:
        k0, b0, eps = 0.01, 0.05, 0.001
    record = _json(capsys, ['margin', '26x25', '--eps', str(eps), '--json', '--quiet'])
    formation = lc.lattice_formation((26, 25), k0=k0, b0=b0, eps=eps)
    assert record['margin'] == lc.stability_margin(formation).margin
    assert record['parameters'] == {'shape': [26, 25], 'k0': k0, 'b0': b0, 'eps': eps,
                                    'axis': 0, 'references': ['x1+'], 'method': 'auto'}


@pytest.mark.parametrize('command', ['margin', 'hinf', 'simulate', 'sweep'])
def test_help_shows_the_defaults(capsys, command):
    assert main([command, '--help']) == 0
    text = ' '.join(capsys.readouterr().out.split())
    for name in ('k0', 'b0', 'eps'):
        assert re.search(rf"--{name} .*?\(default: {cli.DEFAULTS[name]}\b", text), name
    assert 'default: x1+' in text


def test_every_result_prints_its_parameters(capsys, tmp_path):
    record = _json(capsys, ['hinf', '6x5', '--k0', '0.02', '--h2', '--json', '--quiet'])
    assert record['parameters'] == {'shape': [6, 5], 'k0': 0.02, 'b0': cli.DEFAULTS['b0'],
                                    'eps': 0.0, 'axis': 0, 'references': ['x1+'],
                                    'method': 'auto'}
    record = _json(capsys, ['simulate', '6x5', '--points', '21', '--seed', '7', '--json',
                            '--quiet'])
    assert record['parameters']['points'] == 21 and record['parameters']['seed'] == 7
    assert record['parameters']['final_time'] == record['final_time']
    assert main(['margin', '6x5', '--b0', '0.5', '--eps', '0.002', '--quiet']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert ('parameters: shape = 6x5, k0 = 0.01, b0 = 0.5, eps = 0.002, axis = 0, '
            'references = x1+, method = auto') in lines
    assert main(['sweep', 'hinf', '--shapes', '6x5', '--serial', '--quiet']) == 0
    out = capsys.readouterr().out
    assert 'parameters: analysis = hinf, references = x1+' in out
    rows = _json(capsys, ['sweep', 'hinf', '--shapes', '6x5', '--serial', '--json', '--quiet'])
    assert {key: rows[0][key] for key in ('k0', 'b0', 'eps', 'references')} == {
        'k0': cli.DEFAULTS['k0'], 'b0': cli.DEFAULTS['b0'], 'eps': cli.DEFAULTS['eps'],
        'references': ['x1+']}


# -- version, progress, output paths -----------------------------------------------------------

def test_version(capsys):
    import control
    import scipy
    assert main(['--version']) == 0
    out = capsys.readouterr().out.strip()
    assert out == (f"lattice-control {lc.__version__} (python-control {control.__version__}, "
                   f"numpy {np.__version__}, scipy {scipy.__version__})")
    done = subprocess.run([sys.executable, '-m', 'lattice_control', '--version'],
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip() == out


def test_progress_goes_to_stderr_and_json_stays_clean():
    done = subprocess.run([sys.executable, '-m', 'lattice_control', 'simulate', '6x5',
                           '--points', '11', '--json'], capture_output=True, text=True,
                          check=True)
    assert json.loads(done.stdout)['N'] == 25
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 2, done.stderr
    assert re.search(r'simulate: response of the 6x5 lattice, N = 25 vehicles .*11 time points',
                     lines[0])
    assert re.search(r'simulate: done in [0-9.]+ s', lines[1])
    quiet = subprocess.run([sys.executable, '-m', 'lattice_control', 'margin', '6x5',
                            '--quiet'], capture_output=True, text=True, check=True)
    assert quiet.stderr == '' and 'margin: 0.025' in quiet.stdout


def _no_work(monkeypatch):
    import lattice_control.figures
    import lattice_control.stability
    import lattice_control.timeresp

    def fail(*args, **kwargs):
        raise AssertionError('work started before the output path was checked')
    monkeypatch.setattr(lattice_control.stability, 'stability_margin', fail)
    monkeypatch.setattr(lattice_control.timeresp, 'initial_response', fail)
    monkeypatch.setattr(lattice_control.figures, 'kopt_mistuned_figure', fail)


def test_output_paths_are_checked_before_the_work(capsys, tmp_path, monkeypatch):
    _no_work(monkeypatch)
    blocker = tmp_path / 'a-file'
    blocker.write_text('not a folder')
    cases = [
        (['simulate', '6x5', '--csv', str(blocker / 'x.csv')], r'argument --csv: cannot write'),
        (['simulate', '6x5', '--csv', str(tmp_path / 'missing' / 'x.csv')],
         r'argument --csv: cannot write'),
        (['simulate', '6x5', '--csv', str(tmp_path)], r'argument --csv: .* is a folder'),
        (['reproduce', '--out', str(blocker / 'report')], r'argument --out: cannot write in'),
        (['reproduce', '--out', str(blocker)], r'argument --out: cannot write in'),
    ]
    for argv, pattern in cases:
        assert main(argv) == 2, argv
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and re.search(pattern, lines[0]), lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ['a-file']
    assert blocker.read_text() == 'not a folder'


def test_writable_output_check_leaves_no_file_and_keeps_existing_ones(capsys, tmp_path):
    existing = tmp_path / 'old.csv'
    existing.write_text('kept')
    cli._check_writable_file(existing, 'test')
    assert existing.read_text() == 'kept'
    fresh = tmp_path / 'new.csv'
    cli._check_writable_file(fresh, 'test')
    assert not fresh.exists()


def test_help_and_version_return_0_from_main(capsys):
    assert main(['--help']) == 0
    assert 'Formation defaults' in capsys.readouterr().out


# -- the report ----------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def tiny_report(tmp_path_factory):
    out = tmp_path_factory.mktemp('report')
    assert main(['reproduce', '--out', str(out), '--preset', 'tiny', '--quiet']) == 0
    return (out / 'report.md').read_text()


def _section(text, start):
    """The report section whose heading starts with `start`."""
    heading = next(line for line in text.splitlines() if line.startswith(f'## {start}'))
    rest = text.split(heading, 1)[1]
    return heading + rest.split('\n## ', 1)[0]


def test_report_header_names_the_versions_and_the_commit(tiny_report):
    import control
    import scipy
    header = tiny_report.split('\n## ', 1)[0]
    assert re.search(r'^- date: \d{4}-\d\d-\d\d \d\d:\d\d UTC$', header, re.M)
    assert f'lattice_control {lc.__version__}, preset `tiny`' in header
    for name, module in [('python-control', control), ('numpy', np), ('scipy', scipy)]:
        assert f'{name} {module.__version__}' in header
    commit = re.search(r'^- commit: (.*)$', header, re.M).group(1)
    root = pathlib.Path(lc.__file__).resolve().parents[1]
    try:
        head = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        top = subprocess.run(['git', 'rev-parse', '--show-toplevel'], cwd=root,
                             capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        head = top = None
    if head and pathlib.Path(top).resolve() == root:
        assert commit.split()[0] == head
    else:
        assert commit == 'unknown'


def test_report_commit_is_unknown_without_git(monkeypatch):
    import lattice_control.report as report

    def no_git(*args, **kwargs):
        raise FileNotFoundError('git')
    monkeypatch.setattr(report.subprocess, 'run', no_git)
    assert report.environment_info()['commit'] == 'unknown'

    def not_a_checkout(*args, **kwargs):
        raise subprocess.CalledProcessError(128, args[0])
    monkeypatch.setattr(report.subprocess, 'run', not_a_checkout)
    assert report.environment_info()['commit'] == 'unknown'


def test_report_uses_the_papers_numbers_not_latex_labels(tiny_report):
    assert not re.search(r'\bFigs?\. [A-Za-z]', tiny_report)
    assert not re.search(r'\beqs?\. (?!\()', tiny_report)
    for label in ['Eig-trend', 'Eig_comparison', 'mistuned-lseig-compare', 'kopt-mistuned',
                  'H-infinity', 'simulation-symmetric', 's-quad', 'lamda-symmetric']:
        assert label not in tiny_report, label
    numbers = lp.FIGURE_NUMBERS
    assert _section(tiny_report, 'Stability margin and the aspect ratio').splitlines()[0] \
        .endswith(f"(Fig. {numbers['Eig-trend-early']})")
    assert f"(Figs. {numbers['simulation-symmetric']} and {numbers['simulation-mistuned']})" \
        in tiny_report
    assert f"eq. ({lp.EQUATION_NUMBERS['stability-margin-mistuned']}): 2/(b0 (n1-1))" \
        in _section(tiny_report, 'Mistuning')


def test_every_figure_has_a_heading_and_a_sentence(tiny_report):
    lines = tiny_report.splitlines()
    images = [index for index, line in enumerate(lines) if line.startswith('![')]
    assert len(images) == len(lp.STUDIES) + 1
    for previous, index in zip([0, *images], images):
        # A heading of its own: between the previous figure and this one.
        assert any(line.startswith('## ') for line in lines[previous + 1:index]), lines[index]
        below = next(line for line in lines[index + 1:] if line.strip())
        # The sentence under the figure: prose, not a table or another heading.
        assert below[0].isalpha() and below.endswith('.') and len(below.split()) > 6, below


def test_hinf_slopes_are_not_margin_slopes(tiny_report):
    section = _section(tiny_report, 'Disturbance amplification')
    assert 'log S' not in section and 'n/a' not in section
    assert '| series | fitted slope of log \\|\\|G_we\\|\\|_inf against log N |' in section
    study = lp.disturbance_study(lp.TINY['hinf_sides'])
    for name, (slope, _) in study.slopes.items():
        assert f"| {name} | {slope:.3f} |\n" in section


def test_mistuning_section_leads_with_the_derivative_law(tiny_report):
    section = _section(tiny_report, 'Mistuning')
    matches = section.index('What matches')
    departure = section.index('The fixed-eps departure')
    derivative_row = section.index('| dS/deps at eps=0')
    corollary_row = section.index('| S mistuned')
    assert matches < derivative_row < corollary_row < departure
    study = lp.mistuning_study(lp.TINY['mistuning_sides'], nbasis=lp.TINY['pde_basis'])
    law = [row for row in study.comparisons if row.quantity.startswith('dS/deps')][0]
    assert f"{law.relative_difference:+.2%}" in section.split('|', 1)[0]


@pytest.mark.parametrize('command, analysis', [('margin', lc.stability_margin),
                                               ('hinf', lc.hinfnorm)])
def test_method_names_are_the_librarys(capsys, command, analysis):
    formation = lc.lattice_formation((6, 5), k0=0.01, b0=0.05)
    with pytest.raises(ValueError, match="Unknown value 'magic' for method") as library:
        analysis(formation, method='magic')
    assert main([command, '6x5', '--method', 'magic']) == 2
    message = capsys.readouterr().err.strip()
    assert message.endswith(str(library.value)), message


def test_model_options_simulate_the_models_response(capsys):
    record = _json(capsys, ['simulate', '4x3', '--k0', '1', '--b0', '0.8', '--velocity',
                            'relative', '--lag', '0.2', '--final-time', '5', '--points', '6',
                            '--json', '--quiet'])
    formation = lc.lattice_formation((4, 3), k0=1.0, b0=0.8, velocity='relative', lag=0.2)
    # Independent reference: expm of the A assembled from the Laplacian (L_v = 0.8 L_p).
    import scipy.linalg as sla
    L, N = formation.laplacian.toarray(), formation.N
    I, Z = np.eye(N), np.zeros((N, N))
    A = np.block([[Z, I, Z], [Z, Z, I], [-L / 0.2, -0.8 * L / 0.2, -I / 0.2]])
    x0 = lc.random_initial_state(formation, rng=1234)
    assert x0.size == 3 * N
    final = sla.expm(5.0 * A) @ x0
    assert record['max_final_error'] == pytest.approx(np.abs(final[:N]).max(), rel=1e-9)
    assert record['parameters']['velocity'] == 'relative'
    assert record['parameters']['lag'] == 0.2
    assert record['stability_margin'] is None or record['stability_margin'] > 0


def test_delay_options_report_the_pade_error(capsys):
    record = _json(capsys, ['simulate', '5', '--k0', '1', '--b0', '1', '--delay', '0.2',
                            '--pade-order', '3', '--final-time', '4', '--points', '5',
                            '--json', '--quiet'])
    formation = lc.lattice_formation(5, k0=1.0, b0=1.0, delay=0.2)
    assert record['pade_order'] == 3
    assert record['pade_error'] == lc.pade_error(formation, 3).error


@pytest.mark.parametrize('argv, code, pattern', [
    (['margin', '5', '--pade-order', '3'], 2, r"--pade-order: applies to a formation with a "
                                              r"delay"),
    (['simulate', '5', '--lag', '0.1', '--velocity', 'relative', '--quiet'], None,
     r"give --final-time"),
    (['margin', '5', '--lag', '-1'], 2, r"--lag: must be a positive finite number"),
    (['margin', '5', '--velocity', 'sideways'], 2, r"--velocity: invalid choice"),
    (['margin', '5', '--bv0', '0.2'], 1, r"bv0 applies to velocity='mixed' only"),
])
def test_model_options_are_checked(capsys, argv, code, pattern):
    status = main(argv)
    err = capsys.readouterr().err
    if code is None:
        # Refused while the margin of the model is not computed; else it runs.
        if status != 0:
            assert status == 1 and re.search(pattern, err)
        return
    assert status == code
    assert re.search(pattern, err.strip().splitlines()[-1])


def test_sweep_over_lags_passes_the_model(capsys):
    status = main(['sweep', 'margin', '--shapes', '5', '--k0', '1', '--b0', '1', '--lag',
                   '0.1', '0.2', '--serial', '--quiet', '--json'])
    captured = capsys.readouterr()
    if status == 0:
        records = json.loads(captured.out)
        assert [r['lag'] for r in records] == [0.1, 0.2]
    else:
        # The margin of a lagged formation is refused by an analysis that does not handle it.
        assert status == 1 and 'lag tau=0.1' in captured.err
