"""``manipctl simulate`` with realistic sensing: ``--sensing``, ``--encoder-counts``, ``--encoder-side``,
``--observer``, ``--observer-cutoff``, ``--observer-jerk``, ``--current-sensing``, ``--current-resolution``,
``--observer-current-bias``, ``--measurement-delay``."""

from __future__ import annotations

import json

import pytest

FAST = ["--samples", "1000"]
RUN = ["simulate", "puma3", "--controller", "linear", "--payload", "5", "--duration", "0.3", "--json", *FAST]


def test_encoder_and_observer_run_and_are_recorded(cli, tmp_path):
    code, out, err = cli(*RUN, "--sensing", "encoder", "--encoder-counts", "4096", "--observer", "kalman",
                         "--measurement-delay", "2e-4", "--out", tmp_path / "run")
    assert code == 0, err
    d = json.loads(out)
    assert d["status"] == "ok" and max(d["max_abs_error"]) < 0.05
    manifest = json.loads((tmp_path / "run" / "manifest.json").read_text())
    text = json.dumps(manifest)
    assert '"sensing": "encoder"' in text and '"encoder_counts": 4096' in text and "measurement_delay" in text


def test_current_sensing_from_the_command_line(cli, tmp_path):
    code, out, err = cli(*RUN, "--sensing", "encoder", "--current-sensing", "--current-resolution", "1e-3,2e-3,1e-3",
                         "--observer-current-bias", "5e-3", "--out", tmp_path / "run")
    assert code == 0, err
    assert json.loads(out)["status"] == "ok"
    text = json.dumps(json.loads((tmp_path / "run" / "manifest.json").read_text()))
    assert '"current_sensing": true' in text and '"current_resolution": [0.001, 0.002, 0.001]' in text
    assert '"observer_current_bias": 0.005' in text


def test_bumpless_start_from_the_command_line(cli):
    _, out, _ = cli(*RUN)
    code, out2, err = cli(*RUN, "--start", "bumpless")
    assert code == 0, err
    rest, bump = json.loads(out), json.loads(out2)
    assert bump["max_abs_error"][1] < rest["max_abs_error"][1]  # the shoulder's start-up sag is gone


@pytest.mark.parametrize(("args", "text"), [
    (["--sensing", "sonar"], "--sensing: invalid choice"),
    (["--start", "hot"], "--start: invalid choice"),
    (["--encoder-counts", "-3"], "--encoder-counts: must be an integer >= 1"),
    (["--encoder-counts", "lots"], "--encoder-counts: expected an integer"),
    (["--encoder-side", "belt"], "--encoder-side: invalid choice"),
    (["--observer", "magic"], "--observer: invalid choice"),
    (["--sensing", "encoder", "--observer", "none"], "--observer: sensing 'encoder' measures the angle only"),
    (["--observer-cutoff", "0"], "--observer-cutoff: must be > 0"),
    (["--observer-jerk", "x"], "--observer-jerk: expected a number"),
    (["--measurement-delay", "1.5e-4"], "--measurement-delay: must be an integer multiple of the step"),
    (["--measurement-delay", "-1"], "--measurement-delay: must be >= 0"),
    (["--measurement-delay", "9"], "--measurement-delay: must not exceed the duration"),
    (["--current-sensing"], "--current-sensing: the measured current is read by a Kalman observer"),
    (["--sensing", "encoder", "--current-sensing", "--current-resolution", "fine"],
     "--current-resolution: expected a number"),
    (["--sensing", "encoder", "--current-sensing", "--current-resolution", "-1"], "--current-resolution: must be >= 0"),
    (["--sensing", "encoder", "--current-resolution", "1e-3"], "--current-resolution: is a setting of current sensing"),
    (["--sensing", "encoder", "--current-sensing", "--perturbation", "0.5"], "--current-sensing: a structural perturbation"),
])
def test_bad_sensing_options_exit_2_with_one_line(cli, args, text):
    code, out, err = cli("simulate", "puma3", "--controller", "linear", "--duration", "0.3", *FAST,
                         *args)  # a negative value is taken as the option's (cli.common.join_negative_values)
    assert code == 2 and out == ""
    assert text in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_campaign_simulation_block_takes_the_sensing_fields():
    from pathlib import Path

    import yaml

    from manipctl.errors import ConfigError
    from manipctl.campaigns.spec import parse_campaign_text

    text = (Path(__file__).resolve().parents[1] / "examples" / "campaign_puma3.yaml").read_text()
    data = yaml.safe_load(text)
    data["simulation"].update(sensing="encoder", encoder_counts=4096, encoder_side="link",
                              observer="filtered-difference", observer_cutoff=250.0, measurement_delay=2e-4)
    c = parse_campaign_text(yaml.safe_dump(data))
    sc = c.base_scenario()
    assert (sc.sensing, sc.encoder_counts, sc.encoder_side, sc.observer, sc.observer_cutoff, sc.measurement_delay) == \
        ("encoder", 4096, "link", "filtered-difference", 250.0, 2e-4)
    data["simulation"]["encoder_counts"] = 0
    with pytest.raises(ConfigError, match=r"simulation\.encoder_counts: must be an integer >= 1 \(got 0\)"):
        parse_campaign_text(yaml.safe_dump(data))
    data["simulation"].update(encoder_counts=4096, observer="kalman", current_sensing=True, current_resolution=1e-3,
                              observer_current_bias=2e-3)
    sc = parse_campaign_text(yaml.safe_dump(data)).base_scenario()
    assert (sc.current_sensing, sc.current_resolution, sc.observer_current_bias) == (True, 1e-3, 2e-3)
    data["simulation"]["observer"] = "filtered-difference"
    with pytest.raises(ConfigError, match=r"simulation\.current_sensing: the measured current is read by a Kalman"):
        parse_campaign_text(yaml.safe_dump(data))
