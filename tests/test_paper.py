import os
import pathlib
import re

import numpy as np
import pytest

import lattice_control as lc
import lattice_control.paper as lp


def test_aspect_ratio_study_uses_exact_margins_and_theorem_1():
    sides = [5, 10, 40]
    study = lp.aspect_ratio_study(sides, k0=0.01, b0=0.5)
    for m, value, formula in zip(sides, study.series['square'],
                                 study.series['square (Theorem 1)']):
        lattice = lc.Lattice((m + 1, m))
        # Independent: the exact discrete closed form for symmetric gains.
        assert value == pytest.approx(lc.symmetric_margin_exact(lattice, 0.01, 0.5), rel=1e-12)
        assert formula == pytest.approx(lc.theorem1_margin(m + 1, 0.01, 0.5), rel=1e-15)
    assert study.slopes['n1 - 1 = 5'][0] == pytest.approx(0.0, abs=1e-12)
    assert 'Theorem 1' in study.comparisons[0].formula


def test_mistuning_study_shows_the_fixed_eps_departure():
    study = lp.mistuning_study([10, 20, 40], nbasis=8)
    row = study.comparisons[0]
    # At fixed eps = 0.1 k0 the exact margin exceeds Corollary 2 by far at N = 1600 ...
    assert row.computed > 2 * row.predicted
    # ... while dS/deps at eps = 0 approaches Theorem 2 with error O(1/n1).
    errors = np.abs(study.series['derivative'] / study.series['Theorem 2 derivative'] - 1)
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.02
    assert any('1108.1844' in note for note in study.notes)


def test_simulation_decay_rates_match_the_margins_for_real_modes():
    study = lp.simulation_study(points=401)
    for row in study.comparisons:
        assert row.computed == pytest.approx(row.predicted, rel=0.05), row.quantity
    response = study.series['1D, 26 nodes']
    assert response.noutputs == 25 and response.time.size == 401


def test_boundary_factors_approach_8_and_4():
    study = lp.boundary_study([10, 40, 160])
    symmetric, mistuned = study.series['symmetric factor'], study.series['mistuned factor']
    assert np.all(np.diff(np.abs(symmetric - 8)) < 0) and abs(symmetric[-1] - 8) < 0.1
    assert np.all(np.diff(np.abs(mistuned - 4)) < 0) and abs(mistuned[-1] - 4) < 0.05


def test_disturbance_study_reproduces_the_paper_ordering():
    study = lp.disturbance_study([5, 10, 15])
    assert np.all(study.series['2D symmetric'] < study.series['1D symmetric'])
    assert np.all(study.series['2D mistuned'] < study.series['2D symmetric'])
    # ... and reverses for strong mistuning (eps = k0/2 > b0 sqrt(k0)/2) at large N.
    strong = lp.disturbance_study([5, 25]).series
    assert strong['2D mistuned, eps = k0/2'][0] < strong['2D symmetric'][0]
    assert strong['2D mistuned, eps = k0/2'][1] > strong['2D symmetric'][1]
    f = lc.lattice_formation(26, k0=0.01, b0=0.05)
    assert study.series['1D symmetric'][0] == pytest.approx(float(lc.hinfnorm(f)[0]), rel=1e-9)


def test_eigenvalue_comparison_and_large_scale():
    comparison = lp.eigenvalue_comparison_study((6, 5), count=4, nbasis=6)
    assert comparison.series['state space'].shape == (4,)
    assert comparison.comparisons[0].relative_difference < 0.2
    large = lp.large_scale_study([100, 1000])
    assert large.series['N (2D)'][-1] == 10**6
    assert large.slopes['2D symmetric'][0] == pytest.approx(-1.0, abs=0.01)
    h2 = [large.series[f'H2^2/N, {D}D'] for D in (1, 2, 3)]
    assert np.all(np.diff(h2[0]) > 0)              # grows with N in 1-D
    assert h2[2][-1] / h2[2][0] < h2[0][-1] / h2[0][0]


def test_analysis_point_and_comparison():
    assert lp.analysis_point('hinf', (6, 5), k0=0.01, b0=0.05)['N'] == 25
    with pytest.raises(ValueError, match="Unknown value 'x' for analysis"):
        lp.analysis_point('x', (6, 5), k0=0.01, b0=0.05)
    row = lp.Comparison('q', 'f', 1.1, 1.0)
    assert row.relative_difference == pytest.approx(0.1)


# -- the paper's figure and equation numbers -------------------------------------------------

_TEX_NAME = 'stability-margin-scaling-laws.tex'


