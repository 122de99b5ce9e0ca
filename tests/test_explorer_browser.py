"""The explorer in a real browser: ``castor-tsypkin explore --no-browser --port 0`` as a
subprocess, driven by Playwright in a headless system Chromium (``/usr/bin/chromium``,
which ``.ci/run`` installs where it is missing; Playwright downloads no browser here).

One server and one browser page are shared by the tests of this module, in order: the
case 5 page and its wobble crossing, a new ``k`` and the crossings ``predict`` gives for
it (with the warm update time measured and printed, not asserted), bad values, the
truncated locus and the simulation, the listening socket, the console, Ctrl-C.
"""
from __future__ import annotations

import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from castor_tsypkin import locus_crossings, paper_case, predict

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))
import explorer_browser as eb  # noqa: E402  (tools/: shared with the docs' screenshot)

CASE5 = paper_case(5)

sync_api = pytest.importorskip("playwright.sync_api")
pytest.importorskip("panel")
if not os.path.exists(eb.CHROMIUM):
    if os.environ.get("CI"):
        pytest.fail(f"no Chromium at {eb.CHROMIUM}: .ci/run installs it (apt-get install "
                    "chromium)", pytrace=False)
    pytest.skip(f"no Chromium at {eb.CHROMIUM} (apt-get install chromium)",
                allow_module_level=True)


def _fast_freqs(params):
    return [lc.frequency_hz for lc in
            predict(params, sliding_orbits=False, census=False).limit_cycles]


