"""Parameter sweeps: evaluate an analysis over a grid, locally or on a Dask cluster.

:func:`sweep` takes any function of keyword arguments and a grid of values, runs every grid
point on an executor (local processes by default, any ``concurrent.futures.Executor``, or a
``dask.distributed.Client``), shows progress, and returns a :class:`SweepResult` table in grid
order, whatever order the points finished in.
"""

import concurrent.futures
import dataclasses
import itertools
import numbers
import os
import pickle
import time

import numpy as np

from ._progress import progress_bar

__all__ = ['sweep', 'SweepResult', 'grid_points']


def grid_points(grid):
    """Expand a grid into a list of keyword dictionaries.

    Parameters
    ----------
    grid : mapping or sequence of mappings
        A mapping ``{name: values}`` gives the Cartesian product of the values, the last name
        varying fastest (C order, like the lattice numbering); a scalar value is held fixed.
        A sequence of mappings lists the points explicitly.

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.grid_points({'n': [10, 20], 'eps': [0.0, 0.1], 'k0': 0.01})
    [{'n': 10, 'eps': 0.0, 'k0': 0.01}, {'n': 10, 'eps': 0.1, 'k0': 0.01}, {'n': 20, 'eps': 0.0, 'k0': 0.01}, {'n': 20, 'eps': 0.1, 'k0': 0.01}]
    """
    if hasattr(grid, 'items'):
        names = list(grid)
        axes = []
        for name in names:
            values = grid[name]
            if isinstance(values, (str, bytes, numbers.Number)) or values is None \
                    or not hasattr(values, '__iter__'):
                values = [values]
            axes.append(list(values))
        return [dict(zip(names, combination)) for combination in itertools.product(*axes)]
    try:
        points = [dict(point) for point in grid]
    except (TypeError, ValueError):
        raise TypeError("grid must be a mapping {name: values} or a sequence of mappings, "
                        f"got {type(grid).__name__}") from None
    return points


