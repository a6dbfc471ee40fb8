"""The ``lattice-control`` command line (also ``python -m lattice_control``).

Subcommands: ``reproduce`` (the paper's figures and a report), ``margin``, ``hinf``,
``simulate``, ``sweep``, ``export`` (a benchmark system and its reference values, as files)
and ``check-solver`` (python-control's solvers against a benchmark's reference values).
The command only parses options, calls the library and prints; results go to stdout
(``--json`` for JSON), with the parameters they were computed with, and start and finish
lines to stderr (``--quiet`` drops them).  Bad options give a one-line message and a
non-zero exit status, never a traceback: 2 for malformed or inconsistent options and
unwritable output paths (checked before any work), 1 for values the library rejects.
"""

import argparse
import json
import math
import pathlib
import re
import sys
import time

__all__ = ['main']


#: Formation defaults of ``margin``, ``hinf``, ``simulate`` and ``sweep``: those of the README's
#: Python example (``lc.lattice_formation((26, 25), k0=0.01, b0=0.05, eps=0.001)`` is
#: ``lattice-control margin 26x25 --eps 0.001``).  The paper's margin figures use b0 = 0.5.
DEFAULTS = {'k0': 0.01, 'b0': 0.05, 'eps': 0.0, 'axis': 0, 'references': 'x1+'}

# The library's method names, checked while parsing (with the library's message) so that a
# typo fails before the start line and the work.
_MARGIN_METHODS = ('auto', 'structured', 'sparse', 'dense')
_HINF_METHODS = ('auto', 'structured', 'sparse', 'slycot')

_SHAPE = re.compile(r'[0-9]+([x,][0-9]+)*')


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _UsageError(f"{self.prog}: error: {message}")


class _UsageError(Exception):
    pass


def _shape(text):
    compact = text.strip().lower().replace(' ', '')
    if not _SHAPE.fullmatch(compact):
        raise argparse.ArgumentTypeError(
            f"shape must look like 26x25 or 26,25 (positive integers joined by single x or "
            f"commas), got {text!r}")
    return tuple(int(part) for part in compact.replace(',', 'x').split('x'))


def _integer_at_least(minimum, what):
    """An argparse type: an integer >= `minimum`; `what` ends the message."""
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer {what}, got {text!r}")
        return value
    return parse


_points = _integer_at_least(2, ">= 2 (the first and the last time point at least)")
_states = _integer_at_least(4, "number of states >= 4")


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not value > 0 or math.isinf(value):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _method(valid):
    """The library's own method check (names, aliases and message) as an argparse type."""
    def check(text):
        from ._validation import check_method
        try:
            return check_method(text, valid)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return check


def _references(text):
    if text.replace(',', '').replace(' ', '').isdigit():
        return [int(part) for part in text.split(',') if part.strip()]
    return [face.strip() for face in text.split(',') if face.strip()]


def _formation_options(parser):
    parser.add_argument('shape', type=_shape, help='lattice shape n1xn2x..., e.g. 26x25')
    parser.add_argument('--k0', type=float, default=DEFAULTS['k0'],
                        help='nominal proportional gain (default: %(default)s)')
    parser.add_argument('--b0', type=float, default=DEFAULTS['b0'],
                        help='velocity damping gain (default: %(default)s)')
    parser.add_argument('--eps', type=float, default=DEFAULTS['eps'],
                        help='Theorem 2 mistuning, 0 <= eps < k0 (default: %(default)s, '
                             'symmetric gains)')
    parser.add_argument('--axis', type=int, default=DEFAULTS['axis'],
                        help='mistuned axis, 0-based, below the number of dimensions '
                             '(default: %(default)s)')
    parser.add_argument('--references', type=_references,
                        default=_references(DEFAULTS['references']),
                        help="faces such as x1+,x2- or 'all', or node numbers 0,5,9 "
                             f"(default: {DEFAULTS['references']})")
    _model_options(parser)
    parser.add_argument('--json', action='store_true', help='print JSON')
    parser.add_argument('--quiet', action='store_true',
                        help='no start and finish lines on stderr')


#: The vehicle and controller options, as ``lattice_formation``'s keywords (None: not given).
_MODEL_KEYWORDS = ('velocity', 'bv0', 'eps_v', 'lag', 'delay', 'delay_on')


