"""The paper's numerical experiments, recomputed by lattice_control.

Each ``*_study`` function recomputes one figure group of Hao, Barooah and Mehta and returns a
:class:`Study`: the series to plot, and :class:`Comparison` rows setting each asymptotic
formula beside the exact value with their relative difference.  The command line
(``lattice-control reproduce``) and the notebooks draw and tabulate these; nothing here
plots.

:data:`DEFAULT` sizes finish in 20 to 30 seconds on a shared 2-core machine (figures included);
:data:`FULL` uses the paper's sizes (and more: the exact methods reach ``N = 10^9``) in
one to two minutes.
"""

import math

import numpy as np

from . import literature as _literature
from ._study import Comparison, Study
from .formation import Formation, lattice_formation
from .formulas import (corollary1_margin, corollary2_margin, dirichlet_mistuned_margin,
                       dirichlet_symmetric_margin, lemma_margin, theorem1_margin,
                       theorem3_eigenvalue)
from .gains import dirichlet_mistuned_gains, mistuned_gains, profile_gains, symmetric_gains
from .lattice import Lattice
from .pde import pde_eigenvalues
from .fitting import fitted_slope
from .stability import least_stable_eigenvalues, stability_margin
from .sysnorm import h2norm, hinfnorm
from .timeresp import decay_horizon, initial_response, random_initial_state

__all__ = ['Study', 'Comparison', 'DEFAULT', 'FULL', 'TINY', 'STUDIES', 'FIGURE_NUMBERS',
           'EQUATION_NUMBERS', 'aspect_ratio_study',
           'eigenvalue_comparison_study', 'margin_trend_study', 'mistuning_study',
           'perturbation_study',
           'simulation_study', 'disturbance_study', 'boundary_study', 'large_scale_study',
           'analysis_point']


#: The paper's figure numbers, by LaTeX label (``fig:<label>``), for the figures this module
#: recomputes.  Derived from the paper's source (stability-margin-scaling-laws.tex): figures
#: are numbered in the order of their ``\begin{figure}`` environments that carry a
#: ``\caption``, ignoring commented-out ones.
FIGURE_NUMBERS = {
    'Eig-trend-early': 4, 'kopt-mistuned': 5, 'Eig_comparison': 8, 'Eig-trend': 9,
    'mistuned-lseig-compare': 10, 'simulation-symmetric': 12, 'simulation-mistuned': 13,
    'H-infinity': 14, 'bc': 15,
}

#: The paper's equation numbers, by LaTeX label (``eq:<label>``), for the equations the report
#: cites.  Derived from the same source: every row of an ``equation``, ``align`` (and the
#: like) environment gets the next number unless it carries ``\notag``, ``\nonumber`` or
#: ``\tag``; a label on an unnumbered row names the number printed beside its display.
EQUATION_NUMBERS = {
    'less_stable_eigenvalue': 4, 'stability-margin-symmetric-square': 5,
    'optimal-mistuned-gains': 6, 'stability-margin-mistuned': 7,
    'stability-margin-asymmetric-square': 8, 'lamda-symmetric': 35, 's-quad': 36,
}


def _fig(*labels):
    """``'Fig. 4'`` or ``'Figs. 12 and 13'``: the paper's names for figure `labels`."""
    numbers = [str(FIGURE_NUMBERS[label]) for label in labels]
    return f"Fig. {numbers[0]}" if len(numbers) == 1 else f"Figs. {' and '.join(numbers)}"


def _eq(label):
    """``'eq. (7)'``: the paper's name for equation `label`."""
    return f"eq. ({EQUATION_NUMBERS[label]})"


_COROLLARY1 = f"Corollary 1, {_eq('stability-margin-symmetric-square')}"
_COROLLARY2 = f"Corollary 2, {_eq('stability-margin-asymmetric-square')}"


#: Sizes of the default run (20 to 30 seconds on a shared 2-core machine, figures included).
DEFAULT = {
    'aspect_sides': [5, 10, 15, 20, 25, 50, 100, 200, 400],
    'square_sides': [5, 10, 15, 20, 25, 40, 60],
    'mistuning_sides': [5, 10, 15, 20, 25, 40, 60],
    'eigen_shape': (26, 25), 'eigen_count': 30, 'pde_basis': 12,
    'hinf_sides': [5, 10, 15, 20, 25],
    'boundary_sides': [10, 20, 40, 80, 160, 320], 'perturbation_sides': [10, 20, 40, 80],
    'simulation_points': 1001, 'large_sides': [1000, 10000, 31623],
}

#: The paper's sizes (and the same trends carried further where the exact methods allow).
FULL = {
    'aspect_sides': [5, 10, 15, 20, 25, 50, 100, 200, 400, 1000, 2000],
    'square_sides': [5, 10, 15, 20, 25, 40, 60, 80],
    'mistuning_sides': [5, 10, 15, 20, 25, 40, 60, 80],
    'eigen_shape': (26, 25), 'eigen_count': 60, 'pde_basis': 16,
    'hinf_sides': [5, 10, 15, 20, 25, 50, 100],
    'boundary_sides': [10, 20, 40, 80, 160, 320, 640, 1280],
    'perturbation_sides': [10, 20, 40, 80, 160, 320],
    'simulation_points': 2001, 'large_sides': [1000, 10000, 31623, 100000],
}


def _margin(formation):
    return stability_margin(formation).margin


def _pde_margin(formation, nbasis):
    return -float(np.real(pde_eigenvalues(formation, nbasis=nbasis, k=1)[0]))


