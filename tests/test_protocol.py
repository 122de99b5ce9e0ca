"""One result protocol: every result object has ``to_dict()`` (strict JSON), a readable
``__str__``, ``_repr_html_`` and, where it holds data to draw, ``.plot()`` returning a
:class:`~castor_tsypkin.plotting.PlotResult` whose artists show that data.

The results are built from paper case 5 (castor, sliding orbit at the wobble crossing)
and from the ``--tf "1" "1 3 3 1" --hysteresis 0.05`` loop.  Every expected number is the
object's own attribute (or the waveform it returns), so the checks are exact: the
protocol copies numbers, it never recomputes them.  Where a tolerance appears, the
comment says why.
"""
from __future__ import annotations

import html.parser
import json

import numpy as np
import pytest
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from castor_tsypkin import paper_case, predict, simulate, sweep, tsypkin_locus
from castor_tsypkin._protocol import fmt
from castor_tsypkin.plotting import PlotResult
from castor_tsypkin.relay import locus_crossings, tf_relay_system

TWO_PI = 2 * np.pi


# ----------------------------------------------------------------------------- objects
@pytest.fixture(scope="module")
def objs():
    """Every result type, from case 5 and from the --tf loop."""
    p = paper_case(5)
    tf = tf_relay_system([1], [1, 3, 3, 1], hysteresis=0.05)
    pred = predict(p)
    wob = pred.limit_cycles[-1]               # 8.7475 Hz, slides at the switch
    assert wob.sliding_orbit is not None      # the 7.31 Hz Filippov orbit
    pred_tf = predict(tf, band_hz=None)
    (lc_tf,) = pred_tf.limit_cycles
    sim = simulate(p, initial="small", duration=6.0)
    sim_tf = simulate(tf, initial="small", duration=30.0)
    assert sim.steady is not None and sim_tf.steady is not None
    # a grid that hits an undamped locus pole exactly, so the dict has singular samples
    from castor_tsypkin.relay.locus import locus_poles

    pole = locus_poles(p.relay_system(), (TWO_PI * 1, TWO_PI * 40), "exact")[0]
    w = np.sort(np.append(TWO_PI * np.geomspace(1, 40, 200), pole))
    return {
        "params": p,
        "locus": tsypkin_locus(p, w),
        "locus_tf": tsypkin_locus(tf, np.geomspace(0.1, 10, 300), harmonics=5),
        "crossing": wob.crossing,
        "crossing_tf": lc_tf.crossing,
        "cycle": wob,
        "cycle_tf": lc_tf,
        "waveforms": wob.waveforms(301),
        "waveforms_tf": lc_tf.waveforms(301),
        "orbit": wob.sliding_orbit,
        "prediction": pred,
        "prediction_tf": pred_tf,
        "simulation": sim,
        "simulation_tf": sim_tf,
        "steady": sim.steady,
        "steady_tf": sim_tf.steady,
        "sweep": sweep(p, {"k": [5e4, 1e5, 3e5]}, what="orbits", executor="serial"),
    }


def _get(d, path):
    for key in path:
        d = d[key]
    return d


def _theta_deg(x, names):
    return np.degrees(x[:, list(names).index("theta")])


