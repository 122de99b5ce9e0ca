"""Every input gets a bounded, clear answer (issue 30): the issue's own list, one test
per item, each ending with a result, a cost line or a one-line error.

The numbers asserted come from closed forms (the FOPDT relay cycle, the double
integrator) or from the physical reason the domain states (the growth ``e^{g h}`` of an
unstable mode over a half period).  Runtimes are not asserted here (the suite's
``--durations`` lists them; each stays well under 10 s on the 2 shared cores).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from contract import assert_one_line_error, strict_json

from castor_tsypkin.castor import paper_case


def fopdt(K, T, L, d=1.0):
    """Period and amplitude of the relay cycle of K e^{-Ls}/(Ts+1), eps = 0, in the form
    exact to rounding: P = 2 T ln(2 e^{L/T} - 1) = 2 L + 2 T log1p(-expm1(-L/T)),
    a = K d (1 - e^{-L/T}) (written independently of relay.delay.fopdt_relay_cycle)."""
    x = L / T
    return 2 * L + 2 * T * math.log1p(-math.expm1(-x)), -K * d * math.expm1(-x)


# ------------------------------------------------------------------ no answer (hangs)
def test_wide_band_with_unstable_mode_is_refused_with_the_reason(run_cli):
    """case 5, --fmin 1e-3 --fmax 1e4 (formerly no exit in 180 s): its mode of growth rate
    g = 8.12 1/s grows by e^(g/(2 fmin)) = e^4062 over a half period, beyond e^709.8."""
    rs = paper_case(5).relay_system()
    g = float(np.max(rs.eigenvalues.real))
    status, out, err = run_cli(["predict", "--case", "5", "--fmin", "1e-3", "--fmax", "1e4",
                                "--no-census", "--json"])
    msg = assert_one_line_error(status, out, err, "fmin must be at least", "grows by")
    lowest = g / (2 * math.log(np.finfo(float).max))
    assert f"{lowest:.3g} Hz" in msg


def test_a_million_harmonics_is_a_cost_line(run_cli):
    """--harmonics 1000000 (formerly no exit in 180 s): refused naming --force; above the
    stated maximum, a domain error."""
    status, out, err = run_cli(["predict", "--case", "5", "--harmonics", "1000000",
                                "--no-census", "--json"])
    assert_one_line_error(status, out, err, "predict would take about", "1000000 harmonics",
                          "give --force")
    status, out, err = run_cli(["predict", "--case", "5", "--harmonics", "1000001"])
    assert_one_line_error(status, out, err, "harmonics must be at most 1000000")


@pytest.mark.parametrize("command", ["predict", "autotune"])
def test_long_delay_fopdt_answers_with_the_closed_form(run_cli, command):
    """1/(p+1) e^{-1e6 p} (formerly no exit in 180 s): the fundamental cycle has the
    closed form's period 2L + 2T ln 2 and amplitude 1 - e^{-L/T} = 1 (rel 1e-9: the
    half period is refined by Brent's method to 4 eps relative)."""
    P, a = fopdt(1.0, 1.0, 1e6)
    status, out, err = run_cli([command, "--tf", "1", "1 1", "--delay", "1e6", "--json"])
    assert status == 0 and err == ""
    d = strict_json(out)
    if command == "predict":
        first = d["limit_cycles"][0]
        assert first["period_s"] == pytest.approx(P, rel=1e-9)
        assert first["amplitude_output"] == pytest.approx(a, rel=1e-9)
        assert first["orbitally_stable"] is True
    else:
        assert d["period_s"] == pytest.approx(P, rel=1e-9)
        assert d["amplitude_output"] == pytest.approx(a, rel=1e-9)


@pytest.mark.parametrize("command", ["predict", "autotune"])
def test_short_delay_fopdt_finds_the_closed_form(run_cli, command):
    """1/(p+1) e^{-1e-12 p} (formerly no cycle): P = 4e-12 - 2e-24 = 3.999999999998e-12 s
    and a = 1e-12 - 5e-25 (the closed form in its exact form; the direct one,
    2 ln(2 e^{1e-12} - 1), rounds to 4.00036e-12, the issue's 4.0002e-12)."""
    P, a = fopdt(1.0, 1.0, 1e-12)
    assert P == pytest.approx(4e-12 - 2e-24, rel=1e-12)
    status, out, err = run_cli([command, "--tf", "1", "1 1", "--delay", "1e-12", "--json"])
    assert status == 0 and err == ""
    d = strict_json(out)
    got = d["limit_cycles"][0] if command == "predict" else d
    assert got["period_s"] == pytest.approx(P, rel=1e-9)
    assert got["amplitude_output"] == pytest.approx(a, rel=1e-9)