def _model_options(parser, many=False):
    """The model options of :func:`lattice_control.lattice_formation` (lists with `many`)."""
    nargs = '+' if many else None
    parser.add_argument('--velocity', choices=['absolute', 'relative', 'mixed'], nargs=nargs,
                        default=None, help="velocity feedback: absolute damping b0 (the "
                        "paper's), relative (b0 is the relative velocity gain) or mixed "
                        "(absolute b0 and relative --bv0) (default: absolute)")
    parser.add_argument('--bv0', type=_positive, default=None,
                        help="relative velocity gain of --velocity mixed")
    parser.add_argument('--eps-v', type=float, default=None,
                        help='mistuning of the relative velocity gains along --axis '
                             '(default: 0)')
    parser.add_argument('--lag', type=_positive, nargs=nargs, default=None,
                        help='actuator time constant tau (default: no lag)')
    parser.add_argument('--delay', type=_positive, nargs=nargs, default=None,
                        help='delay h of the relative measurements or of the whole feedback '
                             '(default: no delay)')
    parser.add_argument('--delay-on', choices=['relative', 'feedback'], default=None,
                        help='what the delay acts on (default: relative)')
    if not many:
        parser.add_argument('--pade-order', type=_integer_at_least(1, ">= 1"), default=None,
                            help='Pade order of the delay in time responses (default: 6)')


def _model_keywords(options):
    """The model options given, as lattice_formation's keywords."""
    return {name: getattr(options, name) for name in _MODEL_KEYWORDS
            if getattr(options, name, None) is not None}


def _subparser(commands, name, help):
    return commands.add_parser(name, help=help, description=help[0].upper() + help[1:] + '.',
                               formatter_class=argparse.RawDescriptionHelpFormatter)