# ------------------------------------------------------------------ fixtures
def _group(pgid):
    """Live processes of the process group ``pgid`` (from /proc; no psutil)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                st = f.read()
        except OSError:
            continue
        rest = st[st.rindex(")") + 2:].split()
        if int(rest[2]) == pgid and rest[0] != "Z":
            out.append(int(d))
    return out


class Server:
    def __init__(self, proc, url, stderr):
        self.proc, self.url, self.stderr = proc, url, stderr

    @property
    def port(self):
        return int(self.url.rstrip("/").rsplit(":", 1)[1])


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    err = open(tmp_path_factory.mktemp("explore") / "stderr.txt", "w+")
    # a cold start compiles the numba kernels before serving (~35 s idle, minutes on a
    # loaded machine): the URL comes once the page can be served without a compile
    proc, url = eb.start_server(["--case", "5"], err, timeout=900)
    try:
        yield Server(proc, url, err)
    finally:
        eb.stop(proc)
        err.close()


def _text(f):
    f.seek(0)
    return f.read()


@pytest.fixture(scope="module")
def browser(server, tmp_path_factory):
    """``(page, console_errors, page_errors, requests)`` of one page on the server."""
    pw = sync_api.sync_playwright().start()
    ctx = eb.launch(pw, tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp()))
    page = ctx.new_page()
    errors, page_errors, requests = [], [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: page_errors.append(str(e)))
    page.on("request", lambda r: requests.append(r.url))
    page.set_default_timeout(30_000)
    page.goto(server.url, timeout=120_000)
    try:
        yield page, errors, page_errors, requests
    finally:
        ctx.close()
        pw.stop()


def _crossings(page):
    return page.get_by_test_id("crossings")


def _wait_text(locator, text, timeout=30_000):
    locator.filter(has_text=text).wait_for(timeout=timeout)


def _type(page, name, text):
    field = page.get_by_test_id(f"param-{name}")
    field.fill(text)
    field.press("Enter")


#: in the page: type ``text`` into ``input``, send it as the field's change event, and
#: resolve with the milliseconds until the crossings box shows ``expected`` (a
#: MutationObserver on the box's shadow root), or -1 after 20 s
_TIMED_CHANGE = """
([input, root, text, expected]) => new Promise((resolve) => {
  let t0 = 0;
  const seen = () => {
    const box = root.querySelector('[data-testid="crossings"]');
    return box !== null && box.textContent.includes(expected);
  };
  const obs = new MutationObserver(() => {
    if (seen()) { const dt = performance.now() - t0; obs.disconnect(); resolve(dt); }
  });
  obs.observe(root, {subtree: true, childList: true, characterData: true});
  input.value = text;
  t0 = performance.now();
  input.dispatchEvent(new Event('change'));
  setTimeout(() => { obs.disconnect(); resolve(-1); }, 20000);
})
"""


def _timed_change(page, name, value, expected):
    field = page.get_by_test_id(f"param-{name}").element_handle()
    root = _crossings(page).element_handle().evaluate_handle("e => e.getRootNode()")
    return page.evaluate(_TIMED_CHANGE, [field, root, value, expected])


# ------------------------------------------------------------------ the tests, in order
def test_case5_page_shows_the_wobble_crossing(browser):
    page, *_ = browser
    # the exact-locus wobble crossing of case 5 (README; the paper's N -> inf limit)
    _wait_text(_crossings(page), "8.7475 Hz")
    assert "8.7475 Hz: sliding at the switch (32)" in _crossings(page).inner_text()
    # one field per parameter of the loop, found by its data-testid
    from castor_tsypkin.explorer.parameters import parameter_table

    for p in parameter_table(CASE5):
        field = page.get_by_test_id(f"param-{p.name}")
        assert field.count() == 1 and float(field.input_value()) == p.value
    # the census arrives on its own: the stable asymmetric orbit is the attractor
    _wait_text(page.get_by_test_id("attractors"), "asymmetric 7.30778 Hz")


def test_typing_k_shows_the_crossings_predict_gives(browser, record_property, capsys):
    page, *_ = browser
    k = 1.5e5
    expect = _fast_freqs(CASE5.replace(k=k))
    _type(page, "k", "1.5e5")
    _wait_text(_crossings(page), f"{expect[-1]:.4f} Hz")
    text = _crossings(page).inner_text()
    shown = [float(line.split(" Hz")[0]) for line in text.splitlines() if " Hz:" in line]
    # each crossing as predict gives it for that k, to the 4 decimals the page prints
    assert shown == [round(f, 4) for f in expect]

    # the warm update: field change -> new numbers in the page, measured in the page
    # (reported, not asserted: it depends on the machine's load)
    times = []
    for i, kk in enumerate([1.05e5, 1.1e5, 1.15e5, 1.2e5, 1.25e5, 1.3e5, 1.35e5, 1.4e5,
                            1.45e5, 1.55e5, 1.6e5, 1.65e5]):
        want = f"{_fast_freqs(CASE5.replace(k=kk))[-1]:.4f} Hz"
        dt = _timed_change(page, "k", f"{kk:g}", want)
        assert dt >= 0, f"k = {kk:g}: the page did not show {want} within 20 s"
        if i >= 2:                      # the first two warm the page's code paths
            times.append(dt)
    # while a long census runs (k = 2e5: ~4 s of sliding orbits and census in the
    # worker thread), a change still shows at once
    _type(page, "k", "2e5")
    _wait_text(_crossings(page), f"{_fast_freqs(CASE5.replace(k=2e5))[-1]:.4f} Hz")
    busy = _timed_change(page, "k", "1.9e5",
                         f"{_fast_freqs(CASE5.replace(k=1.9e5))[-1]:.4f} Hz")
    assert busy >= 0
    cpu = next((ln.split(":", 1)[1].strip() for ln in open("/proc/cpuinfo")
                if ln.startswith("model name")), "unknown CPU")
    line = (f"explorer warm update, case 5, field change -> new crossings on the page: "
            f"median {statistics.median(times):.0f} ms, max {max(times):.0f} ms over "
            f"{len(times)} changes; {busy:.0f} ms while a census runs ({cpu}, "
            f"{os.cpu_count()} CPUs)")
    record_property("explorer_warm_update_ms", statistics.median(times))
    with capsys.disabled():
        print("\n" + line)


def test_bad_values_get_a_message_and_the_server_survives_100(browser, server):
    page, *_ = browser
    message = page.get_by_test_id("message")
    head = _crossings(page).inner_text().splitlines()[0]     # "... (parameter set N)"
    _type(page, "k", "abc")
    _wait_text(message, "k must be a number, got 'abc' [N/m]")
    assert _crossings(page).inner_text().splitlines()[0] == head
    for i in range(100):     # three kinds of bad value, each text new (so each is sent)
        text, words = [(f"x{i}", f"got 'x{i}'"), (f"-{i + 1}", f"got -{i + 1}.0 [N/m]"),
                       (f"{i + 1}e999", f"got '{i + 1}e999'")][i % 3]
        _type(page, "k", text)
        _wait_text(message, words, timeout=10_000)
    assert server.proc.poll() is None
    assert "Traceback" not in message.inner_text()
    assert _crossings(page).inner_text().splitlines()[0] == head   # nothing applied
    # an impossible relay (levels of the same sign): the API's refusal, on the page
    _type(page, "relay_low", "0.5")
    _wait_text(message, "relay levels must satisfy high > 0 > low")
    _type(page, "relay_low", "-1")
    # ... and a good value still updates the page and clears the message
    want = _fast_freqs(CASE5.replace(k=1.7e5))[-1]
    _type(page, "k", "1.7e5")
    _wait_text(_crossings(page), f"{want:.4f} Hz")
    assert "must be" not in message.inner_text()


def test_truncated_locus_and_simulation(browser, tmp_path):
    page, *_ = browser
    _type(page, "k", "1e5")
    _wait_text(_crossings(page), "8.7475 Hz")
    _type(page, "harmonics", "5")
    expect = [c.frequency_hz for c in locus_crossings(CASE5, harmonics=5)]
    _wait_text(page.get_by_test_id("truncated"), ", ".join(f"{f:.4f}" for f in expect))
    _wait_text(page.get_by_test_id("attractors"), "asymmetric 7.30778 Hz")
    select = page.locator("select")
    orbit = next(t for t in select.locator("option").all_inner_texts()
                 if "7.3078 Hz, asymmetric sliding orbit" in t)
    select.select_option(label=orbit)
    page.get_by_role("button", name="simulate").click()
    sim = page.get_by_test_id("simulation")
    _wait_text(sim, "end of the run")
    # started on the stable orbit, the event-exact simulation stays on it: its steady
    # frequency (exact switch times) is the Newton orbit's 7.30778 Hz to the 4 decimals
    # printed (they agree to ~1e-9 Hz, far from a rounding edge of 7.3078)
    assert "end of the run: 7.3078 Hz" in sim.inner_text()
    png = tmp_path / "explorer.png"
    page.screenshot(path=str(png), full_page=True)
    head = png.read_bytes()[:24]
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and width >= 1000 and height >= 1000


def _listeners(port):
    """``[(family, address)]`` of the sockets listening on ``port`` (/proc/net/tcp*)."""
    out = []
    for fam in ("tcp", "tcp6"):
        try:
            lines = open(f"/proc/net/{fam}").read().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            local, state = ln.split()[1], ln.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:     # 0A: TCP_LISTEN
                out.append((fam, addr))
    return out


def test_server_listens_on_127_0_0_1_only(server):
    # one IPv4 listener, on 127.0.0.1 (little-endian hex 0100007F), none on IPv6
    assert _listeners(server.port) == [("tcp", "0100007F")]
    with socket.create_connection(("127.0.0.1", server.port), timeout=5):
        pass
    # another loopback address of this machine: a wildcard bind would accept it
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("127.0.0.2", server.port), timeout=5).close()


def test_no_console_errors_and_nothing_fetched_from_elsewhere(browser, server):
    page, errors, page_errors, requests = browser
    assert errors == [] and page_errors == []
    assert requests and all(u.startswith(server.url) or u.startswith(("data:", "blob:"))
                            for u in requests), [u for u in requests
                                                 if not u.startswith(server.url)]


def test_ctrl_c_stops_the_server_with_one_line(server):
    os.killpg(server.proc.pid, signal.SIGINT)
    try:
        status = server.proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pytest.fail("no exit within 10 s of SIGINT")
    assert status == 130
    assert _text(server.stderr) == "castor-tsypkin: interrupted\n"
    time.sleep(0.3)
    assert _group(server.proc.pid) == []
