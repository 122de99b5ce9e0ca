"""The explorer page, built with Panel (HoloViz) and Bokeh.

Imported only by :func:`castor_tsypkin.explore` and ``castor-tsypkin explore``: Panel is
the optional ``explore`` extra.  Everything the page shows comes from
:mod:`castor_tsypkin.explorer.model`; this module lays it out and keeps it current.
"""
from __future__ import annotations

import functools
import html
import threading
import traceback

import numpy as np
import panel as pn
import param
from bokeh.models import (
    ColumnDataSource,
    CustomJSTickFormatter,
    FixedTicker,
    HoverTool,
    Range1d,
    Span,
)
from bokeh.plotting import figure
from bokeh.transform import factor_cmap, factor_mark
from panel.custom import JSComponent
from panel.io.state import set_curdoc

from ..relay.locus import parse_harmonics
from .model import (
    Session,
    Worker,
    amplitude_label,
    format_value,
    full_view,
    row_waveform,
    simulate_row,
    truncated_view,
)
from .parameters import GROUPS

__all__ = ["ExplorerApp", "ParamField"]

#: the crossing classes of the locus markers (model.crossing_class, and the spurious
#: crossings), with their colour and marker
CLASSES = ("stable cycle", "unstable cycle", "cycle", "sliding at the switch (32)",
           "not simple (extra switch)", "wrong switch direction", "spurious")
_COLORS = ("#2ca02c", "#d62728", "#7f7f7f", "#ff7f0e", "#9467bd", "#8c564b", "#c7c7c7")
_MARKERS = ("circle", "circle", "circle", "square", "square", "square", "x")

#: periods of the selected waveform drawn without a simulation, and simulated by default
WAVE_PERIODS = 2
SIM_PERIODS = 20

_GROUP_TITLES = {"castor": "Castor", "relay": "Relay", "delay": "Dead time",
                 "band": "Band [Hz]"}


class ParamField(JSComponent):
    """An editable number: a text ``<input data-testid="param-<testid>">`` (any text
    reaches Python, which checks it), with a slider where the parameter has a range.

    The text is sent on Enter or when the field loses focus, the slider's value while
    it moves (at most every 40 ms, and its last value).

    Parameters
    ----------
    testid : str
        The field's name: ``data-testid="param-<testid>"``.
    label, unit, title : str
        Shown beside the field; ``title`` on hover.
    text : str
        What the field reads (set by the page and by the user).
    placeholder : str
        Shown while the field is empty.
    slider : {"", "log", "linear"}
        The slider's scale; ``""``: no slider.
    low, high : float or None
        The slider's range.
    invalid : bool
        Mark the field as holding a value that was not applied.
    **params
        Panel layout options (``width``, ``sizing_mode``, ...).
    """

    testid = param.String(default="")
    label = param.String(default="")
    unit = param.String(default="")
    text = param.String(default="")
    placeholder = param.String(default="")
    slider = param.String(default="")
    low = param.Number(default=None, allow_None=True)
    high = param.Number(default=None, allow_None=True)
    invalid = param.Boolean(default=False)
    title = param.String(default="")

    _esm = """
export function render({ model }) {
  const row = document.createElement('div');
  row.className = 'ct-field';
  const label = document.createElement('label');
  label.className = 'ct-label';
  label.textContent = model.label;
  label.title = model.title;
  const input = document.createElement('input');
  input.type = 'text';
  input.inputMode = 'decimal';
  input.spellcheck = false;
  input.autocomplete = 'off';
  input.className = 'ct-input';
  input.value = model.text;
  input.placeholder = model.placeholder;
  input.title = model.title;
  input.setAttribute('data-testid', 'param-' + model.testid);
  label.htmlFor = input.id = 'ct-' + model.testid;
  const unit = document.createElement('span');
  unit.className = 'ct-unit';
  unit.textContent = model.unit ? '[' + model.unit + ']' : '';
  row.append(label, input, unit);
  const send = () => { if (model.text !== input.value) { model.text = input.value; } };
  input.addEventListener('change', send);
  input.addEventListener('keydown', (e) => { if (e.key === 'Enter') { send(); } });
  let slider = null;
  const STEPS = 1000;
  const toPos = (v) => {
    const lo = model.low, hi = model.high;
    if (!(isFinite(v))) { return 0; }
    const u = model.slider === 'log' ? Math.log(v / lo) / Math.log(hi / lo) : (v - lo) / (hi - lo);
    return Math.round(STEPS * Math.min(1, Math.max(0, u)));
  };
  const fromPos = (p) => {
    const lo = model.low, hi = model.high, u = p / STEPS;
    const v = model.slider === 'log' ? lo * Math.pow(hi / lo, u) : lo + u * (hi - lo);
    return String(Number(v.toPrecision(4)));
  };
  if (model.slider) {
    slider = document.createElement('input');
    slider.type = 'range';
    slider.min = 0;
    slider.max = STEPS;
    slider.step = 1;
    slider.className = 'ct-slider';
    slider.setAttribute('data-testid', 'slider-' + model.testid);
    slider.value = toPos(Number(model.text));
    let timer = null;
    slider.addEventListener('input', () => {
      input.value = fromPos(Number(slider.value));
      if (timer === null) {   // at most one value per 40 ms while it moves, the last one too
        send();
        timer = setTimeout(() => { timer = null; send(); }, 40);
      }
    });
    row.append(slider);
  }
  model.on('text', () => {
    if (input.value !== model.text) { input.value = model.text; }
    const v = Number(model.text);   // a bad text leaves the slider where it was
    if (slider && model.text.trim() !== '' && isFinite(v)) { slider.value = toPos(v); }
  });
  model.on('invalid', () => { row.classList.toggle('ct-invalid', model.invalid); });
  row.classList.toggle('ct-invalid', model.invalid);
  return row;
}
"""

    _stylesheets = ["""
.ct-field { display: grid; grid-template-columns: 7.5em 7.5em auto; align-items: center;
            column-gap: 0.4em; margin: 1px 0; font-size: 13px; }
.ct-label { font-family: monospace; overflow: hidden; text-overflow: ellipsis; }
.ct-input { width: 7em; font-family: monospace; padding: 1px 3px; }
.ct-unit { color: #666; font-size: 11px; white-space: nowrap; }
.ct-slider { grid-column: 1 / span 3; width: 100%; margin: 0 0 4px 0; }
.ct-invalid .ct-input { border: 2px solid #d62728; background: #fff0f0; }
"""]


