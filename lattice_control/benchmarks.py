"""A scalable benchmark family with exactly known answers, for testing control software.

Benchmark collections for control and model reduction (SLICOT's benchmark library, COMPleib,
the MOR Wiki) ship fixed systems.  The formations here scale to any size, have as many
inputs and outputs as half their states (``m = p = n / 2``: one disturbance ``w[i]`` and one
position error ``e[i]`` per vehicle) and come with reference values that the package's
structured methods compute to a stated accuracy at any size: the stability margin and the
least stable eigenvalue, the H-infinity norm of ``G_we`` and its peak frequency, and the H2
norm.

Members
-------
The keys of :data:`BENCHMARKS`; a size is the number of states ``n = 2 N`` (``N`` vehicles).

``platoon_sym``
    1-D, symmetric gains, reference at ``x1+`` (the paper's margin figures: ``k0 = 0.01``,
    ``b0 = 0.5``).  Any even ``n >= 4``.
``platoon_overdamped``
    A 1-D platoon with weak coupling and heavy damping (``k0 = 0.001``, ``b0 = 5``): the
    margin ``~ pi^2 k0 / (4 b0 N^2)`` is below ``1e-8`` from ``n = 444`` on (``3.1e-9`` at
    ``n = 800``), while the system stays stable and its norms finite.
``lattice2d_sym``, ``lattice3d_sym``
    ``(k+1) x k`` and ``(k+1) x k x k`` lattices, symmetric gains (the README's ``k0 = 0.01``,
    ``b0 = 0.05``): ``n = 2 k^2`` (``lattice2d_sym_n1250_m625_p625`` is the 26 x 25 lattice)
    and ``n = 2 k^3``.
``lattice2d_underdamped``
    ``(k+1) x k``, symmetric, ``k0 = 1``, ``b0 = 0.05``: every mode is lightly damped
    (``Re s = -b0/2``) and the H-infinity peak is a resonance at ``w > 0``.
``lattice2d_mistuned``
    ``(k+1) x k``, Theorem 2 mistuning along ``x1`` (``eps = 0.001``): ``L`` is not
    symmetric.
``lattice2d_dirichlet``
    ``(k+2) x (k+2)`` with every face a reference face (``references='all'``), symmetric.
``platoon_dirichlet``
    1-D with references at both ends and the all-Dirichlet mistuning
    (:func:`~lattice_control.dirichlet_mistuned_gains`, ``eps = 0.001``).
``platoon_strong``
    1-D, strongly mistuned (``eps = k0 / 2``, gain ratio 3 along every edge): above the
    threshold ``eps > b0 sqrt(k0) / 2`` the H-infinity norm grows exponentially with ``N``
    (``6.8e3`` at 16 vehicles, ``1.9e8`` at 64, ``1.6e14`` at 128), and ``A`` is far from
    normal.  References are given up to ``n = 256``; the exported system exists at any
    size.

Every system is the formation's ``StateSpace`` of :func:`lattice_control.formation_ss`:
state ``[p; v]`` (positions, then velocities, vehicles in C order over the lattice with the
reference nodes skipped), ``A = [[0, I], [-L, -b0 I]]``, ``B = [0; I]``, ``C = [I, 0]``,
``D = 0``.

Reference values and their accuracy
-----------------------------------
``margin``, ``eigenvalue``
    :func:`lattice_control.stability_margin` with ``method='exact'``: ``lambda_min`` of
    ``L`` as the sum of the 1-D axis operators' least eigenvalues, each to a few ulps
    relative, and the root of ``s^2 + b0 s + lambda_min = 0`` without cancellation; stated
    relative accuracy ``1e-14``.
``hinf``, ``peak_frequency``
    :func:`lattice_control.hinfnorm` with ``method='structured'``.  Symmetric ``L``: the
    closed form ``1 / lambda_min`` (peak at ``w = 0``) or ``1 / (b0 sqrt(lambda_min -
    b0^2/4))`` at ``w^2 = lambda_min - b0^2/2``, accurate like ``lambda_min`` (``1e-14``).
    One non-symmetric axis: the norm of the 1-D block at the least eigenvalue of the other
    axes, maximised over ``w`` to ``tol = 1e-12``; stated accuracy ``1e-10`` (the frequency
    ``1e-7``), and ``certified`` says whether the Hamiltonian level-set test confirmed the
    global peak (1-D blocks of up to 200 vehicles).
``h2``
    :func:`lattice_control.h2norm` with ``method='structured'``: the modal sum
    ``sum 1 / (2 b0 lambda_i)`` over the Kronecker spectrum of ``L`` (symmetric), or small
    Lyapunov equations of the 1-D blocks (one non-symmetric axis, dense Bartels-Stewart,
    whose error grows with the non-normality of the block); stated accuracy ``1e-12`` for
    the modal sum and ``1e-8`` for the Lyapunov blocks.  Where the blocks exceed the
    structured method's budget (``lattice2d_mistuned`` above ``n = 99458``, ``k = 223``)
    the value is None and ``method`` says why.

For ``platoon_strong`` the references were checked against mpmath at 40 digits beyond the
conditioning of the gain ratios: margin, H-infinity and H2 norms at ``n = 16, 32, 64`` (to
``1e-14``); the gain at the reference frequency, and that it is a local maximum, at
``n = 128`` and ``256`` (to ``2e-15`` and ``6e-15``); the H2 norm at ``n = 256`` from the
eigenvectors of the symmetrised ``L`` (to ``3.1e-9``: the Lyapunov blocks' error, within
the stated ``1e-8``).  At ``n = 256`` the level-set test cannot certify the peak
(``eps * gain * ||L|| > 1e-6``): ``certified`` is False there.

Files
-----
:func:`export_benchmark` writes ``NAME_nN_mM_pP.{A,B,C,D}.mtx`` (MatrixMarket coordinate
files, 17 significant digits, so that reading back gives the identical doubles) or one
``NAME_nN_mM_pP.mat`` (MATLAB, sparse ``A``, ``B``, ``C``, ``D``), and a JSON sidecar
``NAME_nN_mM_pP.json`` with the parameters, the reference values, how each was computed, its
stated accuracy and the package versions.  :func:`load_benchmark` reads either back.

Regression runner
-----------------
:func:`check_solver` runs a solver (``control.norm(sys, 'inf')``, ``control.norm(sys, 2)``,
``control.poles``, or any callable) on the ``control.StateSpace`` built from the files read
back, for a series of sizes, in a child process with a time limit, and reports the relative
error against the reference and the time per call, stopping the series at the first call
that exceeds the time budget.  The result prints as a table for a bug report
(:meth:`SolverCheck.table`) and as JSON (:meth:`SolverCheck.to_json`).

Examples
--------
The 11 x 10 member: its reference margin against dense ``eig`` of the matrices read back:

>>> import tempfile
>>> import numpy as np
>>> import lattice_control as lc
>>> folder = tempfile.mkdtemp()
>>> stem = lc.export_benchmark('lattice2d_sym', 200, folder)
>>> stem.name
'lattice2d_sym_n200_m100_p100'
>>> loaded = lc.load_benchmark(stem)
>>> margin = -np.linalg.eigvals(loaded.A.toarray()).real.max()
>>> bool(np.isclose(margin, loaded.references['margin']['value'], rtol=1e-10))
True
"""