# Per object: (dict path, the object's value, format the text report uses or None).
# The values are the attributes themselves; the dict must hold them unchanged.
def _checks(name, o):
    if name == "params":
        return [(("k",), o.k, "g"), (("v",), o.v, "g"), (("mu",), o.mu, "g"),
                (("alpha_deg",), o.alpha_deg, "g"), (("name",), o.name, None)]
    if name.startswith("locus"):
        return [(("harmonics",), o.harmonics, None), (("level",), o.level, None),
                (("omega_rad_s", 0), float(o.omega[0]), None),
                (("frequency_hz", -1), float(o.frequency_hz[-1]), ".4g")]
    if name.startswith("crossing"):
        return [(("frequency_hz",), o.frequency_hz, ".6g"), (("omega_rad_s",), o.omega, None),
                (("re_F",), o.re_F, ".6g"), (("bound",), o.bound, ".4g"),
                (("slope",), o.slope, ".4g"), (("tsypkin_stable",), o.tsypkin_stable, None)]
    if name.startswith("cycle"):
        c = [(("frequency_hz",), o.frequency_hz, ".4f"), (("re_F",), o.re_F, None),
             (("amplitude_output",), o.amplitude_output, ".4g"),
             (("switch_margin",), o.switch_margin, "+.4g"), (("simple",), o.simple, None),
             (("sliding_at_switch",), o.sliding_at_switch, None)]
        if name == "cycle":
            c += [(("amplitude_deg",), float(np.degrees(o.state_amplitude("theta"))), None),
                  (("sliding_orbit", "frequency_hz"), o.sliding_orbit.frequency_hz, None)]
        else:
            c += [(("amplitude_deg",), None, None),
                  (("multipliers",), [float(m) for m in o.multipliers], None)]
        return c
    if name.startswith("waveforms"):
        return [(("method",), o.method, None), (("t_s", -1), float(o.t[-1]), ".6g"),
                (("y", 7), float(o.y[7]), None), (("w", 0), float(o.w[0]), None),
                (("states", o.state_names[0], 5), float(o.x[5, 0]), None)]
    if name == "orbit":
        return [(("frequency_hz",), o.frequency_hz, ".4f"),
                (("amplitude_deg",), float(np.degrees(o.amplitude("theta"))), ".4g"),
                (("sliding_percent",), o.sliding_percent, ".1f"),
                (("symmetric",), o.symmetric, None),
                (("multipliers",), [float(m) for m in o.multipliers], None)]
    if name.startswith("prediction"):
        lc = o.limit_cycles[-1]
        return [(("band_hz",), list(o.band_hz), None),
                (("relay_height",), o.system.relay_height, None),
                (("hysteresis",), o.system.hysteresis, None),
                (("limit_cycles", -1, "frequency_hz"), lc.frequency_hz, ".4f"),
                (("limit_cycles", -1, "switch_margin"), lc.switch_margin, "+.3g")]
    if name.startswith("simulation"):
        return [(("status",), o.status, None), (("switches",), o.switches, "d"),
                (("duration_s",), o.duration_s, "g"), (("events_count",), len(o.events), None),
                (("steady", "frequency_hz"), o.steady.frequency_hz, ".6g")]
    if name.startswith("steady"):
        c = [(("frequency_hz",), o.frequency_hz, ".6g"), (("period_s",), o.period_s, ".6g"),
             (("sliding_percent",), o.sliding_percent, ".4g"), (("periodic",), o.periodic, None)]
        if name == "steady":
            c.append((("amplitude_deg",), o.amplitude_deg, ".6g"))
        else:
            # a generic loop has no display states: no castor keys at the relay level
            # (the CLI adds them as null; tests/test_simulate_cli.py)
            assert "amplitude_deg" not in o.to_dict()
            c += [(("amplitude_output",), o.amplitude_output, ".6g")]
        return c
    if name == "sweep":
        i = int(np.flatnonzero(o.has_oscillation)[0])
        return [(("axes", "k"), [5e4, 1e5, 3e5], None), (("what",), "orbits", None),
                (("frequency_hz", i), float(o.frequency_hz[i]), ".4f"),
                (("amplitude_deg", i), float(o.amplitude_deg[i]), ".4g"),
                (("has_oscillation",), o.has_oscillation.tolist(), None)]
    raise AssertionError(name)


NAMES = ["params", "locus", "locus_tf", "crossing", "crossing_tf", "cycle", "cycle_tf",
         "waveforms", "waveforms_tf", "orbit", "prediction", "prediction_tf", "simulation",
         "simulation_tf", "steady", "steady_tf", "sweep"]


# ------------------------------------------------------------------------------ to_dict
@pytest.mark.parametrize("name", NAMES)
def test_to_dict_is_strict_json_and_holds_the_attributes(objs, name):
    o = objs[name]
    d = o.to_dict()
    text = json.dumps(d, allow_nan=False)   # raises on NaN/inf and on numpy scalars
    assert json.loads(text) == d            # plain types only: the round trip is exact
    for path, value, _ in _checks(name, o):
        assert _get(d, path) == value, path


def test_locus_dict_marks_the_singular_samples(objs):
    loc = objs["locus"]
    d = loc.to_dict()
    sing = np.asarray(d["singular"])
    assert sing.sum() == 1 and np.array_equal(sing, loc.singular)   # the pole sample
    re = np.array([np.nan if v is None else v for v in d["re_F"]])
    # None exactly where singular, else the locus values themselves
    assert np.array_equal(np.isnan(re), loc.singular)
    assert np.array_equal(re[~sing], loc.F.real[~sing])


