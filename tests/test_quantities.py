"""Periodic statistics and point values."""

import numpy as np

from workbench.quantities import periodic_statistics, relative_error


def test_periodic_statistics_of_a_shifted_sine():
    t = np.arange(0, 3.0, 1e-3)
    f = 0.3 + 2.0 * np.sin(2 * np.pi * 4.4 * t + 0.3) * (1 - np.exp(-5 * t))
    s = periodic_statistics(t, f)
    assert abs(s["frequency"] - 4.4) < 1e-3
    assert abs(s["mean"] - 0.3) < 1e-3
    assert abs(s["amplitude"] - 2.0) < 2e-3


def test_series_without_oscillation_has_no_frequency():
    t = np.linspace(0, 1, 50)
    s = periodic_statistics(t, 1 - np.exp(-t))
    assert np.isnan(s["frequency"])
    assert 0.0 < s["mean"] < 1.0


def test_relative_error():
    assert relative_error(1.01, 1.0) == 0.010000000000000009
    assert np.isnan(relative_error(None, 1.0))