import dataclasses
import json
import math
import multiprocessing
import pathlib
import platform
import tempfile
import time
import warnings

import numpy as np
import scipy.io
import scipy.sparse as sp

from ._version import __version__
from .formation import Formation, lattice_formation
from .gains import dirichlet_mistuned_gains, symmetric_gains
from .lattice import Lattice
from .stability import stability_margin
from .sysnorm import h2norm, hinfnorm

__all__ = ['BENCHMARKS', 'BenchmarkMember', 'Benchmark', 'LoadedBenchmark', 'SolverCheck',
           'benchmark', 'benchmark_sizes', 'export_benchmark', 'load_benchmark',
           'check_solver', 'BENCHMARK_SOLVERS']

#: Relative accuracy stated for each reference (see the module docstring).
_RTOL = {'margin': 1e-14, 'eigenvalue': 1e-14, 'hinf_closed_form': 1e-14,
         'hinf_search': 1e-10, 'frequency_search': 1e-7, 'h2': 1e-12,
         'h2_lyapunov': 1e-8}

#: ``tol`` of the structured H-infinity search (one non-symmetric axis).
_HINF_TOL = 1e-12

#: Significant digits written to MatrixMarket files: 17 round-trip every double.
_MTX_PRECISION = 17

_FORMATS = ('mtx', 'mat')


