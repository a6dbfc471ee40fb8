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