def _parser():
    parser = _Parser(prog='lattice-control', description=_DESCRIPTION,
                     epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--version', action=_Version, nargs=0,
                        help='print the versions of lattice_control, python-control, numpy '
                             'and scipy, and exit')
    commands = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)

    reproduce = _subparser(commands, 'reproduce', "regenerate the paper's figures and a report")
    reproduce.add_argument('--out', default='lattice-control-report',
                           help='output folder, created if missing (default: %(default)s)')
    reproduce.add_argument('--full', action='store_true', help="the paper's sizes")
    reproduce.add_argument('--preset', choices=['default', 'full', 'tiny'], default=None,
                           help='sizes: default, full (same as --full) or tiny (a smoke '
                                'test); default: the default preset, or full with --full')
    reproduce.add_argument('--force', action='store_true', help='overwrite an existing report')
    reproduce.add_argument('--only', nargs='+', metavar='STUDY',
                           help='run only these studies (default: all)')
    reproduce.add_argument('--quiet', action='store_true', help='no progress lines')

    margin = _subparser(commands, 'margin', 'stability margin of a lattice formation')
    _formation_options(margin)
    margin.add_argument('--method', type=_method(_MARGIN_METHODS), default='auto',
                        help=f"{', '.join(_MARGIN_METHODS)}; 'exact' is an alias of "
                             "'structured' (default: %(default)s)")

    hinf = _subparser(commands, 'hinf', 'H-infinity (and H2) norm of G_we')
    _formation_options(hinf)
    hinf.add_argument('--method', type=_method(_HINF_METHODS), default='auto',
                      help=f"{', '.join(_HINF_METHODS)}; 'exact' is an alias of "
                           "'structured' (default: %(default)s)")
    hinf.add_argument('--h2', action='store_true', help='also the H2 norm')

    simulate = _subparser(commands, 'simulate', 'response to the random initial condition')
    _formation_options(simulate)
    simulate.add_argument('--final-time', type=_positive, default=None,
                          help='simulation horizon (default: 8 / margin, at most 1e5)')
    simulate.add_argument('--points', type=_points, default=1001,
                          help='number of time points, at least 2 (default: %(default)s)')
    simulate.add_argument('--seed', type=int, default=1234,
                          help='random seed (default: %(default)s)')
    simulate.add_argument('--csv', default=None,
                          help='write the position errors to this CSV (default: none)')

    sweep = _subparser(commands, 'sweep', 'an analysis over a grid of sizes and gains')
    sweep.add_argument('analysis', choices=['margin', 'hinf'], help='what to compute')
    sweep.add_argument('--shapes', type=_shape, nargs='+', required=True,
                       help='lattice shapes, e.g. 11x10 21x20')
    sweep.add_argument('--k0', type=float, nargs='+', default=[DEFAULTS['k0']],
                       help=f"nominal proportional gains (default: {DEFAULTS['k0']})")
    sweep.add_argument('--b0', type=float, nargs='+', default=[DEFAULTS['b0']],
                       help=f"velocity damping gains (default: {DEFAULTS['b0']})")
    sweep.add_argument('--eps', type=float, nargs='+', default=[DEFAULTS['eps']],
                       help=f"Theorem 2 mistunings (default: {DEFAULTS['eps']})")
    sweep.add_argument('--references', type=_references,
                       default=_references(DEFAULTS['references']),
                       help=f"reference faces or node numbers (default: "
                            f"{DEFAULTS['references']})")
    _model_options(sweep, many=True)
    sweep.add_argument('--serial', action='store_true', help='run in this process')
    sweep.add_argument('--json', action='store_true', help='print JSON')
    sweep.add_argument('--quiet', action='store_true', help='no progress on stderr')

    from .benchmarks import BENCHMARK_SOLVERS, BENCHMARKS
    export = _subparser(commands, 'export', 'write a benchmark system and its reference values')
    export.add_argument('name', type=_choice('benchmark', BENCHMARKS),
                        help=f"benchmark name: {', '.join(BENCHMARKS)}")
    export.add_argument('--n', type=_states, nargs='+', required=True,
                        help='numbers of states (2 k^D for the member), e.g. 1250')
    export.add_argument('--format', type=_choice('format', ('mtx', 'mat')), default='mtx',
                        help='mtx (MatrixMarket A, B, C, D) or mat (one MATLAB file) '
                             '(default: %(default)s)')
    export.add_argument('--out', default='.',
                        help='output folder, created if missing (default: %(default)s)')
    export.add_argument('--json', action='store_true', help='print JSON')
    export.add_argument('--quiet', action='store_true',
                        help='no start and finish lines on stderr')

    check = _subparser(commands, 'check-solver',
                       "run a python-control solver on a benchmark series and compare it "
                       "with the reference values")
    check.add_argument('name', type=_choice('benchmark', BENCHMARKS),
                       help=f"benchmark name: {', '.join(BENCHMARKS)}")
    check.add_argument('--n', type=_states, nargs='+', default=None,
                       help='numbers of states (2 k^D for the member), e.g. 200 800')
    check.add_argument('--up-to', type=_states, default=None, metavar='N_MAX',
                       help='instead of --n: sizes doubling from --from to N_MAX')
    check.add_argument('--from', dest='n_from', type=_states, default=50, metavar='N_MIN',
                       help='first size with --up-to (default: %(default)s)')
    check.add_argument('--solver', type=_choice('solver', BENCHMARK_SOLVERS), default='hinf',
                       help="hinf (control.norm(sys, 'inf')), h2 (control.norm(sys, 2)), "
                            "poles (control.poles, compared by margin) or linfnorm "
                            "(default: %(default)s)")
    check.add_argument('--time-budget', type=_positive, default=60.0,
                       help='seconds a call may take; the series stops at the first call '
                            'over it (default: %(default)s)')
    check.add_argument('--json', action='store_true', help='print JSON')
    check.add_argument('--quiet', action='store_true', help='no progress on stderr')
    return parser


def _choice(what, valid):
    def check(text):
        if text not in valid:
            raise argparse.ArgumentTypeError(
                f"Unknown value {text!r} for {what}; valid options are "
                + ', '.join(repr(name) for name in valid))
        return text
    return check


_DESCRIPTION = ("Stability margins, H-infinity norms and responses of vehicle formations on "
                "D-dimensional lattices,\nand the figures and report of Hao, Barooah and "
                "Mehta's paper.")

_EPILOG = (
    f"Formation defaults: k0 = {DEFAULTS['k0']}, b0 = {DEFAULTS['b0']}, eps = {DEFAULTS['eps']}, "
    f"references {DEFAULTS['references']},\nthose of the README's Python example; the paper's "
    "margin figures use --b0 0.5.\nProgress goes to stderr, results to stdout.")


class _Version(argparse.Action):
    """``--version``, importing python-control only when asked."""

    def __call__(self, parser, namespace, values, option_string=None):
        import numpy
        import scipy

        import control

        from ._version import __version__
        print(f"lattice-control {__version__} (python-control {control.__version__}, "
              f"numpy {numpy.__version__}, scipy {scipy.__version__})")
        parser.exit()