@dataclasses.dataclass(frozen=True)
class BenchmarkMember:
    """One member of the family: a formation recipe whose size is the number of states.

    Attributes
    ----------
    name : str
    ndim : int
        Lattice dimension D.
    gains : {'symmetric', 'mistuned', 'dirichlet_mistuned'}
    k0, b0, eps : float
    references : {'x1+', 'all'}
    max_states : int or None
        Largest ``n`` with reference values (None: any ``n``).
    description : str
    """

    name: str
    ndim: int
    gains: str
    k0: float
    b0: float
    eps: float
    references: str
    description: str
    max_states: int = None

    def vehicles_per_axis(self, n):
        """``k`` with ``n = 2 k^D``, or None when `n` is not a size of this member."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
            return None
        k = round((n / 2) ** (1 / self.ndim))
        for candidate in (k - 1, k, k + 1):
            if candidate >= 2 and 2 * candidate ** self.ndim == n:
                return candidate
        return None

    def shape(self, n):
        """The lattice shape of the member with `n` states."""
        k = self._check_size(n)
        if self.references == 'all':
            return (k + 2,) * self.ndim
        return (k + 1,) + (k,) * (self.ndim - 1)

    def _check_size(self, n):
        k = self.vehicles_per_axis(n)
        if k is None:
            raise ValueError(
                f"n must be a number of states of {self.name}, 2 k^{self.ndim} with an "
                f"integer k >= 2 (nearest: {_nearest_text(self, n)}), got n={n!r}")
        if self.max_states is not None and n > self.max_states:
            raise ValueError(
                f"n must be at most {self.max_states} for {self.name} (the largest size "
                f"whose reference values are certified), got n={n}")
        return k

    def formation(self, n):
        """The :class:`~lattice_control.Formation` with `n` states."""
        shape = self.shape(n)
        if self.gains == 'dirichlet_mistuned':
            lattice = Lattice(shape, references=self.references)
            return Formation(lattice, dirichlet_mistuned_gains(lattice, self.k0, self.b0,
                                                               self.eps))
        if self.gains == 'symmetric' and self.references == 'all':
            lattice = Lattice(shape, references='all')
            return Formation(lattice, symmetric_gains(lattice, self.k0, self.b0))
        return lattice_formation(shape, k0=self.k0, b0=self.b0, eps=self.eps,
                                 references=self.references)

    def parameters(self):
        """The member's parameters, as written to the sidecar."""
        return {'ndim': self.ndim, 'gains': self.gains, 'k0': self.k0, 'b0': self.b0,
                'eps': self.eps, 'references': self.references}


def _nearest_text(member, n):
    try:
        target = float(n)
    except (TypeError, ValueError):
        target = 8.0
    k = max(2, int((max(target, 8.0) / 2) ** (1 / member.ndim)))
    sizes = [2 * j ** member.ndim for j in (k, k + 1)]
    return ' or '.join(map(str, sizes))


BENCHMARKS = {member.name: member for member in [
    BenchmarkMember('platoon_sym', 1, 'symmetric', 0.01, 0.5, 0.0, 'x1+',
                    "1-D platoon, symmetric gains (the paper's margin figures)"),
    BenchmarkMember('platoon_overdamped', 1, 'symmetric', 0.001, 5.0, 0.0, 'x1+',
                    "1-D platoon, weak symmetric gains, heavy damping: margin below 1e-8 "
                    "from n = 444"),
    BenchmarkMember('lattice2d_sym', 2, 'symmetric', 0.01, 0.05, 0.0, 'x1+',
                    "(k+1) x k lattice, symmetric gains (the README's example)"),
    BenchmarkMember('lattice3d_sym', 3, 'symmetric', 0.01, 0.05, 0.0, 'x1+',
                    "(k+1) x k x k lattice, symmetric gains"),
    BenchmarkMember('lattice2d_underdamped', 2, 'symmetric', 1.0, 0.05, 0.0, 'x1+',
                    "(k+1) x k lattice, symmetric, lightly damped: resonant H-infinity peak"),
    BenchmarkMember('lattice2d_mistuned', 2, 'mistuned', 0.01, 0.05, 0.001, 'x1+',
                    "(k+1) x k lattice, Theorem 2 mistuning along x1"),
    BenchmarkMember('lattice2d_dirichlet', 2, 'symmetric', 0.01, 0.05, 0.0, 'all',
                    "(k+2) x (k+2) lattice, every face a reference face, symmetric gains"),
    BenchmarkMember('platoon_dirichlet', 1, 'dirichlet_mistuned', 0.01, 0.05, 0.001, 'all',
                    "1-D platoon, references at both ends, all-Dirichlet mistuning"),
    BenchmarkMember('platoon_strong', 1, 'mistuned', 0.01, 0.05, 0.005, 'x1+',
                    "1-D platoon, strongly mistuned (gain ratio 3): exponential H-infinity "
                    "growth", max_states=256),
]}


