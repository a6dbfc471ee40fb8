"""The ``lattice-control`` command line (also ``python -m lattice_control``).

Subcommands: ``reproduce`` (the paper's figures and a report), ``margin``, ``hinf``,
``simulate`` and ``sweep``.  The command only parses options, calls the library and prints;
bad options give a one-line message and a non-zero exit status, never a traceback.
"""

import argparse
import json
import sys
import time

__all__ = ['main']


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _UsageError(f"{self.prog}: error: {message}")


class _UsageError(Exception):
    pass


def _shape(text):
    try:
        shape = tuple(int(part) for part in text.lower().replace(',', 'x').split('x') if part)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"shape must look like 26x25 or 26,25, got {text!r}") from None
    if not shape:
        raise argparse.ArgumentTypeError(f"shape must look like 26x25 or 26,25, got {text!r}")
    return shape


def _references(text):
    if text.replace(',', '').replace(' ', '').isdigit():
        return [int(part) for part in text.split(',') if part.strip()]
    return [face.strip() for face in text.split(',') if face.strip()]


def _formation_options(parser):
    parser.add_argument('shape', type=_shape, help='lattice shape n1xn2x..., e.g. 26x25')
    parser.add_argument('--k0', type=float, default=0.01, help='nominal proportional gain')
    parser.add_argument('--b0', type=float, default=0.5, help='velocity damping gain')
    parser.add_argument('--eps', type=float, default=0.0, help='Theorem 2 mistuning')
    parser.add_argument('--axis', type=int, default=0, help='mistuned axis (0-based)')
    parser.add_argument('--references', type=_references, default=['x1+'],
                        help="faces such as x1+,x2- or 'all', or node numbers 0,5,9")
    parser.add_argument('--json', action='store_true', help='print JSON')


def _parser():
    parser = _Parser(prog='lattice-control', description=__doc__.split('\n')[0])
    commands = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)

    reproduce = commands.add_parser('reproduce', help="regenerate the paper's figures and a "
                                                      'report')
    reproduce.add_argument('--out', default='lattice-control-report',
                           help='output folder (created if missing)')
    reproduce.add_argument('--full', action='store_true', help="the paper's sizes")
    reproduce.add_argument('--preset', choices=['default', 'full', 'tiny'], default=None,
                           help='sizes: default, full (same as --full) or tiny (a smoke test)')
    reproduce.add_argument('--force', action='store_true', help='overwrite an existing report')
    reproduce.add_argument('--only', nargs='+', metavar='STUDY',
                           help='run only these studies')
    reproduce.add_argument('--quiet', action='store_true', help='no progress lines')

    margin = commands.add_parser('margin', help='stability margin of a lattice formation')
    _formation_options(margin)
    margin.add_argument('--method', default='auto', help='auto, exact, sparse or dense')

    hinf = commands.add_parser('hinf', help='H-infinity (and H2) norm of G_we')
    _formation_options(hinf)
    hinf.add_argument('--method', default='auto', help='auto, structured, sparse or slycot')
    hinf.add_argument('--h2', action='store_true', help='also the H2 norm')

    simulate = commands.add_parser('simulate', help='response to the random initial condition')
    _formation_options(simulate)
    simulate.add_argument('--final-time', type=float, default=None, help='simulation horizon')
    simulate.add_argument('--points', type=int, default=1001, help='number of time points')
    simulate.add_argument('--seed', type=int, default=1234, help='random seed')
    simulate.add_argument('--csv', default=None, help='write the position errors to this CSV')

    sweep = commands.add_parser('sweep', help='an analysis over a grid of sizes and gains')
    sweep.add_argument('analysis', choices=['margin', 'hinf'], help='what to compute')
    sweep.add_argument('--shapes', type=_shape, nargs='+', required=True,
                       help='lattice shapes, e.g. 11x10 21x20')
    sweep.add_argument('--k0', type=float, nargs='+', default=[0.01])
    sweep.add_argument('--b0', type=float, nargs='+', default=[0.5])
    sweep.add_argument('--eps', type=float, nargs='+', default=[0.0])
    sweep.add_argument('--references', type=_references, default=['x1+'])
    sweep.add_argument('--serial', action='store_true', help='run in this process')
    sweep.add_argument('--json', action='store_true', help='print JSON')
    return parser