def _check_options(options):
    """Reject option combinations argparse cannot see, before any work starts."""
    command = f"lattice-control {options.command}"
    shape = getattr(options, 'shape', None)
    if shape is not None and not 0 <= options.axis < len(shape):
        raise _UsageError(
            f"{command}: error: argument --axis: must be an integer in 0..{len(shape) - 1} "
            f"for the {len(shape)}-D shape {_cell(shape)}, got {options.axis}")
    if getattr(options, 'csv', None):
        _check_writable_file(options.csv, f"{command}: error: argument --csv")
    if options.command in ('export', 'check-solver'):
        _check_benchmark_sizes(options, command)
    if options.command == 'export':
        _check_writable_folder(options.out, f"{command}: error: argument --out")


def _check_benchmark_sizes(options, command):
    from .benchmarks import BENCHMARKS, benchmark_sizes
    if options.command == 'check-solver':
        if (options.n is None) == (options.up_to is None):
            raise _UsageError(f"{command}: error: give either --n or --up-to, got "
                              f"{'both' if options.n else 'neither'}")
        if options.up_to is not None:
            options.n = benchmark_sizes(options.name, options.n_from, options.up_to)
            if not options.n:
                raise _UsageError(f"{command}: error: argument --up-to: no size of "
                                  f"{options.name} lies in {options.n_from}..{options.up_to}")
    member = BENCHMARKS[options.name]
    for n in options.n:
        try:
            member._check_size(n)
        except ValueError as exc:
            raise _UsageError(f"{command}: error: argument --n: {exc}") from None


def _check_writable_file(name, context):
    """Fail now, not after the work, if `name` cannot be written."""
    path = pathlib.Path(name)
    if path.is_dir():
        raise _UsageError(f"{context}: {name} is a folder, expected a file name")
    existed = path.exists()
    try:
        with open(path, 'a'):
            pass
    except OSError as exc:
        raise _UsageError(f"{context}: cannot write {name}: "
                          f"{exc.strerror or type(exc).__name__}") from None
    if not existed:
        path.unlink()


def _check_writable_folder(name, context):
    """Create folder `name` if missing and make sure a file can be written in it."""
    import tempfile
    path = pathlib.Path(name)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise _UsageError(f"{context}: cannot write in {name}: "
                          f"{exc.strerror or type(exc).__name__}") from None


class _Progress:
    """Start and finish lines on stderr, so that stdout (and --json) stays clean."""

    def __init__(self, options, what):
        self.command = f"lattice-control {options.command}"
        self.enabled = not options.quiet
        self.what = what

    def __enter__(self):
        self.start = time.perf_counter()
        if self.enabled:
            print(f"{self.command}: {self.what} ...", file=sys.stderr, flush=True)
        return self

    def __exit__(self, kind, value, traceback):
        if self.enabled and kind is None:
            print(f"{self.command}: done in {time.perf_counter() - self.start:.2f} s",
                  file=sys.stderr, flush=True)
        return False


def _parameters(options, *names):
    """The parameters a result was computed with, for printing beside it."""
    record = {'shape': tuple(options.shape), 'k0': options.k0, 'b0': options.b0,
              'eps': options.eps, 'axis': options.axis, 'references': options.references}
    record.update(_model_keywords(options))
    if getattr(options, 'pade_order', None) is not None:
        record['pade_order'] = options.pade_order
    record.update({name: getattr(options, name) for name in names})
    return record


def _formation(options):
    from .formation import lattice_formation
    keywords = _model_keywords(options)
    if 'eps_v' in keywords:
        keywords['eps_v'] = float(keywords['eps_v'])
    formation = lattice_formation(options.shape, k0=options.k0, b0=options.b0, eps=options.eps,
                                  references=options.references, axis=options.axis, **keywords)
    if options.pade_order is not None and formation.delay is None:
        raise _UsageError(f"lattice-control {options.command}: error: argument --pade-order: "
                          "applies to a formation with a delay (give --delay)")
    return formation


def _size(formation):
    return f"{_cell(tuple(formation.lattice.shape))} lattice, N = {formation.N} vehicles"


def _print(record, as_json):
    if as_json:
        print(json.dumps(record, default=_jsonable))
    else:
        for key, value in record.items():
            if isinstance(value, dict):
                value = ', '.join(f"{name} = {_cell(item)}" for name, item in value.items())
            print(f"{key}: {value}")