def _as_record(point, value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {field.name: getattr(value, field.name)
                 for field in dataclasses.fields(value) if not field.name.startswith('_')}
    elif hasattr(value, '_asdict'):
        value = value._asdict()
    if not hasattr(value, 'items'):
        value = {'value': value}
    clash = set(point) & set(value)
    if clash:
        raise ValueError(f"the function's result names {sorted(clash)}, which are also grid "
                         "parameters; rename them")
    return {**point, **value}


class SweepResult:
    """The table of a sweep: one record (dict) per grid point, in grid order.

    Attributes
    ----------
    records : list of dict
        Grid parameters merged with the function's result fields.
    elapsed : float
        Wall-clock seconds the sweep took.
    """

    def __init__(self, records, elapsed=0.0):
        self.records = records
        self.elapsed = elapsed

    @property
    def columns(self):
        names = {}
        for record in self.records:
            names.update(dict.fromkeys(record))
        return list(names)

    def column(self, name):
        """One column as a numpy array."""
        if name not in self.columns:
            raise KeyError(f"no column {name!r}; columns are {self.columns}")
        return np.array([record.get(name) for record in self.records])

    def to_pandas(self):
        """The table as a ``pandas.DataFrame`` (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError("SweepResult.to_pandas needs pandas: pip install pandas") from exc
        return pd.DataFrame.from_records(self.records, columns=self.columns)

    def __len__(self):
        return len(self.records)

    def __iter__(self):
        return iter(self.records)

    def __getitem__(self, index):
        return self.records[index]

    def __eq__(self, other):
        return isinstance(other, SweepResult) and self.records == other.records

    def __repr__(self):
        columns = ', '.join(self.columns)
        return (f"<SweepResult: {len(self.records)} points, columns ({columns}), "
                f"{self.elapsed:.3g} s>")


def _blas_threads_per_worker(workers):
    """BLAS threads each of `workers` processes may use without oversubscribing the CPUs."""
    return max(1, (os.cpu_count() or 1) // max(workers, 1))


def _share_blas_threads(count):
    # The points already run in parallel, one per process: BLAS threads on top of them
    # would contend for the same cores (the loky/joblib rule: CPUs / workers each).
    from threadpoolctl import threadpool_limits
    threadpool_limits(limits=count, user_api='blas')


def _is_dask_client(executor):
    return type(executor).__module__.split('.')[0] == 'distributed' and \
        hasattr(executor, 'gather') and hasattr(executor, 'submit')


def sweep(function, grid, *, executor=None, progress=None, max_workers=None):
    """Evaluate ``function(**point)`` on every point of a parameter grid.

    Parameters
    ----------
    function : callable
        Called with one grid point's keyword arguments.  It may return a mapping (its items
        become columns), a dataclass or namedtuple (its fields become columns), or anything
        else (a column ``value``).  For process and Dask executors it must be picklable (a
        module-level function, or ``functools.partial`` of one).
    grid : mapping or sequence of mappings
        See :func:`grid_points`.
    executor : None, 'serial', concurrent.futures.Executor or dask.distributed.Client
        Where to run: None starts (and shuts down) a local ``ProcessPoolExecutor``;
        ``'serial'`` runs in this process; an Executor or a Dask client is used as given, so
        a sweep that outgrows one machine runs on a Dask cluster unchanged.
    progress : None, bool or callable, optional
        A tqdm progress bar (a widget in Jupyter): None (default) shows it in interactive
        sessions only, True always, False never; a callable is called as
        ``progress(done, total)`` after each point instead.
    max_workers : int, optional
        Processes of the default executor (default: the number of CPUs).

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> import lattice_control as lc
    >>> def vehicles(n1, n2):
    ...     return {'N': lc.Lattice((n1, n2)).N}
    >>> table = lc.sweep(vehicles, {'n1': [3, 5], 'n2': [2, 4]}, executor='serial',
    ...                  progress=False)
    >>> table.column('N').tolist()
    [4, 8, 8, 16]
    """
    if not callable(function):
        raise TypeError(f"function must be callable, got {type(function).__name__}")
    points = grid_points(grid)
    start = time.perf_counter()
    results = [None] * len(points)

    def record(index, value):
        results[index] = _as_record(points[index], value)
        bar.update()

    def failed(index, exc):
        if hasattr(exc, 'add_note'):
            exc.add_note(f"while evaluating grid point {points[index]}")
        raise exc

    def collect(futures, as_completed):
        for future in as_completed(list(futures)):
            index = futures[future]
            try:
                value = future.result()
            except Exception as exc:
                failed(index, exc)
            record(index, value)

    with progress_bar(len(points), 'sweep', progress, unit='point') as bar:
        if executor == 'serial':
            for index, point in enumerate(points):
                try:
                    value = function(**point)
                except Exception as exc:
                    failed(index, exc)
                record(index, value)
        elif _is_dask_client(executor):
            from distributed import as_completed
            collect({executor.submit(function, pure=False, **point): index
                     for index, point in enumerate(points)}, as_completed)
        else:
            owned = executor is None
            if owned:
                try:
                    pickle.dumps(function)
                except Exception as exc:
                    raise TypeError(
                        "function must be picklable to run in worker processes (define it at "
                        "module level or use functools.partial); or pass executor='serial'; "
                        f"pickling it raised {exc!r}") from exc
                workers = max_workers or os.cpu_count() or 1
                executor = concurrent.futures.ProcessPoolExecutor(
                    max_workers=workers, initializer=_share_blas_threads,
                    initargs=(_blas_threads_per_worker(workers),))
            elif not isinstance(executor, concurrent.futures.Executor):
                raise TypeError("executor must be None, 'serial', a concurrent.futures.Executor "
                                f"or a dask.distributed.Client, got {executor!r}")
            try:
                collect({executor.submit(function, **point): index
                         for index, point in enumerate(points)}, concurrent.futures.as_completed)
            finally:
                if owned:
                    executor.shutdown(cancel_futures=True)
    return SweepResult(results, elapsed=time.perf_counter() - start)
