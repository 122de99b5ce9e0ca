"""Paper cases: Fig. 7 table, trail t', initial conditions, Fig. 10 values."""
from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest

from castor_tsypkin.castor import FIG10, PAPER_CASES, CastorParameters, initial_condition, paper_case

FIELDS_12 = ("I_s", "I_wo", "M_s", "M_w", "k", "alpha_deg", "s", "v", "mu", "R", "g", "h")

#: Each case as its variation from case 5 (section 6 and the conclusions of section 10),
#: typed in independently of castor_tsypkin.castor.cases.
CASE5 = dict(I_s=0.125, I_wo=0.540, M_s=10, M_w=10, k=1e5, alpha_deg=25, s=0.05, v=20, mu=1,
             R=1250, g=9.8, h=0)
VARIATIONS = {
    1: dict(alpha_deg=0, s=-0.07678), 2: dict(alpha_deg=10, s=-0.02468),
    3: dict(alpha_deg=14.83, s=0), 4: dict(alpha_deg=20, s=0.02583), 5: {},
    6: dict(h=0.05), 7: dict(g=0), 8: dict(mu=0.5), 9: dict(R=2500), 10: dict(R=625),
    11: dict(v=10), 12: dict(v=30), 13: dict(v=40), 14: dict(alpha_deg=0, s=-0.15),
    15: dict(s=-0.07678), 16: dict(alpha_deg=0, s=-0.07678, k=1e4),
    17: dict(alpha_deg=0, s=-0.07678, k=1e6), 18: dict(k=1e4), 19: dict(k=1e6),
    20: dict(I_wo=1.080, M_w=20), 21: dict(I_s=0.250, M_s=20),
    22: dict(v=10), 23: {}, 24: dict(v=30), 25: dict(v=40),
}


@pytest.mark.parametrize("n", range(1, 26))
def test_case_values(n):
    expected = dict(CASE5, **VARIATIONS[n])
    p = paper_case(n)
    assert isinstance(p, CastorParameters)
    for nm in FIELDS_12:
        assert getattr(p, nm) == expected[nm], nm
    assert p.rw_plus_rt == 0.3 and p.t_prime_m is None  # t' is derived, not typed in
    assert p.name == f"case {n}"
    assert PAPER_CASES[n] is p


def _paper_text():
    """The seed paper's text, if the shared folder is next to the checkout (as in CI)."""
    here = pathlib.Path(__file__).resolve()
    for root in here.parents:
        cand = root / "shared" / "seed" / "000_79414a7c75bd9660.txt"
        if cand.is_file():
            return cand.read_text(encoding="utf-8")
    return None


def test_rows_match_the_paper_text():
    text = _paper_text()
    if text is None:
        pytest.skip("shared/seed paper text not found next to the checkout")
    rows = {}
    for line in text.splitlines():
        m = re.match(r"^(\d+)\.\t(.*)$", line)
        cells = m.group(2).split("\t") if m else []
        if len(cells) == 12 and all(re.fullmatch(r"-?[0-9.]+|10\^\d", c) for c in cells):
            rows[int(m.group(1))] = [float(c.replace("10^", "1e")) for c in cells]
    assert sorted(rows) == list(range(1, 22))
    for n, vals in rows.items():
        assert [getattr(paper_case(n), nm) for nm in FIELDS_12] == vals


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_trail_is_constant_over_the_rake_scan(n):
    """Section 6: rake varied "at constant trail"; MODEL-NOTES: t' = 0.07678 m.

    s and t' are both printed to 5 decimals, so each carries a rounding error of up to
    5e-6 m: tolerance 1e-5 m.
    """
    assert paper_case(n).t_prime == pytest.approx(0.07678, abs=1e-5)


@pytest.mark.parametrize("n", [6, 7, 8, 9, 10, 11, 12, 13, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25])
def test_trail_other_cases(n):
    assert paper_case(n).t_prime == pytest.approx(0.07678, abs=1e-5)  # same rounding as above


def test_trail_cases_14_and_15():
    # case 14: alpha = 0, s = -0.15 -> t' = -s exactly
    assert paper_case(14).t_prime == pytest.approx(0.15, abs=1e-15)
    # case 15: MODEL-NOTES gives t' ~ 0.2036 m (4 decimals)
    assert paper_case(15).t_prime == pytest.approx(0.2036, abs=5e-5)


def test_repeats_equal_their_originals():
    for n, orig in {22: 11, 23: 5, 24: 12, 25: 13}.items():
        assert paper_case(n) == paper_case(orig)


@pytest.mark.parametrize("n", range(1, 26))
def test_initial_conditions(n):
    x0 = initial_condition(n)
    expected = [1e-5, 0, 1e-5, 0] if n >= 22 else [0.2, 0, 0.01, 0]
    np.testing.assert_array_equal(x0, expected)
    x0[0] = 99.0  # a fresh copy each time
    assert initial_condition(n)[0] != 99.0


@pytest.mark.parametrize("bad", [0, 26, -1, 2.5, "5", None, True])
def test_unknown_case(bad):
    with pytest.raises(ValueError, match="no paper case .*; cases are 1–25"):
        paper_case(bad)
    with pytest.raises(ValueError, match="cases are 1–25"):
        initial_condition(bad)


def test_unknown_case_message_exact():
    with pytest.raises(ValueError) as info:
        paper_case(26)
    assert str(info.value) == "no paper case 26; cases are 1–25"


def test_registry_is_read_only():
    assert sorted(PAPER_CASES) == list(range(1, 26))
    with pytest.raises(TypeError):
        PAPER_CASES[26] = paper_case(5)


def test_fig10_values():
    # MODEL-NOTES, Fig. 10: theory amp, sim amp, theory freq, sim freq, sliding %
    published = {1: (4.4, 4.5, 8.2, 8.5, 21), 2: (4.1, 4.4, 8.7, 8.5, 20),
                 3: (3.6, 4.1, 8.6, 8.1, 22), 5: (2.5, 3.0, 8.7, 8.1, 50),
                 10: (2.0, 3.0, 8.8, 8.2, 5)}
    assert sorted(FIG10) == sorted(published)
    keys = ("theory_amplitude_deg", "sim_amplitude_deg", "theory_frequency_hz",
            "sim_frequency_hz", "sim_sliding_percent")
    for n, vals in published.items():
        assert isinstance(FIG10[n], dict) and set(FIG10[n]) == set(keys)
        assert tuple(FIG10[n][k] for k in keys) == vals


def test_case5_sanity_eigenvalues():
    """Case 5's linear part: det(pI - A) = p^4 - (b + l) p^2 + (b l - a m) (closed form).

    Compare with numpy's eigenvalues (independent route; rel 1e-9 for an eigen solver on
    a 4x4 matrix whose entries span 1..1e4).
    """
    p = paper_case(5)
    lam2 = np.roots([1.0, -(p.b + p.l), p.b * p.l - p.a * p.m])
    closed = np.sort_complex(np.concatenate([np.sqrt(lam2 + 0j), -np.sqrt(lam2 + 0j)]))
    numeric = np.sort_complex(np.linalg.eigvals(p.A) + 0j)
    np.testing.assert_allclose(closed, numeric, rtol=1e-9, atol=1e-9 * math.sqrt(abs(p.l)))