def _jsonable(value):
    if isinstance(value, complex):
        return [value.real, value.imag]
    if hasattr(value, 'tolist'):
        return value.tolist()
    return str(value)


def _margin(options):
    from .stability import stability_margin
    formation = _formation(options)
    with _Progress(options, f"stability margin of the {_size(formation)}, method "
                            f"{options.method}"):
        result = stability_margin(formation, method=options.method)
    _print({'formation': repr(formation), 'N': formation.N, 'margin': result.margin,
            'eigenvalue': complex(result.eigenvalue), 'method': result.method,
            'parameters': _parameters(options, 'method')}, options.json)


def _hinf(options):
    from .sysnorm import h2norm, hinfnorm
    formation = _formation(options)
    with _Progress(options, f"H-infinity {'and H2 norms' if options.h2 else 'norm'} of the "
                            f"{_size(formation)}, method {options.method}"):
        # H2 first: where no H2 method applies it refuses at once, before the H-infinity run.
        h2 = float(h2norm(formation)) if options.h2 else None
        gain, frequency = hinfnorm(formation, method=options.method)[:2]
        record = {'formation': repr(formation), 'N': formation.N, 'hinf': float(gain),
                  'peak_frequency': float(frequency)}
        if options.h2:
            record['h2'] = h2
    record['parameters'] = _parameters(options, 'method')
    _print(record, options.json)


def _simulate(options):
    import numpy as np

    from .exceptions import MethodNotApplicableError
    from .stability import stability_margin
    from .timeresp import decay_horizon, initial_response
    formation = _formation(options)
    with _Progress(options, f"response of the {_size(formation)} at {options.points} time "
                            "points"):
        try:
            margin = stability_margin(formation).margin
        except MethodNotApplicableError as exc:
            if options.final_time is None:
                raise MethodNotApplicableError(
                    f"{exc} (the default horizon needs the margin: give --final-time)") from None
            margin = None
        final = options.final_time or decay_horizon(margin, max_time=1e5)
        timepts = np.linspace(0.0, final, options.points)
        response = initial_response(formation, timepts, initial_state='random',
                                    rng=options.seed, pade_order=options.pade_order)
        outputs = np.asarray(response.outputs).reshape(-1, timepts.size)
        if options.csv:
            response.to_pandas().to_csv(options.csv, index=False)
    record = {'formation': repr(formation), 'N': formation.N, 'final_time': final,
              'max_initial_error': float(np.abs(outputs[:, 0]).max()),
              'max_final_error': float(np.abs(outputs[:, -1]).max()),
              'stability_margin': margin, 'csv': options.csv}
    if response.pade_order is not None:
        record['pade_order'] = response.pade_order
        record['pade_error'] = None if response.pade_error is None else \
            response.pade_error.error
        record['pade_relative_error'] = None if response.pade_error is None else \
            response.pade_error.relative
    record['parameters'] = _parameters(options, 'points', 'seed') | {'final_time': final}
    _print(record, options.json)


def _sweep(options):
    from .paper import analysis_point
    from .sweep import sweep
    grid = {'analysis': [options.analysis], 'shape': options.shapes, 'k0': options.k0,
            'b0': options.b0, 'eps': options.eps, 'references': [options.references]}
    for name, value in _model_keywords(options).items():
        grid[name] = value if isinstance(value, list) else [value]
    points = math.prod(len(values) for values in grid.values())
    with _Progress(options, f"{options.analysis} at {points} point{'s' * (points != 1)} (shapes "
                            f"{', '.join(map(_cell, options.shapes))})"):
        table = sweep(analysis_point, grid, executor='serial' if options.serial else None,
                      progress=not options.quiet)
    if options.json:
        print(json.dumps(table.records, default=_jsonable))
    else:
        columns = [c for c in table.columns if c not in ('analysis', 'references')]
        print(f"parameters: analysis = {options.analysis}, references = "
              f"{_cell(options.references)}")
        print('  '.join(f"{c:>14}" for c in columns))
        for record in table:
            print('  '.join(f"{_cell(record.get(c)):>14}" for c in columns))


def _cell(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, tuple):
        return 'x'.join(map(str, value))
    if isinstance(value, list):
        return ','.join(map(str, value))
    return str(value)