def test_short_delay_simulation_names_the_longest_run_that_fits(run_cli):
    """A switch every ~tau = 1e-12 s: 20 s would hold 4e13 switches; the error names the
    longest duration, 1e7 switches x tau / 2 = 5e-06 s."""
    status, out, err = run_cli(["simulate", "--tf", "1", "1 1", "--delay", "1e-12", "--json"])
    assert_one_line_error(status, out, err, "duration must be at most 5e-06 s", "memory")


def test_endless_duration_is_out_of_the_time_domain(run_cli):
    """--duration 1e308: beyond 2^53 grid steps t + dt rounds to t; the limit is
    2^53 dt with dt = 0.2/rho of case 5."""
    rho = float(np.max(np.abs(paper_case(5).relay_system().eigenvalues)))
    status, out, err = run_cli(["simulate", "--case", "5", "--duration", "1e308", "--json"])
    assert_one_line_error(status, out, err, f"at most {2 ** 53 * 0.2 / rho:.3g} s", "2^53")


def test_long_simulation_is_a_cost_line(run_cli):
    status, out, err = run_cli(["simulate", "--case", "5", "--duration", "1e5", "--json"])
    assert_one_line_error(status, out, err, "simulate would take about", "give --force")


def test_many_continuation_steps_is_a_cost_line(run_cli):
    status, out, err = run_cli(["continue", "--case", "5", "--param", "v", "15:25",
                                "--steps", "100000", "--json"])
    assert_one_line_error(status, out, err, "continue would take about", "give --force")
    status, out, err = run_cli(["continue", "--case", "5", "--param", "v", "15:25",
                                "--steps", "10000000"])
    assert_one_line_error(status, out, err, "steps must be at most 1000000")


def test_high_degree_is_a_cost_line_before_its_eigenvalues(run_cli):
    """A --tf of degree 3000 (formerly no exit in 120 s): its O(n^3) eigendecomposition
    is estimated before it is computed; degree 60000 is beyond the memory domain
    (formerly a 26.8 GiB MemoryError)."""
    den = " ".join(["1"] + ["0"] * 2999 + ["2"])
    status, out, err = run_cli(["predict", "--tf", "1", den])
    assert_one_line_error(status, out, err, "eigendecomposition of a 3000-state loop",
                          "give --force")
    den = ",".join(["1"] + ["0"] * 59999 + ["2"])
    status, out, err = run_cli(["predict", "--tf", "1", den])
    assert_one_line_error(status, out, err, "60000 states", "more than the 5000")


# ------------------------------------------------------------------ tracebacks
def test_extreme_band_is_one_line(run_cli):
    status, out, err = run_cli(["predict", "--case", "5", "--fmin", "1e-308", "--fmax", "1e308"])
    assert_one_line_error(status, out, err, "fmin must be at least")
    status, out, err = run_cli(["predict", "--case", "5", "--fmax", "1e308"])
    assert_one_line_error(status, out, err, "fmax must be at most")


def fopdt_hysteresis(K, T, L, d, eps):
    """The FOPDT relay cycle with hysteresis: a = K d - (K d - eps) e^{-L/T},
    h = L + T ln((a + K d)/(K d - eps)), P = 2 h (the derivation of
    relay.delay.fopdt_relay_cycle's docstring, written out again here)."""
    Kd = K * d
    a = Kd - (Kd - eps) * math.exp(-L / T)
    return 2 * (L + T * math.log((a + Kd) / (Kd - eps))), a


def test_delayed_continuation_follows_the_closed_form(run_cli):
    """Formerly AttributeError '_amplitude_source' of a DelayedLimitCycle.  The branch of
    the fundamental cycle of 1/(p+1) e^{-0.5 p} over the hysteresis has, at every point,
    the FOPDT closed form's period and amplitude (rel 1e-9: each point is refined to
    rounding by Brent's method)."""
    status, out, err = run_cli(["continue", "--tf", "1", "1 1", "--delay", "0.5", "--param",
                                "hysteresis", "0:0.3", "--steps", "6", "--json"])
    assert status == 0 and err == ""
    d = strict_json(out)
    fund = next(b for b in d["branches"] if b["points"][0]["stable"])
    # the whole range (a step may be halved where the frequency moves fast)
    values = [pt["value"] for pt in fund["points"]]
    assert values[0] == 0.0 and values[-1] == 0.3 and len(values) >= 7
    for pt in fund["points"]:
        P, a = fopdt_hysteresis(1.0, 1.0, 0.5, 1.0, pt["value"])
        assert 1.0 / pt["frequency_hz"] == pytest.approx(P, rel=1e-9)
        assert pt["amplitude_output"] == pytest.approx(a, rel=1e-9)


