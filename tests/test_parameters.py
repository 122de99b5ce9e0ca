"""CastorParameters: validation, derived quantities, state space, replace and TOML I/O."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from castor_tsypkin.castor import PARAMETER_UNITS, CastorParameters, paper_case
from castor_tsypkin.castor.parameters import tomllib

FIELDS_12 = ("I_s", "I_wo", "M_s", "M_w", "k", "alpha_deg", "s", "v", "mu", "R", "g", "h")
POSITIVE = ("I_s", "I_wo", "M_w", "k", "v", "mu", "R", "rw_plus_rt")
NONNEGATIVE = ("M_s", "g")
ANY_FINITE = ("s", "h", "t_prime_m")


def base(**changes):
    """Case 5 of Fig. 7, typed in here independently of the case registry."""
    kw = dict(I_s=0.125, I_wo=0.540, M_s=10.0, M_w=10.0, k=1e5, alpha_deg=25.0, s=0.05,
              v=20.0, mu=1.0, R=1250.0, g=9.8, h=0.0)
    kw.update(changes)
    return CastorParameters(**kw)


# ----------------------------------------------------------------------------- validation
def test_fields_in_fig7_order_then_extras():
    names = CastorParameters.field_names()
    assert names[:12] == FIELDS_12
    assert names[12:] == ("rw_plus_rt", "t_prime_m", "name")


def test_defaults():
    p = base()
    assert p.rw_plus_rt == 0.3 and p.t_prime_m is None and p.name == ""


def test_the_example_message_of_the_issue():
    with pytest.raises(ValueError, match=re.escape("v must be > 0, got 0.0 [m/s]")):
        base(v=0.0)


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_positive_fields(name, value):
    with pytest.raises(ValueError) as info:
        base(**{name: value})
    msg = str(info.value)
    assert msg == f"{name} must be > 0, got {value} [{PARAMETER_UNITS[name]}]"


@pytest.mark.parametrize("name", NONNEGATIVE)
def test_nonnegative_fields(name):
    base(**{name: 0.0})  # zero is allowed (g = 0 is case 7)
    with pytest.raises(ValueError) as info:
        base(**{name: -0.5})
    assert str(info.value) == f"{name} must be >= 0, got -0.5 [{PARAMETER_UNITS[name]}]"


@pytest.mark.parametrize("name", ANY_FINITE)
@pytest.mark.parametrize("value", [-3.0, 0.0, 2.5])
def test_fields_that_may_take_any_finite_value(name, value):
    assert getattr(base(**{name: value}), name) == value


@pytest.mark.parametrize("value", [-1e-9, 90.0, 120.0, -30.0])
def test_alpha_range(value):
    with pytest.raises(ValueError, match=re.escape(f"got {value} [deg]")) as info:
        base(alpha_deg=value)
    assert "alpha_deg" in str(info.value) and "0 <= alpha_deg < 90" in str(info.value)


def test_alpha_limits_inside():
    assert base(alpha_deg=0.0).alpha == 0.0
    assert base(alpha_deg=89.999).alpha_deg == 89.999


@pytest.mark.parametrize("name", FIELDS_12 + ("rw_plus_rt", "t_prime_m"))
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(name, value):
    with pytest.raises(ValueError) as info:
        base(**{name: value})
    assert str(info.value) == f"{name} must be finite, got {value} [{PARAMETER_UNITS[name]}]"


@pytest.mark.parametrize("name", FIELDS_12)
@pytest.mark.parametrize("value", ["20", None, True, [1.0], 1 + 2j])
def test_non_numeric_rejected(name, value):
    with pytest.raises(ValueError) as info:
        base(**{name: value})
    assert str(info.value) == (f"{name} must be a number, got {value!r} "
                               f"[{PARAMETER_UNITS[name]}]")


def test_integers_and_numpy_numbers_become_floats():
    p = base(M_s=10, k=np.int64(100000), v=np.float32(20.0))
    assert type(p.M_s) is float and type(p.k) is float and type(p.v) is float
    assert p == base()


def test_frozen():
    with pytest.raises(AttributeError):
        base().v = 30.0


def test_name_not_compared():
    assert base(name="x") == base(name="y")


# ----------------------------------------------------------------------------- derived
def test_t_prime_eq6_and_override():
    p = base(s=0.01, rw_plus_rt=0.4)
    # eq. (6) evaluated by hand: 0.4 sin(25 deg) - 0.01
    assert p.t_prime == pytest.approx(0.4 * 0.42261826174069944 - 0.01, rel=1e-15)
    q = p.replace(t_prime_m=0.123)
    assert q.t_prime == 0.123
    assert q.d == pytest.approx(0.123 / 20.0, rel=1e-15)


def test_d_and_e():
    p = base()
    assert p.e == 1 / 20
    assert p.d == pytest.approx(p.t_prime / 20, rel=1e-15)


@pytest.mark.parametrize("n", range(1, 26))
def test_coefficients_agree_with_the_sympy_derivation(n):
    """Closed forms (23) in parameters.py vs the coefficients solved by sympy from (20).

    Two independent routes evaluating the same rational expressions in double precision:
    they may differ by a few rounding errors, so rel 1e-12 (plus a tiny absolute
    floor for coefficients that vanish, e.g. c = 0 when t' = -s in case 1).
    """
    from castor_tsypkin.castor import derive_model

    p = paper_case(n)
    num = derive_model().numeric(p)["coefficients"]
    for nm in "abclmnde":
        assert getattr(p, nm) == pytest.approx(num[nm], rel=1e-12, abs=1e-9), nm


@pytest.mark.parametrize("n", range(1, 26))
def test_state_space_reproduces_the_equations_of_motion(n):
    """A x - u eps' must equal the accelerations of (20) solved numerically.

    Second method: assemble (20) (lever arm corrected, divided by s as the force balance
    (19a) so that s = 0 is allowed) as a 2x2 mass-matrix system and solve it with numpy.
    Conditioning of that 2x2 system is modest (entries ~1), so rel 1e-10.
    """
    p = paper_case(n)
    rng = np.random.default_rng(n)
    sa = math.sin(p.alpha)
    I = p.I_s + p.I_wo
    for _ in range(5):
        th, thd, de, ded = rng.normal(size=4) * (0.1, 1.0, 0.01, 0.1)
        eps = rng.choice([-1.0, 1.0])
        F = p.R * (p.mu * eps - th * sa)
        # [I 0; M_w s M_w] (th'', de'') = rhs
        M = np.array([[I, 0.0], [p.M_w * p.s, p.M_w]])
        rhs = np.array([p.s * p.k * de - F * (p.t_prime + p.s) + p.M_s * p.g * p.h * th * sa
                        - p.R * sa * de,
                        -p.k * de + F + p.M_w * p.g * th * sa])
        thdd, dedd = np.linalg.solve(M, rhs)
        x = np.array([th, thd, de, ded])
        xdot = p.A @ x - p.u * eps
        np.testing.assert_allclose(xdot, [thd, thdd, ded, dedd], rtol=1e-10, atol=1e-10)


def test_A_structure_misprint_fixed():
    p = base()
    A = p.A
    assert A[1, 1] == 0.0  # (30) prints c here; MODEL-NOTES: it must be 0
    np.testing.assert_array_equal(A[[0, 2]], [[0, 1, 0, 0], [0, 0, 0, 1]])
    np.testing.assert_array_equal(p.u, [0.0, -p.c, 0.0, -p.n])
    np.testing.assert_array_equal(p.q, [1.0, p.d, 0.0, -p.e])


def test_arrays_are_read_only():
    p = base()
    for arr in (p.A, p.u, p.q):
        with pytest.raises(ValueError):
            arr[0] = 42.0


@pytest.mark.parametrize("n", range(1, 26))
def test_qTu_matches_eq35(n):
    """Eq. (35) typed in from the paper; same floating-point expression, rel 1e-12."""
    p = paper_case(n)
    eq35 = (p.mu * p.R / p.v) * (1 / p.M_w + (p.t_prime + p.s) ** 2 / (p.I_s + p.I_wo))
    assert p.qTu == pytest.approx(eq35, rel=1e-12)
    assert p.qTu > 0  # so sliding (32) is possible


def test_relay_system():
    from castor_tsypkin.relay import RelaySystem

    p = paper_case(5)
    rs = p.relay_system()
    assert isinstance(rs, RelaySystem)
    np.testing.assert_array_equal(rs.A, p.A)
    np.testing.assert_array_equal(rs.B, p.u)
    np.testing.assert_array_equal(rs.C, p.q)
    assert (rs.relay_height, rs.hysteresis) == (1.0, 0.0)
    assert rs.name == "case 5"
    assert rs.state_names == ("theta", "theta_dot", "delta", "delta_dot")
    assert rs.output_name == "sigma"
    assert (rs.divergence_limit, rs.divergence_state) == (1.0, 0)
    assert rs.CB == pytest.approx(p.qTu, rel=1e-15)
    assert base().relay_system().name == "castor"


# ----------------------------------------------------------------------------- replace
def test_replace_makes_a_validated_copy():
    p = base()
    q = p.replace(v=30.0)
    assert q.v == 30.0 and p.v == 20.0
    with pytest.raises(ValueError, match=re.escape("v must be > 0, got -1.0 [m/s]")):
        p.replace(v=-1.0)


def test_replace_unknown_name_lists_known():
    with pytest.raises(ValueError) as info:
        base().replace(speed=3.0)
    msg = str(info.value)
    assert "speed" in msg
    for nm in CastorParameters.field_names():
        assert nm in msg


# ----------------------------------------------------------------------------- TOML / dict
@pytest.mark.parametrize("n", range(1, 26))
def test_toml_round_trip(n, tmp_path):
    p = paper_case(n)
    path = tmp_path / "p.toml"
    path.write_text(p.to_toml())
    back = CastorParameters.from_toml(path)
    assert back == p and back.name == p.name
    assert back.to_toml() == p.to_toml()


def test_toml_round_trip_with_explicit_trail_and_awkward_name(tmp_path):
    p = base(t_prime_m=0.1 + 0.2, name='odd "name" \\ ü', s=1 / 3)
    path = tmp_path / "p.toml"
    path.write_text(p.to_toml(), encoding="utf-8")
    back = CastorParameters.from_toml(path)
    assert back == p and back.name == p.name and back.s == 1 / 3


def test_to_toml_is_toml_with_units():
    text = base().to_toml()
    tomllib.loads(text)
    assert "[m/s]" in text and "[kg m^2]" in text and "[deg]" in text


def test_dict_round_trip():
    p = base(name="x")
    assert CastorParameters.from_dict(p.to_dict()) == p


def test_hand_written_fixture_equals_case5(data_dir):
    p = CastorParameters.from_toml(data_dir / "case5.toml")
    assert p == paper_case(5)
    assert p.name == "case 5 from file"


def test_unknown_key_lists_known(data_dir):
    with pytest.raises(ValueError) as info:
        CastorParameters.from_toml(data_dir / "bad_unknown_key.toml")
    msg = str(info.value)
    assert "unknown parameter(s) speed" in msg
    for nm in CastorParameters.field_names():
        assert nm in msg


def test_missing_key():
    d = base().to_dict()
    del d["k"], d["R"]
    with pytest.raises(ValueError, match="missing parameter.*k, R"):
        CastorParameters.from_dict(d)


def test_not_a_table():
    with pytest.raises(ValueError, match="expected a table"):
        CastorParameters.from_dict([1, 2])


@pytest.mark.parametrize("fname, pattern", [
    ("bad_v_zero.toml", re.escape("v must be > 0, got 0.0 [m/s]")),
    ("bad_negative_inertia.toml", re.escape("I_s must be > 0, got -0.125 [kg m^2]")),
    ("bad_nan.toml", re.escape("k must be finite, got nan [N/m]")),
    ("bad_malformed.toml", "malformed TOML"),
])
def test_bad_files(data_dir, fname, pattern):
    with pytest.raises(ValueError, match=pattern):
        CastorParameters.from_toml(data_dir / fname)


def test_string_value_in_toml(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(base().to_toml().replace("v = 20.0", 'v = "20"'))
    with pytest.raises(ValueError, match=re.escape("v must be a number, got '20' [m/s]")):
        CastorParameters.from_toml(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        CastorParameters.from_toml(tmp_path / "nope.toml")
