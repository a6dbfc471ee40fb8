"""Every analysis against an extended-precision (mpmath) reference on small formations.

Random lattices (D = 1..3, a few to a dozen vehicles) with reference faces or explicit
reference nodes, direction-dependent per-edge gains (stable and unstable), tiny gains on some
edges, damping from 1e-4 to 1e6, symmetric, Theorem-2 mistuned and strongly mistuned gains.
The references (:mod:`_mpreference`) assemble the model from the lattice definitions and the
raw gain arrays and compute in mpmath at 40 digits or more; they share no code with
lattice_control's numerics.

The rule for every analysis and method: it returns the reference value (to the accuracy it
claims), or it says it cannot, by a ``UserWarning`` or an exception (ValueError,
RuntimeError, ArithmeticError).  A wrong value without a warning is a failure.  For an
unstable or ungrounded formation the norms are infinite, and must be reported as ``inf`` with
a warning.  On ordinary cases (moderate gains and damping, no tiny gains, mild mistuning)
``method='auto'`` must return the value without a warning.

Accuracy claimed: ``'auto'``, ``'exact'`` and ``'structured'`` are held to full relative
accuracy (margins 3e-10, norms 1e-9, eigenvalue lists 1e-8 of their largest modulus), and
every time-response method to 1e-8 of the response's largest value.  The methods documented as backward stable only
(``'dense'`` and ``'sparse'`` eigenvalues, ``'sparse'`` and ``'slycot'`` H-infinity,
``'lyapunov'`` and ``'slycot'`` H2) are held to the first-order perturbation bound of that
claim, computed from the reference (eigenvalue condition numbers, ``gain ||L||``, the
Lyapunov operator's conditioning): the rounding of the assembled Laplacian alone can cost
them many digits on tiny ground gains or heavy damping, which the reference does not have.
"""

import math
import warnings

import control as ct
import mpmath as mp
import numpy as np
import pytest
import scipy.linalg as la
from hypothesis import HealthCheck, Phase, assume, given, settings, strategies as st

import lattice_control as lc
from _mpreference import Case, reference_mask, sort_rightmost, solve_triangular_lyapunov

UNIT_ROUNDOFF = np.finfo(float).eps / 2
# A method that cannot do a case may say so by raising one of these.
DECLINED = (ValueError, RuntimeError, ArithmeticError)
# Relative accuracy required where a method claims full accuracy (margins, norms).
MARGIN_RTOL = 3e-10
NORM_RTOL = 1e-9
# Eigenvalue lists: ARPACK's backward error 1e-8 on the shifted-inverted operator.
LIST_RTOL = 1e-8
RESPONSE_RTOL = 1e-8
MARGIN_METHODS = ('auto', 'exact', 'sparse', 'dense')
HINF_METHODS = ('auto', 'structured', 'sparse', 'slycot')
H2_METHODS = ('auto', 'structured', 'lyapunov', 'slycot')
RESPONSE_METHODS = ('auto', 'modal', 'sparse', 'dense')
# Methods that claim backward stability only (their documentation): they are held to the
# first-order perturbation bound of that claim instead of relative accuracy.
BACKWARD_STABLE = {'margin': ('sparse', 'dense'), 'hinf': ('sparse', 'slycot'),
                   'h2': ('lyapunov', 'slycot')}


def property_settings(examples):
    """Seeded, database-free hypothesis runs without shrinking (a failing example costs
    mpmath time, and its label already says what it is)."""
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    phases=[Phase.explicit, Phase.generate], report_multiple_bugs=False,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


# -- building formations and cases -----------------------------------------------------------
def build(case, gains=None):
    """The package's Formation for `case`, after checking that its A equals the Case's A.

    `gains` (a factory result such as ``lc.mistuned_gains``) replaces ``lc.Gains`` built
    from the case's arrays.  Off-diagonal, identity and damping entries must be identical;
    the diagonal of L is a sum of gains whose rounding depends on the order of summation, so
    it may differ from the exactly rounded sum of the Case by a few units in the last place.
    """
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        lattice = lc.Lattice(case.shape, references=case.references)
        if gains is None:
            gains = lc.Gains(lattice, case.forward, case.backward, case.damping_full)
        formation = lc.Formation(lattice, gains)
    assert np.array_equal(lattice.reference_mask, case.mask)
    A = np.asarray(formation.to_ss().A)
    N = case.N
    assert A.shape == case.A.shape
    diagonal = np.arange(N, 2 * N), np.arange(N)
    off = np.ones(A.shape, dtype=bool)
    off[diagonal] = False
    assert np.array_equal(A[off], case.A[off])
    np.testing.assert_allclose(A[diagonal], case.A[diagonal], rtol=4 * UNIT_ROUNDOFF, atol=0)
    return formation


