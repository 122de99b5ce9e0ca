"""No file is ever lost (issue 30, item 3).

Every command that writes a file writes it to a temporary file in the same folder and
renames it over the target (``castor_tsypkin._atomic``).  Here the last two steps fail
on purpose (``os.replace`` or the flush to disk, ``os.fsync``, raise ENOSPC as a full
disk does): the command exits 2 with one line naming the option, the old file is byte
for byte as it was, and no temporary file is left beside it.  Also: png, svg and pdf
are written; an empty file name is refused before any work; a closed standard output is
an error (status 2), not a silent success.
"""
from __future__ import annotations

import errno
import os
import pathlib
import subprocess
import sys

import pytest
from contract import assert_answer, assert_one_line_error

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: (command id, argv before the file, the option, argv after it); small loops and short
#: runs, so that each command reaches its write in a second or two
WRITERS = [
    ("locus", ["locus", "--tf", "1", "1 3 3 1"], "-o", []),
    ("predict", ["predict", "--tf", "1", "1 3 3 1", "--no-census"], "--plot", []),
    ("simulate", ["simulate", "--tf", "1", "1 3 3 1", "--duration", "2"], "--plot", []),
    ("sweep", ["sweep", "--case", "5", "--param", "v", "15:25:2", "--workers", "1"], "-o", []),
    ("continue", ["continue", "--tf", "1", "1 3 3 1", "--param", "relay_height", "1:1.2",
                  "--steps", "3"], "-o", []),
    ("autotune", ["autotune", "--tf", "1", "1 1", "--delay", "0.5"], "--plot", []),
]
OLD = b"the user's previous figure, which must survive\n" * 50


def _disk_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("what", ["replace", "fsync"])
@pytest.mark.parametrize("cid,before,option,after", WRITERS, ids=[w[0] for w in WRITERS])
def test_failed_write_keeps_the_old_file(run_cli, tmp_path, monkeypatch, cid, before, option,
                                         after, what):
    target = tmp_path / "old.png"
    target.write_bytes(OLD)
    monkeypatch.setattr(os, what, _disk_full)
    status, out, err = run_cli([*before, option, target, *after])
    flag = "-o/--output" if option == "-o" else option
    assert_one_line_error(status, out, err, f"{flag} {target}", "no space left on device")
    assert target.read_bytes() == OLD                    # byte-identical
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.png"]   # no temporary file


@pytest.mark.parametrize("cid,before,option,after", WRITERS, ids=[w[0] for w in WRITERS])
def test_empty_file_name_is_refused_before_the_work(run_cli, cid, before, option, after):
    """``--plot ''`` and ``-o ''`` are errors (formerly accepted silently)."""
    status, out, err = run_cli([*before, option, "", *after])
    assert_one_line_error(status, out, err, "file name is empty")


@pytest.mark.parametrize("ext,magic", [("svg", b"<?xml"), ("pdf", b"%PDF"), ("png", b"\x89PNG")])
@pytest.mark.parametrize("cid", ["locus", "predict"])
def test_matplotlib_formats_are_written(run_cli, tmp_path, cid, ext, magic):
    """``-o plot.svg`` and ``-o plot.pdf`` (formerly refused: '-o must name a .png
    file'); the file starts with its format's signature."""
    before, option, after = next((b, o, a) for c, b, o, a in WRITERS if c == cid)
    target = tmp_path / f"plot.{ext}"
    target.write_bytes(OLD)
    status, out, err = run_cli([*before, option, target, *after])
    assert_answer(status, out, err)
    assert status == 0
    assert target.read_bytes().startswith(magic)
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]


def test_unknown_format_is_refused(run_cli, tmp_path):
    status, out, err = run_cli(["locus", "--case", "5", "-o", tmp_path / "plot.xyz"])
    assert_one_line_error(status, out, err, "unknown figure format 'xyz'", "png, svg, pdf")


def test_paper_out_empty_is_refused(run_cli):
    """``paper --out ''`` formerly wrote its figures into the current folder."""
    status, out, err = run_cli(["paper", "--quick", "--out", ""])
    assert_one_line_error(status, out, err, "--out", "empty")


def test_paper_writes_atomically(tmp_path, monkeypatch):
    """The report's writer (its figures and report.md/html go through ``_atomic``):
    a failed rename keeps the old report byte-identical, with no temporary file."""
    import matplotlib.pyplot as plt

    from castor_tsypkin import _atomic
    from castor_tsypkin.studies.paper import _save

    report = tmp_path / "report.md"
    report.write_bytes(OLD)
    fig_path = tmp_path / "fig.png"
    fig_path.write_bytes(OLD)
    monkeypatch.setattr(os, "replace", _disk_full)
    with pytest.raises(OSError) as info:
        _atomic.write_text(report, "new report")
    assert info.value.filename == str(report)
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    with pytest.raises(OSError):
        _save(fig, fig_path)
    assert report.read_bytes() == OLD and fig_path.read_bytes() == OLD
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "report.md"]


def test_replaced_file_keeps_its_permissions_and_links(tmp_path):
    """A successful write keeps the old file's mode, and a symbolic link goes on naming
    the (new) file instead of being replaced by it."""
    from castor_tsypkin import _atomic

    target = tmp_path / "data.txt"
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.txt"
    link.symlink_to(target)
    _atomic.write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    assert (os.stat(target).st_mode & 0o777) == 0o640


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux /dev/full")
def test_a_device_is_written_in_place_not_replaced(run_cli):
    """``--plot /dev/full``: the device is written (and fails: ENOSPC), never replaced
    by a regular file (a rename over it would, as root, destroy the device node)."""
    status, out, err = run_cli(["predict", "--tf", "1", "1 3 3 1", "--no-census",
                                "--plot", "/dev/full"])
    assert_one_line_error(status, out, err, "--plot /dev/full: no space left on device")
    assert not os.path.isfile("/dev/full")      # still a character device


def test_closed_stdout_is_an_error(tmp_path):
    """``predict --json >&-``: formerly exit 0 with nothing written."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "castor_tsypkin", "predict", "--tf", "1", "1 1", "--json"]
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                       env=env, cwd=tmp_path, timeout=60, preexec_fn=lambda: os.close(1))
    assert p.returncode == 2
    assert p.stderr.splitlines() == ["castor-tsypkin: error: writing standard output: "
                                     "it is closed"]
