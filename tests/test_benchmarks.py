import json
import math
import re
import time

import control as ct
import numpy as np
import pytest
import scipy.io
import scipy.linalg as la

import lattice_control as lc
from lattice_control.cli import main

# One small size per member (n <= 400 states) for the dense checks; python-control's
# linfnorm (SLICOT AB13DD) is slow with m = p = n/2, so its sizes stay below 100 states.
SMALL = {'platoon_sym': 60, 'platoon_overdamped': 60, 'lattice2d_sym': 98,
         'lattice3d_sym': 128, 'lattice2d_underdamped': 72, 'lattice2d_mistuned': 98,
         'lattice2d_dirichlet': 98, 'platoon_dirichlet': 60, 'platoon_strong': 64}
LINF_SIZES = {'lattice2d_sym': 50, 'lattice3d_sym': 54, 'lattice2d_underdamped': 50,
              'lattice2d_mistuned': 50, 'lattice2d_dirichlet': 50}


def _dense(loaded):
    return [matrix.toarray() for matrix in (loaded.A, loaded.B, loaded.C, loaded.D)]


def _gain_at(A, B, C, w):
    """sigma_max(C (j w I - A)^{-1} B) by dense LU and SVD."""
    response = C @ la.solve(1j * w * np.eye(A.shape[0]) - A, B)
    return la.svdvals(response)[0]


def _h2_lyapunov(A, B, C):
    gramian = la.solve_continuous_lyapunov(A, -B @ B.T)
    return math.sqrt(np.trace(C @ gramian @ C.T))


def test_every_member_is_listed_with_its_parameters():
    assert set(SMALL) == set(lc.BENCHMARKS)
    for name, member in lc.BENCHMARKS.items():
        assert member.name == name
        n = SMALL[name]
        assert lc.benchmark(name, n).n == n


