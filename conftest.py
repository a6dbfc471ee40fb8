"""Test-session setup shared by the doctests in lattice_control/ and the tests in tests/.

The session runs with the BLAS threads a user gets (no thread variables are set here): the
library limits the threads itself around its loops of small dense problems
(:mod:`lattice_control._threads`), and tests/test_threads.py checks that this keeps such
analyses from being slower with the default threads than with one.
"""
