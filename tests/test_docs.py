"""The README and the documentation sources stay true to the code.

* the README is short (at most 200 lines) and names no commit, issue or machine path;
* its Python example runs and prints what its comments say;
* its table lists every command the CLI parser has, and nothing else;
* the script that draws its figure runs.
"""
from __future__ import annotations

import contextlib
import io
import re
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def _python_blocks(text):
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_is_short_and_has_no_history():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    # a commit hash (7-40 hex digits with at least one letter and one digit), an issue
    # number, or a path of a development machine has no place in a user's README
    hexes = [w for w in re.findall(r"\b[0-9a-f]{7,40}\b", text)
             if re.search(r"[a-f]", w) and re.search(r"\d", w)]
    assert hexes == []
    assert re.search(r"issue\s*#?\d|#\d{1,3}\b", text, flags=re.I) is None
    assert re.search(r"(/work/|/home/|/tmp/|/root/|\.\./shared)", text) is None


def test_readme_example_runs_and_says_what_it_prints():
    blocks = _python_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) == 1
    import matplotlib

    matplotlib.use("Agg")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], "README.md", "exec"), {"__name__": "readme"})
    lines = out.getvalue().splitlines()
    # the comments of the example state these values; they come from predict() and
    # simulate(), two independent computations that agree on the orbit to 1e-6
    assert "False True" in lines
    assert "7.3078 Hz, 3.796 deg" in lines
    assert "ok 7.3078 Hz" in lines


def test_readme_lists_every_cli_command():
    from castor_tsypkin.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    commands = set(sub.choices)
    text = README.read_text(encoding="utf-8")
    listed = set(re.findall(r"^\| `castor-tsypkin (\S+)` \| .+ \|$", text, flags=re.M))
    assert listed == commands


def test_readme_figure_script_reruns(tmp_path):
    script = ROOT / "docs" / "scripts" / "readme_figure.py"
    out = tmp_path / "locus.png"
    ns = runpy.run_path(str(script))
    pred = ns["make_figure"](out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the caption's numbers: the wobble crossing and the orbit it settles on
    wob = pred.limit_cycles[-1]
    assert f"{wob.frequency_hz:.4f}" == "8.7475" and wob.sliding_at_switch
    assert f"{wob.sliding_orbit.frequency_hz:.4f}" == "7.3078"
    # the committed figure exists where the README points
    assert (ROOT / "docs" / "_static" / "case5_locus.png").is_file()
