"""Periodic statistics and point values."""

import numpy as np
import pytest

from workbench.quantities import crossing_frequency, periodic_statistics, relative_error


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


def test_secondary_maxima_are_not_taken_for_a_period():
    # Two humps per period, as the Turek-Hron FSI2 lift: the fundamental is 2 Hz.
    t = np.arange(0, 4.0, 2e-3)
    f = 1.0 + np.sin(2 * np.pi * 2.0 * t) + 0.6 * np.sin(2 * np.pi * 6.0 * t)
    s = periodic_statistics(t, f)
    assert abs(s["frequency"] - 2.0) < 2e-3
    hi, lo = f[t > 3.0].max(), f[t > 3.0].min()
    assert abs(s["amplitude"] - 0.5 * (hi - lo)) < 1e-3
    assert abs(s["mean"] - 0.5 * (hi + lo)) < 1e-3


def test_crossing_frequency_over_a_short_window():
    # A cycle and a half at 5 Hz, sampled at 80 points per cycle, offset and phase-shifted.
    t = np.arange(0, 0.3 + 1e-9, 1 / 400)
    assert abs(crossing_frequency(t, 0.2 + np.sin(2 * np.pi * 5.0 * t + 0.7)) - 5.0) < 0.05
    # the same with a decaying transient at the natural frequency on top
    f = np.sin(2 * np.pi * 5.0 * t) + 0.3 * np.exp(-10 * t) * np.sin(2 * np.pi * 6.2 * t)
    assert abs(crossing_frequency(t, f) - 5.0) < 0.25


def test_crossing_frequency_ignores_a_square_drives_ringing_about_the_mean():
    """A 1 Hz square response with a 3 Hz ringing after each switch crosses its mean 18
    times in three periods; the hysteresis band counts the six of the fundamental."""
    t = np.arange(0, 3 + 1e-9, 1 / 40)
    square = np.sign(np.sin(2 * np.pi * t + 1e-9))
    f = square.copy()
    for k in range(6):
        after = t >= 0.5 * k
        s = t[after] - 0.5 * k
        f[after] -= 2.0 * square[after][0] * np.exp(-2 * s) * np.cos(2 * np.pi * 3 * s)
    g = f - f.mean()
    assert np.sum(np.signbit(g[:-1]) != np.signbit(g[1:])) == 18
    assert crossing_frequency(t, f, band=0.0) > 2.5  # every crossing counted
    assert crossing_frequency(t, f) == pytest.approx(1.0, abs=0.01)


def test_crossing_frequency_without_oscillation_is_nan():
    t = np.linspace(0, 1, 50)
    assert np.isnan(crossing_frequency(t, 1 - np.exp(-t)))  # crosses its mean once
    assert np.isnan(crossing_frequency(t[:2], t[:2]))