def aspect_ratio_study(sides=None, *, k0=0.01, b0=0.5):
    """Fig. 4 (``fig:Eig-trend-early``): the margin of three 2-D lattice shapes against N.

    Shapes (Assumption 2 references, symmetric gains): ``n1 - 1 = 5`` with ``n2 = N/5``;
    ``n1 - 1 = N/5`` with ``n2 = 5``; square ``n1 - 1 = n2 = sqrt(N)``, for ``N = m^2`` with
    ``m`` in `sides`.  Theorem 1 predicts slopes 0, -2 and -1 of ``log S`` against ``log N``.

    Examples
    --------
    >>> import lattice_control.paper as lp
    >>> study = lp.aspect_ratio_study([5, 10, 20])
    >>> sorted(study.slopes)
    ['n1 - 1 = 5', 'n1 - 1 = N/5', 'square']
    >>> round(study.slopes['n1 - 1 = 5'][0], 6)     # the margin does not depend on N
    0.0
    """
    sides = DEFAULT['aspect_sides'] if sides is None else sides
    N = np.array([m * m for m in sides], dtype=float)
    shapes = {'n1 - 1 = 5': lambda n: (6, n // 5), 'n1 - 1 = N/5': lambda n: (n // 5 + 1, 5),
              'square': lambda n: (math.isqrt(n) + 1, math.isqrt(n))}
    expected = {'n1 - 1 = 5': 0.0, 'n1 - 1 = N/5': -2.0, 'square': -1.0}
    study = Study('aspect_ratio',
                  f"Stability margin and the aspect ratio ({_fig('Eig-trend-early')})",
                  {'k0': k0, 'b0': b0, 'N': N.astype(int).tolist()}, series={'N': N})
    for name, shape_of in shapes.items():
        margins, formula = [], []
        for n in N.astype(int):
            shape = shape_of(int(n))
            margins.append(_margin(lattice_formation(shape, k0=k0, b0=b0)))
            formula.append(theorem1_margin(shape[0], k0, b0))
        margins, formula = np.array(margins), np.array(formula)
        study.series[name] = margins
        study.series[name + ' (Theorem 1)'] = formula
        study.slopes[name] = (fitted_slope(N, margins, tail=3), expected[name])
        study.comparisons.append(Comparison(
            f"S, {name}, N={int(N[-1])}",
            f"Theorem 1, {_eq('less_stable_eigenvalue')}: pi^2 k0/(4 b0 (n1-1)^2)",
            float(formula[-1]), float(margins[-1])))
    study.series = {key: study.series[key] for key in ['N', *shapes]} | {
        key: value for key, value in study.series.items() if key.endswith('(Theorem 1)')}
    short = study.comparisons[0]
    study.notes.append(
        "Theorem 1 is asymptotic in n1: the exact discrete margin falls below it by a "
        "relative amount of about 1/(n1-1) (the PDE's own O(1/n1^4) term is smaller). With "
        f"n1 - 1 = 5 at every N the formula stays {short.relative_difference:+.1%} off the "
        "exact value: the n1 - 1 = 5 curve is flat as predicted, but never reaches the "
        "formula's level. Using n1 - 1/2 in place of n1 - 1 (formulas.theorem1_margin("
        "variant='half')) is far closer.")
    return study


def eigenvalue_comparison_study(shape=None, *, k0=0.01, b0=0.05, count=None, nbasis=None):
    """Fig. 8 (``fig:Eig_comparison``): closed-loop eigenvalues of the state space and of the PDE.

    The least stable `count` eigenvalues of the ``26 x 25`` symmetric formation and of its
    PDE model (Galerkin with `nbasis` functions per axis; exact in the basis for symmetric
    gains).
    """
    shape = DEFAULT['eigen_shape'] if shape is None else tuple(shape)
    count = DEFAULT['eigen_count'] if count is None else count
    nbasis = DEFAULT['pde_basis'] if nbasis is None else nbasis
    formation = lattice_formation(shape, k0=k0, b0=b0)
    state_space = np.asarray(least_stable_eigenvalues(formation, count))
    pde = np.asarray(pde_eigenvalues(formation, nbasis=nbasis, k=count))
    study = Study('eigenvalue_comparison',
                  f"State-space and PDE eigenvalues ({_fig('Eig_comparison')})",
                  {'shape': shape, 'k0': k0, 'b0': b0, 'count': count, 'nbasis': nbasis},
                  series={'state space': state_space, 'PDE': pde})
    study.comparisons.append(Comparison(
        'least stable eigenvalue (real part)',
        f"PDE model, {_eq('s-quad')} with {_eq('lamda-symmetric')}",
        float(pde[0].real), float(state_space[0].real)))
    study.notes.append(
        "The PDE eigenvalues match the state-space ones best near the imaginary axis (low "
        "wave numbers): the finite-difference error grows with the wave number.")
    return study


def margin_trend_study(sides=None, *, k0=0.01, b0=0.5, nbasis=None):
    """Fig. 9 (``fig:Eig-trend``): square symmetric formations, state space, PDE, Corollary 1."""
    sides = DEFAULT['square_sides'] if sides is None else sides
    nbasis = DEFAULT['pde_basis'] if nbasis is None else nbasis
    N = np.array([m * m for m in sides], dtype=float)
    exact, pde = [], []
    for m in sides:
        formation = lattice_formation((m + 1, m), k0=k0, b0=b0)
        exact.append(_margin(formation))
        pde.append(_pde_margin(formation, nbasis))
    exact, pde = np.array(exact), np.array(pde)
    formula = corollary1_margin(N, 2, k0, b0)
    study = Study('margin_trend', 'Symmetric square lattices: SSM, PDE and Corollary 1 '
                  f"({_fig('Eig-trend')})", {'k0': k0, 'b0': b0, 'N': N.astype(int).tolist()},
                  series={'N': N, 'state space': exact, 'PDE': pde, 'Corollary 1': formula})
    study.slopes['state space'] = (fitted_slope(N, exact, tail=3), -1.0)
    study.comparisons.append(Comparison(f"S, square, N={int(N[-1])}",
                                        f"{_COROLLARY1}: pi^2 k0/(4 b0 N^(2/D))",
                                        float(formula[-1]), float(exact[-1])))
    study.comparisons.append(Comparison(f"S, square, N={int(N[-1])}", 'PDE model',
                                        float(pde[-1]), float(exact[-1])))
    return study


def mistuning_study(sides=None, *, k0=0.01, b0=0.5, eps=0.001, nbasis=None):
    """Fig. 10 (``fig:mistuned-lseig-compare``): nominal and mistuned square lattices.

    Series: exact and PDE margins, symmetric and mistuned (Theorem 2 gains), Corollary 2,
    and the exact first-order content of Theorem 2, ``(S(eps') - S(0)) / eps'`` at
    ``eps' = 1e-6 k0``, against ``2 / (b0 (n1 - 1))``.
    """
    sides = DEFAULT['mistuning_sides'] if sides is None else sides
    nbasis = DEFAULT['pde_basis'] if nbasis is None else nbasis
    N = np.array([m * m for m in sides], dtype=float)
    series = {name: [] for name in ['nominal', 'nominal PDE', 'mistuned', 'mistuned PDE',
                                    'derivative']}
    tiny = 1e-6 * k0
    for m in sides:
        shape = (m + 1, m)
        nominal = lattice_formation(shape, k0=k0, b0=b0)
        mistuned = lattice_formation(shape, k0=k0, b0=b0, eps=eps)
        series['nominal'].append(_margin(nominal))
        series['nominal PDE'].append(_pde_margin(nominal, nbasis))
        series['mistuned'].append(_margin(mistuned))
        # The transport term makes modes vary like exp(-r x1), r = eps (n1 - 1)/k0; the
        # Fourier basis needs about 6 r functions along x1 to resolve them.
        along_x1 = max(nbasis, int(math.ceil(6 * eps * m / k0)) + 2)
        series['mistuned PDE'].append(_pde_margin(mistuned, (along_x1, nbasis)))
        slightly = lattice_formation(shape, k0=k0, b0=b0, eps=tiny)
        series['derivative'].append((_margin(slightly) - series['nominal'][-1]) / tiny)
    series = {name: np.array(values) for name, values in series.items()}
    formula = corollary2_margin(N, 2, k0, b0, eps)
    study = Study('mistuning', f"Mistuning ({_fig('mistuned-lseig-compare')})",
                  {'k0': k0, 'b0': b0, 'eps': eps, 'N': N.astype(int).tolist()},
                  series={'N': N, **series, 'Corollary 2': formula})
    n1 = np.array(sides) + 1
    derivative_formula = 2.0 / (b0 * (n1 - 1))
    study.series['Theorem 2 derivative'] = derivative_formula
    study.slopes['mistuned'] = (fitted_slope(N, series['mistuned'], tail=3), -0.5)
    study.slopes['nominal'] = (fitted_slope(N, series['nominal'], tail=3), -1.0)
    study.comparisons.append(Comparison(
        f"S mistuned, N={int(N[-1])}",
        f"{_COROLLARY2}: 2 eps/(b0 N^(1/D))",
        float(formula[-1]), float(series['mistuned'][-1]),
        note='asymptotic in eps -> 0: departs at fixed eps as N grows'))
    study.comparisons.append(Comparison(
        f"dS/deps at eps=0, N={int(N[-1])}",
        f"Theorem 2, {_eq('stability-margin-mistuned')}: 2/(b0 (n1-1))",
        float(derivative_formula[-1]), float(series['derivative'][-1])))
    law = study.comparisons[1]
    study.notes.append(
        "What matches: Theorem 2 and Corollary 2 are first order in eps (eps -> 0 before "
        "n1 -> infinity), and their first-order content, the exact derivative dS/deps at "
        "eps = 0, follows Theorem 2's 2/(b0 (n1-1)) with error O(1/n1): "
        f"{law.relative_difference:+.2%} at N = {int(N[-1])} (right panel).")
    study.notes.append(
        f"The fixed-eps departure: at eps = {eps:g} the exact margin leaves 2 eps/(b0 (n1-1)) "
        "once eps (n1-1)/k0 is no longer small (it is "
        f"{eps * (n1[-1] - 1) / k0:.3g} at N = {int(N[-1])}) and levels off near "
        f"eps^2/(k0 b0) = {eps**2 / (k0 * b0):.3g}, the size-independent margin of Hao and "
        "Barooah (arXiv 1108.1844). So the mistuned slope flattens "
        f"({study.slopes['mistuned'][0]:.2f} against Corollary 2's -0.5) and Corollary 2 "
        "falls below the exact margin: the regime the first-order theorem leaves out, not "
        "a failed reproduction.")
    return study


def _profile_margin(lattice, k0, b0, eps):
    """Exact margin of `lattice` with ``k^f = k0 + eps x1``, ``k^b = k0 - eps x1`` (x1 only)."""
    def forward(*x):
        return k0 + eps * x[0]

    def backward(*x):
        return k0 - eps * x[0]
    # The sparse method: dense eig with its error estimate is slow under load, not better.
    return stability_margin(Formation(lattice, profile_gains(lattice, forward, backward, b0)),
                            method='sparse').margin


def perturbation_study(sides=None, *, k0=0.01, b0=0.5):
    """The Lemma and Theorem 3 (mistuning as a perturbation) beside exact margins.

    Lattices ``(m + 1) x m`` for ``m`` in `sides` (Assumption 2).  The Lemma's
    ``lambda`` (``lemma_margin``, discrete and PDE models) is set beside the exact symmetric
    margin and beside the exact first-order gain ``dS/deps`` of Theorem 2's design
    (forward difference at ``eps' = 1e-6 k0``, as in :func:`mistuning_study`).  Theorem 3 is
    checked on a profile that varies along ``x1``, ``k^f = k0 + eps x1`` and
    ``k^b = k0 - eps x1`` (``k~_1^m = 2 x1``, ``k~_1^s = 0``): its ``dS/deps`` against the
    exact one (central difference).
    """
    sides = DEFAULT['perturbation_sides'] if sides is None else sides
    tiny = 1e-6 * k0
    N = np.array([m * m for m in sides], dtype=float)
    names = ['S exact', 'S Lemma (discrete)', 'S Lemma (PDE)', 'dS/deps exact',
             'dS/deps Lemma (discrete)', 'dS/deps Lemma (PDE)', 'profile dS/deps exact',
             'profile dS/deps Theorem 3']
    series = {name: [] for name in names}
    for m in sides:
        lattice, n1 = Lattice((m + 1, m)), m + 1
        nominal = _margin(Formation(lattice, symmetric_gains(lattice, k0, b0)))
        series['S exact'].append(nominal)
        series['S Lemma (discrete)'].append(float(lemma_margin(n1, k0, b0)))
        series['S Lemma (PDE)'].append(float(lemma_margin(n1, k0, b0, model='pde')))
        mistuned = _margin(Formation(lattice, mistuned_gains(lattice, k0, b0, tiny)))
        series['dS/deps exact'].append((mistuned - nominal) / tiny)
        for model in ('discrete', 'pde'):
            step = (lemma_margin(n1, k0, b0, tiny, model=model)
                    - lemma_margin(n1, k0, b0, model=model)) / tiny
            series[f"dS/deps Lemma ({'PDE' if model == 'pde' else model})"].append(float(step))
        series['profile dS/deps exact'].append(
            (_profile_margin(lattice, k0, b0, tiny) - _profile_margin(lattice, k0, b0, -tiny))
            / (2 * tiny))
        # Theorem 3 gives s_min; the margin is -s_min, and the formula is affine in eps.
        series['profile dS/deps Theorem 3'].append(-(
            theorem3_eigenvalue((n1, m), k0, b0, tiny, km1=lambda *x: 2 * x[0])
            - theorem3_eigenvalue((n1, m), k0, b0, 0.0)) / tiny)
    series = {name: np.array(values) for name, values in series.items()}
    study = Study('perturbation', 'The Lemma and Theorem 3: mistuning as a perturbation',
                  {'k0': k0, 'b0': b0, 'eps (derivative step)': tiny,
                   'profile': 'k^f = k0 + eps x1, k^b = k0 - eps x1',
                   'N': N.astype(int).tolist()}, series={'N': N, **series})
    last = f"N={int(N[-1])}"
    study.comparisons += [
        Comparison(f"S symmetric, {last}", "Lemma, discrete lambda", series['S Lemma (discrete)'][-1],
                   series['S exact'][-1], note='exact for symmetric gains'),
        Comparison(f"S symmetric, {last}", "Lemma, PDE lambda", series['S Lemma (PDE)'][-1],
                   series['S exact'][-1]),
        Comparison(f"dS/deps Theorem 2 design, {last}", "Lemma, discrete lambda",
                   series['dS/deps Lemma (discrete)'][-1], series['dS/deps exact'][-1]),
        Comparison(f"dS/deps Theorem 2 design, {last}", "Lemma, PDE lambda",
                   series['dS/deps Lemma (PDE)'][-1], series['dS/deps exact'][-1]),
        Comparison(f"dS/deps profile k~1^m = 2 x1, {last}", "Theorem 3",
                   series['profile dS/deps Theorem 3'][-1], series['profile dS/deps exact'][-1]),
    ]
    errors = np.abs(series['profile dS/deps Theorem 3'] / series['profile dS/deps exact'] - 1)
    study.slopes['profile dS/deps exact'] = (fitted_slope(N, series['profile dS/deps exact'],
                                                          tail=3), -0.5)
    study.slopes['Theorem 3 relative error'] = (fitted_slope(N, errors, tail=3), -0.5)
    study.notes.append(
        "The Lemma's discrete lambda reproduces the exact symmetric margin (it is the exact "
        "least eigenvalue of the grounded path); its PDE lambda, like Theorem 1, is off by "
        f"a relative O(1/n1) ({study.comparisons[1].relative_difference:+.2%} at "
        f"{last}).")
    study.notes.append(
        "Theorem 3 is first order in eps and asymptotic in n1: for the profile "
        "k~1^m = 2 x1 its dS/deps = eps pi/(2 b0 (n1-1)) int 2 x1 sin(pi x1) dx1 = "
        "1/(b0 (n1-1)) per unit eps, and the exact derivative approaches it with relative "
        f"error O(1/n1) ({errors[0]:.2%} at N = {int(N[0])}, {errors[-1]:.2%} at N = "
        f"{int(N[-1])}).")
    return study


def _decay_rate(response):
    """Exponential decay rate of ``max_i |p~_i(t)|`` over the last half of a response."""
    time = np.asarray(response.time)
    outputs = np.asarray(response.outputs).reshape(-1, time.size)
    envelope = np.max(np.abs(outputs), axis=0)
    tail = slice(time.size // 2, None)
    # The running maximum from the right removes the oscillation of underdamped modes.
    upper = np.maximum.accumulate(envelope[tail][::-1])[::-1]
    return -float(np.polyfit(time[tail], np.log(upper), 1)[0])


def simulation_study(*, k0=0.01, b0=0.05, eps=0.001, points=None, final_time=None, rng=1234):
    """Figs. 12 and 13 (``fig:simulation-symmetric``, ``-mistuned``): initial-condition responses.

    Four formations from the paper's random initial condition (positions and velocities
    uniform on [-0.01, 0.01], seeded by `rng`): 25 vehicles on a 1-D lattice and on a
    ``6 x 5`` lattice (the same initial errors), and the ``16 x 15`` lattice with symmetric
    and with mistuned gains.  The decay rate fitted to each envelope is compared with the
    stability margin.
    """
    points = DEFAULT['simulation_points'] if points is None else points
    generator = np.random.default_rng(rng)
    cases = {'1D, 26 nodes': lattice_formation(26, k0=k0, b0=b0),
             '2D, 6 x 5': lattice_formation((6, 5), k0=k0, b0=b0),
             '16 x 15 symmetric': lattice_formation((16, 15), k0=k0, b0=b0),
             '16 x 15 mistuned': lattice_formation((16, 15), k0=k0, b0=b0, eps=eps)}
    shared = random_initial_state(cases['1D, 26 nodes'], rng=generator)
    study = Study('simulation', 'Initial-condition responses '
                  f"({_fig('simulation-symmetric', 'simulation-mistuned')})",
                  {'k0': k0, 'b0': b0, 'eps': eps, 'rng': rng})
    large = random_initial_state(cases['16 x 15 symmetric'], rng=generator)
    margins = {name: _margin(formation) for name, formation in cases.items()}
    horizons = {name: final_time or decay_horizon(margin, max_time=4000.0)
                for name, margin in margins.items()}
    # Each of the paper's two figures draws its pair of panels over one time axis.
    pairs = [('1D, 26 nodes', '2D, 6 x 5'), ('16 x 15 symmetric', '16 x 15 mistuned')]
    shared_span = {name: max(horizons[a] for a in pair) for pair in pairs for name in pair}
    study.parameters['time axes'] = [list(pair) for pair in pairs]
    for name, formation in cases.items():
        margin = margins[name]
        x0 = shared if formation.N == 25 else large
        timepts = np.linspace(0.0, shared_span[name], points)
        response = initial_response(formation, timepts, initial_state=x0)
        study.series[name] = response
        if horizons[name] < shared_span[name]:
            # The fit needs the decay of this formation's own span: over the shared one
            # its errors sink to rounding level long before the end.
            own = np.linspace(0.0, horizons[name], points)
            rate = _decay_rate(initial_response(formation, own, initial_state=x0))
        else:
            rate = _decay_rate(response)
        study.comparisons.append(Comparison(
            f"decay rate, {name}", 'stability margin S (exact)', margin, rate,
            note='envelope of max_i |p~_i(t)| over the second half'))
    study.notes.append(
        "The errors decay like exp(-S t): the fitted envelope rate matches the margin where "
        "the least stable mode dominates the tail (underdamped modes decay at b0/2).")
    return study


def disturbance_study(sides=None, *, k0=0.01, b0=0.05, eps=0.0001, eps_percent=0.001):
    """Fig. 14 (``fig:H-infinity``): the H-infinity norm of ``G_we`` against N.

    (a) the same N vehicles on a 1-D lattice and on a square 2-D lattice, symmetric gains;
    (b) the square 2-D lattice, symmetric against mistuned (Theorem 2).  The paper's caption
    names two mistuning amounts: "+-10 % mistuning" (`eps_percent` = 0.1 k0 = 0.001) and
    "eps = 0.0001" (`eps`); both are computed.
    """
    sides = DEFAULT['hinf_sides'] if sides is None else sides
    N = np.array([m * m for m in sides], dtype=float)
    strong = 0.5 * k0
    percent = f"2D mistuned, eps = {eps_percent:g} (+-{eps_percent / k0:.0%})"
    series = {name: [] for name in ['1D symmetric', '2D symmetric', '2D mistuned', percent,
                                    '2D mistuned, eps = k0/2']}
    for m in sides:
        series['2D mistuned, eps = k0/2'].append(float(hinfnorm(lattice_formation(
            (m + 1, m), k0=k0, b0=b0, eps=strong))[0]))
        series['1D symmetric'].append(float(hinfnorm(lattice_formation(m * m + 1, k0=k0,
                                                                       b0=b0))[0]))
        series['2D symmetric'].append(float(hinfnorm(lattice_formation((m + 1, m), k0=k0,
                                                                       b0=b0))[0]))
        series['2D mistuned'].append(float(hinfnorm(lattice_formation(
            (m + 1, m), k0=k0, b0=b0, eps=eps))[0]))
        series[percent].append(float(hinfnorm(lattice_formation(
            (m + 1, m), k0=k0, b0=b0, eps=eps_percent))[0]))
    series = {name: np.array(values) for name, values in series.items()}
    study = Study('disturbance',
                  f"Disturbance amplification ||G_we||_inf ({_fig('H-infinity')})",
                  {'k0': k0, 'b0': b0, 'eps': eps, 'eps (+-10 %)': eps_percent,
                   'N': N.astype(int).tolist()}, series={'N': N, **series})
    for name, values in series.items():
        study.slopes[name] = (fitted_slope(N, values, tail=3), float('nan'))
    study.notes.append(
        "Paper's trends: the 2-D graph amplifies less than the 1-D one at the same N "
        f"({bool(np.all(series['2D symmetric'] < series['1D symmetric']))} here), and "
        "mistuning lowers the norm on the 2-D lattice "
        f"({bool(np.all(series['2D mistuned'] < series['2D symmetric']))} here at eps = "
        f"{eps:g}, {bool(np.all(series[percent] < series['2D symmetric']))} at eps = "
        f"{eps_percent:g}). With "
        "symmetric L and uniform damping the peak is 1/lambda_min at omega = 0 when "
        "lambda_min <= b0^2/2, else 1/(b0 sqrt(lambda_min - b0^2/4)) at a resonance.")
    study.notes.append(
        "The paper's caption gives two mistuning amounts for part (b): \"+-10 % mistuning\", "
        f"which with k0 = {k0:g} is eps = {eps_percent:g} (the value of the simulations), and "
        f"\"eps = {eps:g}\" (+-{eps / k0:.0%}). The series '2D mistuned' is eps = {eps:g}, "
        f"the caption's number; '{percent}' is the +-10 % reading. Both are drawn.")
    threshold = b0 * math.sqrt(k0) / 2
    reversed_at = [int(n) for n, a, b in zip(N, series['2D mistuned, eps = k0/2'],
                                              series['2D symmetric']) if a > b]
    study.notes.append(
        "The ordering is a small-eps result. Theorem 2's gains make ||G_we|| grow "
        f"exponentially in N once eps > b0 sqrt(k0)/2 = {threshold:g} (asymmetric platoons, "
        "Herman et al., arXiv 1409.4605): with eps = k0/2 the mistuned norm exceeds the "
        "symmetric one here from N = "
        f"{reversed_at[0] if reversed_at else 'beyond the sizes computed'}.")
    return study


def boundary_study(sides=None, *, k0=0.01, b0=0.5, eps=None, fixed_eps=0.001):
    """Sec. "Other boundary conditions" (Fig. 15): two and four Dirichlet faces.

    Symmetric: the margin of the ``(m+2) x (m+2)`` lattice with every face a reference face
    over that of Assumption 2's ``(m+1) x m`` lattice (the paper: a factor 8, against
    ``2 pi^2 k0/(b0 N)``).  Mistuned: the first-order gain ``dS/deps`` of the Heaviside
    design over that of Theorem 2's (a factor 4, against ``8 eps/(b0 sqrt(N))``), and the
    all-Dirichlet mistuned margin at the fixed `fixed_eps` against the corollary.  The
    paper's case (b), "2 Dirichlet and 2 Neumann boundaries", with the same ``N = m^2``
    vehicles: two adjacent reference faces (``(m+1) x (m+1)``, faces ``x1+`` and ``x2+``)
    and two opposite ones (``(m+2) x m``, faces ``x1+`` and ``x1-``); the paper gives no
    formula for them, the PDE (eq. PDE_D with those Dirichlet faces) predicts factors 2 and
    4 over Assumption 2.
    """
    sides = DEFAULT['boundary_sides'] if sides is None else sides
    tiny = 1e-6 * k0 if eps is None else eps
    N = np.array([m * m for m in sides], dtype=float)
    series = {name: [] for name in ['all-Dirichlet', 'Assumption 2', 'all-Dirichlet dS/deps',
                                    'Assumption 2 dS/deps', 'all-Dirichlet mistuned',
                                    '2 Dirichlet (adjacent)', '2 Dirichlet (opposite)']}
    for m in sides:
        dirichlet = Lattice((m + 2, m + 2), references='all')
        base = stability_margin(Formation(dirichlet, symmetric_gains(dirichlet, k0, b0))).margin
        series['all-Dirichlet'].append(base)
        tuned = stability_margin(Formation(dirichlet, dirichlet_mistuned_gains(
            dirichlet, k0, b0, tiny))).margin
        series['all-Dirichlet dS/deps'].append((tuned - base) / tiny)
        series['all-Dirichlet mistuned'].append(stability_margin(Formation(
            dirichlet, dirichlet_mistuned_gains(dirichlet, k0, b0, fixed_eps))).margin)
        one_face = Lattice((m + 1, m))
        nominal = stability_margin(Formation(one_face, symmetric_gains(one_face, k0, b0))).margin
        series['Assumption 2'].append(nominal)
        mistuned = stability_margin(Formation(one_face, mistuned_gains(one_face, k0, b0,
                                                                       tiny))).margin
        series['Assumption 2 dS/deps'].append((mistuned - nominal) / tiny)
        for name, lattice in [('2 Dirichlet (adjacent)', Lattice((m + 1, m + 1),
                                                                 references=['x1+', 'x2+'])),
                              ('2 Dirichlet (opposite)', Lattice((m + 2, m),
                                                                 references=['x1+', 'x1-']))]:
            series[name].append(_margin(Formation(lattice, symmetric_gains(lattice, k0, b0))))
    series = {name: np.array(values) for name, values in series.items()}
    study = Study('boundary', f"Other boundary conditions ({_fig('bc')}): the factors 8 and 4",
                  {'k0': k0, 'b0': b0, 'eps (derivative step)': tiny, 'fixed eps': fixed_eps,
                   'N': N.astype(int).tolist()}, series={'N': N, **series})
    study.series['symmetric factor'] = series['all-Dirichlet'] / series['Assumption 2']
    study.series['mistuned factor'] = (series['all-Dirichlet dS/deps']
                                       / series['Assumption 2 dS/deps'])
    study.series['adjacent factor'] = series['2 Dirichlet (adjacent)'] / series['Assumption 2']
    study.series['opposite factor'] = series['2 Dirichlet (opposite)'] / series['Assumption 2']
    study.series['all-Dirichlet mistuned (corollary)'] = (
        dirichlet_symmetric_margin(N, k0, b0) + dirichlet_mistuned_margin(N, k0, b0, fixed_eps))
    last = f"N={int(N[-1])}"
    study.comparisons += [
        Comparison(f"S all-Dirichlet, {last}", '2 pi^2 k0/(b0 N)',
                   float(dirichlet_symmetric_margin(N[-1], k0, b0)),
                   float(series['all-Dirichlet'][-1])),
        Comparison(f"dS/deps all-Dirichlet, {last}", '8/(b0 sqrt(N))',
                   float(dirichlet_mistuned_margin(N[-1], k0, b0, tiny) / tiny),
                   float(series['all-Dirichlet dS/deps'][-1])),
        Comparison(f"S all-Dirichlet mistuned, eps={fixed_eps:g}, {last}",
                   '2 pi^2 k0/(b0 N) + 8 eps/(b0 sqrt(N))',
                   float(study.series['all-Dirichlet mistuned (corollary)'][-1]),
                   float(series['all-Dirichlet mistuned'][-1]),
                   note='first order in eps: departs at fixed eps as N grows'),
        Comparison(f"symmetric factor, {last}", 'paper: 8', 8.0,
                   float(study.series['symmetric factor'][-1])),
        Comparison(f"mistuned factor, {last}", 'paper: 4', 4.0,
                   float(study.series['mistuned factor'][-1])),
        Comparison(f"2 Dirichlet (adjacent) factor, {last}", 'PDE: 2', 2.0,
                   float(study.series['adjacent factor'][-1]), note='paper: no formula'),
        Comparison(f"2 Dirichlet (opposite) factor, {last}", 'PDE: 4', 4.0,
                   float(study.series['opposite factor'][-1]), note='paper: no formula'),
    ]
    study.notes.append(
        "Both factors are limits as N -> infinity; the mistuned one is a statement about "
        "dS/deps at eps = 0 (first order in eps), so it is computed as a derivative.")
    study.notes.append(
        "The all-Dirichlet corollary's length unit is sqrt(N) + 1 spacings, not sqrt(N): the "
        "formula lies above the exact margin by a relative amount of about +2/sqrt(N) "
        f"({study.comparisons[0].relative_difference:+.2%} at {last}, where "
        f"2/sqrt(N) = {2 / math.sqrt(N[-1]):.2%}).")
    fixed = study.comparisons[2]
    study.notes.append(
        f"At the fixed eps = {fixed_eps:g} (+-{fixed_eps / k0:.0%} of k0) the all-Dirichlet "
        "mistuned margin follows the corollary only while eps sqrt(N)/k0 is small (it is "
        f"{fixed_eps * math.sqrt(N[-1]) / k0:.3g} at {last}, relative difference "
        f"{fixed.relative_difference:+.1%}); beyond, as for Theorem 2, the exact margin stops "
        "decaying like 1/sqrt(N).")
    study.notes.append(
        "Two Dirichlet faces (the paper's case (b), drawn without a formula): the PDE's least "
        "eigenvalue is the sum of one term per axis, pi^2 k0/(4 n^2) for a Dirichlet-Neumann "
        "axis and pi^2 k0/n^2 for a Dirichlet-Dirichlet one, so two adjacent faces give a "
        "factor 2 over Assumption 2 and two opposite faces a factor 4 (measured "
        f"{study.series['adjacent factor'][-1]:.3f} and {study.series['opposite factor'][-1]:.3f}"
        f" at {last}).")
    return study


def large_scale_study(sides=None, *, k0=0.01, b0=0.5, eps=0.001):
    """Beyond the paper: exact margins of square 2-D and 3-D lattices up to ``N ~ 10^9``,
    and the H2 norm per vehicle (the coherence measure of Bamieh et al.) against dimension.
    """
    sides = DEFAULT['large_sides'] if sides is None else sides
    study = Study('large_scale', 'Beyond the paper: N up to 10^9, and H2 against dimension',
                  {'k0': k0, 'b0': b0, 'eps': eps})
    N2 = np.array([m * m for m in sides], dtype=float)
    study.series['N (2D)'] = N2
    study.series['2D symmetric'] = np.array(
        [_margin(lattice_formation((m + 1, m), k0=k0, b0=b0)) for m in sides])
    study.series['2D mistuned'] = np.array(
        [_margin(lattice_formation((m + 1, m), k0=k0, b0=b0, eps=eps)) for m in sides])
    cube_sides = sorted({max(int(round(N ** (1 / 3))), 2) for N in N2})
    N3 = np.array([m ** 3 for m in cube_sides], dtype=float)
    study.series['N (3D)'] = N3
    study.series['3D symmetric'] = np.array(
        [_margin(lattice_formation((m + 1, m, m), k0=k0, b0=b0)) for m in cube_sides])
    study.slopes['2D symmetric'] = (fitted_slope(N2, study.series['2D symmetric']), -1.0)
    study.slopes['3D symmetric'] = (fitted_slope(N3, study.series['3D symmetric']), -2 / 3)
    study.comparisons.append(Comparison(
        f"S 2D square, N={int(N2[-1])}", _COROLLARY1, float(corollary1_margin(N2[-1], 2, k0,
                                                                               b0)),
        float(study.series['2D symmetric'][-1])))
    study.comparisons.append(Comparison(
        f"S 3D cube, N={int(N3[-1])}", _COROLLARY1, float(corollary1_margin(N3[-1], 3, k0,
                                                                             b0)),
        float(study.series['3D symmetric'][-1])))
    study.comparisons.append(Comparison(
        f"S 2D mistuned, N={int(N2[-1])}", _COROLLARY2, float(corollary2_margin(
            N2[-1], 2, k0, b0, eps)), float(study.series['2D mistuned'][-1]),
        note='fixed eps: far outside the eps -> 0 regime at this N'))
    h2_sides = {1: [16, 64, 256, 1024], 2: [4, 8, 16, 32], 3: [3, 4, 6, 8]}
    for D, m_values in h2_sides.items():
        sizes, per_vehicle = [], []
        for m in m_values:
            shape = (m + 1,) + (m,) * (D - 1)
            formation = lattice_formation(shape, k0=k0, b0=b0)
            sizes.append(formation.N)
            per_vehicle.append(h2norm(formation) ** 2 / formation.N)
        study.series[f'N (H2, {D}D)'] = np.array(sizes, dtype=float)
        study.series[f'H2^2/N, {D}D'] = np.array(per_vehicle)
    study.notes.append(
        "The exact (Kronecker-sum) method needs only the 1-D spectra, so N = 10^9 costs "
        "milliseconds. The H2 norm squared per vehicle (the steady-state position variance "
        "under unit white disturbances) grows like N in 1-D, like log N in 2-D and stays "
        "bounded in 3-D, the dimension dependence found by Bamieh et al. on tori.")
    return study


#: A configuration small enough for tests (seconds).
TINY = {
    'aspect_sides': [5, 10, 20], 'square_sides': [4, 6, 8], 'mistuning_sides': [4, 6, 8],
    'eigen_shape': (6, 5), 'eigen_count': 6, 'pde_basis': 6, 'hinf_sides': [3, 4],
    'boundary_sides': [4, 8, 16], 'perturbation_sides': [4, 8, 16], 'simulation_points': 101, 'large_sides': [100, 1000],
}

#: Every study, in report order, with the preset keys its size arguments come from.
STUDIES = {
    'aspect_ratio': (aspect_ratio_study, {'sides': 'aspect_sides'}),
    'eigenvalue_comparison': (eigenvalue_comparison_study,
                              {'shape': 'eigen_shape', 'count': 'eigen_count',
                               'nbasis': 'pde_basis'}),
    'margin_trend': (margin_trend_study, {'sides': 'square_sides', 'nbasis': 'pde_basis'}),
    'mistuning': (mistuning_study, {'sides': 'mistuning_sides', 'nbasis': 'pde_basis'}),
    'perturbation': (perturbation_study, {'sides': 'perturbation_sides'}),
    'simulation': (simulation_study, {'points': 'simulation_points'}),
    'disturbance': (disturbance_study, {'sides': 'hinf_sides'}),
    'boundary': (boundary_study, {'sides': 'boundary_sides'}),
    'large_scale': (large_scale_study, {'sides': 'large_sides'}),
}


# The follow-up literature's studies (lattice_control.literature) join the report after the
# paper's own.
for _preset, _sizes in ((DEFAULT, _literature.DEFAULT), (FULL, _literature.FULL),
                        (TINY, _literature.TINY)):
    _preset.update(_sizes)
STUDIES['bounded_margin'] = (_literature.bounded_margin_study,
                             {'lengths': 'bounded_lengths', 'slycot_max': 'bounded_slycot_max'})
STUDIES['coherence'] = (_literature.coherence_study, {'sides': 'coherence_sides'})
STUDIES['coherence_relative'] = (_literature.coherence_relative_study,
                                {'sides': 'coherence_relative_sides'})
STUDIES['higher_order'] = (_literature.higher_order_study, {'sides': 'higher_order_sides'})
STUDIES['delay_margin'] = (_literature.delay_margin_study, {'sides': 'delay_sides'})
STUDIES['predecessor'] = (_literature.predecessor_study,
                          {'lengths': 'predecessor_lengths', 'width': 'predecessor_width',
                           'slycot_max': 'predecessor_slycot_max'})


def analysis_point(analysis, shape, k0, b0, eps=0.0, references='x1+', **model):
    """One sweep point: the margin or H-infinity norm of a lattice formation, as a record.

    `model` holds the vehicle and controller keywords of
    :func:`~lattice_control.lattice_formation` (``velocity``, ``bv0``, ``eps_v``, ``lag``,
    ``delay``, ``delay_on``), so a sweep may run over them.

    Examples
    --------
    >>> import lattice_control.paper as lp
    >>> record = lp.analysis_point('margin', (11, 10), k0=0.01, b0=0.5)
    >>> sorted(record)
    ['N', 'eigenvalue', 'margin', 'method']
    """
    formation = lattice_formation(tuple(shape), k0=k0, b0=b0, eps=eps, references=references,
                                  **model)
    if analysis == 'margin':
        result = stability_margin(formation)
        return {'N': formation.N, 'margin': result.margin,
                'eigenvalue': complex(result.eigenvalue), 'method': result.method}
    if analysis == 'hinf':
        gain, frequency = hinfnorm(formation)[:2]
        return {'N': formation.N, 'hinf': float(gain), 'peak_frequency': float(frequency)}
    raise ValueError(f"Unknown value {analysis!r} for analysis; valid options are 'margin', "
                     "'hinf'")
