"""Behaviour check: the independent-joint linear baseline on puma3 (methods §9.1, numbers of §13.1).

Cycloidal thesis move, 1 ms control period (ZOH), RK4 at 0.1 ms, 3 s, poles (-20, -150, -250), nominal
(a, b) = element midpoints of the decomposition bounds over the trajectory envelope x [0, 20] kg.
"""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.simulation import simulate_batch

# methods §13.1 (an independent prototype; bounds from ~2e4 sampled points, 5 % inflation), mrad
SPEC_MAX_E_Q = {0.0: (12.7, 28.9, 30.8), 10.0: (12.6, 32.9, 28.8), 20.0: (12.5, 36.9, 26.5)}
SPEC_FINAL_J2 = {0.0: 1.85, 10.0: 4.58, 20.0: 7.36}
SPEC_PEAK_U_20KG = (15.0, 28.0, 9.0)  # V, "peak |u| 15/28/9 V"
# The spec rounds to 0.1 mrad (max) and 0.01 mrad (final): half a unit of rounding, plus 0.5 % for the
# sampled bounds (a different sample of the region moves the midpoints: with only 400 points the maxima
# move by up to 0.5 mrad, ~1.5 %; with 2e4 points as here, by well under 0.5 %).
ROUND_MAX, ROUND_FINAL, SAMPLING_RTOL = 0.05, 0.005, 0.005


@pytest.fixture(scope="module")
def baseline(puma3, puma_design):
    rows = simulate_batch(puma3, puma_design, np.array([0.0, 10.0, 20.0]))
    return {r["payload"]: r for r in rows}


def test_linear_baseline_reproduces_spec_13_1(baseline):
    for load, want in SPEC_MAX_E_Q.items():
        got = 1e3 * np.array(baseline[load]["max_e_q"])
        assert baseline[load]["status"] == "ok"
        np.testing.assert_allclose(got, want, rtol=SAMPLING_RTOL, atol=ROUND_MAX, err_msg=f"{load} kg")
        final_j2 = -1e3 * baseline[load]["final_e_q"][1]  # the arm sags: negative error on joint 2
        np.testing.assert_allclose(final_j2, SPEC_FINAL_J2[load], rtol=SAMPLING_RTOL, atol=ROUND_FINAL)
    np.testing.assert_allclose(baseline[20.0]["max_u"], SPEC_PEAK_U_20KG, rtol=0, atol=0.5)  # rounded to 1 V


def test_linear_baseline_error_grows_with_load(baseline):
    """The qualitative claim of methods §9.1 / §9.2 row 2: joint-2 error and its gravity-induced steady error
    grow markedly with the load; the linear law cannot hold the load."""
    e2 = [baseline[m]["max_e_q"][1] for m in (0.0, 10.0, 20.0)]
    f2 = [abs(baseline[m]["final_e_q"][1]) for m in (0.0, 10.0, 20.0)]
    assert e2[0] < e2[1] < e2[2] and e2[2] / e2[0] > 1.2
    assert f2[0] < f2[1] < f2[2] and f2[2] / f2[0] > 3.0
