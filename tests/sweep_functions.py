"""Module-level functions for the sweep tests (worker processes must be able to import them)."""

import lattice_control as lc


def vehicle_count(n1, n2, references='x1+'):
    return {'N': lc.Lattice((n1, n2), references=references).N}


def laplacian_trace(n1, n2, k0):
    formation = lc.lattice_formation((n1, n2), k0=k0, b0=1.0)
    return float(formation.laplacian.diagonal().sum())


def failing(x):
    if x == 2:
        raise ValueError("bad x")
    return x


def blas_threads(x):
    """The BLAS thread limit a worker process runs with."""
    from threadpoolctl import threadpool_info
    return {'threads': max(info['num_threads'] for info in threadpool_info()
                           if info['user_api'] == 'blas')}


def final_error(lag, velocity):
    """The largest position error at t = 4 of a lagged platoon from a uniform initial state."""
    import numpy as np
    formation = lc.lattice_formation(4, k0=1.0, b0=0.8, velocity=velocity, lag=lag)
    response = lc.initial_response(formation, [0.0, 2.0, 4.0], 0.01)
    return {'error': float(np.abs(response.outputs[:, -1]).max())}