def _member(name):
    if name not in BENCHMARKS:
        raise ValueError(f"Unknown benchmark {name!r}; valid options are "
                         + ', '.join(repr(key) for key in BENCHMARKS))
    return BENCHMARKS[name]


def benchmark_sizes(name, n_min, n_max, ratio=2.0):
    """Sizes (numbers of states) of member `name` from `n_min` to `n_max`, about `ratio` apart.

    Each is the valid size nearest to ``n_min ratio^j``; duplicates are dropped.

    Examples
    --------
    >>> import lattice_control as lc
    >>> lc.benchmark_sizes('lattice2d_sym', 100, 2000)
    [98, 200, 392, 800, 1568]
    >>> lc.benchmark_sizes('platoon_sym', 100, 800)
    [100, 200, 400, 800]
    """
    member = _member(name)
    if not ratio > 1:
        raise ValueError(f"ratio must be > 1, got ratio={ratio!r}")
    sizes, target = [], float(n_min)
    while target <= n_max * (1 + 1e-12):
        k = max(2, round((target / 2) ** (1 / member.ndim)))
        n = 2 * k ** member.ndim
        if n_min <= n * ratio ** 0.5 and n <= n_max and n not in sizes:
            sizes.append(n)
        target *= ratio
    return sizes


def _versions():
    import control
    import scipy

    versions = {'lattice_control': __version__, 'python-control': control.__version__,
                'numpy': np.__version__, 'scipy': scipy.__version__,
                'python': platform.python_version()}
    try:
        import slycot
        versions['slycot'] = slycot.__version__
    except ImportError:
        versions['slycot'] = None
    return versions


class Benchmark:
    """One member at one size: its sparse matrices and its reference values.

    Attributes
    ----------
    name : str
        The member's name.
    stem : str
        ``NAME_nN_mM_pP``, the file name without extension.
    n, m, p : int
        States, inputs and outputs.
    formation : Formation
    parameters : dict
        The member's parameters and the lattice shape.
    references : dict
        ``margin``, ``eigenvalue``, ``hinf``, ``peak_frequency`` and ``h2``, each a dict with
        ``value``, ``method`` (how it was computed), ``rtol`` (the stated relative accuracy)
        and, for ``hinf``, ``certified``.  Computed on first use.
    """

    def __init__(self, name, n):
        self.member = _member(name)
        self.name = name
        self.shape = self.member.shape(n)
        self.formation = self.member.formation(n)
        self.n = 2 * self.formation.N
        self.m = self.p = self.formation.N
        self.stem = f"{name}_n{self.n}_m{self.m}_p{self.p}"
        self.parameters = self.member.parameters() | {'shape': list(self.shape)}
        self._references = None

    def __repr__(self):
        return (f"<Benchmark {self.stem}: {' x '.join(map(str, self.shape))} lattice, "
                f"{self.formation.N} vehicles>")

    def matrices(self):
        """Sparse ``A, B, C, D`` (CSR) of the formation's ``StateSpace``."""
        N = self.formation.N
        A = self.formation.state_matrix().tocsr()
        identity = sp.identity(N, format='csr')
        B = sp.vstack([sp.csr_array((N, N)), identity], format='csr')
        C = sp.hstack([identity, sp.csr_array((N, N))], format='csr')
        D = sp.csr_array((N, N))
        return A, B, C, D

    @property
    def references(self):
        if self._references is None:
            self._references = _references(self.formation, self.member.gains == 'symmetric')
        return self._references


