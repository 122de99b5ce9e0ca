"""CLI: ``castor-tsypkin derive`` and ``castor-tsypkin cases``, including bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from castor_tsypkin.castor import CastorParameters, control_coefficients, paper_case


@pytest.mark.parametrize("n", range(1, 26))
def test_derive_json(run_cli, n):
    status, out, err = run_cli(["derive", "--case", n, "--json"])
    assert status == 0 and err == ""
    rep = json.loads(out)
    assert {"case", "t_prime_m", "qTu", "coefficients", "G", "GH"} <= set(rep)
    assert rep["case"] == n
    p = paper_case(n)
    assert set(rep["coefficients"]) == set("abclmnde")
    # the JSON numbers vs the closed forms of CastorParameters (second route, rel 1e-12)
    for nm in "abclmnde":
        assert rep["coefficients"][nm] == pytest.approx(getattr(p, nm), rel=1e-12, abs=1e-9)
    assert rep["t_prime_m"] == pytest.approx(p.t_prime, rel=1e-15)
    assert rep["qTu"] == pytest.approx(p.qTu, rel=1e-12)
    for key in ("G", "GH"):
        assert set(rep[key]) == {"num", "den"}
        assert rep[key]["den"][0] == 1.0  # monic
        assert len(rep[key]["den"]) == 5
    assert len(rep["G"]["num"]) == 3 and len(rep["GH"]["num"]) == 4
    assert rep["GH"]["num"][0] == pytest.approx(p.qTu, rel=1e-12)  # highest power first
    # against python-control's ss2tf (tolerance justified in test_model_control.py; the
    # constant term is the largest coefficient here, so compare with rel 1e-9 to it)
    num, den = control_coefficients(p, "GH")
    np.testing.assert_allclose(rep["GH"]["den"], den, rtol=1e-9, atol=1e-9 * abs(den).max())
    np.testing.assert_allclose(rep["GH"]["num"], num[-4:], rtol=1e-9, atol=1e-9 * abs(num).max())


def test_derive_json_case5_numbers(run_cli):
    """Case 5 against an independent hand evaluation of (23) (MODEL-NOTES formulas).

    Everything here is a rational expression in the Fig. 7 values, sin(25 deg) and
    t' = 0.3 sin(25 deg) - 0.05, evaluated separately below; rel 1e-12.
    """
    status, out, _ = run_cli(["derive", "--case", "5", "--json"])
    rep = json.loads(out)
    sa = 0.42261826174069944  # sin(25 deg)
    tp = 0.3 * sa - 0.05
    I = 0.665
    a = (0.05 * 1e5 - 1250 * sa) / I
    b = (tp + 0.05) * 1250 * sa / I
    c = -(tp + 0.05) * 1250 / I
    l = -0.05 * a - 1e4
    m = (9.8 - 125) * sa - 0.05 * b
    n = 125 - 0.05 * c
    for nm, val in dict(a=a, b=b, c=c, l=l, m=m, n=n, d=tp / 20, e=0.05).items():
        assert rep["coefficients"][nm] == pytest.approx(val, rel=1e-12), nm
    assert rep["qTu"] == pytest.approx(-c * tp / 20 + n / 20, rel=1e-12)
    assert rep["G"]["den"] == pytest.approx([1, 0, -(b + l), 0, b * l - a * m], rel=1e-12)
    assert rep["G"]["num"] == pytest.approx([-c, 0, c * l - a * n], rel=1e-12)


def test_derive_params_file(run_cli, data_dir):
    status, out, err = run_cli(["derive", "--params", data_dir / "case5.toml", "--json"])
    assert status == 0
    rep = json.loads(out)
    assert rep["case"] is None
    _, out5, _ = run_cli(["derive", "--case", "5", "--json"])
    rep5 = json.loads(out5)
    for key in ("t_prime_m", "qTu", "coefficients", "G", "GH"):
        assert rep[key] == rep5[key]  # same numbers from the same parameter values


def test_derive_symbolic_only(run_cli):
    status, out, err = run_cli(["derive"])
    assert status == 0
    assert "a = (-R*sin(alpha) + k*s)/(I_s + I_wo)" in out
    assert "q^T u" in out and "GH(p)" in out
    assert "Numbers for" not in out


def test_derive_json_symbolic_only(run_cli):
    status, out, _ = run_cli(["derive", "--json"])
    rep = json.loads(out)
    assert rep["case"] is None and "coefficients" in rep["symbolic"]


def test_derive_human_with_numbers(run_cli):
    status, out, _ = run_cli(["derive", "--case", "5"])
    assert status == 0
    assert "t' = 0.07678547852 m" in out  # 0.3 sin(25 deg) - 0.05 to 10 digits
    assert "q^T u = 7.7607" in out


def test_derive_latex(run_cli):
    status, out, _ = run_cli(["derive", "--case", "5", "--latex"])
    assert status == 0 and "\\frac" in out and "\\alpha_1" in out


def test_cases_table(run_cli):
    status, out, err = run_cli(["cases"])
    assert status == 0
    lines = out.splitlines()
    rows = [ln for ln in lines if ln.strip()[:2].strip().isdigit()]
    assert len(rows) == 25
    assert "0.07678" in rows[0] and "(0.2, 0, 0.01, 0)" in rows[0]
    assert "0.15000" in rows[13] and "0.20357" in rows[14]
    assert "(1e-05, 0, 1e-05, 0)" in rows[22] and "as 5" in rows[22]


def test_cases_json(run_cli):
    status, out, _ = run_cli(["cases", "--json"])
    rows = json.loads(out)
    assert [r["case"] for r in rows] == list(range(1, 26))
    assert rows[22]["repeats"] == 5 and rows[22]["x0"] == [1e-5, 0, 1e-5, 0]
    assert rows[4]["t_prime_m"] == pytest.approx(0.07678, abs=1e-5)  # table rounding


def test_cases_toml_round_trip(run_cli, tmp_path):
    status, out, _ = run_cli(["cases", "--case", "15", "--toml"])
    assert status == 0
    path = tmp_path / "c15.toml"
    path.write_text(out)
    assert CastorParameters.from_toml(path) == paper_case(15)
    status, out, err = run_cli(["derive", "--params", path, "--json"])
    assert status == 0 and json.loads(out)["t_prime_m"] == pytest.approx(0.2036, abs=5e-5)


def test_cases_toml_needs_case(run_cli):
    status, out, err = run_cli(["cases", "--toml"])
    assert status == 2 and err.strip() == "castor-tsypkin: error: --toml needs --case N"


def _one_line_error(status, out, err):
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("castor-tsypkin: error: ")
    assert "Traceback" not in err
    return err.strip()


def test_derive_case_26(run_cli):
    msg = _one_line_error(*run_cli(["derive", "--case", "26"]))
    assert msg == "castor-tsypkin: error: no paper case 26; cases are 1–25"


def test_cases_case_26(run_cli):
    msg = _one_line_error(*run_cli(["cases", "--case", "26"]))
    assert msg.endswith("no paper case 26; cases are 1–25")


@pytest.mark.parametrize("fname, expected", [
    ("bad_v_zero.toml", "v must be > 0, got 0.0 [m/s]"),
    ("bad_negative_inertia.toml", "I_s must be > 0, got -0.125 [kg m^2]"),
    ("bad_nan.toml", "k must be finite, got nan [N/m]"),
    ("bad_unknown_key.toml", "unknown parameter(s) speed; known parameters are I_s, I_wo"),
    ("bad_malformed.toml", "malformed TOML"),
])
def test_derive_bad_files(run_cli, data_dir, fname, expected):
    msg = _one_line_error(*run_cli(["derive", "--params", data_dir / fname]))
    assert expected in msg


def test_derive_missing_file(run_cli, tmp_path):
    missing = tmp_path / "nope.toml"
    msg = _one_line_error(*run_cli(["derive", "--params", missing]))
    assert msg == f"castor-tsypkin: error: no such file: {missing}"


def test_derive_case_and_params_exclusive(run_cli, data_dir):
    _one_line_error(*run_cli(["derive", "--case", "5", "--params", data_dir / "case5.toml"]))


def test_python_m_bad_input_no_traceback():
    """As a real process: ``python -m castor_tsypkin derive --case 26``."""
    proc = subprocess.run([sys.executable, "-m", "castor_tsypkin", "derive", "--case", "26"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr == "castor-tsypkin: error: no paper case 26; cases are 1–25\n"


@pytest.mark.parametrize("n", [1, 5, 19, 25])
def test_derive_json_H(run_cli, n):
    """``H`` has the format of ``G`` and ``GH`` and G H = GH as polynomials:
    G_num H_num = GH_num H_den (the shared denominator cancels).  The products are sums
    of a few terms of the JSON's double-precision numbers: rel 1e-12 of the largest."""
    status, out, _ = run_cli(["derive", "--case", n, "--json"])
    rep = json.loads(out)
    H = rep["H"]
    assert set(H) == {"num", "den"} and H["den"][0] == 1.0
    assert len(H["num"]) == 4 and len(H["den"]) in (1, 3)
    lhs = np.polymul(rep["G"]["num"], H["num"])
    rhs = np.polymul(rep["GH"]["num"], H["den"])
    k = max(len(lhs), len(rhs))
    lhs = np.concatenate([np.zeros(k - len(lhs)), lhs])
    rhs = np.concatenate([np.zeros(k - len(rhs)), rhs])
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12 * np.abs(rhs).max())
    assert "H" in rep["symbolic"]
