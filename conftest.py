"""Test-session setup shared by the doctests in lattice_control/ and the tests in tests/.

The CI machines have two cores shared with other work; multithreaded BLAS on them makes the
many small dense LAPACK calls of the tests up to 100x slower, so the test session runs
single-threaded BLAS unless the user has chosen otherwise.  (Library code never sets this.)
"""

import os

for _variable in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_variable, '1')