def _references(formation, symmetric):
    margin = stability_margin(formation, method='exact')
    hinf = hinfnorm(formation, method='structured', tol=_HINF_TOL)
    try:
        h2 = float(h2norm(formation, method='structured'))
        h2_reason = None
    except ValueError as exc:
        # Beyond the structured method's budget (many 1-D Lyapunov blocks): no reference.
        h2, h2_reason = None, str(exc).splitlines()[0]
    exact = ("stability_margin(method='exact'): lambda_min of L as the sum of the 1-D axis "
             "operators' least eigenvalues (a few ulps relative) and the root of "
             "s^2 + b0 s + lambda_min without cancellation")
    if symmetric:
        how = ("hinfnorm(method='structured'), symmetric L: closed form 1/lambda_min at w = 0 "
               "or 1/(b0 sqrt(lambda_min - b0^2/4)) at w^2 = lambda_min - b0^2/2")
        gain_rtol = frequency_rtol = _RTOL['hinf_closed_form']
    else:
        how = (f"hinfnorm(method='structured', tol={_HINF_TOL:g}), one non-symmetric axis: "
               "the 1-D block at the least eigenvalue of the other axes, maximised over w "
               "(scan, Brent on the analytic derivative"
               + (", Hamiltonian level-set certificate)" if hinf.certified else
                  "; not certified by the level-set test)"))
        gain_rtol, frequency_rtol = _RTOL['hinf_search'], _RTOL['frequency_search']
    h2_how = ("h2norm(method='structured'): sum of 1/(2 b0 lambda_i) over the Kronecker "
              "spectrum of L" if symmetric else
              "h2norm(method='structured'): Lyapunov equations of the 1-D blocks over the "
              "spectrum of the symmetric axes")
    return {
        'margin': {'value': margin.margin, 'method': exact, 'rtol': _RTOL['margin']},
        'eigenvalue': {'value': [margin.eigenvalue.real, margin.eigenvalue.imag],
                       'method': exact, 'rtol': _RTOL['eigenvalue']},
        'hinf': {'value': float(hinf.gain), 'method': how, 'rtol': gain_rtol,
                 'certified': bool(hinf.certified)},
        'peak_frequency': {'value': float(hinf.frequency), 'method': how,
                           'rtol': frequency_rtol},
        'h2': ({'value': h2, 'method': h2_how,
                'rtol': _RTOL['h2'] if symmetric else _RTOL['h2_lyapunov']}
               if h2_reason is None
               else {'value': None, 'method': f"not available: {h2_reason}", 'rtol': None}),
    }


def benchmark(name, n):
    """Member `name` of the family with `n` states.

    Parameters
    ----------
    name : str
        A key of :data:`BENCHMARKS`.
    n : int
        Number of states, ``2 N`` (``2 k^D`` for the member's lattices).

    Returns
    -------
    Benchmark

    Raises
    ------
    ValueError
        For an unknown `name` or an `n` that is not a size of the member (the message names
        the nearest ones).

    Examples
    --------
    >>> import lattice_control as lc
    >>> b = lc.benchmark('lattice2d_sym', 1250)
    >>> b.stem, b.shape
    ('lattice2d_sym_n1250_m625_p625', (26, 25))
    >>> b.references['hinf']['value'] == lc.hinfnorm(b.formation).gain
    True
    """
    return Benchmark(name, n)


def _stem_paths(stem, fmt):
    if fmt == 'mat':
        return [stem.with_name(stem.name + '.mat')]
    return [stem.with_name(f"{stem.name}.{key}.mtx") for key in 'ABCD']


def export_benchmark(name, n, out, format='mtx'):
    """Write member `name` with `n` states to folder `out`: matrices and a JSON sidecar.

    Parameters
    ----------
    name : str
    n : int
    out : str or pathlib.Path
        Folder, created if missing.
    format : {'mtx', 'mat'}, optional
        MatrixMarket files ``STEM.A.mtx`` .. ``STEM.D.mtx`` (``scipy.io.mmwrite``, 17
        significant digits) or one ``STEM.mat`` (``scipy.io.savemat``, sparse matrices).

    Returns
    -------
    pathlib.Path
        ``out / STEM`` without extension (``STEM = NAME_nN_mM_pP``); pass it to
        :func:`load_benchmark`.

    Examples
    --------
    >>> import tempfile
    >>> import lattice_control as lc
    >>> stem = lc.export_benchmark('platoon_sym', 8, tempfile.mkdtemp(), format='mat')
    >>> sorted(path.name for path in stem.parent.iterdir())
    ['platoon_sym_n8_m4_p4.json', 'platoon_sym_n8_m4_p4.mat']
    """
    if format not in _FORMATS:
        raise ValueError(f"Unknown value {format!r} for format; valid options are "
                         + ', '.join(repr(name) for name in _FORMATS))
    bench = Benchmark(name, n)
    folder = pathlib.Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / bench.stem
    A, B, C, D = bench.matrices()
    if format == 'mat':
        scipy.io.savemat(_stem_paths(stem, 'mat')[0],
                         {'A': A.tocsc(), 'B': B.tocsc(), 'C': C.tocsc(), 'D': D.tocsc()},
                         do_compression=True, oned_as='column')
    else:
        for path, matrix in zip(_stem_paths(stem, 'mtx'), (A, B, C, D)):
            scipy.io.mmwrite(path, sp.coo_matrix(matrix), precision=_MTX_PRECISION,
                             comment=f"{bench.stem}: see {bench.stem}.json")
    sidecar = {
        'name': bench.name, 'stem': bench.stem, 'format': format,
        'n': bench.n, 'm': bench.m, 'p': bench.p,
        'description': bench.member.description,
        'parameters': bench.parameters,
        'model': ("state [p; v] (positions, then velocities; vehicles in C order over the "
                  "lattice, reference nodes skipped), A = [[0, I], [-L, -b0 I]], B = [0; I], "
                  "C = [I, 0], D = 0; inputs w[i], outputs e[i]"),
        'files': [path.name for path in _stem_paths(stem, format)],
        'references': bench.references,
        'versions': _versions(),
    }
    stem.with_name(bench.stem + '.json').write_text(json.dumps(sidecar, indent=1) + '\n')
    return stem


