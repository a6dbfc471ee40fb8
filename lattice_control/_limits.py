"""Every size limit of lattice_control, with its unit and its reason, in one place.

A size limit is a cut-off on the size of a problem (states, vehicles, nodes, signals,
values, variables) at which a method changes (dense below, sparse or structured above) or
a request is refused.  The package reads each one from this module when it is called, so
changing (or, in tests, monkeypatching) a value here changes the behaviour everywhere.
Solver tuning (shift counts, retries, tolerances, seconds budgets) is not a size limit and
stays with its solver.  Public names are also importable from the modules that document
them (``lattice_control.DENSE_MAX_STATES`` and ``lattice_control.statesp.DENSE_MAX_STATES``
read this value).

=====================================  ============  ==========  ===============================
name                                   value         unit        exported by
=====================================  ============  ==========  ===============================
``DENSE_MAX_STATES``                   8192          states      statesp, ``lc``
``MODE_SHAPE_MAX_NODES``               10 000 000    nodes       stability, ``lc``
``MARGIN_AUTO_DENSE_STATES``           400           states
``MARGIN_RESCUE_DENSE_STATES``         1000          states
``DELAY_DENSE_MAX_VEHICLES``           16            vehicles
``DELAY_MARGIN_DENSE_VEHICLES``        64            vehicles
``NORM_DENSE_VEHICLES``                200           vehicles
``NORM_EXPLICIT_MAX_SIGNALS``          48            signals
``NORM_TRIDIAGONAL_LAPACK_NODES``      5000          nodes
``NORM_CERTIFY_MAX_STATES``            400           states
``NORM_BLOCK_ALL_MODES_NODES``         400           nodes
``NORM_DENSE_STABILITY_VEHICLES``      1024          vehicles
``H2_CLOSED_FORM_AXIS``                2048          nodes
``H2_SPECTRUM_MAX_LENGTH``             2^26          values
``H2_MAX_TERMS``                       2 * 10^9      values
``MODAL_ENUMERATE_MAX``                2 000 000     values
``MODAL_NEAREST_SUMS_MAX``             20 000 000    values
``DELAY_ENUMERATE_MAX``                4096          values
``DELAY_STABILITY_VEHICLES``           64            vehicles
``DELAY_SPARSE_STABILITY_VEHICLES``    1024          vehicles
``TIME_PADE_DENSE_VEHICLES``           48            vehicles
``DENSE_AUTO_STATES``                  800           states      timeresp, ``lc``
``TIME_DEFAULT_DENSE_STATES``          1000          states
``STEP_MAX_TRACE_VALUES``              2^28          values
``SENSITIVITY_AUTO_DENSE_VEHICLES``    300           vehicles
``SENSITIVITY_DENSE_MAX_VEHICLES``     2000          vehicles
``SENSITIVITY_DENSE_TRIPLE_STATES``    300           states
``DESIGN_SCAN_VEHICLES``               200           vehicles
``SLSQP_MAX_VARIABLES``                1200          variables
``STUDY_DENSE_CHECK_VEHICLES``         2000          vehicles
``EIGENVALUE_PLOT_ALL_STATES``         2000          states      plotting
``THUMBNAIL_MAX_NODES``                400           nodes
``THUMBNAIL_MAX_SIDE``                 40            nodes
``PANEL_MAX_OUTPUTS``                  5             signals
=====================================  ============  ==========  ===============================

:data:`LIMITS` maps each name to its unit and its reason (one line each).
"""

__all__ = []