def _field(p, text):
    return ParamField(testid=p.name, label=p.name, unit=p.unit, text=text,
                      slider=p.slider, low=p.low, high=p.high, title=p.doc,
                      sizing_mode="stretch_width")


def _held(method):
    """Run ``method`` with the page's lock (in a notebook the worker thread applies its
    results itself) and the document events held and dispatched by Panel
    (``pn.io.hold``): the page changes Bokeh models (the plots' sources, ranges and
    ticks) directly, and Panel may run a callback outside Bokeh's document lock."""
    @functools.wraps(method)
    def run(self, *args, **kwargs):
        with self._lock, pn.io.hold():
            return method(self, *args, **kwargs)

    return run


def _widget(cls, text, **kw):
    """A Panel widget captioned ``text``: its ``label`` (Panel >= 1.9), else ``name``."""
    kw["label" if "label" in cls.param else "name"] = text
    return cls(**kw)


def _html(testid, body):
    return f'<div data-testid="{testid}">{body}</div>'


def _asinh_axis(lt, edge):
    """Tick positions of the asinh axis out to ``edge`` (in asinh units): 0 and
    +-10^k from the linear threshold ``lt`` on."""
    k0 = int(np.ceil(np.log10(lt) - 1e-9))
    pos = [float(np.arcsinh(s * 10.0 ** k / lt)) for k in range(k0, k0 + 12) for s in (-1, 1)]
    return sorted([0.0] + [t for t in pos if abs(t) <= edge])