def _reproduce(options):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from ._version import __version__
    from .figures import kopt_mistuned_figure, study_figure
    from .paper import DEFAULT, FULL, STUDIES, TINY
    from .report import environment_info, report_markdown

    out = pathlib.Path(options.out)
    report = out / 'report.md'
    if report.exists() and not options.force:
        raise _UsageError(f"lattice-control: error: {report} exists; use --force to "
                          "overwrite it")
    names = options.only or list(STUDIES)
    unknown = [name for name in names if name not in STUDIES]
    if unknown:
        raise _UsageError(f"lattice-control: error: unknown study {unknown[0]!r}; valid "
                          f"options are {', '.join(STUDIES)}")
    _check_writable_folder(out, 'lattice-control reproduce: error: argument --out')
    if report.exists():
        _check_writable_file(report, 'lattice-control reproduce: error: argument --out')
    preset_name = options.preset or ('full' if options.full else 'default')
    preset = {'default': DEFAULT, 'full': FULL, 'tiny': TINY}[preset_name]
    start = time.perf_counter()
    if not options.quiet:
        print(f"lattice-control reproduce: {len(names)} studies, preset {preset_name}, "
              f"into {out}", file=sys.stderr, flush=True)

    def save(figure, name):
        for suffix in ('png', 'svg'):
            figure.savefig(out / f"{name}.{suffix}", dpi=120)
        plt.close(figure)

    save(kopt_mistuned_figure(), 'kopt_mistuned')
    studies, figure_names = [], {}
    for index, name in enumerate(names, 1):
        function, sizes = STUDIES[name]
        began = time.perf_counter()
        if not options.quiet:
            print(f"[{index}/{len(names)}] {name} ...", end='', file=sys.stderr, flush=True)
        study = function(**{argument: preset[key] for argument, key in sizes.items()})
        save(study_figure(study), name)
        studies.append(study)
        figure_names[name] = name
        if not options.quiet:
            print(f" {time.perf_counter() - began:.1f} s", file=sys.stderr, flush=True)
    elapsed = time.perf_counter() - start
    text = report_markdown(studies, figure_names, preset=preset_name, elapsed=elapsed,
                           version=__version__, environment=environment_info())
    report.write_text(text)
    if not options.quiet:
        print(f"lattice-control reproduce: done in {elapsed:.1f} s", file=sys.stderr,
              flush=True)
    print(f"wrote {report} and {2 * (len(names) + 1)} figures in {out} (preset "
          f"{preset_name})")


def _export(options):
    from .benchmarks import export_benchmark, load_benchmark
    records = []
    with _Progress(options, f"{options.name} at n = {', '.join(map(str, options.n))} "
                            f"({options.format}) into {options.out}"):
        for n in options.n:
            stem = export_benchmark(options.name, n, options.out, format=options.format)
            sidecar = load_benchmark(stem).sidecar
            records.append({'stem': str(stem), 'n': sidecar['n'], 'm': sidecar['m'],
                            'p': sidecar['p'],
                            'files': sidecar['files'] + [stem.name + '.json'],
                            'references': {key: value['value'] for key, value
                                           in sidecar['references'].items()}})
    if options.json:
        print(json.dumps(records, default=_jsonable))
        return
    for record in records:
        print(f"{record['stem']}: n = {record['n']}, m = {record['m']}, p = {record['p']}; "
              f"files {', '.join(record['files'])}")
        print('  ' + ', '.join(f"{key} = {_cell(value)}"
                               for key, value in record['references'].items()))


def _check_solver(options):
    from .benchmarks import check_solver

    def progress(row):
        if not options.quiet:
            seconds = '' if row['seconds'] is None else f" in {row['seconds']:.3g} s"
            print(f"lattice-control check-solver: n = {row['n']}: {row['status']}{seconds}",
                  file=sys.stderr, flush=True)

    result = check_solver(options.name, options.solver, options.n, options.time_budget,
                          progress=progress)
    print(result.to_json() if options.json else result.table())


_COMMANDS = {'reproduce': _reproduce, 'margin': _margin, 'hinf': _hinf,
             'simulate': _simulate, 'sweep': _sweep, 'export': _export,
             'check-solver': _check_solver}


def main(argv=None):
    """Run the command line; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success (also for ``--help`` and ``--version``), 2 for bad options or an output
        path that cannot be written (checked before any work), 1 for other errors.
    """
    try:
        options = _parser().parse_args(argv)
        _check_options(options)
        _COMMANDS[options.command](options)
    except SystemExit as exc:       # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except _UsageError as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2
    except (ValueError, TypeError, KeyError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"lattice-control: error: {message}", file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