@dataclasses.dataclass
class LoadedBenchmark:
    """Matrices and sidecar read back by :func:`load_benchmark`.

    Attributes
    ----------
    A, B, C, D : scipy.sparse.csr_array
    sidecar : dict
        The JSON sidecar (parameters, ``references``, versions).
    """

    A: object
    B: object
    C: object
    D: object
    sidecar: dict

    @property
    def references(self):
        return self.sidecar['references']

    def to_ss(self):
        """A dense ``control.StateSpace`` of the matrices (python-control densifies anyway)."""
        import control
        return control.ss(*(matrix.toarray() for matrix in (self.A, self.B, self.C, self.D)))


def load_benchmark(path):
    """Read an exported benchmark back: its sparse matrices and its sidecar.

    Parameters
    ----------
    path : str or pathlib.Path
        The stem returned by :func:`export_benchmark`, its ``.json`` sidecar or any of its
        matrix files.

    Returns
    -------
    LoadedBenchmark

    Examples
    --------
    Reading back gives the identical doubles:

    >>> import tempfile
    >>> import lattice_control as lc
    >>> stem = lc.export_benchmark('platoon_strong', 20, tempfile.mkdtemp())
    >>> loaded = lc.load_benchmark(stem)
    >>> A = lc.benchmark('platoon_strong', 20).matrices()[0]
    >>> (loaded.A != A).nnz, loaded.sidecar['n']
    (0, 20)
    """
    path = pathlib.Path(path)
    name = path.name
    for suffix in ('.json', '.mat', '.A.mtx', '.B.mtx', '.C.mtx', '.D.mtx'):
        if name.endswith(suffix):
            name = name[:-len(suffix)]
            break
    stem = path.with_name(name)
    sidecar_path = stem.with_name(name + '.json')
    if not sidecar_path.exists():
        raise FileNotFoundError(f"path must name an exported benchmark (its sidecar "
                                f"{sidecar_path} was not found), got {str(path)!r}")
    sidecar = json.loads(sidecar_path.read_text())
    if sidecar.get('format') == 'mat':
        data = scipy.io.loadmat(_stem_paths(stem, 'mat')[0])
        matrices = [sp.csr_array(data[key]) for key in 'ABCD']
    else:
        matrices = [sp.csr_array(scipy.io.mmread(file)) for file in _stem_paths(stem, 'mtx')]
    return LoadedBenchmark(*matrices, sidecar)


# -- the regression runner -------------------------------------------------------------------

def _margin_of_poles(poles):
    return -float(np.max(np.real(poles)))


#: Named solvers of :func:`check_solver`: ``(what runs, the reference it is compared with)``.
BENCHMARK_SOLVERS = {
    'hinf': ("control.norm(sys, 'inf')", 'hinf'),
    'h2': ('control.norm(sys, 2)', 'h2'),
    'poles': ('control.poles(sys), margin -max Re', 'margin'),
    'linfnorm': ('control.linfnorm(sys)[0]', 'hinf'),
}


