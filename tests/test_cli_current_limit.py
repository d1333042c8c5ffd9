"""``manipctl simulate --current-limit``: the drives' armature-current limit from the command line, and the
current keys of ``--json`` (``peak_current``, ``peak_torque``, ``current_limit``, ``current_limit_exceeded``)."""

from __future__ import annotations

import json

import pytest

FAST = ["--samples", "1000"]
RUN = ["simulate", "puma3", "--controller", "linear", "--payload", "20", "--duration", "0.5", "--step", "5e-4",
       "--json", *FAST]


def test_json_keys_without_a_limit(cli):
    code, out, _ = cli(*RUN)
    assert code == 0
    d = json.loads(out)
    assert len(d["peak_current"]) == 3 and all(v > 0 for v in d["peak_current"])
    assert d["peak_current"] == d["metrics"]["peak_current"]
    assert d["current_limit"] == [None, None, None]  # puma3's file has no motor rating
    assert d["current_limit_exceeded"] is False
    assert d["peak_torque"] == pytest.approx([0.228 * i for i in d["peak_current"]], rel=1e-15)


def test_one_limit_for_every_joint_binds_and_is_flagged(cli, tmp_path):
    code, out, _ = cli(*RUN, "--current-limit", "3.5", "--out", tmp_path / "run")
    d = json.loads(out)
    assert d["current_limit"] == [3.5, 3.5, 3.5]
    assert max(d["peak_current"]) == 3.5  # the shoulder at 20 kg needs more: it saturates at the limit
    assert d["current_limit_exceeded"] is True
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["current_limit_exceeded"] is True and metrics["peak_current"] == d["peak_current"]
    assert code in (0, 1)  # the run may lose track under the weak drive; both are answers


def test_per_joint_limits_and_none(cli):
    _, out, _ = cli(*RUN, "--current-limit", "100,100,100")
    d = json.loads(out)
    assert d["current_limit"] == [100.0, 100.0, 100.0] and d["current_limit_exceeded"] is False
    _, out2, _ = cli(*RUN, "--current-limit", "none")
    d2 = json.loads(out2)
    assert d2["current_limit"] == [None, None, None]
    assert d2["peak_current"] == d["peak_current"]  # a limit never reached changes no bit


@pytest.mark.parametrize(("value", "text"), [
    ("-1", "--current-limit: each current must be in (0, 100000] A"),
    ("0", "--current-limit: each current must be in (0, 100000] A"),
    ("abc", "--current-limit: expected comma-separated numbers"),
    ("1,2", "--current-limit: expected one value or 3, one per joint"),
    ("1,,2", "--current-limit: empty value"),
    ("inf", "--current-limit: expected finite"),
])
def test_bad_values_exit_2_with_one_line(cli, value, text):
    code, out, err = cli("simulate", "puma3", "--controller", "linear", "--duration", "0.1",
                         f"--current-limit={value}" if value.startswith("-") else "--current-limit",
                         *([] if value.startswith("-") else [value]), *FAST)
    assert code == 2 and out == ""
    assert text in err and "Traceback" not in err
    assert len([line for line in err.splitlines() if line.startswith("error:")]) == 1


def test_with_a_perturbation_the_limit_is_refused(cli):
    code, _, err = cli("simulate", "puma3", "--controller", "linear", "--duration", "0.1", "--perturbation", "0.5",
                       "--current-limit", "5", *FAST)
    assert code == 2 and "current_limit" in err and "model B" in err and "Traceback" not in err