def _formation(options):
    from .formation import lattice_formation
    return lattice_formation(options.shape, k0=options.k0, b0=options.b0, eps=options.eps,
                             references=options.references, axis=options.axis)


def _print(record, as_json):
    if as_json:
        print(json.dumps(record, default=_jsonable))
    else:
        for key, value in record.items():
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
    result = stability_margin(formation, method=options.method)
    _print({'formation': repr(formation), 'N': formation.N, 'margin': result.margin,
            'eigenvalue': complex(result.eigenvalue), 'method': result.method}, options.json)


def _hinf(options):
    from .sysnorm import h2norm, hinfnorm
    formation = _formation(options)
    gain, frequency = hinfnorm(formation, method=options.method)[:2]
    record = {'formation': repr(formation), 'N': formation.N, 'hinf': float(gain),
              'peak_frequency': float(frequency)}
    if options.h2:
        record['h2'] = float(h2norm(formation))
    _print(record, options.json)


def _simulate(options):
    import numpy as np

    from .stability import stability_margin
    from .timeresp import initial_response
    formation = _formation(options)
    margin = stability_margin(formation).margin
    final = options.final_time or (min(8.0 / margin, 1e5) if margin > 0 else 1000.0)
    timepts = np.linspace(0.0, final, options.points)
    response = initial_response(formation, timepts, initial_state='random', rng=options.seed)
    outputs = np.asarray(response.outputs).reshape(-1, timepts.size)
    if options.csv:
        response.to_pandas().to_csv(options.csv, index=False)
    _print({'formation': repr(formation), 'N': formation.N, 'final_time': final,
            'max_initial_error': float(np.abs(outputs[:, 0]).max()),
            'max_final_error': float(np.abs(outputs[:, -1]).max()),
            'stability_margin': margin, 'csv': options.csv}, options.json)


def _sweep(options):
    from .paper import analysis_point
    from .sweep import sweep
    grid = {'analysis': [options.analysis], 'shape': options.shapes, 'k0': options.k0,
            'b0': options.b0, 'eps': options.eps, 'references': [options.references]}
    table = sweep(analysis_point, grid, executor='serial' if options.serial else None,
                  progress=not options.json)
    if options.json:
        print(json.dumps(table.records, default=_jsonable))
    else:
        columns = [c for c in table.columns if c not in ('analysis', 'references')]
        print('  '.join(f"{c:>14}" for c in columns))
        for record in table:
            print('  '.join(f"{_cell(record.get(c)):>14}" for c in columns))


def _cell(value):
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, tuple):
        return 'x'.join(map(str, value))
    return str(value)


def _reproduce(options):
    import pathlib

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from . import __version__
    from .figures import kopt_mistuned_figure, study_figure
    from .paper import DEFAULT, FULL, STUDIES, TINY
    from .report import report_markdown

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
    out.mkdir(parents=True, exist_ok=True)
    preset_name = options.preset or ('full' if options.full else 'default')
    preset = {'default': DEFAULT, 'full': FULL, 'tiny': TINY}[preset_name]
    start = time.perf_counter()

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
    text = report_markdown(studies, figure_names, preset=preset_name,
                           elapsed=time.perf_counter() - start, version=__version__)
    report.write_text(text)
    print(f"wrote {report} and {2 * (len(names) + 1)} figures in {out}")


_COMMANDS = {'reproduce': _reproduce, 'margin': _margin, 'hinf': _hinf,
             'simulate': _simulate, 'sweep': _sweep}


def main(argv=None):
    """Run the command line; returns the exit status."""
    try:
        options = _parser().parse_args(argv)
        _COMMANDS[options.command](options)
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
