"""Faults and limits (issue #11): Ctrl-C, discrete-time input, divergence bounds, bounded
memory, ill-conditioned plants, silent NaN, small CLI defects."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from castor_tsypkin import cli

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ["sweep", "--case", "5", "--param", "k", "1e4:1e6:100:log", "--param", "v", "5:40:100",
         "--what", "orbits", "--json"]


# ------------------------------------------------------------------ interrupts
def _procs():
    """{pid: (state, ppid, pgid)} from /proc/*/stat (psutil is not a dependency)."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                st = f.read()
        except OSError:
            continue
        rest = st[st.rindex(")") + 2:].split()
        out[int(d)] = (rest[0], int(rest[1]), int(rest[2]))
    return out


def _group(pgid, exclude=()):
    return [pid for pid, (state, _, pg) in _procs().items()
            if pg == pgid and state != "Z" and pid not in exclude]


def _start(args, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    err = open(tmp_path / "stderr.txt", "w+")
    p = subprocess.Popen([sys.executable, "-m", "castor_tsypkin", *args], cwd=tmp_path,
                         stdout=subprocess.DEVNULL, stderr=err, env=env, text=True,
                         start_new_session=True)
    return p, err


def _wait_for(p, err, pattern, children=0, timeout=120.0):
    """Wait until stderr shows ``pattern`` and the group has ``children`` more processes."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        assert p.poll() is None, "the command ended before it could be interrupted"
        err.seek(0)
        if pattern in err.read() and len(_group(p.pid, exclude=(p.pid,))) >= children:
            return
        time.sleep(0.2)
    raise AssertionError(f"no {pattern!r} within {timeout} s")


def _interrupt(p, err):
    """SIGINT to the whole group, as Ctrl-C at a terminal; returns (status, seconds, stderr)."""
    t0 = time.monotonic()
    os.killpg(p.pid, signal.SIGINT)
    try:
        status = p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()
        raise AssertionError("no exit within 10 s of SIGINT") from None
    elapsed = time.monotonic() - t0
    err.seek(0)
    return status, elapsed, err.read()


def _assert_interrupted(status, elapsed, text, pgid):
    assert status == 130
    # the brief's bound; the measured time is ~0.1-0.3 s on the 2 shared cores
    assert elapsed < 2.0, elapsed
    assert "Traceback" not in text and "Error" not in text, text
    lines = [ln for ln in text.splitlines() if not ln.startswith("sweep: ")]
    assert lines == ["castor-tsypkin: interrupted"], text
    time.sleep(0.3)  # let the kernel reap the killed workers
    assert _group(pgid) == [], "a worker process outlived the interrupted command"


def test_sigint_sweep_with_two_workers(tmp_path):
    p, err = _start(SWEEP + ["-o", "x.png", "--workers", "2"], tmp_path)
    _wait_for(p, err, "sweep: ", children=2)   # workers running, chunks done
    pgid = p.pid
    _assert_interrupted(*_interrupt(p, err), pgid)


def test_sigint_sweep_serial(tmp_path):
    """Serial path: the chunks run compiled kernels in the process itself (formerly a
    64-line ``SystemError: CPUDispatcher(...) returned a result with an exception set``)."""
    p, err = _start(SWEEP + ["--workers", "1"], tmp_path)
    _wait_for(p, err, "sweep: ")
    _assert_interrupted(*_interrupt(p, err), p.pid)


def test_sigint_simulate(tmp_path):
    """A 1e4 s simulation of case 5 runs ~60 s on two shared cores (its event loop in
    pieces of SIM_CHUNK_STEPS grid steps, then the steady-state analysis)."""
    p, err = _start(["simulate", "--case", "5", "--duration", "1e4"], tmp_path)
    time.sleep(6.0)
    assert p.poll() is None
    _assert_interrupted(*_interrupt(p, err), p.pid)


def test_killed_parent_leaves_no_worker(tmp_path):
    """``kill -9`` of the parent mid-sweep: the workers die with it (PR_SET_PDEATHSIG);
    formerly they ran on at 90 % CPU."""
    p, err = _start(SWEEP + ["--workers", "2"], tmp_path)
    _wait_for(p, err, "sweep: ", children=2)
    workers = _group(p.pid, exclude=(p.pid,))
    assert len(workers) >= 2
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    t0 = time.monotonic()
    while _group(p.pid) and time.monotonic() - t0 < 5.0:
        time.sleep(0.1)
    assert _group(p.pid) == [], "orphaned workers"


def test_systemerror_from_interrupted_kernel(capsys, monkeypatch):
    """numba turns a KeyboardInterrupt set during a kernel into ``SystemError`` with the
    interrupt as its context: the CLI reports it as an interrupt, not a traceback."""
    def run(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise SystemError("CPUDispatcher(<function _follow_steps>) returned a result "
                              "with an exception set") from None

    monkeypatch.setattr(cli, "_interrupt_said", [])
    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    parser.set_defaults(func=run)
    sub = next(a for a in parser._actions if a.dest == "command")
    sub.choices["cases"].set_defaults(func=run)
    prev = signal.getsignal(signal.SIGINT)
    try:
        assert cli.main(["cases"]) == 130
    finally:
        signal.signal(signal.SIGINT, prev)
    assert capsys.readouterr().err == "castor-tsypkin: interrupted\n"
    with pytest.raises(SystemError):  # a SystemError of another cause is not hidden
        def bad(args):
            raise SystemError("other")
        sub.choices["cases"].set_defaults(func=bad)
        cli.main(["cases"])
    signal.signal(signal.SIGINT, prev)


# ------------------------------------------------------------------ system checks
def _discrete_inputs():
    import control as ct
    from scipy import signal as sps

    class Sampled:  # anything with a sampling time
        dt = 0.05

    return [ct.tf([1], [1, 0.5], dt=0.1), ct.ss([[0.5]], [[1]], [[1]], [[0]], dt=0.1),
            ct.tf([1], [1, 0.5], dt=True), sps.dlti([1], [1, 0.5], dt=0.1), Sampled()]


@pytest.mark.parametrize("k", range(5))
def test_discrete_time_input_rejected(k):
    """Formerly ``predict(ct.tf([1], [1, 0.5], dt=0.1))`` gave the locus of 1/(p+0.5)."""
    from castor_tsypkin import predict
    from castor_tsypkin.relay.system import as_relay_system, discrete_time_message

    sys_ = _discrete_inputs()[k]
    msg = discrete_time_message(sys_.dt)
    with pytest.raises(ValueError) as e1:
        as_relay_system(sys_)
    assert str(e1.value) == msg and "discrete-time" in msg
    with pytest.raises(ValueError, match="discrete-time"):
        predict(sys_)


def test_continuous_time_inputs_still_accepted():
    import control as ct

    from castor_tsypkin.relay.system import as_relay_system

    for s in (ct.tf([1], [1, 3, 3, 1]), ct.tf([1], [1, 3, 3, 1], dt=0),
              ct.ss(ct.tf([1], [1, 3, 3, 1]))):
        rs = as_relay_system(s)
        # G(0) = 1 for 1/(p+1)^3: -C A^-1 B
        assert float(-rs.C @ np.linalg.solve(rs.A, rs.B)) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("omega", [1 + 2j, np.array([1.0, 2.0 + 0.5j]), [3.0, 1j], 2 + 0j])
def test_complex_omega_rejected(omega):
    from castor_tsypkin.relay.locus import exact_locus, switching_bound

    rs = _cube()
    with pytest.raises(ValueError, match="omega must be real"):
        exact_locus(rs, omega)
    with pytest.raises(ValueError, match="omega must be real"):
        switching_bound(rs, omega)


def test_complex_omega_rejected_by_cycle_functions():
    from castor_tsypkin.relay.cycles import exact_waveform, half_period_jacobian, symmetric_start

    rs = _cube()
    for fn in (symmetric_start, exact_waveform, half_period_jacobian):
        with pytest.raises(ValueError, match="omega must be real"):
            fn(rs, 1.7 + 0.1j)


def _cube(gain=1.0, d=1.0):
    from castor_tsypkin.relay.system import tf_relay_system

    return tf_relay_system(f"{gain!r}", "1 3 3 1", relay_height=d)