@pytest.mark.parametrize("argv,fragments", [
    (["--measured-period", "1e308", "--measured-amplitude", "0.3", "--static-gain", "1"],
     ["measured_period must be at most 1e+150 s"]),
    (["--measured-period", "2", "--measured-amplitude", "1e-300", "--static-gain", "1"],
     ["time constant T", "5e+299"]),
    (["--measured-period", "2", "--measured-amplitude", "1e-300", "--static-gain", "1e308"],
     ["rounds to 0"]),
])
def test_inverse_problem_overflow_is_one_line(run_cli, argv, fragments):
    """Formerly an OverflowError traceback, or five lines of RuntimeWarnings."""
    status, out, err = run_cli(["autotune", *argv])
    assert_one_line_error(status, out, err, *fragments)


def test_identified_model_is_unchanged_for_ordinary_data():
    """The log1p form of the inversion gives the FOPDT back: P, a of K=1, T=1, L=0.5 ->
    (K, T, L) to 1e-12 (the inversion is exact; the closed form above is the data)."""
    from castor_tsypkin.relay.autotune import identify_fopdt

    P, a = fopdt(1.0, 1.0, 0.5)
    m = identify_fopdt(P, a, 1.0)
    assert (m.K, m.T, m.L) == (1.0, pytest.approx(1.0, rel=1e-12), pytest.approx(0.5, rel=1e-12))


@pytest.mark.parametrize("spec,fragments", [
    ("80:100", ["--param alpha_deg = 100", "< 90"]),
])
def test_continuation_range_leaving_the_domain_is_one_line(run_cli, spec, fragments):
    status, out, err = run_cli(["continue", "--case", "5", "--param", "alpha_deg", spec])
    assert_one_line_error(status, out, err, *fragments)


def test_stiffness_to_1e308_names_the_end_and_the_rates(run_cli):
    """Formerly 'dt must be a positive number of seconds, got 0.0', and wrong answers."""
    status, out, err = run_cli(["continue", "--case", "5", "--param", "k", "1e4:1e308"])
    msg = assert_one_line_error(status, out, err, "--param k = 1e+308", "rates")
    assert "dt must be" not in msg


def test_huge_sweep_axis_is_one_line_before_allocation(run_cli):
    status, out, err = run_cli(["sweep", "--case", "5", "--param", "v", "15:25:1e12", "--json"])
    assert_one_line_error(status, out, err, "1e+12 points", "more than the 1e+07")


# ------------------------------------------------------------------ wrong or inconsistent
def test_huge_stiffness_file_is_one_line_and_nothing_on_stdout(run_cli, tmp_path):
    """k = 1e308 (formerly LAPACK's '** On entry to DLASCL' twice on stdout and 'no limit
    cycles' with exit 0)."""
    text = (paper_case(5).to_toml()).replace("k = 100000.0", "k = 1e308")
    assert "k = 1e308" in text
    path = tmp_path / "stiff.toml"
    path.write_text(text)
    status, out, err = run_cli(["predict", "--params", path, "--json"])
    assert out == ""
    assert_one_line_error(status, out, err, "rates")


def test_misleading_fmax_message_is_gone(run_cli):
    """--tf 1 '1 1e308 1e308' formerly said 'fmax must be finite' with no --fmax given."""
    status, out, err = run_cli(["predict", "--tf", "1", "1 1e308 1e308"])
    msg = assert_one_line_error(status, out, err, "rates reach 1e+308 1/s")
    assert "fmax" not in msg


