"""What a castor adds to a relay loop travels as data on RelaySystem, and the relay
layer reports any loop from that data alone (no castor knowledge)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from castor_tsypkin.castor import initial_condition, paper_case
from castor_tsypkin.relay import RelaySystem, simulate, tf_relay_system


@pytest.mark.parametrize("n", range(1, 26))
def test_castor_declares_its_report_data(n):
    rs = paper_case(n).relay_system()
    assert rs.label == f"case {n}" and rs.meta["case"] == n
    assert rs.display == {"theta": ("deg", 180.0 / math.pi), "delta": ("m", 1.0)}
    np.testing.assert_array_equal(rs.initial_states["paper"], initial_condition(n))
    assert rs.initial_states["small"] == (1e-5, 0.0, 1e-5, 0.0)
    assert rs.initial_notes == {}
    assert rs.divergence_limit == 1.0 and rs.state_names[rs.divergence_state] == "theta"


def test_castor_that_is_not_a_paper_case():
    rs = paper_case(5).replace(name="my castor").relay_system()
    assert rs.meta["case"] is None and rs.label == "my castor"
    assert rs.initial_states["paper"] == (0.2, 0.0, 0.01, 0.0)
    assert "not a paper case" in rs.initial_notes["paper"]


def _hysteresis_loop(**extra):
    """K/(T p + 1), K = T = 1, d = 1, eps = 0.2: the output oscillates between -eps and
    +eps with period 2 ln((1 + eps)/(1 - eps)) (closed form)."""
    rs = tf_relay_system("1", "1 1", hysteresis=0.2)
    assert rs.state_names == ("x0",) and rs.C[0] == 1.0  # y = x0
    return dataclasses.replace(rs, **extra)


def test_generic_loop_reports_its_own_display_units():
    rs = _hysteresis_loop(display={"x0": ("mV", 1000.0)}, initial_states={"rest": (0.05,)},
                          initial_notes={"rest": "from 50 mV"})
    res = simulate(rs, "rest", 10.0)
    assert res.initial_label == "rest" and res.notes == ["from 50 mV"]
    assert res.initial_state.tolist() == [0.05]
    st = res.steady.to_dict()
    # x0 = y swings between -0.2 and +0.2 exactly (the switches are located to
    # rounding), mean 0 by symmetry: 200 mV amplitude and peak, rel 1e-10
    assert st["amplitude_mV"] == pytest.approx(200.0, rel=1e-10)
    assert st["peak_mV"] == pytest.approx(200.0, rel=1e-10)
    assert abs(st["mean_mV"]) < 1e-9 * 200.0
    assert res.steady.amplitude_mV == st["amplitude_mV"]
    assert "amplitude_deg" not in st          # the relay adds no castor keys
    assert "x0 amplitude" in str(res.steady) and "mV" in str(res.steady)
    with pytest.raises(AttributeError, match="amplitude_deg"):
        res.steady.amplitude_deg  # noqa: B018


def test_unknown_initial_name_lists_the_named_states():
    rs = _hysteresis_loop(initial_states={"rest": (0.05,)})
    with pytest.raises(ValueError, match=r"initial must be 'paper', 'small', 'rest' or 1 numbers"):
        simulate(rs, "nowhere", 1.0)


@pytest.mark.parametrize("kw, match", [
    ({"display": {"theta": ("deg", 57.3)}}, "display names the state 'theta'"),
    ({"display": {"x0": ("mV",)}}, "must be \\(unit, factor\\)"),
    ({"display": {"x0": ("mV", -1.0)}}, "factor must be > 0"),
    ({"initial_states": {"rest": (0.1, 0.2)}}, "initial_states\\['rest'\\] must be 1 finite"),
])
def test_bad_report_data_is_rejected(kw, match):
    with pytest.raises(ValueError, match=match):
        RelaySystem([[-1.0]], [1.0], [1.0], **kw)