def _named_solver(name):
    import control
    if name == 'hinf':
        return lambda sys: control.norm(sys, 'inf')
    if name == 'h2':
        return lambda sys: control.norm(sys, 2)
    if name == 'poles':
        return lambda sys: _margin_of_poles(control.poles(sys))
    return lambda sys: control.linfnorm(sys)[0]


def _child(connection, stem, solver):
    """Load the benchmark, build the StateSpace, report, run the solver, report."""
    try:
        sys = load_benchmark(stem).to_ss()
        function = _named_solver(solver) if isinstance(solver, str) else solver
        connection.send(('loaded', None))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            start = time.perf_counter()
            value = function(sys)
            seconds = time.perf_counter() - start
        messages = sorted({str(w.message).splitlines()[0] for w in caught})
        connection.send(('done', (complex(value), seconds, messages)))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent, which decides
        text = str(exc).splitlines()[0] if str(exc) else ''
        connection.send(('error', f"{type(exc).__name__}: {text}" if text
                         else type(exc).__name__))
    finally:
        connection.close()


def _run_isolated(stem, solver, time_budget):
    """``(value, seconds, messages, status)`` of one call in a child process."""
    methods = multiprocessing.get_all_start_methods()
    context = multiprocessing.get_context('fork' if 'fork' in methods else 'spawn')
    parent, child = context.Pipe(duplex=False)
    process = context.Process(target=_child, args=(child, str(stem), solver), daemon=True)
    process.start()
    child.close()
    try:
        # Loading and densifying are not timed; the call is, with the budget as its limit.
        if not parent.poll(max(600.0, 20 * time_budget)):
            return None, None, [], 'loading timed out'
        kind, payload = parent.recv()
        if kind == 'error':
            return None, None, [], payload
        start = time.perf_counter()
        if not parent.poll(time_budget):
            return None, time.perf_counter() - start, [], 'timeout'
        kind, payload = parent.recv()
        if kind == 'error':
            return None, time.perf_counter() - start, [], payload
        value, seconds, messages = payload
        return value, seconds, messages, 'ok'
    except EOFError:
        return None, None, [], f"the child process died (exit code {process.exitcode})"
    finally:
        if process.is_alive():
            process.kill()
        process.join()
        parent.close()


def _relative_error(value, reference):
    if value is None:
        return None
    value = complex(value)
    if value.imag != 0 or not math.isfinite(value.real):
        return math.inf
    return abs(value.real - reference) / abs(reference)


@dataclasses.dataclass
class SolverCheck:
    """The result of :func:`check_solver`: one row per size.

    Attributes
    ----------
    name : str
        The member.
    solver : str
        What was run.
    quantity : str
        The reference it was compared with (``'hinf'``, ``'h2'`` or ``'margin'``).
    time_budget : float
    rows : list of dict
        ``n``, ``m``, ``p``, ``reference``, ``value``, ``rel_error``, ``seconds``,
        ``status`` (``'ok'``, ``'timeout'`` or an error message) and ``warnings``.
    versions : dict
    """

    name: str
    solver: str
    quantity: str
    time_budget: float
    rows: list
    versions: dict

    def table(self):
        """The result as a plain-text table, with the versions, for a bug report."""
        lines = [f"benchmark {self.name}, solver {self.solver}, reference {self.quantity}, "
                 f"time budget {self.time_budget:g} s",
                 ', '.join(f"{key} {value}" for key, value in self.versions.items())]
        header = f"{'n':>7} {'m':>6} {'p':>6} {'reference':>14} {'computed':>14} " \
                 f"{'rel. error':>10} {'time [s]':>9}  note"
        lines += [header, '-' * len(header)]
        for row in self.rows:
            value = '' if row['value'] is None else f"{row['value']:.8g}"
            error = '' if row['rel_error'] is None else f"{row['rel_error']:.2e}"
            seconds = '' if row['seconds'] is None else f"{row['seconds']:.3g}"
            if row['status'] == 'timeout':
                seconds = f">{self.time_budget:g}"
            note = '' if row['status'] == 'ok' else row['status']
            if row['warnings']:
                note = '; '.join(filter(None, [note] + row['warnings']))
            reference = '' if row['reference'] is None else f"{row['reference']:.8g}"
            lines.append(f"{row['n']:>7} {row['m']:>6} {row['p']:>6} "
                         f"{reference:>14} {value:>14} {error:>10} {seconds:>9}  "
                         f"{note}".rstrip())
        return '\n'.join(lines)

    def to_json(self):
        """The result as a JSON string."""
        record = dataclasses.asdict(self)
        return json.dumps(record, default=lambda value: None if value is None else str(value))

    def __str__(self):
        return self.table()