@pytest.mark.parametrize('name', sorted(SMALL))
def test_references_agree_with_numpy_on_the_files_read_back(name, tmp_path):
    n = SMALL[name]
    stem = lc.export_benchmark(name, n, tmp_path)
    loaded = lc.load_benchmark(stem)
    A, B, C, D = _dense(loaded)
    N = n // 2
    assert A.shape == (n, n) and B.shape == (n, N) and C.shape == (N, n) and not D.any()
    references = loaded.references
    poles = np.linalg.eigvals(A)
    margin = references['margin']['value']
    assert -poles.real.max() == pytest.approx(margin, rel=1e-8)
    s = complex(*references['eigenvalue']['value'])
    assert np.min(np.abs(poles - s)) <= 1e-8 * abs(s)
    # The peak gain at the reference frequency, and no larger gain on a dense grid around
    # the modes (the frequencies of the poles) and at w = 0.
    gain = references['hinf']['value']
    w_peak = references['peak_frequency']['value']
    assert _gain_at(A, B, C, w_peak) == pytest.approx(gain, rel=1e-8)
    grid = np.unique(np.concatenate([[0.0], np.abs(poles.imag), np.abs(poles)]))
    assert max(_gain_at(A, B, C, w) for w in grid[::max(1, grid.size // 40)]) \
        <= gain * (1 + 1e-8)
    assert _h2_lyapunov(A, B, C) == pytest.approx(references['h2']['value'], rel=1e-8)
    assert ct.norm(loaded.to_ss(), 2) == pytest.approx(references['h2']['value'], rel=1e-8)


@pytest.mark.parametrize('name', sorted(LINF_SIZES))
def test_hinf_reference_agrees_with_slycot_on_the_files_read_back(name, tmp_path):
    stem = lc.export_benchmark(name, LINF_SIZES[name], tmp_path, format='mat')
    loaded = lc.load_benchmark(stem)
    gpeak, fpeak = ct.linfnorm(loaded.to_ss(), 1e-12)
    assert gpeak == pytest.approx(loaded.references['hinf']['value'], rel=1e-8)


@pytest.mark.parametrize('name', ['platoon_sym', 'platoon_dirichlet', 'platoon_strong'])
def test_platoon_hinf_agrees_with_slycot(name, tmp_path):
    # 1-D members at 32 states; platoon_strong at its resonance (gain 2e5, w = 0.085).
    loaded = lc.load_benchmark(lc.export_benchmark(name, 32, tmp_path))
    gpeak, fpeak = ct.linfnorm(loaded.to_ss(), 1e-12)
    assert gpeak == pytest.approx(loaded.references['hinf']['value'], rel=1e-8)
    if name == 'platoon_strong':
        assert fpeak == pytest.approx(loaded.references['peak_frequency']['value'], rel=1e-4)


def test_a_member_near_2000_states(tmp_path):
    # 1568 states (a 29 x 28 lattice): L from the file read back, dense eigvalsh, the
    # closed-loop roots of s^2 + b0 s + lambda, the DC gain from a dense solve.
    loaded = lc.load_benchmark(lc.export_benchmark('lattice2d_sym', 1568, tmp_path))
    A = loaded.A.toarray()
    N = A.shape[0] // 2
    L, b0 = -A[N:, :N], -A[N, N]
    assert np.array_equal(L, L.T)
    lam = la.eigvalsh(L)
    roots = (-b0 + np.sqrt(b0 ** 2 - 4 * lam[0] + 0j)) / 2
    references = loaded.references
    assert -roots.real == pytest.approx(references['margin']['value'], rel=1e-8)
    dc = la.svdvals(la.solve(L, np.eye(N)))[0]
    assert references['peak_frequency']['value'] == 0.0
    assert dc == pytest.approx(references['hinf']['value'], rel=1e-8)
    assert math.sqrt(np.sum(1 / (2 * b0 * lam))) == pytest.approx(references['h2']['value'],
                                                                   rel=1e-8)


def test_files_round_trip_bit_for_bit(tmp_path):
    for name in ('platoon_dirichlet', 'lattice2d_mistuned', 'platoon_strong'):
        bench = lc.benchmark(name, SMALL[name])
        expected = bench.formation.to_ss()
        for fmt in ('mtx', 'mat'):
            loaded = lc.load_benchmark(lc.export_benchmark(name, bench.n, tmp_path / fmt,
                                                           format=fmt))
            for got, want in zip(_dense(loaded), (expected.A, expected.B, expected.C,
                                                  expected.D)):
                assert got.dtype == np.float64 and np.array_equal(got, want)
    # 0.009000000000000001 = 0.01 - 0.001 needs 17 significant digits.
    stem = lc.export_benchmark('platoon_dirichlet', 8, tmp_path / 'digits')
    values = scipy.io.mmread(f"{stem}.A.mtx").data
    assert 0.01 - 0.001 in set(np.abs(values)) and 0.01 - 0.001 != 0.009


def test_sidecar_names_parameters_methods_and_versions(tmp_path):
    stem = lc.export_benchmark('lattice2d_sym', 1250, tmp_path)
    assert stem.name == 'lattice2d_sym_n1250_m625_p625'
    sidecar = json.loads(stem.with_name(stem.name + '.json').read_text())
    assert sidecar['parameters'] == {'ndim': 2, 'gains': 'symmetric', 'k0': 0.01, 'b0': 0.05,
                                     'eps': 0.0, 'references': 'x1+', 'shape': [26, 25]}
    assert sidecar['versions']['python-control'] == ct.__version__
    for record in sidecar['references'].values():
        assert record['method'] and 0 < record['rtol'] <= 1e-7
    assert sidecar['references']['hinf']['certified'] is True
    # The README example's formation: the same values as the library's.
    formation = lc.lattice_formation((26, 25), k0=0.01, b0=0.05)
    assert sidecar['references']['margin']['value'] == lc.stability_margin(formation).margin
    assert sidecar['references']['h2']['value'] == lc.h2norm(formation)


def test_large_platoon_references_match_closed_forms():
    # Grounded path, reference at one end: lambda_j = 4 k0 sin^2((2j - 1) pi / (2 (2N + 1)))
    # and trace(L^{-1}) = sum of distances to the reference / k0 = N (N + 1) / (2 k0).
    N = 200_000
    bench = lc.benchmark('platoon_sym', 2 * N)
    k0, b0 = 0.01, 0.5
    lam = 4 * k0 * math.sin(math.pi / (2 * (2 * N + 1))) ** 2
    references = bench.references
    margin = lam / (b0 / 2 + math.sqrt(b0 ** 2 / 4 - lam))   # cancellation-free root
    assert references['margin']['value'] == pytest.approx(margin, rel=1e-12)
    assert references['hinf']['value'] == pytest.approx(1 / lam, rel=1e-12)
    assert references['h2']['value'] == pytest.approx(math.sqrt(N * (N + 1) / (4 * b0 * k0)),
                                                      rel=1e-12)


def test_large_sidecar_values_agree_with_the_sparse_methods():
    bench = lc.benchmark('lattice3d_sym', 2 * 20 ** 3)        # 16000 states
    sparse = lc.stability_margin(bench.formation, method='sparse')
    assert sparse.margin == pytest.approx(bench.references['margin']['value'], rel=1e-10)
    bench = lc.benchmark('lattice2d_mistuned', 2 * 16 ** 2)
    result = lc.hinfnorm(bench.formation, method='sparse')
    assert result.gain == pytest.approx(bench.references['hinf']['value'], rel=1e-9)


def test_sizes_and_names():
    assert lc.benchmark_sizes('lattice3d_sym', 16, 500) == [16, 54, 128, 250]
    assert lc.BENCHMARKS['lattice2d_dirichlet'].shape(98) == (9, 9)
    assert lc.BENCHMARKS['platoon_dirichlet'].shape(10) == (7,)
    assert lc.BENCHMARKS['lattice3d_sym'].shape(54) == (4, 3, 3)
    assert repr(lc.benchmark('lattice2d_sym', 50)) == \
        '<Benchmark lattice2d_sym_n50_m25_p25: 6 x 5 lattice, 25 vehicles>'


@pytest.mark.parametrize('call, pattern', [
    (lambda: lc.benchmark('nope', 50), r"Unknown benchmark 'nope'; valid options are "),
    (lambda: lc.benchmark('lattice2d_sym', 100),
     r"n must be a number of states of lattice2d_sym, 2 k\^2 .*nearest: 98 or 128.*n=100"),
    (lambda: lc.benchmark('platoon_strong', 258), r"n must be at most 256 .*got n=258"),
    (lambda: lc.export_benchmark('platoon_sym', 8, '.', format='csv'),
     r"Unknown value 'csv' for format"),
    (lambda: lc.check_solver('platoon_sym', 'magic', [8]), r"Unknown value 'magic' for solver"),
    (lambda: lc.check_solver('platoon_sym', len, [8]), r"quantity must be given"),
    (lambda: lc.check_solver('platoon_sym', 'h2', [8], time_budget=0),
     r"time_budget must be a positive number of seconds, got 0"),
    (lambda: lc.check_solver('platoon_sym', 'h2', [9]), r"n must be a number of states"),
    (lambda: lc.benchmark_sizes('platoon_sym', 8, 100, ratio=1), r"ratio must be > 1"),
])
def test_bad_arguments(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()


def test_load_needs_the_sidecar(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"path must name an exported benchmark"):
        lc.load_benchmark(tmp_path / 'missing_n8_m4_p4.A.mtx')


def _sleepy(sys):
    time.sleep(30)
    return 1.0


def _broken(sys):
    raise ArithmeticError("no convergence")


def test_runner_reports_errors_and_stops_at_the_time_budget():
    check = lc.check_solver('platoon_sym', 'poles', [8, 16, 32], time_budget=30)
    assert [row['n'] for row in check.rows] == [8, 16, 32]
    assert all(row['status'] == 'ok' and row['rel_error'] < 1e-10 for row in check.rows)
    margin = -np.linalg.eigvals(lc.benchmark('platoon_sym', 16).formation.to_ss().A).real.max()
    assert check.rows[1]['value'] == pytest.approx(margin, rel=1e-12)
    start = time.perf_counter()
    slow = lc.check_solver('platoon_sym', _sleepy, [8, 16], time_budget=1, quantity='h2')
    assert time.perf_counter() - start < 20
    assert [row['status'] for row in slow.rows] == ['timeout']
    assert '>1' in slow.table()
    broken = lc.check_solver('platoon_sym', _broken, [8], quantity='hinf')
    assert broken.rows[0]['status'] == 'ArithmeticError: no convergence'
    record = json.loads(check.to_json())
    assert record['name'] == 'platoon_sym' and len(record['rows']) == 3
    assert record['versions']['python-control'] == ct.__version__
    assert 'rel. error' in check.table() and 'python-control' in check.table()


def _time_scaled_h2(sys):
    # Slowing time by 1e7 moves every pole within 1e-8 of the imaginary axis, where
    # control.norm answers inf although the system is stable.
    return ct.norm(ct.ss(sys.A * 1e-7, sys.B, sys.C, sys.D), 2, print_warning=False)


def test_runner_reports_an_infinite_answer_as_an_infinite_error():
    check = lc.check_solver('platoon_overdamped', _time_scaled_h2, [16], quantity='h2')
    assert check.rows[0]['value'] == math.inf and check.rows[0]['rel_error'] == math.inf
    assert check.rows[0]['status'] == 'ok'


def test_cli_export_and_check_solver(tmp_path, capsys):
    assert main(['export', 'lattice2d_sym', '--n', '50', '98', '--format', 'mat', '--out',
                 str(tmp_path), '--json', '--quiet']) == 0
    records = json.loads(capsys.readouterr().out)
    assert [record['n'] for record in records] == [50, 98]
    assert (tmp_path / 'lattice2d_sym_n98_m49_p49.mat').exists()
    loaded = lc.load_benchmark(tmp_path / 'lattice2d_sym_n98_m49_p49.json')
    assert records[1]['references']['hinf'] == loaded.references['hinf']['value']
    assert scipy.io.loadmat(tmp_path / 'lattice2d_sym_n98_m49_p49.mat')['A'].nnz == loaded.A.nnz
    assert main(['check-solver', 'platoon_sym', '--n', '8', '16', '--solver', 'poles',
                 '--json', '--quiet']) == 0
    captured = capsys.readouterr()
    assert captured.err == ''
    assert [row['status'] for row in json.loads(captured.out)['rows']] == ['ok', 'ok']
    assert main(['check-solver', 'platoon_sym', '--up-to', '32', '--from', '8', '--solver',
                 'h2']) == 0
    captured = capsys.readouterr()
    assert 'control.norm(sys, 2)' in captured.out and 'n = 32: ok' in captured.err


@pytest.mark.parametrize('argv, pattern', [
    (['export', 'nope', '--n', '50'], r"Unknown value 'nope' for benchmark"),
    (['export', 'lattice2d_sym', '--n', '100'], r"argument --n: n must be a number of states"),
    (['export', 'lattice2d_sym', '--n', 'x'], r"must be an integer number of states >= 4"),
    (['export', 'platoon_sym', '--n', '8', '--format', 'csv'], r"Unknown value 'csv' for "
                                                              r"format"),
    (['check-solver', 'platoon_sym', '--n', '8', '--up-to', '16'],
     r"give either --n or --up-to, got both"),
    (['check-solver', 'platoon_sym'], r"give either --n or --up-to, got neither"),
    (['check-solver', 'platoon_sym', '--n', '8', '--solver', 'magic'],
     r"Unknown value 'magic' for solver"),
    (['check-solver', 'platoon_sym', '--n', '8', '--time-budget', '-1'],
     r"must be a positive finite number"),
    (['check-solver', 'platoon_strong', '--n', '512'], r"n must be at most 256"),
])
def test_cli_bad_options_exit_2_before_any_work(capsys, argv, pattern):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert re.search(pattern, captured.err) and captured.err.count('\n') == 1
    assert captured.out == ''


def test_cli_export_checks_the_output_folder_first(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main(['export', 'platoon_sym', '--n', '8', '--out', str(blocker / 'sub')]) == 2
    assert 'argument --out: cannot write in' in capsys.readouterr().err


def test_readme_benchmark_commands_run(tmp_path, capsys, monkeypatch):
    import pathlib
    readme = pathlib.Path(__file__).resolve().parents[1] / 'README.md'
    if not readme.exists():
        pytest.skip("README.md is not beside the tests")
    block = re.search(r"## Use it as a benchmark\n.*?```bash\n(.*?)```", readme.read_text(),
                      re.S).group(1)
    export, check = [line.split()[1:] for line in block.strip().splitlines()]
    monkeypatch.chdir(tmp_path)
    assert main(export + ['--quiet']) == 0
    assert (tmp_path / 'bench' / 'lattice2d_sym_n1250_m625_p625.A.mtx').exists()
    assert check[:2] == ['check-solver', 'lattice2d_sym']
    # The same command on the smallest sizes only (the README's series runs for minutes).
    up_to = check.index('--up-to') + 1
    assert main(check[:up_to] + ['98'] + check[up_to + 1:] + ['--quiet']) == 0
    assert 'control.norm(sys, \'inf\')' in capsys.readouterr().out


def test_overdamped_margin_crosses_1e_8_at_444_states():
    # Dense eigvalsh of L at 444 and 442 states, and the cancellation-free root.
    for n, below in ((442, False), (444, True)):
        A = lc.benchmark('platoon_overdamped', n).matrices()[0].toarray()
        N = n // 2
        lam = la.eigvalsh(-A[N:, :N])[0]
        b0 = -A[N, N]
        margin = lam / (b0 / 2 + math.sqrt(b0 ** 2 / 4 - lam))
        assert bool(margin < 1e-8) is below
        assert lc.benchmark('platoon_overdamped', n).references['margin']['value'] == \
            pytest.approx(margin, rel=1e-8)


def test_strongly_mistuned_references_against_mpmath():
    # 8 vehicles (gain 1.2e3 at a resonance): 40-digit mpmath references of the model the
    # gains define (tests/_mpreference.py), free of double-precision assembly.
    from _mpreference import Case
    bench = lc.benchmark('platoon_strong', 16)
    gains = bench.formation.gains
    case = Case(bench.shape, 'x1+', [gains.full('forward', 0)], [gains.full('backward', 0)],
                np.full(bench.shape, 0.05), label='platoon_strong n=16')
    references = bench.references
    assert references['hinf']['value'] == pytest.approx(float(case.hinf()[0]), rel=1e-12)
    assert references['h2']['value'] == pytest.approx(float(case.h2()), rel=1e-12)
    assert references['margin']['value'] == pytest.approx(float(case.margin()), rel=1e-12)
