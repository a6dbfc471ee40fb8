"""Fitted scaling laws (lattice_control.fitting)."""

import numpy as np
import pytest

import lattice_control as lc


def test_power_law_and_exponential_rate_are_recovered_from_noisy_data():
    rng = np.random.default_rng(1234)
    N = np.geomspace(10, 1e6, 12)
    noise = np.exp(rng.normal(0, 1e-3, N.size))
    assert lc.fitted_slope(N, 7 * N ** -0.5 * noise) == pytest.approx(-0.5, abs=5e-3)
    n1 = np.arange(10, 130, 10.0)
    assert lc.fitted_slope(n1, 2 * np.exp(0.2137 * n1) * noise, scale='semilog') == \
        pytest.approx(0.2137, abs=5e-4)
    # The tail fits only the last points: a law that changes regime is fitted where it holds.
    y = np.where(N < 1e3, 1.0, N / 1e3)
    assert lc.fitted_slope(N, y, tail=4) == pytest.approx(1.0, rel=1e-12)


def test_fitted_slope_rejects_bad_input():
    with pytest.raises(ValueError, match="Unknown value 'log' for scale"):
        lc.fitted_slope([1, 2], [1, 2], scale='log')
    with pytest.raises(ValueError, match="x and y must be 1-D of equal length >= 2"):
        lc.fitted_slope([1, 2, 3], [1, 2])