def check_solver(name, solver, sizes, time_budget=60.0, *, quantity=None, folder=None,
                 progress=None):
    """Run `solver` on member `name` at each size and compare it with the reference.

    Each size is exported (MatrixMarket) and read back, and the solver runs on the
    ``control.StateSpace`` of the matrices read back, in a child process: a call that takes
    longer than `time_budget` is stopped and reported, and so is an exception.  The series
    stops after the first call that exceeds the budget.

    Parameters
    ----------
    name : str
        A member of :data:`BENCHMARKS`.
    solver : str or callable
        A key of :data:`BENCHMARK_SOLVERS` (``'hinf'``: ``control.norm(sys, 'inf')``, ``'h2'``:
        ``control.norm(sys, 2)``, ``'poles'``: ``control.poles(sys)``, compared through the
        margin ``-max Re``, ``'linfnorm'``), or a function of a ``control.StateSpace``
        returning a number (with `quantity`; picklable where processes are spawned).
    sizes : sequence of int
        Numbers of states, each a size of the member (:func:`benchmark_sizes`).
    time_budget : float, optional
        Seconds one call may take (default 60).
    quantity : {'hinf', 'h2', 'margin'}, optional
        The reference a callable's result is compared with.
    folder : str or pathlib.Path, optional
        Where the files are written (default: a temporary folder, removed afterwards).
    progress : callable, optional
        Called with each row as it is finished (the command line prints them).

    Returns
    -------
    SolverCheck

    Examples
    --------
    >>> import lattice_control as lc
    >>> check = lc.check_solver('platoon_sym', 'poles', [8, 16], time_budget=30)
    >>> [row['status'] for row in check.rows], max(row['rel_error'] for row in check.rows) < 1e-8
    (['ok', 'ok'], True)
    """
    member = _member(name)
    if isinstance(solver, str):
        if solver not in BENCHMARK_SOLVERS:
            raise ValueError(f"Unknown value {solver!r} for solver; valid options are "
                             + ', '.join(repr(key) for key in BENCHMARK_SOLVERS))
        description, default_quantity = BENCHMARK_SOLVERS[solver]
        quantity = quantity or default_quantity
    elif callable(solver):
        if quantity is None:
            raise ValueError("quantity must be given for a callable solver: one of 'hinf', "
                             "'h2', 'margin'")
        description = getattr(solver, '__qualname__', repr(solver))
    else:
        raise TypeError(f"solver must be a name or a callable, got {type(solver).__name__}")
    if quantity not in ('hinf', 'h2', 'margin'):
        raise ValueError(f"Unknown value {quantity!r} for quantity; valid options are "
                         "'hinf', 'h2', 'margin'")
    if not (isinstance(time_budget, (int, float)) and time_budget > 0
            and math.isfinite(time_budget)):
        raise ValueError(f"time_budget must be a positive number of seconds, got "
                         f"{time_budget!r}")
    sizes = list(sizes)
    for n in sizes:
        member._check_size(n)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        target = pathlib.Path(folder) if folder is not None else pathlib.Path(scratch)
        for n in sizes:
            stem = export_benchmark(name, n, target)
            sidecar = load_benchmark(stem).sidecar
            reference = sidecar['references'][quantity]['value']
            if reference is None:
                rows.append({'n': sidecar['n'], 'm': sidecar['m'], 'p': sidecar['p'],
                             'reference': None, 'value': None, 'rel_error': None,
                             'seconds': None, 'warnings': [],
                             'status': sidecar['references'][quantity]['method']})
                if progress is not None:
                    progress(rows[-1])
                continue
            value, seconds, messages, status = _run_isolated(stem, solver, time_budget)
            if status == 'ok' and seconds > time_budget:
                status = 'over the time budget'
            real = None if value is None else (value.real if value.imag == 0 else value)
            row = {'n': sidecar['n'], 'm': sidecar['m'], 'p': sidecar['p'],
                   'reference': reference, 'value': real,
                   'rel_error': _relative_error(value, reference), 'seconds': seconds,
                   'status': status, 'warnings': messages}
            rows.append(row)
            if progress is not None:
                progress(row)
            if status in ('timeout', 'over the time budget'):
                break
    return SolverCheck(name, description, quantity, float(time_budget), rows, _versions())