#: Largest dense ``StateSpace`` (and dense ``A`` of any method): its A alone takes
#: ``8 n^2`` bytes, 512 MB at 8192 states.
DENSE_MAX_STATES = 8192
#: Largest lattice whose mode shape the exact margin builds (complex128: 160 MB).
MODE_SHAPE_MAX_NODES = 10_000_000
#: The margin's ``'auto'`` uses dense ``eig`` up to this many states when the structured
#: method does not apply: below it one LAPACK call beats a factorisation and ARPACK.
MARGIN_AUTO_DENSE_STATES = 400
#: A failed sparse margin search falls back to dense ``eig`` below this many states.
MARGIN_RESCUE_DENSE_STATES = 1000
#: The margin of a delay formation that does not decouple collocates the N-vehicle delay
#: equation densely up to this many vehicles (a matrix of 21 x 3N rows per solve).
DELAY_DENSE_MAX_VEHICLES = 16
#: The delay margin of a formation whose modes do not decouple scans the dense N x N pencil
#: of ``M(i omega)`` (4096 generalized eigenproblems, O(N^3) each) up to this many vehicles.
DELAY_MARGIN_DENSE_VEHICLES = 64
#: H-infinity scans of systems up to this many vehicles use a dense inverse and SVD.
NORM_DENSE_VEHICLES = 200
#: Restricted transfers with at most this many inputs or outputs are formed explicitly.
NORM_EXPLICIT_MAX_SIGNALS = 48
#: 1-D blocks longer than this use LAPACK ``zgttrf`` at the H-infinity scan points.
NORM_TRIDIAGONAL_LAPACK_NODES = 5000
#: H-infinity scans of systems with at most this many states are certified by the
#: Hamiltonian level-set test (one dense eigenproblem of twice this order per iteration).
NORM_CERTIFY_MAX_STATES = 400
#: 1-D blocks of structured H-infinity case (b) up to this long take every mode as a
#: candidate frequency (and 64 scan points); longer ones their 8 lowest.
NORM_BLOCK_ALL_MODES_NODES = 400
#: Norms of formations with uniform damping, a non-symmetrisable ``L`` and at most this many
#: vehicles first try the dense eigenvalues of ``L`` for stability (``O(N^3)``, about 2 s).
NORM_DENSE_STABILITY_VEHICLES = 1024
#: H2 axes longer than this use their closed-form spectrum or the resolvent-trace
#: recurrence instead of LAPACK's O(n^2) eigenvalues.
H2_CLOSED_FORM_AXIS = 2048
#: Longest axis whose full spectrum the H2 sum forms (8 bytes per eigenvalue).
H2_SPECTRUM_MAX_LENGTH = 1 << 26
#: The exact structured H2 sum of the follow-up models refuses beyond this many terms.
H2_MAX_TERMS = 2_000_000_000
#: Per-mode maxima over spectra with at most this many eigenvalues are enumerated (and
#: certified); larger spectra are sampled (:mod:`lattice_control._modal`).
MODAL_ENUMERATE_MAX = 2_000_000
#: The nearest-sum search forms the Kronecker sums of all axes but the longest up to this
#: many.
MODAL_NEAREST_SUMS_MAX = 20_000_000
#: Delayed structured formations with more eigenvalues have their per-mode peaks sampled
#: across the spectrum's interval, and their exact H2 quadrature is refused.
DELAY_ENUMERATE_MAX = 4096
#: Delay formations that do not decouple: the argument principle on the dense
#: ``det M(j w)`` establishes stability up to this many vehicles.
DELAY_STABILITY_VEHICLES = 64
#: Beyond ``DELAY_STABILITY_VEHICLES``, delay formations that do not decouple take their
#: stability from the sparse delay margin (sparse LU of ``M(s)`` at every contour point) up
#: to this many vehicles.
DELAY_SPARSE_STABILITY_VEHICLES = 1024
#: The Pade error of a delay formation whose modes do not decouple is computed densely up
#: to this many vehicles (N x N complex solves at every frequency of its grid).
TIME_PADE_DENSE_VEHICLES = 48
#: Time responses' ``'auto'`` hands well-conditioned formations up to this many states per
#: spatial coordinate, which the structured method cannot take, to python-control.
DENSE_AUTO_STATES = 800
#: Default time vectors are python-control's (dense eigendecomposition) up to this many
#: states, its rule applied to spectral bounds beyond.
TIME_DEFAULT_DENSE_STATES = 1000
#: Largest per-input ``step_response`` result (outputs x traces x times).
STEP_MAX_TRACE_VALUES = 1 << 28
#: Gain sensitivities' ``'auto'`` uses the dense solver up to this many vehicles.
SENSITIVITY_AUTO_DENSE_VEHICLES = 300
#: The dense sensitivity solver's limit: dense eig with left and right vectors, O(N^3).
SENSITIVITY_DENSE_MAX_VEHICLES = 2000
#: The singular triple of ``G(j w)`` for norm gradients comes from a dense SVD up to this
#: many states, above from one sparse LU and Lanczos.
SENSITIVITY_DENSE_TRIPLE_STATES = 300
#: Designs of formations up to this many vehicles scan the H-infinity norm at 48 points
#: instead of ``hinfnorm``'s 400.
DESIGN_SCAN_VEHICLES = 200
#: The design's ``'auto'`` uses SLSQP up to this many variables (its subproblem is dense).
SLSQP_MAX_VARIABLES = 1200
#: Studies check their smallest lattice against dense eigenvalues up to this many vehicles.
STUDY_DENSE_CHECK_VEHICLES = 2000
#: :func:`eigenvalue_plot` draws every eigenvalue up to this many states, else the 200
#: rightmost.
EIGENVALUE_PLOT_ALL_STATES = 2000
#: Largest lattice drawn as a thumbnail in displays (reference nodes included).
THUMBNAIL_MAX_NODES = 400
#: Longest axis drawn as a thumbnail (denser drawings are noise).
THUMBNAIL_MAX_SIDE = 40
#: Responses with up to this many outputs keep python-control's one panel per output.
PANEL_MAX_OUTPUTS = 5