def test_sweep_dict_is_null_where_there_is_no_value(objs):
    sw = objs["sweep"]
    d = sw.to_dict()
    f = d["frequency_hz"]
    assert [v is None for v in f] == list(np.isnan(sw.frequency_hz))
    assert d["base"] == sw.base.to_dict()


# -------------------------------------------------------------------------- str / html
class _Checker(html.parser.HTMLParser):
    """Collects the text and checks that every opened tag is closed in order."""

    VOID = {"br", "hr", "img", "meta", "input"}

    def __init__(self):
        super().__init__()
        self.stack, self.text, self.tags = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, (tag, self.stack)
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


@pytest.mark.parametrize("name", NAMES)
def test_str_and_html_show_the_key_numbers(objs, name):
    o = objs[name]
    text = str(o)
    assert "object at 0x" not in text
    page = o._repr_html_()
    chk = _Checker()
    chk.feed(page)
    chk.close()
    assert chk.stack == [] and "table" in chk.tags
    shown = "".join(chk.text)
    n = 0
    for _, value, spec in _checks(name, o):
        if spec is None:
            continue
        assert format(value, spec) in text, (spec, value)
        if isinstance(value, float):
            assert fmt(value) in shown, value   # html tables: 6 significant digits
            n += 1
    assert n >= 1


def test_html_escapes_text():
    p = paper_case(5).replace(name="<b>case & co</b>")
    page = p._repr_html_()
    assert "<b>case" not in page and "&lt;b&gt;case &amp; co&lt;/b&gt;" in page


# --------------------------------------------------------------------------------- plot
def _is_plot_result(r, n_axes_min=1):
    assert isinstance(r, PlotResult)
    assert isinstance(r.figure, Figure) and len(r.axes) >= n_axes_min
    assert all(isinstance(a, Axes) and a.figure is r.figure for a in r.axes)
    for a in r.artists.values():
        for x in (a if isinstance(a, list) else [a]):
            assert x is None or isinstance(x, Artist) or hasattr(x, "ax")  # colorbar
    return r


def test_locus_plot_draws_the_locus(objs):
    loc = objs["locus_tf"]
    r = _is_plot_result(loc.plot(inset=False))
    x, y = (np.asarray(v, float) for v in r.artists["locus"].get_data())
    fin = np.isfinite(x)
    # the drawn samples are the locus values, in order (breaks are NaN, never values)
    assert np.array_equal(x[fin], loc.F.real) and np.array_equal(y[fin], loc.F.imag)
    assert r.info["linthresh"] > 0 and r.ax is r.axes[0]


def test_prediction_plot_marks_every_cycle_at_its_re_F(objs):
    pred = objs["prediction"]
    r = _is_plot_result(pred.plot(), 2)          # main axes and the inset
    marks = sorted(float(m.get_xdata()[0]) for m in r.artists["crossings"])
    assert marks == sorted(lc.re_F for lc in pred.limit_cycles)


@pytest.mark.parametrize("name", ["cycle", "cycle_tf"])
def test_cycle_plot_draws_the_exact_waveform(objs, name):
    lc = objs[name]
    r = _is_plot_result(lc.plot(n_points=401), 2)
    wf = lc.waveforms(401, method="exact")
    (line,) = r.artists["lines"]
    want = _theta_deg(wf.x, wf.state_names) if name == "cycle" else wf.y
    assert np.array_equal(line.get_ydata(), want)
    assert np.array_equal(line.get_xdata(), 1e3 * wf.t)
    assert np.array_equal(r.artists["relay"].get_ydata(), wf.w)


@pytest.mark.parametrize("name", ["waveforms", "waveforms_tf"])
def test_waveforms_plot_draws_the_samples(objs, name):
    wf = objs[name]
    r = _is_plot_result(wf.plot(), 2)
    (line,) = r.artists["lines"]
    want = _theta_deg(wf.x, wf.state_names) if "theta" in wf.state_names else wf.y
    assert np.array_equal(line.get_ydata(), want)
    assert np.array_equal(r.artists["relay"].get_ydata(), wf.w)


