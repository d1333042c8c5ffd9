"""The pick-up metrics (manipctl.results.pickup) on analytic signals: a step at t_change followed by an
exponential decay, whose peak and recovery time are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from manipctl.errors import ConfigError
from manipctl.results.pickup import peak_after, pickup_metrics, recovery_time

DT = 1e-3
T = np.arange(0, 3000 + 1) * DT  # 0 .. 3 s
TC = 1.0
A, TAU = 0.02, 0.1  # step height (rad) and decay constant (s)


def step_decay(base: float = 0.0) -> np.ndarray:
    """``base`` before t_change, ``A exp(-(t - t_change) / TAU)`` from t_change on."""
    return np.where(T >= TC - 1e-12, A * np.exp(-(T - TC) / TAU), base)


def test_peak_after_is_the_step_height():
    e = step_decay(base=0.05)  # a larger error before the change does not count
    assert peak_after(T, e, TC) == pytest.approx(A, rel=1e-12)
    # signed errors: the magnitude counts
    assert peak_after(T, -e, TC) == pytest.approx(A, rel=1e-12)


def test_recovery_time_of_the_exponential_decay_in_closed_form():
    tol = 1e-3
    expected = TAU * math.log(A / tol)  # A exp(-r / TAU) = tol
    r = recovery_time(T, step_decay(), TC, tol)
    # the first sample strictly below tol: within one sample after the closed form
    assert expected <= r + 1e-12
    assert r - expected <= DT + 1e-12


def test_per_joint_columns_and_tolerances():
    e = np.column_stack([step_decay(), 0.5 * step_decay(), np.zeros_like(T)])
    tol = np.array([1e-3, 1e-3, 1e-3])
    peaks = peak_after(T, e, TC)
    np.testing.assert_allclose(peaks, [A, A / 2, 0.0])
    r = recovery_time(T, e, TC, tol)
    np.testing.assert_allclose(r, [TAU * math.log(A / 1e-3), TAU * math.log(A / 2 / 1e-3), 0.0], atol=DT)
    assert r[2] == 0.0  # below the tolerance from t_change on


def test_a_signal_that_never_recovers_is_inf():
    e = np.where(T >= TC, 0.01 + 0.0 * T, 0.0)  # a constant offset after the change (no integral action)
    assert recovery_time(T, e, TC, 1e-3) == math.inf
    # recovering and then leaving the tolerance again at the end is not a recovery
    e2 = step_decay()
    e2[-1] = 1.0
    assert recovery_time(T, e2, TC, 1e-3) == math.inf


def test_change_at_the_last_sample():
    e = step_decay()
    t_last = float(T[-1])
    e[-1] = 0.003
    assert peak_after(T, e, t_last) == pytest.approx(0.003)
    assert recovery_time(T, e, t_last, 0.01) == 0.0
    assert recovery_time(T, e, t_last, 0.001) == math.inf


def test_pickup_metrics_tolerance_from_the_error_before_the_change():
    before = 4e-4
    e = np.column_stack([step_decay(base=before), step_decay(base=0.0)])
    m = pickup_metrics(T, e, TC, factor=2.0, floor=1e-5)
    np.testing.assert_allclose(m["recovery_tol"], [2 * before, 1e-5])  # the second joint falls back to the floor
    np.testing.assert_allclose(m["max_e_q_after_change"], [A, A])
    np.testing.assert_allclose(m["recovery_time"], [TAU * math.log(A / (2 * before)), TAU * math.log(A / 1e-5)],
                               atol=DT)


@pytest.mark.parametrize("call, field", [
    (lambda: peak_after(T, step_decay()[:-1], TC), "e:"),
    (lambda: peak_after(T[::-1], step_decay(), TC), "t:"),
    (lambda: peak_after(T, step_decay(), 3.5), "t_change:"),
    (lambda: peak_after(T, step_decay(), math.nan), "t_change:"),
    (lambda: peak_after(T, np.full_like(T, math.nan), TC), "e:"),
    (lambda: recovery_time(T, step_decay(), TC, 0.0), "tol:"),
    (lambda: recovery_time(T, np.column_stack([T, T]), TC, [1.0, 1.0, 1.0]), "tol:"),
    (lambda: pickup_metrics(T, step_decay(), TC, factor=-1.0), "factor:"),
])
def test_bad_input_names_the_argument(call, field):
    with pytest.raises(ConfigError) as exc:
        call()
    assert str(exc.value).startswith(field)
