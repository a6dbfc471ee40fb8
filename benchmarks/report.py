"""Time the asv benchmarks without asv, and compare two source trees in one run.

``python -m benchmarks.report`` times every ``time_*`` method of every class in
``benchmarks/bench_*.py`` at the first value of each parameter (``--all-params`` for the whole
grid) and prints a table.  ``--against DIR`` times the same benchmarks in the source tree DIR
(for example an older checkout made with ``git worktree add``) in alternating rounds, so that
both trees see the same machine load, and adds the ratio ``this / DIR`` per benchmark: the
before/after comparison of a redesign.  Each tree runs in its own interpreter with its own
``lattice_control`` and ``benchmarks`` on ``sys.path``; a benchmark that exists in only one
tree is listed without a ratio.  Times are the best of ``--repeat`` calls after one warm-up
call, as asv reports them (minimum, the least disturbed by other work).

Run from the repository root::

    python -m benchmarks.report --against ../old-checkout --json ratios.json
"""

import argparse
import importlib
import itertools
import json
import math
import os
import pathlib
import subprocess
import sys
import time


def _benchmarks(tree, all_params):
    """Yield ``(key, class, method name, params tuple)`` for every benchmark of `tree`."""
    folder = tree / 'benchmarks'
    for path in sorted(folder.glob('bench_*.py')):
        module = importlib.import_module(f'benchmarks.{path.stem}')
        for class_name in sorted(vars(module)):
            cls = getattr(module, class_name)
            if not isinstance(cls, type) or cls.__module__ != module.__name__:
                continue
            grid = getattr(cls, 'params', None)
            if grid is None:
                combos = [()]
            else:
                grid = grid if grid and isinstance(grid[0], (list, tuple)) else [grid]
                combos = list(itertools.product(*grid)) if all_params \
                    else [tuple(values[0] for values in grid)]
            for method in sorted(name for name in vars(cls) if name.startswith('time_')):
                for params in combos:
                    key = f"{path.stem}.{class_name}.{method}({', '.join(map(repr, params))})"
                    yield key, cls, method, params


def _time_one(cls, method, params, repeat):
    instance = cls()
    if hasattr(instance, 'setup'):
        instance.setup(*params)
    try:
        function = getattr(instance, method)
        function(*params)       # warm-up: caches, lazy assembly, first imports
        best = math.inf
        for _ in range(repeat):
            start = time.perf_counter()
            function(*params)
            best = min(best, time.perf_counter() - start)
        return best
    finally:
        if hasattr(instance, 'teardown'):
            instance.teardown(*params)


def _worker(args):
    tree = pathlib.Path(args.tree).resolve()
    sys.path.insert(0, str(tree))
    import lattice_control
    if tree not in pathlib.Path(lattice_control.__file__).resolve().parents:
        raise SystemExit(f"lattice_control was imported from {lattice_control.__file__}, "
                         f"not from {tree}")
    results = {}
    for key, cls, method, params in _benchmarks(tree, args.all_params):
        if args.match and args.match not in key:
            continue
        try:
            results[key] = _time_one(cls, method, params, args.repeat)
        except NotImplementedError:     # asv's "skip this parameter combination"
            continue
        except Exception as exc:        # reported, not fatal: the other tree may lack an API
            results[key] = f"{type(exc).__name__}: {exc}"[:200]
    json.dump(results, sys.stdout)


def _run_tree(tree, args):
    env = dict(os.environ, PYTHONPATH=str(tree))
    # This file runs the worker, so a tree without it (an old checkout) can be measured.
    command = [sys.executable, str(pathlib.Path(__file__).resolve()), '--worker',
               '--tree', str(tree), '--repeat', str(args.repeat)] + (['--all-params'] if args.all_params else []) \
        + (['--match', args.match] if args.match else [])
    done = subprocess.run(command, cwd=tree, env=env, capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout)


def _merge(best, new):
    for key, value in new.items():
        old = best.get(key)
        if isinstance(value, float) and (not isinstance(old, float) or value < old):
            best[key] = value
        elif old is None:
            best[key] = value


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m benchmarks.report',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('--against', metavar='DIR', help="source tree to compare with")
    parser.add_argument('--rounds', type=int, default=2,
                        help="alternating rounds per tree with --against (default 2)")
    parser.add_argument('--repeat', type=int, default=3, help="timed calls per benchmark")
    parser.add_argument('--all-params', action='store_true', help="the whole parameter grid")
    parser.add_argument('--match', help="only benchmarks whose name contains this text")
    parser.add_argument('--json', metavar='FILE', help="also write the table as JSON")
    parser.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--tree', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return _worker(args)
    here = pathlib.Path(__file__).resolve().parent.parent
    trees = [here] + ([pathlib.Path(args.against).resolve()] if args.against else [])
    best = [{} for _ in trees]
    for _ in range(args.rounds if args.against else 1):
        for j, tree in enumerate(trees):
            _merge(best[j], _run_tree(tree, args))
    rows = []
    for key in sorted(set().union(*best)):
        values = [b.get(key) for b in best]
        ratio = (values[0] / values[1] if len(values) == 2 and all(
            isinstance(v, float) and v > 0 for v in values) else None)
        rows.append(dict(benchmark=key, seconds=values[0],
                         against=values[1] if len(values) == 2 else None, ratio=ratio))
    width = max(len(r['benchmark']) for r in rows) if rows else 10
    for r in rows:
        show = [f"{v:10.4g}" if isinstance(v, float) else f"{str(v)[:40]:>10}"
                for v in (r['seconds'], r['against']) if v is not None or args.against]
        ratio = f"{r['ratio']:7.2f}" if r['ratio'] is not None else ''
        print(f"{r['benchmark']:<{width}}  {'  '.join(show)}  {ratio}")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == '__main__':
    main()
