"""lattice_control: stability margins, disturbance norms and responses of lattice formations.

An extension of python-control for N double-integrator vehicles whose information graph is a
D-dimensional lattice (Hao, Barooah and Mehta, "Stability margin scaling laws for distributed
formation control as a function of network structure").

Errors and warnings (:mod:`lattice_control.exceptions`; each subclasses a built-in)
    FormationTooLargeError, MethodNotApplicableError, ResponseTooLargeError,
    ResponseBoundError, MarginNoConvergence, LongRunWarning
Information graphs (:mod:`lattice_control.lattice`)
    Lattice, InformationGraph
Gains (:mod:`lattice_control.gains`)
    Gains, GraphGains, symmetric_gains, mistuned_gains, dirichlet_mistuned_gains,
    predecessor_gains, profile_gains, transfer_gains, GAIN_RANGE
Sparse formation model (:mod:`lattice_control.formation`)
    Formation, AxisOperator, lattice_formation
python-control systems (:mod:`lattice_control.statesp`)
    formation_to_ss, formation_ss, formation_model, FormationModel, FormationStateSpace,
    DENSE_MAX_STATES, DEFAULT_PADE_ORDER
Stability margin, the paper's Definition 1 (:mod:`lattice_control.stability`)
    stability_margin, least_stable_eigenvalues, StabilityMargin, MODE_SHAPE_MAX_NODES
Delay margins and the follow-up models' closed forms (:mod:`lattice_control.delays`)
    delay_margin, DelayMargin, mode_delay_margin, delay_margin_limit, rprv_roots,
    rprv_margin, lag_stability_threshold, critical_size
Disturbance norms of G_we (:mod:`lattice_control.sysnorm`)
    hinfnorm, HinfNorm, h2norm, H2Norm
Time responses (:mod:`lattice_control.timeresp`)
    initial_response, step_response, forced_response, random_initial_state,
    physical_positions, decay_horizon, MODAL_MAX_CONDITION, DENSE_AUTO_STATES,
    DENSE_AUTO_MAX_CONDITION, MAX_MEMORY_FRACTION, LONG_RUN_SECONDS, DEFAULT_GRID_SECONDS,
    pade_error, PadeError, PADE_WARN_RELATIVE
The paper's closed forms (:mod:`lattice_control.formulas`)
    theorem1_margin, corollary1_margin, theorem2_margin, corollary2_margin,
    dirichlet_symmetric_margin, dirichlet_mistuned_margin, asymmetric_margin_limit,
    hinf_growth_rate, predecessor_margin, predecessor_hinfnorm, predecessor_hinf_growth_rate,
    lemma_least_eigenvalue, lemma_margin, theorem3_eigenvalue,
    symmetric_axis_eigenvalues,
    symmetric_laplacian_eigenvalues, symmetric_laplacian_eigenvalue_min,
    symmetric_margin_exact
The PDE model (:mod:`lattice_control.pde`)
    PDEModel, pde_eigenvalues
Gain sensitivities (:mod:`lattice_control.sensitivity`)
    gain_sensitivity, GainSensitivity
Gain design beyond the paper (:mod:`lattice_control.design`)
    design_gains, GainDesign
Scaling studies of designs (:mod:`lattice_control.studies`)
    scaling_study, ScalingStudy
Parameter sweeps (:mod:`lattice_control.sweep`)
    sweep, SweepResult, grid_points
Fitted scaling laws (:mod:`lattice_control.fitting`)
    fitted_slope
A benchmark family with exactly known answers (:mod:`lattice_control.benchmarks`)
    benchmark, Benchmark, BENCHMARKS, BenchmarkMember, benchmark_sizes, export_benchmark,
    load_benchmark, LoadedBenchmark, check_solver, SolverCheck, BENCHMARK_SOLVERS
Plots (:mod:`lattice_control.plotting`; each returns a ``control.ControlPlot``)
    margin_plot, eigenvalue_plot, error_plot, hinf_plot, lattice_plot, mode_plot

Every analysis has python-control's shape, ``f(sys, *, method='auto', tol=..., rng=None,
**kwargs)``, and one method vocabulary: ``'structured'`` is the exact per-mode method of
separable formations in every analysis (``'exact'``, ``'modal'`` and ``'closed_form'``, its
former names, are aliases), beside ``'sparse'``, ``'dense'`` and an analysis' own.  Every
result is a number first: :class:`StabilityMargin` and :class:`H2Norm` are frozen ``float``
subclasses and :class:`HinfNorm` a ``(gain, frequency)`` tuple that acts as its gain, each
carrying the method that computed it.

Private cores, one a line.  The public modules above import them, and they import each
other and :mod:`~lattice_control.exceptions` only (never a public module); no import forms a
cycle, deferred ones included (``tests/test_layers.py``):

``_lattice``, ``_gains``, ``_formation``
    the model's classes: information graphs, gains (with ``symmetric_gains``), the Formation
    with its axis operators and model options
``_statespace``
    the dense ``StateSpace`` of a formation, its signal labels and its identity
``_resolve``
    the one resolver from a Formation or a StateSpace to the analysed model
``_dynamics``
    the vehicle and controller models: ``M(s)``, state matrices, modal decoupling
``_limits``
    every size limit (dense/sparse cut-offs) with its unit and reason
``_validation``
    argument checks, the method vocabulary and its aliases, ``tol``
``_spectral``
    relatively accurate 1-D axis spectra and closed-loop roots
``_separable``
    Kronecker-sum structure: axis spectra, smallest sums, Perron pairs, the rightmost order
``_modal``
    extrema of a per-mode quantity over the Kronecker-sum spectrum
``_modelroots``
    rightmost roots of the follow-up models: Newton-polished modes, delay collocation and
    the argument-principle count
``_delaymargin``
    delay margins: per-mode crossing frequencies, the pencil scan of coupled modes
``_eigensearch``
    the certified sparse search of the rightmost closed-loop eigenvalues
``_directed``
    closed-loop spectra of directed formations, block by strongly connected block
``_propagate``
    the time-response solvers, their growth bounds and the choice among them
``_axisproducts``
    per-axis (Kronecker) products on the lattice-shaped array
``_delaysteps``
    exact time responses of decoupled delay formations by the method of steps
``_pade``
    the H-infinity error of the Pade approximation of a delay
``_galerkin``
    the Galerkin discretisation of the PDE model
``_peaksearch``
    the frequency-peak search of the H-infinity norms and the one singular-triple routine
``_hinf``
    the H-infinity drivers of the paper's model: structured cases, sparse search, rescaling
``_h2``
    the exact H2 sums: Kronecker spectra, resolvent traces, selected inversion, Gramians
``_verdicts``
    stability verdicts before a norm: structure, dense certificate, the margin
``_modelnorms``
    H-infinity and H2 norms of the follow-up models
``_selinv``
    the diagonal of a sparse SPD inverse by selected inversion (nested dissection)
``_sensitivity``
    gradients of margin and norm, shared by sensitivity and design
``_gain_arrays``
    which entries of per-node gain arrays name an edge
``_gaindesign``
    ``GainDesign``, the result of a design
``_results``
    number-like frozen results
``_study``
    the studies' data (``Study``, ``Comparison``) of paper and literature
``_drawing``
    matplotlib drawing shared by the plots and the displays of responses
``_threads``, ``_progress``, ``_display``, ``_version``
    BLAS threads for small dense loops, tqdm bars, short and HTML displays, the version

Not star-imported: :mod:`lattice_control.paper` (the paper's experiments),
:mod:`lattice_control.figures` (their figures), :mod:`lattice_control.report` and
:mod:`lattice_control.cli` (the ``lattice-control`` command).

Examples
--------
>>> import lattice_control as lc
>>> sys = lc.formation_ss((6, 5), k0=0.01, b0=0.05)
>>> sys.ninputs, sys.noutputs, sys.nstates
(25, 25, 50)
"""

from .exceptions import *  # noqa: F401,F403
from .lattice import *  # noqa: F401,F403
from .gains import *  # noqa: F401,F403
from .formation import *  # noqa: F401,F403
from .statesp import *  # noqa: F401,F403
from .stability import *  # noqa: F401,F403
from .delays import *  # noqa: F401,F403
from .formulas import *  # noqa: F401,F403
from .pde import *  # noqa: F401,F403
from .sysnorm import *  # noqa: F401,F403
from .timeresp import *  # noqa: F401,F403
from .sweep import *  # noqa: F401,F403
from .fitting import *  # noqa: F401,F403
from .plotting import *  # noqa: F401,F403
from .sensitivity import *  # noqa: F401,F403
from .design import *  # noqa: F401,F403
from .studies import *  # noqa: F401,F403
from .benchmarks import *  # noqa: F401,F403
from ._version import __version__  # noqa: F401