def _paper_source():
    """The paper's LaTeX source, if this checkout can see it (else the test skips)."""
    root = pathlib.Path(__file__).resolve().parents[1]
    candidates = [os.environ.get('LATTICE_CONTROL_PAPER_TEX', ''),
                  root / 'shared' / 'paper' / _TEX_NAME,
                  root.parent / 'shared' / 'paper' / _TEX_NAME]
    for candidate in candidates:
        if candidate and pathlib.Path(candidate).is_file():
            return pathlib.Path(candidate).read_text()
    pytest.skip(f'the paper source {_TEX_NAME} is not available')


def _uncommented(text):
    return '\n'.join(re.sub(r'(?<!\\)%.*', '', line) for line in text.splitlines())


def _tex_figure_numbers(text):
    """LaTeX's numbering: each figure environment with a caption takes the next number."""
    numbers, count = {}, 0
    for body in re.findall(r'\\begin\{figure\*?\}(.*?)\\end\{figure\*?\}', text, re.S):
        if '\\caption' in body:
            count += 1
            for label in re.findall(r'\\label\s*\{fig:([^}]*)\}', body):
                numbers[label] = count
    return numbers


def _tex_equation_numbers(text):
    """amsmath's numbering: every row of a numbered display not marked notag/nonumber/tag.

    Rows end at ``\\\\`` outside braces and inner environments (``split``, matrices); a
    label on an unnumbered row is given the number printed beside its display.
    """
    numbers, count = {}, 0
    environments = 'equation|align|gather|multline|eqnarray|alignat|flalign'
    for name, body in re.findall(rf'\\begin\{{({environments})\}}(.*?)\\end\{{\1\}}', text,
                                 re.S):
        rows, depth = [''], 0
        for token in re.split(r'(\\begin\{[^}]*\}|\\end\{[^}]*\}|\\\\|(?<!\\)[{}])', body):
            if token.startswith('\\begin') or token == '{':
                depth += 1
            elif token.startswith('\\end') or token == '}':
                depth -= 1
            if token == '\\\\' and depth == 0 and name not in ('equation', 'multline'):
                rows.append('')
            else:
                rows[-1] += token
        if len(rows) > 1 and not rows[-1].strip():
            rows.pop()
        printed = []
        for row in rows:
            if re.search(r'\\(notag|nonumber)\b|\\tag\*?\s*\{', row):
                printed.append(None)
            else:
                count += 1
                printed.append(count)
        shown = next((number for number in printed if number), None)
        for row, number in zip(rows, printed):
            for label in re.findall(r'\\label\s*\{eq:([^}]*)\}', row):
                numbers[label] = number or shown
    return numbers


def test_figure_and_equation_numbers_follow_the_paper_source():
    text = _uncommented(_paper_source())
    figures = _tex_figure_numbers(text)
    assert {label: figures.get(label) for label in lp.FIGURE_NUMBERS} == lp.FIGURE_NUMBERS
    equations = _tex_equation_numbers(text)
    assert {label: equations.get(label) for label in lp.EQUATION_NUMBERS} == \
        lp.EQUATION_NUMBERS
    # Spot checks of the parser on displays read by eye: eq. (1) is the vehicle dynamics, and
    # the closed-loop system with its matrix rows inside \matt{...} is a single number.
    assert equations['vehicle-dynamics'] == 1
    assert equations['new_dynamics'] + 1 == equations['closedloop-wholeplatoon']


def test_titles_and_formulas_cite_the_papers_numbers():
    study = lp.aspect_ratio_study([5, 10])
    assert study.title.endswith(f"(Fig. {lp.FIGURE_NUMBERS['Eig-trend-early']})")
    assert study.comparisons[0].formula.startswith(
        f"Theorem 1, eq. ({lp.EQUATION_NUMBERS['less_stable_eigenvalue']}): ")
    study = lp.eigenvalue_comparison_study((6, 5), count=2, nbasis=4)
    assert study.comparisons[0].formula == (
        f"PDE model, eq. ({lp.EQUATION_NUMBERS['s-quad']}) with "
        f"eq. ({lp.EQUATION_NUMBERS['lamda-symmetric']})")