def test_steady_duration_of_a_delayed_loop(run_cli):
    """--duration steady with --delay (formerly 'duration must be a number'): the run
    settles on the FOPDT cycle, whose period is the closed form's (rel 1e-6: the
    periodicity test's tolerance)."""
    P, a = fopdt(1.0, 1.0, 0.5)
    status, out, err = run_cli(["simulate", "--tf", "1", "1 1", "--delay", "0.5",
                                "--duration", "steady", "--json"])
    assert status == 0 and err == ""
    d = strict_json(out)
    assert d["steady_stop"] == "periodic"
    assert d["steady"]["period_s"] == pytest.approx(P, rel=1e-6)
    assert d["steady"]["amplitude_output"] == pytest.approx(a, rel=1e-6)


def test_delay_with_measured_experiment_is_not_ignored(run_cli):
    status, out, err = run_cli(["autotune", "--measured-period", "1.66359",
                                "--measured-amplitude", "0.393469", "--static-gain", "1",
                                "--delay", "0.5"])
    assert_one_line_error(status, out, err, "--delay", "identifies the dead time")


def test_paper_caps_its_workers_with_a_notice(run_cli, monkeypatch):
    """paper --workers 64 on a 2-CPU machine formerly forked 64 workers silently."""
    import castor_tsypkin.studies.paper as paper_mod
    from castor_tsypkin.commands.paper import useful_workers

    assert useful_workers(64, cpus=2)[0] == 2 and "more than the 2 CPU" in useful_workers(
        64, cpus=2)[1]
    assert useful_workers(2, cpus=2) == (2, None)
    seen = {}

    def fake_report(out, quick, progress, workers):
        seen["workers"] = workers
        return {"report": "report.md"}

    monkeypatch.setattr(paper_mod, "build_report", fake_report)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    status, out, err = run_cli(["paper", "--quick", "--workers", "64"])
    assert status == 0 and seen["workers"] == 2
    assert err.splitlines() == [useful_workers(64, cpus=2)[1]]


def test_bool_duration_is_refused_by_the_api():
    """simulate(paper_case(5), duration=True) was accepted as 1 s."""
    from castor_tsypkin.relay.simulation import simulate
    from castor_tsypkin.relay.system import tf_relay_system

    for sys in (paper_case(5), tf_relay_system("1", "1 1", delay=0.5)):
        with pytest.raises(ValueError, match="duration must be a number of seconds"):
            simulate(sys, duration=True)


@pytest.mark.parametrize("argv", [
    ["predict", "--tf", "-1e-3", "1 1", "--json"],
    ["simulate", "--tf", "1", "1 1", "--initial", "-1e1", "--duration", "1", "--json"],
    ["predict", "--tf", "1", "1 3 3 1", "--fmin", "1e-2", "--input", "-2.5E-1", "--json"],
])
def test_negative_exponent_numbers_are_values(run_cli, argv):
    """Formerly 'argument --tf: expected 2 arguments' (argparse's negative-number
    matcher knew only -1 and -.5)."""
    status, out, err = run_cli(argv)
    assert "expected" not in err
    if status == 0:
        strict_json(out)
    else:   # the input relay shape may still be refused by the analysis (one line)
        assert_one_line_error(status, out, err, "input")


def test_every_parser_takes_negative_numbers():
    from castor_tsypkin.cli import NEGATIVE_NUMBER, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert parser._negative_number_matcher is NEGATIVE_NUMBER
    for name, p in sub.choices.items():
        assert p._negative_number_matcher is NEGATIVE_NUMBER, name
    for text in ("-1", "-1.5", "-.5", "-1e-3", "-2.5E+10", "-inf", "-nan", "-1e1"):
        assert NEGATIVE_NUMBER.match(text), text
    for text in ("-o", "--json", "-1e", "-e1", "-1.5.2"):
        assert not NEGATIVE_NUMBER.match(text), text


@pytest.mark.parametrize("argv", [
    ["sweep", "--case", "5", "--param", "v", "15:25:2", "--workers", "1", "--json"],
    ["continue", "--tf", "1", "1 3 3 1", "--param", "relay_height", "1:1.2", "--steps", "3",
     "--json"],
])
def test_json_of_two_identical_runs_is_identical(run_cli, argv):
    """Formerly they differed by elapsed_s; --timing puts it on stderr."""
    runs = [run_cli(argv) for _ in range(2)]
    assert all(s == 0 for s, _, _ in runs)
    assert runs[0][1] == runs[1][1]
    assert "elapsed_s" not in runs[0][1]
    status, out, err = run_cli([*argv, "--timing"])
    assert status == 0 and out == runs[0][1]
    assert [ln for ln in err.splitlines() if "took" in ln][0].endswith(" s")