#: ``name -> (unit, reason)`` for every limit above.
LIMITS = {
    'DENSE_MAX_STATES': (
        'states', "a dense A takes 8 n^2 bytes (512 MB at the limit); beyond, the sparse "
        "Formation is the model"),
    'MODE_SHAPE_MAX_NODES': (
        'nodes', "the lattice-shaped complex128 mode shape takes 16 bytes per node"),
    'MARGIN_AUTO_DENSE_STATES': (
        'states', "below it one dense eig is faster than a sparse factorisation and ARPACK"),
    'MARGIN_RESCUE_DENSE_STATES': (
        'states', "a failed sparse margin search can afford dense eig (refined and counted)"),
    'DELAY_DENSE_MAX_VEHICLES': (
        'vehicles', "the collocated delay equation is dense, (M + 1) 3N rows, O(N^3) per eig"),
    'DELAY_MARGIN_DENSE_VEHICLES': (
        'vehicles', "the pencil scan solves 4096 dense N x N generalized eigenproblems "
        "(about 40 s at 64 vehicles on two cores)"),
    'NORM_DENSE_VEHICLES': (
        'vehicles', "a dense inverse and SVD per frequency beats sparse LU below it"),
    'NORM_EXPLICIT_MAX_SIGNALS': (
        'signals', "few inputs or outputs: the restricted transfer is formed explicitly"),
    'NORM_TRIDIAGONAL_LAPACK_NODES': (
        'nodes', "long 1-D blocks need partial pivoting (zgttrf) to stay accurate"),
    'NORM_CERTIFY_MAX_STATES': (
        'states', "one dense Hamiltonian eigenproblem per level-set step costs less than "
        "the scan it certifies"),
    'NORM_BLOCK_ALL_MODES_NODES': (
        'nodes', "all modes of a short 1-D block cost less than the scan; a long one's few "
        "lowest carry its resonances"),
    'NORM_DENSE_STABILITY_VEHICLES': (
        'vehicles', "dense eig of L with error bounds (O(N^3)) beats the sparse margin search "
        "below it"),
    'H2_CLOSED_FORM_AXIS': (
        'nodes', "LAPACK's O(n^2) axis spectrum is slower than the closed form beyond it"),
    'H2_SPECTRUM_MAX_LENGTH': (
        'values', "the full axis spectrum takes 8 bytes per eigenvalue"),
    'H2_MAX_TERMS': (
        'values', "an exact sum of 2e9 terms takes about 10 s; beyond, the per-vehicle "
        "variance of a smaller formation is the answer"),
    'MODAL_ENUMERATE_MAX': (
        'values', "every eigenvalue evaluated (certified) costs O(N); beyond, sampling"),
    'MODAL_NEAREST_SUMS_MAX': (
        'values', "the sums of the other axes are held in memory, 8 bytes each"),
    'DELAY_ENUMERATE_MAX': (
        'values', "each delayed mode needs its own frequency grid and quadrature"),
    'DELAY_STABILITY_VEHICLES': (
        'vehicles', "the phase of det M(jw) winds with every mode: its grid grows with N"),
    'DELAY_SPARSE_STABILITY_VEHICLES': (
        'vehicles', "the sparse delay margin factors M(s) at up to 8192 contour points"),
    'TIME_PADE_DENSE_VEHICLES': (
        'vehicles', "N x N complex solves at every frequency of the Pade error grid"),
    'DENSE_AUTO_STATES': (
        'states', "dense expm per step is fast and accurate for small well-conditioned "
        "formations"),
    'TIME_DEFAULT_DENSE_STATES': (
        'states', "python-control's default time vector needs a dense eigendecomposition"),
    'STEP_MAX_TRACE_VALUES': (
        'values', "one trace per input makes outputs x inputs x times values (2 GB here)"),
    'SENSITIVITY_AUTO_DENSE_VEHICLES': (
        'vehicles', "below it dense eig with left and right vectors is faster than sparse"),
    'SENSITIVITY_DENSE_MAX_VEHICLES': (
        'vehicles', "dense eig with both eigenvector sets is O(N^3) in time, O(N^2) in memory"),
    'SENSITIVITY_DENSE_TRIPLE_STATES': (
        'states', "a dense SVD of M(w) is cheaper than ARPACK's setup below it"),
    'DESIGN_SCAN_VEHICLES': (
        'vehicles', "each design iteration scans the norm: a coarser scan, kept exact by the "
        "level-set certificate of small systems"),
    'SLSQP_MAX_VARIABLES': (
        'variables', "SLSQP's quadratic subproblem is dense, O(n^3) per iteration"),
    'STUDY_DENSE_CHECK_VEHICLES': (
        'vehicles', "the dense check of a study is O(N^3); beyond, the closed forms alone"),
    'EIGENVALUE_PLOT_ALL_STATES': (
        'states', "beyond it drawing every eigenvalue is slow and unreadable"),
    'THUMBNAIL_MAX_NODES': (
        'nodes', "a hand-written SVG of more nodes is large and unreadable"),
    'THUMBNAIL_MAX_SIDE': (
        'nodes', "more nodes along one axis draw as noise"),
    'PANEL_MAX_OUTPUTS': (
        'signals', "more than a few panels are unreadable; the envelope view replaces them"),
}

#: The units a limit may have.
UNITS = ('states', 'vehicles', 'nodes', 'signals', 'values', 'variables')


def forward(module, names):
    """A module ``__getattr__`` that reads `names` from here when they are looked up.

    Public modules keep documenting their limits under their public names
    (``statesp.DENSE_MAX_STATES``) without holding a copy that could disagree with this
    module: ``names`` maps a module's name to the name here.
    """
    def __getattr__(name):
        if name in names:
            return globals()[names[name]]
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    return __getattr__