def test_perturbation_study_sets_the_lemma_and_theorem_3_beside_exact_values():
    sides = [8, 16, 32]
    k0, b0 = 0.01, 0.5
    study = lp.perturbation_study(sides, k0=k0, b0=b0)
    for m, exact in zip(sides, study.series['S exact']):
        # Independent: the least eigenvalue of the grounded path by dense eigvalsh.
        n1 = m + 1
        L = 2 * np.eye(n1 - 1) - np.eye(n1 - 1, k=1) - np.eye(n1 - 1, k=-1)
        L[0, 0] = 1.0      # the free end x1 = 0 (Neumann); x1 = 1 is the reference
        lam = k0 * np.linalg.eigvalsh(L)[0]
        assert exact == pytest.approx(2 * lam / (b0 + np.sqrt(b0 ** 2 - 4 * lam)), rel=1e-10)
    assert np.allclose(study.series['S Lemma (discrete)'], study.series['S exact'], rtol=1e-10)
    # Theorem 3 for k~1^m = 2 x1: eps pi/(2 b0 (n1-1)) * int_0^1 2 x sin(pi x) dx = 1/(b0 (n1-1)).
    assert np.allclose(study.series['profile dS/deps Theorem 3'],
                       1 / (b0 * np.array(sides)), rtol=1e-9)
    errors = np.abs(study.series['profile dS/deps Theorem 3'] / study.series['profile dS/deps exact']
                    - 1)
    assert np.all(np.diff(errors) < 0) and errors[-1] < 0.05
    # The exact dS/deps by dense eigenvalues of the mistuned 1-D operator (x2 is Neumann).
    m, step = sides[0], 1e-7
    def least(e):
        lat = lc.Lattice(m + 1)
        g = lc.profile_gains(lat, forward=lambda x: k0 + e * x, backward=lambda x: k0 - e * x,
                             damping=b0)
        lam = np.linalg.eigvals(lc.Formation(lat, g).laplacian.toarray()).real.min()
        return 2 * lam / (b0 + np.sqrt(b0 ** 2 - 4 * lam))
    dense = (least(step) - least(-step)) / (2 * step)
    assert study.series['profile dS/deps exact'][0] == pytest.approx(dense, rel=1e-5)
    assert 'Theorem 3' in study.comparisons[-1].formula


def test_boundary_study_two_dirichlet_faces_and_fixed_eps():
    sides = [6, 12]
    k0, b0, eps = 0.01, 0.5, 0.001
    study = lp.boundary_study(sides, k0=k0, b0=b0, fixed_eps=eps)
    for index, m in enumerate(sides):
        # Independent: dense eigenvalues of the closed-loop matrix assembled here.
        def dense_margin(lattice, gains):
            A = lc.Formation(lattice, gains).state_matrix().toarray()
            return -np.linalg.eigvals(A).real.max()
        adjacent = lc.Lattice((m + 1, m + 1), references=['x1+', 'x2+'])
        opposite = lc.Lattice((m + 2, m), references=['x1+', 'x1-'])
        assert adjacent.N == opposite.N == m * m
        assert study.series['2 Dirichlet (adjacent)'][index] == pytest.approx(
            dense_margin(adjacent, lc.symmetric_gains(adjacent, k0, b0)), rel=1e-9)
        assert study.series['2 Dirichlet (opposite)'][index] == pytest.approx(
            dense_margin(opposite, lc.symmetric_gains(opposite, k0, b0)), rel=1e-9)
        full = lc.Lattice((m + 2, m + 2), references='all')
        assert study.series['all-Dirichlet mistuned'][index] == pytest.approx(
            dense_margin(full, lc.dirichlet_mistuned_gains(full, k0, b0, eps)), rel=1e-8)
    # The PDE's factors 2 and 4 (a Dirichlet-Neumann axis pi^2/4, Dirichlet-Dirichlet pi^2).
    assert abs(study.series['adjacent factor'][-1] - 2) < 0.01
    opposite = study.series['opposite factor']
    assert abs(opposite[-1] - 4) < abs(opposite[0] - 4) < 0.7      # an O(1/sqrt(N)) approach
    row = study.comparisons[0]
    # The corollary's length unit is sqrt(N) + 1: the formula lies above the exact margin.
    assert row.relative_difference > 0
    assert any(f"{row.relative_difference:+.2%}" in note for note in study.notes)


def test_disturbance_study_shows_both_eps_of_the_caption():
    study = lp.disturbance_study([3, 4])
    assert study.parameters['eps'] == 0.0001 and study.parameters['eps (+-10 %)'] == 0.001
    name = '2D mistuned, eps = 0.001 (+-10%)'
    f = lc.lattice_formation((4, 3), k0=0.01, b0=0.05, eps=0.001)
    assert study.series[name][0] == pytest.approx(float(lc.hinfnorm(f)[0]), rel=1e-9)
    assert any('+-10 %' in note and '0.0001' in note for note in study.notes)


def test_simulation_pairs_share_their_time_axis():
    study = lp.simulation_study(points=201)
    for pair in study.parameters['time axes']:
        times = [study.series[name].time for name in pair]
        assert np.array_equal(times[0], times[1])
    for row in study.comparisons:
        assert row.computed == pytest.approx(row.predicted, rel=0.05), row.quantity
