import concurrent.futures
import io

import numpy as np
import pytest

import lattice_control as lc
from sweep_functions import failing, laplacian_trace, vehicle_count

GRID = {'n1': [3, 4, 6], 'n2': [2, 5], 'k0': [0.5, 2.0]}


def _expected():
    # Trace of L: every directed edge leaving a vehicle contributes k0 (independent count).
    rows = []
    for point in lc.grid_points(GRID):
        lat = lc.Lattice((point['n1'], point['n2']))
        coords = lat.coordinates(lat.vehicle_nodes)
        degree = sum(((coords[:, d] > 0).astype(int) + (coords[:, d] < lat.shape[d] - 1))
                     for d in range(2))
        rows.append({**point, 'value': point['k0'] * degree.sum()})
    return rows


def test_grid_is_c_ordered_product():
    points = lc.grid_points({'a': [1, 2], 'b': 'x', 'c': [3, 4]})
    assert points == [{'a': 1, 'b': 'x', 'c': 3}, {'a': 1, 'b': 'x', 'c': 4},
                      {'a': 2, 'b': 'x', 'c': 3}, {'a': 2, 'b': 'x', 'c': 4}]
    assert lc.grid_points([{'a': 1}, {'a': 5}]) == [{'a': 1}, {'a': 5}]
    with pytest.raises(TypeError, match='grid must be a mapping'):
        lc.grid_points(5)


def test_serial_processes_and_threads_agree_with_the_reference():
    expected = _expected()
    serial = lc.sweep(laplacian_trace, GRID, executor='serial', progress=False)
    processes = lc.sweep(laplacian_trace, GRID, progress=False, max_workers=2)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        threads = lc.sweep(laplacian_trace, GRID, executor=pool, progress=False)
    for table in (serial, processes, threads):
        assert [r['n1'] for r in table] == [r['n1'] for r in expected]
        assert np.allclose(table.column('value'), [r['value'] for r in expected])
    assert serial == processes == threads


def test_dask_local_cluster_gives_the_same_table():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        table = lc.sweep(laplacian_trace, GRID, executor=client, progress=False)
    assert table == lc.sweep(laplacian_trace, GRID, executor='serial', progress=False)


def test_records_table_and_pandas():
    table = lc.sweep(vehicle_count, {'n1': [3, 5], 'n2': [3, 4],
                                     'references': ['x1+', 'all']},
                     executor='serial', progress=False)
    assert table.columns == ['n1', 'n2', 'references', 'N']
    # (n1 - 1) n2 vehicles with references on x1+, (n1 - 2)(n2 - 2) with all faces.
    assert table.column('N').tolist() == [6, 1, 8, 2, 12, 3, 16, 6]
    frame = table.to_pandas()
    assert list(frame.columns) == table.columns and len(frame) == 8
    assert 'SweepResult: 8 points' in repr(table)


def test_progress_bar_and_callback():
    calls = []
    lc.sweep(vehicle_count, {'n1': [3, 4], 'n2': [2]}, executor='serial',
             progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 2), (2, 2)]
    from lattice_control._progress import progress_bar
    stream = io.StringIO()
    with progress_bar(2, 'sweep', True, unit='point', file=stream) as bar:
        bar.update()
        bar.update()
    text = stream.getvalue()
    assert 'sweep' in text and '2/2' in text


def test_reporter_follows_a_search_of_unknown_length(capfd):
    # The hook a search calls once per step, learning its total on the way.
    from lattice_control._progress import reporter
    calls = []
    report = reporter(lambda done, total: calls.append((done, total)), 'shifts', unit='shift')
    report(1)
    report(2, 5)
    report(5, 5)          # closes; a later call would open a new bar
    assert calls == [(1, None), (2, 5), (5, 5)]
    report = reporter(None, 'shifts')       # nobody watches: quiet
    report(1, 2)
    report(2, 2)
    assert capfd.readouterr().err == ''
    with pytest.raises(TypeError, match='progress must be None, True, False or a callable'):
        reporter('verbose', 'shifts')


def test_progress_is_quiet_when_nobody_watches(capfd):
    # pytest's captured stderr is no terminal and no Jupyter kernel runs: no bar by default.
    lc.sweep(vehicle_count, {'n1': [3, 4], 'n2': [2]}, executor='serial')
    assert capfd.readouterr().err == ''


def test_errors_name_the_grid_point():
    with pytest.raises(ValueError, match='bad x') as info:
        lc.sweep(failing, {'x': [1, 2, 3]}, executor='serial', progress=False)
    assert "while evaluating grid point {'x': 2}" in str(info.value.__notes__)
    with pytest.raises(TypeError, match='must be picklable'):
        lc.sweep(lambda x: x, {'x': [1]}, progress=False)
    with pytest.raises(TypeError, match='executor must be None'):
        lc.sweep(failing, {'x': [1]}, executor=3, progress=False)
    with pytest.raises(ValueError, match=r"also grid parameters"):
        lc.sweep(lambda x: {'x': 1}, {'x': [1]}, executor='serial', progress=False)
