"""Drive the explorer page in a headless system Chromium: start ``castor-tsypkin explore``,
launch the browser with Playwright, and (run as a script) take the screenshot of the
docs.

Usage: ``python tools/explorer_browser.py [--out docs/_static/explorer.png]`` makes the
screenshot of case 5 with the truncated locus (N = 5) and the simulation of the stable
sliding orbit overlaid on its waveform.  The browser tests
(``tests/test_explorer_browser.py``) start the server and the browser with the same
functions.

Playwright's own browser download does not work on these machines: the browser is
Debian's ``chromium`` (``apt-get install chromium``; ``.ci/run`` installs it), at
``$CASTOR_TSYPKIN_CHROMIUM`` or ``/usr/bin/chromium``.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the system Chromium
CHROMIUM = os.environ.get("CASTOR_TSYPKIN_CHROMIUM", "/usr/bin/chromium")
#: the flags of a headless Chromium on a machine without network, GPU or sandbox
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


def start_server(args, stderr, timeout=900.0):
    """Start ``python -m castor_tsypkin explore ARGS --no-browser --port 0`` in its own
    process group and read the URL from its first stdout line.

    Parameters
    ----------
    args : list of str
        The system options, e.g. ``["--case", "5"]``.
    stderr : file
        Where the server's standard error goes.
    timeout : float
        Seconds to wait for the URL (a cold start compiles the numba kernels first).

    Returns
    -------
    (subprocess.Popen, str)
        The server process and its URL.

    Raises
    ------
    RuntimeError
        If no URL came within ``timeout`` (the process is killed).
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "castor_tsypkin", "explore", *args,
                             "--no-browser", "--port", "0"], stdout=subprocess.PIPE,
                            stderr=stderr, text=True, env=env, cwd=ROOT,
                            start_new_session=True)
    first = []
    reader = threading.Thread(target=lambda: first.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    if not first or not first[0].startswith("http://127.0.0.1:"):
        stop(proc)
        raise RuntimeError(f"castor-tsypkin explore gave no URL within {timeout:g} s: {first}")
    return proc, first[0].strip()


def stop(proc):
    """Kill the server's process group (if it still runs) and reap it."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def launch(playwright, user_data_dir, width=1400, height=1600):
    """A headless Chromium context on a fresh profile in ``user_data_dir``.

    Parameters
    ----------
    playwright : playwright.sync_api.Playwright
    user_data_dir : str or Path
        An empty directory for the browser's profile.
    width, height : int
        Viewport in CSS pixels.

    Returns
    -------
    playwright.sync_api.BrowserContext
    """
    return playwright.chromium.launch_persistent_context(
        str(user_data_dir), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
        viewport={"width": width, "height": height})


def screenshot(out):
    """Make the docs' screenshot of case 5 at ``out`` (PNG)."""
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp, open(Path(tmp) / "stderr.txt", "w") as err:
        proc, url = start_server(["--case", "5"], err)
        try:
            with sync_playwright() as pw:
                ctx = launch(pw, Path(tmp) / "profile", height=1500)
                page = ctx.new_page()
                page.set_default_timeout(60_000)
                page.goto(url)
                page.get_by_test_id("attractors").filter(has_text="asymmetric").wait_for()
                field = page.get_by_test_id("param-harmonics")
                field.fill("5")
                field.press("Enter")
                page.get_by_test_id("truncated").filter(has_text="Hz").wait_for()
                select = page.locator("select")
                label = next(t for t in select.locator("option").all_inner_texts()
                             if "asymmetric sliding orbit" in t)
                select.select_option(label=label)
                page.get_by_role("button", name="simulate").click()
                page.get_by_test_id("simulation").filter(has_text="end of the run").wait_for()
                page.mouse.move(0, 0)
                page.wait_for_timeout(500)
                page.screenshot(path=str(out), full_page=True)
                ctx.close()
        finally:
            stop(proc)


def main(argv=None):
    """``python tools/explorer_browser.py [--out FILE]``: write the screenshot."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "_static" / "explorer.png"))
    args = ap.parse_args(argv)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    screenshot(args.out)
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