# Cases and formations by content: an example that hypothesis draws again, or a regression
# case shared by several parametrisations, computes its mpmath references once.
_DRAWN = {}


def cached_case(make, *args, **kwargs):
    key = (make.__name__, repr(args), repr(sorted(kwargs.items())))
    if key not in _DRAWN:
        _DRAWN[key] = make(*args, **kwargs)
    return _DRAWN[key]


def faces_of(D, draw):
    names = [f"x{d + 1}{side}" for d in range(D) for side in '-+']
    choice = draw(st.sampled_from(['x1+', 'all', 'subset']))
    if choice != 'subset':
        return choice
    return draw(st.lists(st.sampled_from(names), min_size=1, max_size=len(names), unique=True))


@st.composite
def cases(draw, max_vehicles=10):
    """A Case, its Formation, and whether it is ordinary (see the module docstring)."""
    kind = draw(st.sampled_from(['lightly damped random', 'symmetric', 'mistuned',
                                 'lightly damped random', 'strongly mistuned', 'random',
                                 'lightly damped random', 'separable', 'random']))
    # Direction-dependent gains on lattices with cycles (D >= 2, no axis of length 1; on a
    # tree any gains are symmetrisable), damped near the threshold of instability.
    cycles = kind == 'lightly damped random'
    D = draw(st.integers(2 if cycles else 1, 3))
    if D == 1:
        shape = (draw(st.integers(2, max_vehicles + 2)),)
    elif D == 2:
        low = 3 if cycles else 1
        shape = (draw(st.integers(low, 5)), draw(st.integers(low, 5)))
    else:
        shape = tuple(draw(st.lists(st.integers(2 if cycles else 1, 3), min_size=3,
                                    max_size=3)))
    nodes = math.prod(shape)
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    where = draw(st.sampled_from(['faces', 'nodes', 'faces', 'nodes', 'faces', 'faces',
                                  'nodes', 'none']))
    if where == 'faces':
        references = faces_of(D, draw)
    elif where == 'nodes':
        count = draw(st.integers(1, max(1, nodes // 3)))
        references = np.sort(rng.choice(nodes, size=count, replace=False))
    else:
        references = None
    N = int((~reference_mask(shape, references)).sum())
    assume(1 <= N <= max_vehicles)

    k0 = 10.0 ** draw(st.floats(-2, 1))
    b0 = 10.0 ** draw(st.one_of(st.sampled_from([-4.0, -2.0, -1.0, 0.0, 2.0, 6.0]),
                                st.floats(-4, 6)))
    threshold = draw(st.floats(0.2, 2.0)) if cycles else None
    if cycles:
        kind = 'random'
    tiny = draw(st.booleans()) and kind in ('random', 'separable')
    nonuniform = draw(st.booleans())
    axis = draw(st.integers(0, D - 1))
    factory = None
    if kind in ('symmetric', 'mistuned', 'strongly mistuned'):
        fraction = {'symmetric': 0.0, 'mistuned': draw(st.floats(0.0, 0.9)),
                    'strongly mistuned': draw(st.sampled_from([0.99, 0.999, 0.9999]))}[kind]
        eps = fraction * k0
        kind = f"{kind} eps={fraction}k0"
        forward = [np.full(shape, k0) for _ in range(D)]
        backward = [np.full(shape, k0) for _ in range(D)]
        forward[axis] = np.full(shape, k0 + eps)
        backward[axis] = np.full(shape, k0 - eps)
        if not nonuniform:
            factory = (lambda lattice: lc.mistuned_gains(lattice, k0, b0, eps, axis=axis)) \
                if eps > 0 else (lambda lattice: lc.symmetric_gains(lattice, k0, b0))
    elif kind == 'random':
        for _ in range(8):
            forward = [k0 * rng.uniform(0.5, 2.0, shape) for _ in range(D)]
            backward = [k0 * rng.uniform(0.5, 2.0, shape) for _ in range(D)]
            if threshold is None:
                break
            # With uniform damping b the pair of a non-real eigenvalue lambda of L is
            # -b/2 +- j sqrt(lambda) to first order: unstable for b < 2 |Im sqrt(lambda)|.
            # Scale b0 around the largest such threshold (a fraction below 1: unstable).
            L = Case(shape, references, forward, backward, 1.0).L
            growth = np.abs(np.sqrt(np.linalg.eigvals(L).astype(complex)).imag).max()
            if growth > 1e-3 * math.sqrt(k0):
                b0 = 2 * growth * threshold
                break
    else:
        def profile(d):
            axis_shape = [1] * D
            axis_shape[d] = shape[d]
            return np.broadcast_to(k0 * rng.uniform(0.5, 2.0, axis_shape), shape).copy()
        forward = [profile(d) for d in range(D)]
        backward = [profile(d) for d in range(D)]
    if tiny:
        for table in forward + backward:
            hit = rng.random(shape) < 0.2
            table[hit] = 10.0 ** rng.uniform(-12, -8, hit.sum())
    damping = b0 * rng.uniform(0.5, 2.0, shape) if nonuniform else np.full(shape, b0)
    ordinary = (not kind.startswith('strongly') and not tiny and 0.05 <= b0 <= 20
                and references is not None)
    label = (f"{kind} shape={shape} refs={references!r} k0={k0:.3g} b0={b0:.3g} "
             f"tiny={tiny} nonuniform={nonuniform} axis={axis} seed={seed}")
    key = (label, tuple(a.tobytes() for a in forward + backward + [damping]))
    if key not in _DRAWN:
        case = Case(shape, references, forward, backward, damping, label)
        _DRAWN[key] = case, build(case, None if factory is None else factory(
            lc.Lattice(shape, references=references)))
    return _DRAWN[key] + (ordinary,)


def run(call):
    """``(value, warned, error)``: the result, whether a UserWarning was issued, the
    declining exception (if any)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        try:
            value = call()
        except DECLINED as exc:
            return None, True, exc
    return value, any(issubclass(w.category, UserWarning) for w in caught), None


def check_all(case, failures):
    assert not failures, '\n'.join(f"{case!r}: {text}" for text in failures)


# -- the checks, shared by the property tests and the regression cases -----------------------
def backward_eigenvalue_tolerance(case, s):
    """First-order bound for a backward-stable eigensolver: ``|ds| <= c n u ||A||_F kappa(s)``.

    It covers the rounding of the assembled L as well (whose diagonal sums gains of very
    different sizes), which is what the dense and sparse methods start from.
    """
    n = 2 * case.N
    kappa = float(case.condition_number(s))
    return 100 * n * UNIT_ROUNDOFF * np.linalg.norm(case.A) * kappa


def margin_failures(case, formation, method, ordinary=False):
    result, warned, error = run(lambda: lc.stability_margin(formation, method))
    if error is not None:
        return [f"margin {method}: raised {error!r} on an ordinary case"] \
            if method == 'auto' and ordinary else []
    if not case.grounded:
        return [] if result.margin == 0 and warned else [
            f"margin {method}: {result.margin} (warned={warned}) for an ungrounded "
            "formation, expected 0 with a warning"]
    if warned:
        return [f"margin {method}: warned on an ordinary case"] \
            if method == 'auto' and ordinary else []
    reference = float(case.margin())
    error_ = abs(result.margin - reference)
    tolerance = MARGIN_RTOL * abs(reference)
    if error_ > tolerance and method in BACKWARD_STABLE['margin']:
        tolerance = max(tolerance, backward_eigenvalue_tolerance(case, case.eigenvalues()[0]))
    if error_ > tolerance:
        return [f"margin {method}: {result.margin!r}, reference {reference!r} (relative "
                f"error {error_ / abs(reference):.3g}, no warning)"]
    return []


def eigenvalue_failures(case, formation, method, k, ordinary=False):
    """The k values must be eigenvalues of A (as a multiset) and the k rightmost ones."""
    values, warned, error = run(lambda: lc.least_stable_eigenvalues(formation, k, method))
    if error is not None:
        return [f"eigenvalues {method}: raised {error!r} on an ordinary case"] \
            if method == 'auto' and ordinary else []
    if warned:
        return [f"eigenvalues {method}: warned on an ordinary case"] \
            if method == 'auto' and ordinary and case.grounded else []
    spectrum = case.eigenvalues()
    spectrum_c = np.array([complex(s) for s in spectrum])
    values = np.asarray(values, dtype=complex)
    if values.shape != (k,):
        return [f"eigenvalues {method}: shape {values.shape}, expected ({k},)"]
    strict = LIST_RTOL * np.abs(spectrum_c[:k]).max()

    def tolerance(error_, s):
        if error_ > strict and method in BACKWARD_STABLE['margin']:
            return max(strict, backward_eigenvalue_tolerance(case, s))
        return strict

    available = list(range(spectrum_c.size))
    for value in values:
        distance = np.abs(spectrum_c[available] - value)
        j = int(np.argmin(distance))
        s = spectrum[available[j]]
        if distance[j] > tolerance(distance[j], s):
            return [f"eigenvalues {method}: {value} is not an eigenvalue of A, or one returned "
                    f"too often (nearest unused {complex(s)}); returned {values.tolist()}, "
                    f"reference rightmost {spectrum_c[:k].tolist()}"]
        available.pop(j)
    # Nothing right of the returned values is missing: the real parts, in order.
    got = np.sort(values.real)[::-1]
    for j, s in enumerate(spectrum[:k]):
        if abs(got[j] - float(mp.re(s))) > tolerance(abs(got[j] - float(mp.re(s))), s):
            return [f"eigenvalues {method}: real parts {got.tolist()} are not those of the "
                    f"{k} rightmost {spectrum_c[:k].tolist()} (an eigenvalue is missing)"]
    return []


def lyapunov_inverse_norm(case):
    """Estimate of ``||X -> A X + X A^T||^{-1}``: ``kappa(V)^2 / min |s_i + conj(s_j)|``."""
    values, vectors = np.linalg.eig(case.A)
    poles = np.array([complex(s) for s in case.eigenvalues()])
    gap = np.abs(poles[:, None] + poles[None, :].conj()).min()
    return np.linalg.cond(vectors) ** 2 / gap


def norm_failures(case, formation, which, method, ordinary=False):
    """H-infinity (`which` = 'hinf') or H2 norms of G_we against the reference."""
    function = lc.hinfnorm if which == 'hinf' else lc.h2norm
    result, warned, error = run(lambda: function(formation, method))
    if error is not None:
        if method == 'auto' and not case.stable:
            return [f"{which} {method}: raised {error!r} for an unstable formation, expected "
                    "inf with a warning"]
        return [f"{which} {method}: raised {error!r} on an ordinary case"] \
            if method == 'auto' and ordinary else []
    gain = result.gain if which == 'hinf' else result
    if not case.stable:
        return [] if gain == math.inf and warned else [
            f"{which} {method}: {gain!r} (warned={warned}) for an unstable or ungrounded "
            f"formation (margin {float(case.margin()):.3g}), expected inf with a warning"]
    if warned:
        return [f"{which} {method}: warned on an ordinary case"] \
            if method == 'auto' and ordinary else []
    if which == 'hinf':
        reference, _ = case.hinf()
        at_frequency = case.mp_gain(result.frequency) if np.isfinite(result.frequency) \
            and result.frequency >= 0 else 0.0
        # The reference search gives a lower bound; the package may find a higher peak.
        reference = max(reference, at_frequency)
        tolerance = NORM_RTOL
        if method in BACKWARD_STABLE['hinf']:
            # Documented (sysnorm): about u kappa relative, kappa = gain ||L||_inf.
            tolerance = max(tolerance, 100 * UNIT_ROUNDOFF * reference
                            * np.abs(case.L).sum(axis=1).max())
        if method == 'slycot':
            # Documented (sysnorm): AB13DD's imaginary-axis eigenvalue tests of the Hamiltonian
            # lose about u ||A|| / margin in stiff formations (heavy damping, slow modes).
            tolerance = max(tolerance, 10 * UNIT_ROUNDOFF * np.abs(case.A).sum(axis=1).max()
                            / float(case.margin()))
        if not abs(gain / reference - 1) <= tolerance:
            return [f"hinf {method}: gain {gain!r}, reference {reference!r} (relative error "
                    f"{abs(gain / reference - 1):.3g})"]
        if at_frequency < reference * (1 - 1e-8):
            return [f"hinf {method}: frequency {result.frequency!r} has gain "
                    f"{at_frequency!r}, below the peak {reference!r}"]
        return []
    reference = case.h2()
    tolerance = NORM_RTOL
    if method in BACKWARD_STABLE['h2'] and not abs(gain / reference - 1) <= tolerance:
        # Lyapunov solvers: relative error about u ||A|| ||Lyap^{-1}||.
        tolerance = max(tolerance, 100 * 2 * case.N * UNIT_ROUNDOFF
                        * np.linalg.norm(case.A) * lyapunov_inverse_norm(case))
    if not abs(gain / reference - 1) <= tolerance:
        return [f"h2 {method}: {gain!r}, reference {reference!r} (relative error "
                f"{abs(gain / reference - 1):.3g})"]
    return []


def response_times(case):
    """41 equally spaced times: a few slowest time constants, at most ~5 / ||A|| per step."""
    rate = abs(float(case.margin())) if case.grounded else 0.0
    end = 3.0 / rate if rate > 0 else math.inf
    end = min(end, 200.0 / np.abs(case.A).sum(axis=1).max())
    return np.linspace(0.0, end, 41)


def response_failures(case, formation, method, T, x0, inputs, ordinary=False,
                      reference=None):
    """Initial response from `x0` and step responses of `inputs` (None: none) on `T`."""
    failures = []
    expected = case.initial_response(T, x0) if reference is None else reference
    runs = [('initial_response', expected,
             lambda: lc.initial_response(formation, T, x0, method=method))]
    if inputs is not None:
        runs.append(('step_response', case.step_response(T, inputs),
                     lambda: lc.step_response(formation, T, input_indices=list(inputs),
                                              method=method)))
    for name, expected, call in runs:
        resp, warned, error = run(call)
        if error is not None or warned:
            if method == 'auto' and ordinary:
                failures.append(f"{name} {method}: raised {error!r} or warned on an ordinary "
                                "case")
            continue
        scale = np.abs(expected).max()
        error_ = np.abs(resp.outputs - expected).max()
        if not error_ <= RESPONSE_RTOL * scale:
            failures.append(f"{name} {method}: max error {error_:.3g} against max |p| "
                            f"{scale:.3g} (no warning)")
    return failures


# -- property tests --------------------------------------------------------------------------
# Each example is checked with every method, and the failures of all methods are reported
# together: the mpmath reference of an example is computed once.
@property_settings(60)
@given(drawn=cases(max_vehicles=12))
def test_margin_and_least_stable_eigenvalues_match_mpmath(drawn):
    case, formation, ordinary = drawn
    failures = []
    for method in MARGIN_METHODS:
        failures += margin_failures(case, formation, method, ordinary)
        failures += eigenvalue_failures(case, formation, method, min(6, 2 * case.N), ordinary)
    check_all(case, failures)


@property_settings(40)
@given(drawn=cases(max_vehicles=8))
def test_hinfnorm_matches_mpmath(drawn):
    case, formation, ordinary = drawn
    check_all(case, [text for method in HINF_METHODS
                     for text in norm_failures(case, formation, 'hinf', method, ordinary)])


@property_settings(40)
@given(drawn=cases(max_vehicles=8))
def test_h2norm_matches_mpmath(drawn):
    case, formation, ordinary = drawn
    check_all(case, [text for method in H2_METHODS
                     for text in norm_failures(case, formation, 'h2', method, ordinary)])


@property_settings(25)
@given(drawn=cases(max_vehicles=8), seed=st.integers(0, 2**32 - 1))
def test_initial_and_step_responses_match_mpmath(drawn, seed):
    case, formation, ordinary = drawn
    rng = np.random.default_rng(seed)
    x0 = rng.standard_normal(2 * case.N)
    inputs = sorted(set(rng.integers(0, case.N, 2).tolist()))
    T = response_times(case)
    check_all(case, [text for method in RESPONSE_METHODS
                     for text in response_failures(case, formation, method, T, x0, inputs,
                                                   ordinary)])


# -- the references against plain numpy / slycot on well-conditioned cases --------------------
def _ordinary_case(seed=3, shape=(3, 3), b0=0.4, references='x1+', nonuniform=True):
    rng = np.random.default_rng(seed)
    D = len(shape)
    forward = [rng.uniform(0.5, 2.0, shape) for _ in range(D)]
    backward = [rng.uniform(0.5, 2.0, shape) for _ in range(D)]
    damping = b0 * (rng.uniform(0.5, 2.0, shape) if nonuniform else np.ones(shape))
    return Case(shape, references, forward, backward, damping, f"ordinary seed={seed}")


def test_validate_assembly_on_the_paper_example_laplacian():
    # The package docstring's 1-D mistuned example (eq. grounded_laplacian): k0 = 1,
    # eps = 0.25, so forward 1.25, backward 0.75, written out by hand.
    case = Case((4,), 'x1+', [np.full(4, 1.25)], [np.full(4, 0.75)], np.full(4, 0.5))
    np.testing.assert_array_equal(case.L, [[1.25, -1.25, 0], [-0.75, 2.0, -1.25],
                                           [0, -0.75, 2.0]])
    build(case, lc.mistuned_gains(lc.Lattice(4), k0=1.0, b0=0.5, eps=0.25))


def test_validate_eigenvalues_match_numpy_on_a_well_conditioned_case():
    for nonuniform in (False, True):
        case = _ordinary_case(nonuniform=nonuniform)
        expected = np.linalg.eigvals(case.A)
        got = np.array([complex(s) for s in case.eigenvalues()])
        assert got.size == expected.size
        for value in expected:
            assert np.abs(got - value).min() < 1e-12
        assert all(got[i].real >= got[i + 1].real - 1e-12 for i in range(got.size - 1))
        # The eigenvalue condition number from inverse iteration equals numpy's.
        s = case.eigenvalues()[0]
        w, vl, vr = la.eig(case.A, left=True)
        j = int(np.argmin(np.abs(w - complex(s))))
        kappa = 1 / abs(vl[:, j].conj() @ vr[:, j])
        assert float(case.condition_number(s)) == pytest.approx(kappa, rel=1e-6)


def test_validate_eigenvalues_do_not_depend_on_the_working_precision():
    # Strongly mistuned platoon: condition ~ 1999^(N/2); the chosen precision must suffice.
    k0, eps = 1.0, 0.999
    case = Case((9,), 'x1+', [np.full(9, k0 + eps)], [np.full(9, k0 - eps)],
                np.full(9, 0.3) * np.linspace(1, 2, 9))
    low = [complex(s) for s in case.eigenvalues()]
    with mp.workdps(case.dps + 30):
        high = [complex(s) for s in case._eigenvalues()]
    np.testing.assert_allclose(low, high, rtol=1e-14)
    # The symmetrised Laplacian (off-diagonals sqrt(k+ k-)) has the same spectrum as L.
    N = case.N
    sym = np.diag(case.L.diagonal()) - np.diag(np.full(N - 1, np.sqrt((k0 + eps) * (k0 - eps))),
                                               1) \
        - np.diag(np.full(N - 1, np.sqrt((k0 + eps) * (k0 - eps))), -1)
    lam = np.linalg.eigvalsh(sym)
    with mp.workdps(case.dps):
        lam_mp = sorted(float(mp.re(v)) for v in mp.eig(case.mp_L(), left=False, right=False))
    np.testing.assert_allclose(lam_mp, lam, rtol=1e-12)


def test_validate_hinf_matches_slycot_and_closed_form():
    case = _ordinary_case()
    gain, frequency = case.hinf()
    sys = ct.ss(case.A, np.vstack([np.zeros((case.N, case.N)), np.eye(case.N)]),
                np.hstack([np.eye(case.N), np.zeros((case.N, case.N))]), 0)
    gpeak, fpeak = ct.linfnorm(sys, 1e-12)
    assert gain == pytest.approx(gpeak, rel=1e-9)
    # Symmetric L, uniform damping: 1/lambda_min (peak at DC) or the resonance
    # 1 / (b sqrt(lambda - b^2/4)) (the normal-mode closed form).
    for b in (2.0, 0.05):
        L = np.array([[2.0, -1.0, 0], [-1.0, 2.0, -1.0], [0, -1.0, 1.0]])
        case = Case((4,), 'x1-', [np.ones(4)], [np.ones(4)], np.full(4, b))
        np.testing.assert_array_equal(case.L, L)
        lam = np.linalg.eigvalsh(L)[0]
        expected = 1 / lam if lam <= b * b / 2 else 1 / (b * np.sqrt(lam - b * b / 4))
        assert case.hinf()[0] == pytest.approx(expected, rel=1e-13)


def test_validate_h2_matches_scipy_and_the_modal_sum():
    case = _ordinary_case()
    B = np.vstack([np.zeros((case.N, case.N)), np.eye(case.N)])
    P = la.solve_continuous_lyapunov(case.A, -B @ B.T)
    assert case.h2() == pytest.approx(np.sqrt(np.trace(P[:case.N, :case.N])), rel=1e-10)
    # The Gramian solves the Lyapunov equation in mpmath to its precision.
    with mp.workdps(case.dps):
        A = case.mp_A()
        X = case.lyapunov()
        BB = mp.matrix(2 * case.N, 2 * case.N)
        for i in range(case.N, 2 * case.N):
            BB[i, i] = 1
        assert mp.mnorm(A * X + X * A.T + BB, 1) < mp.mpf(10) ** (-case.dps + 5)
    # Symmetric L with uniform damping: ||G||_2^2 = trace(L^{-1}) / (2 b).
    b = 0.7
    case = Case((4, 3), ['x1+', 'x2-'], [np.full((4, 3), 1.3)] * 2, [np.full((4, 3), 1.3)] * 2,
                np.full((4, 3), b))
    assert case.h2() ** 2 == pytest.approx(np.trace(np.linalg.inv(case.L)) / (2 * b),
                                           rel=1e-12)
    # Bartels-Stewart back substitution on a tiny triangular case, by the Kronecker form.
    with mp.workdps(30):
        T = mp.matrix([[mp.mpc(-1, 2), 3], [0, mp.mpc(-0.5, -1)]])
        F = mp.matrix([[1, mp.mpc(0, 1)], [mp.mpc(0, -1), 2]])
        Y = solve_triangular_lyapunov(T, F)
        assert mp.mnorm(T * Y + Y * T.H + F, 1) < mp.mpf(10) ** -25


def test_validate_responses_match_scipy_expm_and_each_other():
    case = _ordinary_case(nonuniform=False)
    T = np.linspace(0, 12, 25)
    x0 = np.random.default_rng(5).standard_normal(2 * case.N)
    expected = np.array([(la.expm(case.A * t) @ x0)[:case.N] for t in T]).T
    got = case.initial_response(T, x0)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_allclose(case.modal_initial_response(T, x0), got, rtol=0,
                               atol=1e-14 * np.abs(expected).max())
    # Step on inputs 0 and 3: x(t) = A^{-1} (e^{At} - I) B u.
    N = case.N
    steps = case.step_response(T, [0, 3])
    for column, vehicle in enumerate([0, 3]):
        Bu = np.zeros(2 * N)
        Bu[N + vehicle] = 1.0
        exact = np.array([np.linalg.solve(case.A, (la.expm(case.A * t) - np.eye(2 * N)) @ Bu)
                          for t in T]).T
        np.testing.assert_allclose(steps[:, column], exact[:N], rtol=0,
                                   atol=1e-11 * np.abs(exact).max())


def test_validate_reference_order_is_the_documented_one():
    # stability's module docstring: Re descending; ties by |Im| ascending, Im > 0 first.
    values = [mp.mpc(-1), mp.mpc(-0.5, 2), mp.mpc(-0.5, -2), mp.mpc(-0.5, -1),
              mp.mpc(-0.5, 1), mp.mpc(-2)]
    assert [complex(s) for s in sort_rightmost(values)] == [
        -0.5 + 1j, -0.5 - 1j, -0.5 + 2j, -0.5 - 2j, -1, -2]


def test_validate_mask_matches_the_lattice_definition():
    for shape, references in [((4, 3), 'x1+'), ((4, 3), ['x2-', 'x1-']), ((3, 3, 3), 'all'),
                              ((5, 2), np.array([0, 7]))]:
        case = Case(shape, references, [1.0] * len(shape), [1.0] * len(shape), 1.0)
        assert np.array_equal(case.mask, lc.Lattice(shape, references=references)
                              .reference_mask)


# -- regression cases ------------------------------------------------------------------------


def _random_case(shape, references, b0, seed=0):
    rng = np.random.default_rng(seed)
    D = len(shape)
    forward = [rng.uniform(0.5, 2, shape) for _ in range(D)]
    backward = [rng.uniform(0.5, 2, shape) for _ in range(D)]
    return Case(shape, references, forward, backward, np.full(shape, b0), 'random')


@pytest.mark.parametrize('which, method', [('margin', m) for m in MARGIN_METHODS]
                         + [('hinf', m) for m in HINF_METHODS] + [('h2', m) for m in H2_METHODS])
def test_norms_of_an_unstable_formation_are_infinite_with_a_warning(which, method):
    case = cached_case(_random_case, (4, 5), 'x1+', 0.01)
    formation = build(case)
    assert float(case.margin()) == pytest.approx(-0.0295, abs=5e-5)   # unstable
    if which == 'margin':
        check_all(case, margin_failures(case, formation, method))
    else:
        check_all(case, norm_failures(case, formation, which, method))


@pytest.mark.parametrize('method', RESPONSE_METHODS)
def test_response_of_a_stable_strongly_mistuned_platoon_is_not_blown_up(method):
    k0, b0, eps = 6.3, 0.2, 0.999 * 6.3
    case = cached_case(Case, (26,), 'x1+', [np.full(26, k0 + eps)], [np.full(26, k0 - eps)],
                       np.full(26, b0), 'strongly mistuned platoon')
    formation = build(case, lc.mistuned_gains(lc.Lattice(26), k0, b0, eps))
    assert float(case.margin()) == pytest.approx(0.1, rel=1e-6)
    x0 = lc.random_initial_state(formation, rng=1)
    T = np.linspace(0, 2000, 101)
    # The modal mpmath reference: the transient grows to ~4e25 before it decays to ~6e-52.
    expected = case.modal_initial_response(T, x0)
    check_all(case, response_failures(case, formation, method, T, x0, None,
                                      reference=expected))


def _tiny_ground_gains_case():
    rng = np.random.default_rng(0)
    s = (6, 4)
    m = reference_mask(s, np.array([2, 3, 6]))
    fw = [rng.uniform(.5, 2, s) for _ in range(2)]
    bw = [rng.uniform(.5, 2, s) for _ in range(2)]
    fw[0][:-1][m[1:]] = 1e-8
    bw[0][1:][m[:-1]] = 1e-8
    fw[1][:, :-1][m[:, 1:]] = 1e-8
    bw[1][:, 1:][m[:, :-1]] = 1e-8
    return Case(s, np.array([2, 3, 6]), fw, bw, np.full(s, 0.3), 'tiny ground gains')


@pytest.mark.parametrize('method', MARGIN_METHODS)
def test_eigenvalues_with_tiny_ground_gains_are_distinct_and_complete(method):
    case = cached_case(_tiny_ground_gains_case)
    formation = build(case)
    check_all(case, eigenvalue_failures(case, formation, method, 12)
              + margin_failures(case, formation, method))


@pytest.mark.parametrize('k0, b0', [(1.0, 1e8), (1e-14, 1.0)])
def test_auto_margin_of_a_platoon_with_an_end_reference_is_accurate(k0, b0):
    case = cached_case(Case, (20,), np.array([19]), [np.full(20, k0)], [np.full(20, k0)],
                       np.full(20, b0), f"platoon k0={k0} b0={b0}")
    check_all(case, margin_failures(case, build(case), 'auto'))


def test_auto_margin_of_random_gains_with_heavy_damping_is_accurate():
    case = cached_case(_random_case, (5, 4), 'x1+', 1e7)
    check_all(case, margin_failures(case, build(case), 'auto'))


def test_auto_margin_of_a_mistuned_platoon_with_nonuniform_damping_keeps_its_sign():
    # Reference at x1-, gains pointing away from it, damping varying along the platoon:
    # truly, if barely, stable (margin about 1e-29 by mpmath).
    n, k0, eps = 10, 1.0, 0.999
    damping = 0.2 * (1 + np.linspace(0, 1, n))
    case = cached_case(Case, (n,), 'x1-', [np.full(n, k0 + eps)], [np.full(n, k0 - eps)],
                       damping, 'mistuned x1- nonuniform damping')
    assert case.margin() > 0
    check_all(case, margin_failures(case, build(case), 'auto'))


@pytest.mark.parametrize('scale', [1e149, 1e-149, 1e200, 1e-300])
def test_hinfnorm_with_extreme_gain_scales(scale):
    # L = c L1 and b = sqrt(c) b1 give M(w) = c M1(w / sqrt(c)): gain g1 / c at sqrt(c) w1.
    # 1e+-149 keeps the gains (0.5 .. 2 times c) at the ends of lc.GAIN_RANGE, where the
    # value must be right; 1e200 and 1e-300 lie outside it and must be refused.
    unit = cached_case(_random_case, (4, 3), 'x1+', 0.5, seed=2)
    case = Case(unit.shape, 'x1+', [a * scale for a in unit.forward],
                [a * scale for a in unit.backward], unit.damping_full * math.sqrt(scale))
    gain, frequency = unit.hinf()
    result, warned, error = run(lambda: lc.hinfnorm(build(case)))
    low, high = lc.GAIN_RANGE
    if not (low <= 0.5 * scale and 2 * scale <= high):
        assert isinstance(error, ValueError) and 'GAIN_RANGE' in str(error), error
        return
    assert error is None and not warned, error
    assert abs(result.gain * scale / gain - 1) <= NORM_RTOL, \
        f"gain {result.gain!r}, expected {gain / scale!r} (the unit-scale peak / {scale})"
    assert result.frequency / math.sqrt(scale) == pytest.approx(frequency, rel=1e-6,
                                                                    abs=1e-12)


@pytest.mark.parametrize('k0', [1e-10, 1e-12])
@pytest.mark.parametrize('method', ['auto', 'slycot'])
def test_hinfnorm_of_a_stable_formation_with_a_tiny_margin_is_not_silently_inf(method, k0):
    # Margins 8e-12 and 8e-14: python-control's linfnorm is 4e-6 off at the first and
    # calls the second unstable (inf).
    case = cached_case(Case, (6,), 'x1+', [np.full(6, k0)], [np.full(6, k0)], np.full(6, 1.0),
                       f"tiny gains k0={k0}")
    assert 0 < case.margin() < 1e-10
    check_all(case, norm_failures(case, build(case), 'hinf', method))