class ExplorerApp(pn.viewable.Viewer):
    """The interactive locus explorer of one relay loop (a Panel object).

    Parameters
    ----------
    source : CastorParameters, RelaySystem or python-control LTI
        The loop, as :func:`~castor_tsypkin.analysis.prediction.predict` takes it.
    band_hz : (float, float), optional
        Band searched [Hz]; default 1-40 Hz for a castor, else the loop's default band.

    Attributes
    ----------
    session : castor_tsypkin.explorer.model.Session
        The parameters and the views computed for them.
    """

    def __init__(self, source, band_hz=None, **params):
        super().__init__(**params)
        self._lock = threading.RLock()
        self.session = Session(source, band_hz)
        self._doc = pn.state.curdoc      # the server session's document, if any
        self._worker = Worker()
        self._full = None          # FullView of the current generation, once computed
        self._truncated = None     # TruncatedView of the current generation
        self._simulation = None
        self._harmonics = None     # N of the truncated locus, None when off
        self._page_errors = {}     # non-parameter fields: harmonics, simulation
        self._build()
        self._show_fast(self.session.view)
        if self._doc is not None and self._doc.session_context is not None:
            self._doc.on_session_destroyed(lambda ctx: self._worker.close())

    def __panel__(self):
        return self._layout

    # ------------------------------------------------------------------ layout
    def _build(self):
        s = self.session
        rs = s.base.system
        self.fields = {p.name: _field(p, s.texts[p.name]) for p in s.table}
        for f in self.fields.values():
            f.param.watch(self._on_text, "text")
        groups = []
        for g in GROUPS:
            mine = [self.fields[p.name] for p in s.table if p.group == g]
            if mine:
                groups += [pn.pane.HTML(f"<b>{_GROUP_TITLES[g]}</b>", margin=(8, 5, 0, 5)),
                           *mine]
        self.harmonics_field = ParamField(
            testid="harmonics", label="N", unit="odd harmonics", placeholder="off",
            title="draw the locus truncated to N odd harmonics too (the paper's method); "
                  "empty or 'exact': off", sizing_mode="stretch_width")
        self.harmonics_field.param.watch(self._on_harmonics, "text")
        groups += [pn.pane.HTML("<b>Truncated locus</b>", margin=(8, 5, 0, 5)),
                   self.harmonics_field]
        sidebar = pn.Column(*groups, width=300, margin=(0, 10))

        self.title = pn.pane.HTML(
            f"<h2 style='margin:4px 0'>castor-tsypkin explorer: "
            f"{html.escape(rs.name or 'relay loop')}</h2>", sizing_mode="stretch_width")
        self.message = pn.pane.HTML(_html("message", ""), sizing_mode="stretch_width")
        self.status = pn.pane.HTML(_html("status", ""), sizing_mode="stretch_width")

        # the locus, on asinh axes (linear near the origin, logarithmic beyond)
        self._locus_src = ColumnDataSource(dict(x=[], y=[], f=[], re=[], im=[]))
        self._trunc_src = ColumnDataSource(dict(x=[], y=[], f=[], re=[], im=[]))
        self._cross_src = ColumnDataSource(dict(x=[], y=[], f=[], re=[], cls=[]))
        self._tcross_src = ColumnDataSource(dict(x=[], y=[], f=[], re=[]))
        self._lt = 1.0             # linear threshold of the asinh axes
        fmt = CustomJSTickFormatter(args=dict(lt=1.0), code="""
            const v = lt * Math.sinh(tick);
            return Math.abs(v) < 1e-300 ? '0' : String(Number(v.toPrecision(1)));""")
        p = figure(height=430, sizing_mode="stretch_width", title="Tsypkin locus",
                   x_axis_label="Re F (asinh scale)", y_axis_label="Im F (asinh scale)",
                   tools="pan,wheel_zoom,box_zoom,reset,save", match_aspect=False)
        p.x_range, p.y_range = Range1d(-1, 1), Range1d(-1, 1)
        for ax in (p.xaxis[0], p.yaxis[0]):
            ax.formatter = fmt
            ax.ticker = FixedTicker(ticks=[0.0])
        self._fmt = fmt
        self._tickers = (p.xaxis[0].ticker, p.yaxis[0].ticker)
        p.line([-1e3, 0], [0, 0], color="#ff7f0e", line_width=5, alpha=0.45,
               legend_label="negative real axis")
        self._level = Span(location=0, dimension="width", line_color="#2ca02c",
                           line_dash="dashed", line_width=1.5)
        p.add_layout(self._level)
        loc = p.line("x", "y", source=self._locus_src, color="#1f77b4", line_width=1.6,
                     legend_label="exact locus")
        p.line("x", "y", source=self._trunc_src, color="#9467bd", line_width=1.3,
               line_dash="dashed", legend_label="truncated locus")
        cr = p.scatter("x", "y", source=self._cross_src, size=11, line_color="black",
                       fill_color=factor_cmap("cls", list(_COLORS), list(CLASSES)),
                       marker=factor_mark("cls", list(_MARKERS), list(CLASSES)),
                       legend_field="cls")
        tcr = p.scatter("x", "y", source=self._tcross_src, size=9, marker="diamond",
                        fill_color="white", line_color="#9467bd", line_width=2,
                        legend_label="truncated-locus crossing")
        p.add_tools(HoverTool(renderers=[loc], tooltips=[("f [Hz]", "@f{0.0000}"),
                                                         ("Re F", "@re"), ("Im F", "@im")]))
        p.add_tools(HoverTool(renderers=[cr], tooltips=[("f [Hz]", "@f{0.0000}"),
                                                        ("Re F", "@re"), ("", "@cls")]))
        p.add_tools(HoverTool(renderers=[tcr], tooltips=[("f [Hz]", "@f{0.0000}")]))
        p.legend.label_text_font_size = "10px"
        p.legend.click_policy = "hide"
        p.add_layout(p.legend[0], "right")
        self.locus_fig = p
        self.crossings = pn.pane.HTML(_html("crossings", ""), sizing_mode="stretch_width")
        self.truncated = pn.pane.HTML(_html("truncated", ""), sizing_mode="stretch_width")
        self.cycles = pn.pane.HTML(_html("cycles", ""), sizing_mode="stretch_width")
        self.attractors = pn.pane.HTML(_html("attractors", ""), sizing_mode="stretch_width")

        # the waveform of the selected row and the simulation overlay
        self.select = _widget(pn.widgets.Select, "waveform of", options={}, width=420)
        self.select.param.watch(self._on_select, "value")
        self.duration_field = ParamField(
            testid="duration", label="duration", unit="s", placeholder=f"{SIM_PERIODS} periods",
            title=f"simulated time [s]; empty: {SIM_PERIODS} periods of the selected waveform",
            width=260)
        self.simulate_button = _widget(
            pn.widgets.Button, "simulate", width=110, margin=(24, 10, 5, 10),
            **({"color": "primary"} if "color" in pn.widgets.Button.param
               else {"button_type": "primary"}))
        self.simulate_button.on_click(self._on_simulate)
        self._wave_src = ColumnDataSource(dict(t=[], v=[]))
        self._sim_src = ColumnDataSource(dict(t=[], v=[]))
        w = figure(height=300, sizing_mode="stretch_width", title="waveform",
                   x_axis_label="time since the start of the period [s]",
                   tools="pan,wheel_zoom,box_zoom,reset,save")
        w.line("t", "v", source=self._wave_src, color="#1f77b4", line_width=2,
               legend_label="exact periodic waveform")
        w.line("t", "v", source=self._sim_src, color="#ff7f0e", line_width=1.3,
               line_dash="dashed", legend_label="event-exact simulation")
        w.legend.label_text_font_size = "10px"
        w.add_layout(w.legend[0], "right")
        self.wave_fig = w
        self.simulation = pn.pane.HTML(_html("simulation", ""), sizing_mode="stretch_width")

        main = pn.Column(
            self.title, self.message, self.status,
            pn.pane.Bokeh(self.locus_fig, sizing_mode="stretch_width"),
            self.crossings, self.truncated,
            pn.pane.HTML("<b>Checked cycles and orbits</b>", margin=(10, 5, 0, 5)),
            self.cycles,
            pn.pane.HTML("<b>Attractors</b>", margin=(10, 5, 0, 5)), self.attractors,
            pn.Row(self.select, self.duration_field, self.simulate_button),
            pn.pane.Bokeh(self.wave_fig, sizing_mode="stretch_width"), self.simulation,
            sizing_mode="stretch_width")
        self._layout = pn.Row(sidebar, main, sizing_mode="stretch_width")

    # ------------------------------------------------------------------ events
    @_held
    def _on_text(self, event):
        name = event.obj.testid
        try:
            view = self.session.set_text(name, event.new)
        except ValueError:
            self._show_errors()
            return
        except Exception as exc:  # noqa: BLE001 - a defect: one line on the page, logged
            self.session.errors[name] = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
            traceback.print_exc()
            self._show_errors()
            return
        self._show_fast(view)

    @_held
    def _on_harmonics(self, event):
        text = event.new.strip()
        try:
            N = None if not text else parse_harmonics(text)
        except ValueError as exc:
            self._page_errors["harmonics"] = str(exc)
            self.harmonics_field.invalid = True
            self._show_errors()
            return
        self._page_errors.pop("harmonics", None)
        self.harmonics_field.invalid = False
        self._harmonics = None if N == "exact" else N
        self._truncated = None
        self._show_truncated()
        self._start_truncated(self.session.view)
        self._show_errors()

    @_held
    def _on_select(self, event):
        self._simulation = None
        self._show_waveform()

    @_held
    def _on_simulate(self, event=None):
        row = self._selected_row()
        if row is None:
            return
        text = self.duration_field.text.strip()
        try:
            duration = (SIM_PERIODS * float(row.source.period_s) if not text
                        else float(text))
        except ValueError:
            self._page_errors["duration"] = (f"duration must be a number of seconds, got "
                                            f"{text!r} [s]")
            self.duration_field.invalid = True
            self._show_errors()
            return
        self._page_errors.pop("duration", None)
        self.duration_field.invalid = False
        self._show_errors()
        gen, loop = self.session.generation, self.session.loop
        self.simulation.object = _html("simulation", f"simulating {duration:g} s ...")
        self._worker.submit("simulation",
                            lambda: simulate_row(loop, row, duration, gen),
                            self._posted(self._apply_simulation, "simulation"))

    # ------------------------------------------------------------------ showing
    def _show_errors(self):
        errs = dict(self.session.errors, **self._page_errors)
        for name, f in self.fields.items():
            f.invalid = name in self.session.errors
        if not errs:
            self.message.object = _html("message", "")
            return
        items = "".join(f"<li>{html.escape(m)}</li>" for m in errs.values())
        self.message.object = _html(
            "message", f"<div style='color:#b00020;border:1px solid #d62728;padding:4px 8px;"
                       f"background:#fff0f0'><b>Not applied:</b><ul style='margin:2px 0'>"
                       f"{items}</ul>The page shows the results of the last valid "
                       f"values.</div>")

    def _show_fast(self, view):
        from ..plotting.locus_plot import choose_linthresh

        self._full = None
        self._truncated = None
        self._simulation = None
        pred = view.prediction
        cycles = list(pred.limit_cycles)
        spurious = view.spurious
        lt = choose_linthresh(view, cycles + [lc for lc, _ in spurious])
        self._lt = lt
        T = lambda v: np.arcsinh(np.asarray(v, float) / lt)  # noqa: E731
        F = view.F
        self._locus_src.data = dict(x=T(F.real), y=T(F.imag), f=view.frequency_hz,
                                    re=F.real, im=F.imag)
        self._level.location = float(T(view.level))
        res = [lc.re_F for lc in cycles] + [lc.re_F for lc, _ in spurious]
        self._cross_src.data = dict(
            x=T(res), y=np.full(len(res), float(T(view.level))),
            f=[lc.frequency_hz for lc in cycles] + [lc.frequency_hz for lc, _ in spurious],
            re=res, cls=[r.label for r in view.rows if r.kind == "cycle"]
            + ["spurious"] * len(spurious))
        fin = np.abs(F[np.isfinite(F)])
        lim = max([3.0 * abs(r) for r in res] + [float(np.percentile(fin, 50)) if fin.size
                                                 else 1.0, 4.0 * abs(view.level), 10 * lt])
        edge = float(T(lim))
        self.locus_fig.x_range.update(start=-edge, end=edge)
        self.locus_fig.y_range.update(start=-edge, end=edge)
        ticks = _asinh_axis(lt, edge)
        for tk in self._tickers:
            tk.ticks = ticks
        self._fmt.args = dict(lt=float(lt))
        band = view.loop.band_hz
        self.locus_fig.title.text = (f"Tsypkin locus (exact), {band[0]:.4g}-{band[1]:.4g} Hz; "
                                     f"linear for |F| < {lt:.2g}")
        items = [f"<li data-testid='crossing'><b>{lc.frequency_hz:.4f} Hz</b>: "
                 f"{html.escape(r.label)}, (47) {r.tsypkin}</li>"
                 for lc, r in zip(cycles, [r for r in view.rows if r.kind == "cycle"])]
        items += [f"<li data-testid='crossing'>{lc.frequency_hz:.4f} Hz: spurious "
                  f"({html.escape(why)})</li>" for lc, why in spurious]
        notes = "".join(f"<li>note: {html.escape(n)}</li>"
                        for n in getattr(pred, "notes", []))
        self.crossings.object = _html(
            "crossings", f"<b>Crossings of the exact locus</b> (parameter set {view.generation})"
                         f"<ul style='margin:2px 0'>{''.join(items) or '<li>none in the band</li>'}"
                         f"{notes}</ul>")
        self._show_rows(view.rows, complete=False)
        self.attractors.object = _html("attractors", "<i>following the motion from every "
                                                     "crossing (census) ...</i>")
        self.status.object = _html("status", "<i>computing the sliding orbits and the "
                                             "census ...</i>")
        self._show_truncated()
        self._update_select(view.rows)
        self._show_errors()
        gen, loop = view.generation, view.loop
        self._worker.submit("full", lambda: full_view(loop, gen),
                            self._posted(self._apply_full, "census"))
        self._start_truncated(view)

    def _start_truncated(self, view):
        if self._harmonics is None:
            return
        N, gen, loop = self._harmonics, view.generation, view.loop
        self.truncated.object = _html("truncated", f"<i>truncated locus, N = {N} ...</i>")
        self._worker.submit("truncated", lambda: truncated_view(loop, N, gen),
                            self._posted(self._apply_truncated, "truncated locus"))

    def _show_rows(self, rows, complete):
        rs = self.session.loop.system
        head = ("<tr><th>kind</th><th>f [Hz]</th>"
                f"<th>{html.escape(amplitude_label(rs))}</th><th>what it is</th>"
                "<th>(47)</th><th>stability</th><th>sliding</th><th>found from</th></tr>")
        body = "".join(
            f"<tr data-testid='row-{r.key.replace(' ', '-')}'><td>{r.kind}</td>"
            f"<td style='text-align:right'>{r.frequency_hz:.4f}</td>"
            f"<td style='text-align:right'>{r.amplitude:.4g}</td><td>{html.escape(r.label)}</td>"
            f"<td>{r.tsypkin}</td><td>{r.stability}</td><td>{html.escape(r.sliding)}</td>"
            f"<td>{html.escape(r.origin)}</td></tr>" for r in rows)
        tail = "" if complete else ("<tr><td colspan='8'><i>sliding orbits: computing ..."
                                    "</i></td></tr>")
        self.cycles.object = _html(
            "cycles", "<table style='border-collapse:collapse;font-size:13px' border='1' "
                      f"cellpadding='3'>{head}{body}{tail}</table>")

    def _update_select(self, rows):
        old = self._selected_row()
        options = {f"{r.kind}: {r.frequency_hz:.4f} Hz, {r.label}": r.key for r in rows}
        keep = None
        if old is not None and rows:
            same = [r for r in rows if r.kind == old.kind] or rows
            keep = min(same, key=lambda r: abs(r.frequency_hz - old.frequency_hz)).key
        elif rows:
            keep = max((r for r in rows if r.kind == "cycle"), default=rows[0],
                       key=lambda r: r.frequency_hz).key
        self._rows = {r.key: r for r in rows}
        self.select.param.update(options=options, value=keep)
        self._show_waveform()

    def _selected_row(self):
        return getattr(self, "_rows", {}).get(self.select.value)

    def _show_waveform(self):
        row = self._selected_row()
        if row is None:
            self._wave_src.data = dict(t=[], v=[])
            self._sim_src.data = dict(t=[], v=[])
            self.wave_fig.title.text = "waveform (no cycle in the band)"
            return
        sim = self._simulation if (self._simulation is not None
                                   and self._simulation.row_key == row.key) else None
        periods = WAVE_PERIODS
        if sim is not None and sim.t.size:
            periods = float(sim.t[-1]) / float(row.source.period_s)
        t, v, label = row_waveform(row, periods)
        self._wave_src.data = dict(t=t, v=v)
        self._sim_src.data = (dict(t=sim.t, v=sim.values) if sim is not None
                              else dict(t=[], v=[]))
        self.wave_fig.yaxis[0].axis_label = label
        self.wave_fig.title.text = f"{row.kind} at {row.frequency_hz:.4f} Hz: {row.label}"
        if sim is None:
            self.simulation.object = _html("simulation", "")

    # ------------------------------------------------------------------ slow results
    def _posted(self, apply, what):
        """``done(result, error)`` for the worker: on the page's event loop (under the
        document lock, events held), ``apply(result)``, or a one-line message for an
        error."""
        doc = self._doc

        def on_page(result, error):
            with self._lock, pn.io.hold():
                if error is None:
                    self._page_errors.pop(what, None)
                    apply(result)
                    return
                self._page_errors[what] = f"{what}: {' '.join(str(error).split())}"
                if not isinstance(error, ValueError):     # a defect: logged for us
                    traceback.print_exception(error)
                self._show_errors()
                self.status.object = _html("status", "")

        def done(result, error):
            if doc is not None and doc.session_context is not None:
                with set_curdoc(doc):
                    pn.state.execute(lambda: on_page(result, error), schedule=True)
            else:          # a notebook: Panel sends the changes itself
                on_page(result, error)

        return done

    def _apply_full(self, full):
        if not self.session.current(full.generation):
            return        # computed for parameters the page no longer shows
        self._full = full
        self._show_rows(full.rows, complete=True)
        if full.attractors is None:
            self.attractors.object = _html("attractors", "<i>no census for a loop with "
                                                         "delay</i>")
        else:
            items = "".join(f"<li>{html.escape(a)}</li>" for a in full.attractors)
            self.attractors.object = _html("attractors",
                                           f"<ul style='margin:2px 0'>{items or '<li>none</li>'}"
                                           "</ul>")
        self.status.object = _html("status", "")
        self._update_select(full.rows)
        self._show_errors()

    def _apply_truncated(self, tv):
        if not self.session.current(tv.generation) or tv.harmonics != self._harmonics:
            return
        self._truncated = tv
        self._show_truncated()

    def _show_truncated(self):
        tv = self._truncated
        if self._harmonics is None or tv is None:
            self._trunc_src.data = dict(x=[], y=[], f=[], re=[], im=[])
            self._tcross_src.data = dict(x=[], y=[], f=[], re=[])
            if self._harmonics is None:
                self.truncated.object = _html("truncated", "")
            return
        lt = self._lt
        T = lambda v: np.arcsinh(np.asarray(v, float) / lt)  # noqa: E731
        self._trunc_src.data = dict(x=T(tv.F.real), y=T(tv.F.imag), f=tv.frequency_hz,
                                    re=tv.F.real, im=tv.F.imag)
        level = self.session.view.level
        self._tcross_src.data = dict(x=T([c[1] for c in tv.crossings]),
                                     y=np.full(len(tv.crossings), float(T(level))),
                                     f=[c[0] for c in tv.crossings],
                                     re=[c[1] for c in tv.crossings])
        fs = ", ".join(f"{c[0]:.4f}" for c in tv.crossings) or "none"
        self.truncated.object = _html("truncated", f"<b>Crossings of the locus truncated to "
                                                   f"N = {tv.harmonics}</b>: {fs} Hz")

    def _apply_simulation(self, sim):
        if not self.session.current(sim.generation):
            return
        row = self._selected_row()
        if row is None or row.key != sim.row_key:
            return
        self._simulation = sim
        self._show_waveform()
        self.simulation.object = _html(
            "simulation", "<b>Simulation</b> from the start of the selected waveform: "
                          + "; ".join(html.escape(s) for s in sim.summary))

    # ------------------------------------------------------------------ programmatic use
    def set_value(self, name, value):
        """Type ``value`` into field ``name``, as a user does on the page.

        Parameters
        ----------
        name : str
            A field of :attr:`session` (``k``, ``relay_low``, ...).
        value : float or str
            A number, or the text to type (a bad one gets the page's message).

        Raises
        ------
        ValueError
            For a name that is not a field.
        """
        text = value if isinstance(value, str) else format_value(value)
        self.session.parameter(name)
        self.fields[name].text = text

    def close(self):
        """End the background thread of this page."""
        self._worker.close()