def test_orbit_plot_passes_through_the_segments(objs):
    orb = objs["orbit"]
    r = _is_plot_result(orb.plot())
    (line,) = r.artists["lines"]
    t = np.asarray(line.get_xdata()) / 1e3
    y = np.asarray(line.get_ydata())
    i = list(orb.system.state_names).index("theta")
    t0 = orb.segments[0].t0
    for s in orb.segments:
        # each segment's first sample is its start state (flow at time 0: the identity,
        # to rounding of the augmented exponential, hence 1e-12 relative)
        k = int(np.flatnonzero(np.isclose(t, s.t0 - t0, rtol=0, atol=1e-15))[-1])
        assert y[k] == pytest.approx(np.degrees(s.x0[i]), rel=1e-12, abs=1e-12)
    # the sampled peak is below the exact one (state_max) and within the sampling error
    # of ~800 samples per period: a peak between two samples 2 pi/800 apart is missed by
    # about (2 pi/800)^2/8 ~ 8e-6 relative on a sinusoid; 1e-4 leaves a factor 13 for the
    # non-sinusoidal shape
    top = np.degrees(orb.state_max[i])
    assert y.max() <= top * (1 + 1e-12) and y.max() >= top * (1 - 1e-4)
    assert len(r.artists["sliding"]) == sum(s.mode == 0 for s in orb.segments)


@pytest.mark.parametrize("name", ["simulation", "simulation_tf"])
def test_simulation_plot_draws_the_run(objs, name):
    sim = objs[name]
    r = _is_plot_result(sim.plot())
    line = r.artists["lines"][0]
    want = np.degrees(sim.x[:, 0]) if sim.system.display else sim.y
    assert np.array_equal(line.get_xdata(), sim.t) and np.array_equal(line.get_ydata(), want)
    assert len(r.artists["sliding"]) == sum(s.mode == 0 and s.t1 > s.t0 for s in sim.segments)


def test_sweep_plot_draws_the_amplitudes(objs):
    sw = objs["sweep"]
    r = _is_plot_result(sw.plot(), 2)
    a = np.asarray(r.artists["amplitude"].get_ydata(), float)
    want = np.where(sw.has_oscillation, sw.amplitude_deg, np.nan)
    assert np.array_equal(a, want, equal_nan=True)
    assert np.array_equal(r.artists["amplitude"].get_xdata(), sw.axes["k"])


def test_plot_result_lines_are_its_line_artists(objs):
    r = objs["cycle_tf"].plot()
    assert r.lines == r.artists["lines"] + [r.artists["relay"]]


# ------------------------------------------------------------------- names and aliases
def test_locus_crossings_are_not_limit_cycles(objs):
    """``locus_crossings`` gives the candidates, ``predict`` the checked cycles built on
    them; each name means one thing (the old alias ``relay.limit_cycles`` is gone)."""
    import castor_tsypkin.relay as relay
    from castor_tsypkin.relay import LimitCycle, LocusCrossing

    p = objs["params"]
    new = locus_crossings(p)
    assert not hasattr(relay, "limit_cycles")
    assert all(isinstance(c, LocusCrossing) for c in new)
    pred = objs["prediction"]
    assert all(isinstance(lc, LimitCycle) for lc in pred.limit_cycles)
    assert [lc.crossing for lc in pred.limit_cycles] == new


def test_old_names_are_gone(objs):
    """One name for one thing: the removed aliases of to_dict, of the plot results' dict
    indexing and of the names filippov forwarded to simulation are not there."""
    from castor_tsypkin.relay import filippov

    for name in ("simulation", "steady", "params"):
        assert not hasattr(objs[name], "as_dict")
    assert not hasattr(objs["prediction"], "cycle_dict")
    with pytest.raises(TypeError):
        objs["cycle_tf"].plot()["ax"]
    for name in ("simulate", "SimulationResult", "DEFAULT_DURATION_S"):
        assert not hasattr(filippov, name)


def test_cli_json_is_to_dict(objs, run_cli):
    """``predict --json`` and ``locus --json`` print the objects' to_dict()."""
    status, out, _ = run_cli(["predict", "--tf", "1", "1 3 3 1", "--hysteresis", "0.05",
                              "--json"])
    assert status == 0
    assert json.loads(out) == objs["prediction_tf"].to_dict()
    status, out, _ = run_cli(["locus", "--tf", "1", "1 3 3 1", "--hysteresis", "0.05",
                              "--json"])
    assert status == 0
    rec = json.loads(out)["crossings"]
    want = objs["crossing_tf"].to_dict()
    assert len(rec) == 1 and {k: rec[0][k] for k in want} == want
