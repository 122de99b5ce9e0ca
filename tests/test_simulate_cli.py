"""CLI tests of ``castor-tsypkin simulate``."""
import json

import numpy as np

from castor_tsypkin.cli import main


def run_json(capsys, *argv):
    status = main(["simulate", *argv, "--json"])
    out = capsys.readouterr().out
    return status, json.loads(out)


def test_case5_small_json_keys(capsys):
    status, d = run_json(capsys, "--case", "5", "--initial", "small", "--duration", "10")
    assert status == 0
    for key in ("status", "duration_s", "initial_state", "switches", "steady"):
        assert key in d
    assert d["status"] == "ok" and d["case"] == 5 and d["duration_s"] == 10.0
    assert d["initial_state"] == [1e-5, 0.0, 1e-5, 0.0]
    st = d["steady"]
    for key in ("amplitude_deg", "peak_deg", "mean_deg", "frequency_hz", "sliding_percent",
                "periodic"):
        assert key in st
    assert st["periodic"] is True
    # the steady state does not depend on the start (same orbit from the Fig. 7 start);
    # both runs are exact, so they agree to the periodicity tolerance (1e-6)
    status, d2 = run_json(capsys, "--case", "5", "--duration", "12")
    assert d2["initial_state"] == [0.2, 0.0, 0.01, 0.0]
    assert np.isclose(d2["steady"]["frequency_hz"], st["frequency_hz"], rtol=1e-6)
    assert np.isclose(d2["steady"]["amplitude_deg"], st["amplitude_deg"], rtol=1e-6)


def test_diverged_run_is_valid_json_exit_0(capsys):
    status, d = run_json(capsys, "--case", "18", "--duration", "5")
    assert status == 0
    assert d["status"] == "diverged" and d["steady"] is None
    assert 0 < d["status_time_s"] < 5


def test_tf_loop_with_hysteresis(capsys):
    # K/(Tp+1), K = 1, T = 1, d = 1, eps = 0.2: period 2 ln((1 + 0.2)/(1 - 0.2))
    status, d = run_json(capsys, "--tf", "1", "1 1", "--hysteresis", "0.2", "--duration", "10")
    assert status == 0 and d["case"] is None
    st = d["steady"]
    assert st["amplitude_deg"] is None
    assert np.isclose(st["frequency_hz"], 1 / (2 * np.log(1.2 / 0.8)), rtol=1e-10)
    assert np.isclose(st["amplitude_output"], 0.2, rtol=1e-10)


def test_bad_input_one_line_exit_2(capsys):
    for argv in (["--case", "5", "--duration", "0"],
                 ["--case", "5", "--initial", "1,2"],
                 ["--case", "5", "--initial", "a,b,c,d"],
                 ["--tf", "1", "1 1 1", "--initial", "paper"]):
        status = main(["simulate", *argv])
        err = capsys.readouterr().err
        assert status == 2
        assert err.count("\n") == 1 and "error" in err


def test_text_report_and_plot(tmp_path, capsys):
    out = tmp_path / "run.png"
    status = main(["simulate", "--case", "2", "--duration", "3", "--plot", str(out)])
    text = capsys.readouterr().out
    assert status == 0 and out.exists() and out.stat().st_size > 1000
    assert "frequency" in text and "sliding" in text
