"""Relay autotuning: the true ultimate point, the DF estimates, PID rules, the inverse
FOPDT problem and the CLI."""
import json

import numpy as np
import pytest
from scipy.optimize import brentq

from castor_tsypkin.relay.autotune import identify_fopdt, pid_rules, relay_autotune
from castor_tsypkin.relay.delay import simulate_delayed
from castor_tsypkin.relay.system import tf_relay_system


@pytest.mark.parametrize("L", [0.1, 0.5, 2.0])
def test_fopdt_autotune_against_closed_forms(L):
    K, T, d = 1.5, 1.0, 0.8
    res = relay_autotune(tf_relay_system([K], [T, 1], relay_height=d, delay=L))
    P = 2 * T * np.log(2 * np.exp(L / T) - 1)
    a = K * d * (1 - np.exp(-L / T))
    assert res.period_s == pytest.approx(P, rel=1e-9)
    assert res.amplitude_output == pytest.approx(a, rel=1e-9)
    # ultimate point of K e^{-Ls}/(Ts+1): atan(w T) + w L = pi, Ku = sqrt(1 + (w T)^2)/K
    wu = brentq(lambda w: np.arctan(w * T) + w * L - np.pi, 1e-9, np.pi / L, xtol=1e-15)
    assert res.ultimate_omega == pytest.approx(wu, rel=1e-12)
    assert res.ultimate_gain == pytest.approx(np.sqrt(1 + (wu * T) ** 2) / K, rel=1e-12)
    assert res.df_ultimate_gain == pytest.approx(4 * d / (np.pi * a), rel=1e-9)
    assert res.df_gain_error_percent == pytest.approx(
        100 * (4 * d / (np.pi * a) / res.ultimate_gain - 1), rel=1e-9)
    zn = res.pid_from_true["ziegler_nichols"]["pid"]
    assert zn["kp"] == pytest.approx(0.6 * res.ultimate_gain, rel=1e-15)
    assert zn["ti_s"] == pytest.approx(res.ultimate_period_s / 2, rel=1e-15)


def test_pid_rules_values():
    r = pid_rules(2.2, 6.3)
    assert r["tyreus_luyben"]["pid"]["kp"] == pytest.approx(1.0)
    assert r["tyreus_luyben"]["pid"]["td_s"] == pytest.approx(1.0)
    assert r["ziegler_nichols"]["pi"]["kp"] == pytest.approx(0.99)


@pytest.mark.parametrize("eps", [0.0, 0.05])
def test_inverse_problem_from_simulated_experiment(eps):
    K, T, L, d = 2.0, 3.0, 1.2, 0.5
    rs = tf_relay_system([K], [T, 1], relay_height=d, hysteresis=eps, delay=L)
    sim = simulate_delayed(rs, "small", 120.0)
    st = sim.steady
    assert st.periodic
    m = identify_fopdt(st.period_s, st.amplitude_output, K, relay_height=d, hysteresis=eps)
    # the simulated period and amplitude agree with the exact cycle to ~1e-13; the
    # inversion is a closed form, so (K, T, L) come back to well within 1e-6
    assert m.K == K
    assert m.T == pytest.approx(T, rel=1e-6)
    assert m.L == pytest.approx(L, rel=1e-6)


def test_inverse_problem_bad_amplitude():
    with pytest.raises(ValueError, match="measured_amplitude"):
        identify_fopdt(2.0, 3.0, 1.0)          # a >= K d: no FOPDT gives it


def test_higher_order_df_error_sign():
    # 1/(s+1)^3 e^{-0.5 s}: the oscillation is close to sinusoidal, the DF error small
    res = relay_autotune(tf_relay_system([1], [1, 3, 3, 1], delay=0.5))
    assert abs(res.df_gain_error_percent) < 10
    assert res.cycle.orbitally_stable


def test_cli_autotune_json_and_inverse(capsys):
    from castor_tsypkin.cli import main

    assert main(["autotune", "--tf", "1", "1 1", "--delay", "0.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("period_s", "amplitude_output", "df_ultimate_gain", "df_ultimate_period_s",
                "ultimate_gain", "ultimate_period_s", "df_gain_error_percent",
                "df_period_error_percent", "pid"):
        assert key in d
    assert d["period_s"] == pytest.approx(2 * np.log(2 * np.exp(0.5) - 1), rel=1e-9)
    assert main(["autotune", "--measured-period", str(d["period_s"]),
                 "--measured-amplitude", str(d["amplitude_output"]), "--static-gain", "1",
                 "--json"]) == 0
    d2 = json.loads(capsys.readouterr().out)
    assert d2["identified"]["L_s"] == pytest.approx(0.5, rel=1e-9)
    assert d2["identified"]["T_s"] == pytest.approx(1.0, rel=1e-9)
    assert main(["autotune", "--tf", "1", "1 1", "--delay", "inf"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "delay must be finite" in err[0]


def test_result_object_and_plot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = relay_autotune(tf_relay_system([1], [1, 1], delay=0.5))
    assert "DF error" in str(res) and "<table>" in res._repr_html_()
    json.dumps(res.to_dict())
    art = res.plot()
    assert len(art.artists["lines"]) >= 3
    plt.close(art.figure)


def test_delay_free_autotune_uses_delay_free_cycles():
    # 1/(s+1)^3: ultimate point at w = sqrt(3) (phase -3 atan w = -pi), Ku = 8
    rs = tf_relay_system([1], [1, 3, 3, 1])
    res = relay_autotune(rs)
    assert res.ultimate_omega == pytest.approx(np.sqrt(3), rel=1e-12)
    assert res.ultimate_gain == pytest.approx(8.0, rel=1e-12)
    from castor_tsypkin.relay.crossings import locus_crossings

    assert res.period_s == pytest.approx(locus_crossings(rs, (0.01, 3))[0].period_s, rel=1e-12)


def test_autotune_with_hysteresis_closed_form():
    K, T, L, d, eps = 1.0, 2.0, 0.4, 1.0, 0.1
    res = relay_autotune(tf_relay_system([K], [T, 1], relay_height=d, hysteresis=eps,
                                         delay=L))
    a = K * d - (K * d - eps) * np.exp(-L / T)
    P = 2 * (L + T * np.log((a + K * d) / (K * d - eps)))
    assert res.period_s == pytest.approx(P, rel=1e-9)
    assert res.amplitude_output == pytest.approx(a, rel=1e-9)
    m = identify_fopdt(res.period_s, res.amplitude_output, K, d, eps)
    assert (m.T, m.L) == pytest.approx((T, L), rel=1e-9)
