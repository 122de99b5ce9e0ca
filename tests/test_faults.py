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


_STARTED = []


@pytest.fixture(autouse=True)
def _no_leftovers():
    """Whatever a test started is killed (its whole group), even when the test fails."""
    yield
    while _STARTED:
        pgid = _STARTED.pop()
        for pid in _group(pgid):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass


def _start(args, tmp_path, **extra_env):
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1", **extra_env)
    err = open(tmp_path / "stderr.txt", "w+")
    p = subprocess.Popen([sys.executable, "-m", "castor_tsypkin", *args], cwd=tmp_path,
                         stdout=subprocess.DEVNULL, stderr=err, env=env, text=True,
                         start_new_session=True)
    _STARTED.append(p.pid)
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
    # progress lines, and the cost line of a run started with --force
    lines = [ln for ln in text.splitlines()
             if not ln.startswith("sweep: ") and "(--force; Ctrl-C stops it)" not in ln]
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
    pieces of SIM_CHUNK_STEPS grid steps, then the steady-state analysis); its estimate
    is above the cost limit, so it needs --force (which prints the estimate first)."""
    p, err = _start(["simulate", "--case", "5", "--duration", "1e4", "--force"], tmp_path)
    time.sleep(6.0)
    assert p.poll() is None
    _assert_interrupted(*_interrupt(p, err), p.pid)


def test_sigint_during_first_compilation(tmp_path):
    """The one-time numba compilation (~80 s; here forced by an empty cache directory)
    swallows a KeyboardInterrupt raised inside LLVM's callbacks: the CLI ends the
    process itself (formerly it ran on for minutes after Ctrl-C)."""
    p, err = _start(["predict", "--case", "5"], tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "nc"))
    time.sleep(10.0)          # well inside the compilation of the kernels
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


# ------------------------------------------------------------------ divergence bound
@pytest.mark.parametrize("gain, d", [(1e8, 1.0), (1.0, 1e7)])
def test_large_loop_gain_gives_the_cycle_not_divergence(gain, d):
    """Formerly ``simulate --tf 1e8 "1 3 3 1"`` (and d = 1e7) said "diverged" at t = 1.33 s:
    the fixed 1e6 bound.  The simulated steady cycle must be predict's stable one."""
    from castor_tsypkin import predict
    from castor_tsypkin.relay.simulation import simulate

    rs = _cube(gain, d)
    lc, = predict(rs, band_hz=None, sliding_orbits=False).limit_cycles
    # G(p) = K/(p+1)^3: Im G(j w) = 0 at w = sqrt(3) for the first harmonic; the exact
    # cycle is near it (0.2718 Hz vs 0.2757 Hz)
    assert lc.frequency_hz == pytest.approx(np.sqrt(3) / (2 * np.pi), rel=0.02)
    # the largest multiplier is 0.147: 200 s = 54 periods converge far below 1e-6
    res = simulate(rs, initial="small", duration=200.0)
    assert res.status == "ok" and res.steady.periodic
    # both are exact (event-exact simulation vs closed-form cycle), converged to the
    # 1e-6 periodicity tolerance: agreement to 1e-6 relative
    assert res.steady.peak_output == pytest.approx(lc.amplitude_output, rel=1e-6)
    assert res.steady.frequency_hz == pytest.approx(lc.frequency_hz, rel=1e-6)
    # the motion respects the rigorous bound |y| <= d ||g||_1 + kappa |x0| (||g||_1 = K
    # for K/(p+1)^3, g >= 0)
    assert np.max(np.abs(res.y)) <= d * gain * (1 + 1e-3) + 1e-5 * 1.3


def test_output_bound_closed_forms():
    from castor_tsypkin.relay.bounds import output_bound

    # 1/(p+1): g = e^-t, ||g||_1 = 1, sup|e^-t| = 1; trapezoid with h = T/400 = 0.11 s
    # overestimates by h^2/12 ~ 1e-3
    l1, kap = output_bound([[-1.0]], [1.0], [1.0])
    assert l1 == pytest.approx(1.0, rel=2e-3) and kap == pytest.approx(1.0)
    # K/(p+1)^3 (g = K t^2 e^-t / 2 >= 0): ||g||_1 = K
    rs = _cube(5.0)
    l1, _ = output_bound(rs.A, rs.B, rs.C)
    assert l1 == pytest.approx(5.0, rel=2e-3)
    # not Hurwitz: no finite bound
    assert output_bound([[1.0]], [1.0], [1.0]) == (np.inf, np.inf)
    assert output_bound([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], [1.0, 0.0]) == (np.inf, np.inf)


def test_unstable_plant_still_diverges_and_castor_keeps_one_radian():
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.relay.filippov import FilippovFlow
    from castor_tsypkin.relay.system import tf_relay_system

    # y' = y + w, |w| = d = 1, y0 = 3: y = 1 + 2 e^t passes the generic bound 1e6 * 3
    segs = FilippovFlow(tf_relay_system([1], [1, -1])).advance([3.0], 1, 100.0)
    assert segs[-1].end == "diverged"
    assert segs[-1].t1 == pytest.approx(np.log((3e6 - 1) / 2), rel=1e-12)
    assert FilippovFlow(paper_case(18).relay_system())._limit(np.zeros(4)) == 1.0


# ------------------------------------------------------------------ bounded memory, costs
def test_long_simulation_keeps_a_bounded_tail(monkeypatch):
    """The run is integrated in pieces and keeps at most MAX_SEGMENTS segments and
    MAX_SAMPLES samples (formerly everything: ~25 MB/s for case 5); the steady state
    of the kept tail is the same as the one of the whole run."""
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.relay import simulation as F

    full = F.simulate(paper_case(5), duration=40.0)
    assert full.notes == [] and len(full.segments) > 1000
    monkeypatch.setattr(F, "SIM_CHUNK_STEPS", 700)     # ~1.4 s pieces: 29 of them
    monkeypatch.setattr(F, "MAX_SEGMENTS", 300)
    monkeypatch.setattr(F, "MAX_SAMPLES", 2000)
    res = F.simulate(paper_case(5), duration=40.0)
    # output step coarsened to 40 s / 1000; 1000 grid samples + one per segment (1174)
    # are more than 2000: the first ones are dropped
    assert len(res.segments) == 300 and res.t.size == 2000 and len(res.events) == 300
    assert res.t[0] > 0 and res.t[-1] == pytest.approx(40.0) and np.all(np.diff(res.t) >= 0)
    assert any("MAX_SEGMENTS = 300" in n for n in res.notes)
    assert res.switches == full.switches
    # the pieces restart from exact end states: the same motion to rounding; a converged
    # cycle (periodic to 1e-6) measured on fewer periods agrees to ~1e-9
    st, sf = res.steady, full.steady
    assert st.periodic and sf.periodic
    assert st.frequency_hz == pytest.approx(sf.frequency_hz, rel=1e-8)
    assert st.amplitude_deg == pytest.approx(sf.amplitude_deg, rel=1e-8)
    assert st.sliding_percent == pytest.approx(sf.sliding_percent, rel=1e-6)
    # final state of the kept samples equals the unchunked run's final state
    np.testing.assert_allclose(res.x[-1], full.x[-1], rtol=1e-7, atol=1e-12)


def test_sweep_cost_notice(tmp_path):
    """Formerly 1e6 points (26 min) and --workers 1000 were accepted without a word."""
    from castor_tsypkin.commands.sweep import PER_POINT_S, cost_notice

    big = cost_notice(10 ** 6, "predict", 2, cpus=2)
    assert len(big) == 1 and "10" in big[0] and "min" in big[0]
    # 1e6 points x 3 ms / 2 workers = 1500 s = 25 min
    assert f"about {10 ** 6 * PER_POINT_S['predict'] / 2 / 60:.0f} min" in big[0]
    many = cost_notice(3, "orbits", 1000, cpus=2)
    assert len(many) == 1 and "--workers 1000" in many[0] and "2 CPU" in many[0]
    assert cost_notice(10 ** 4, "predict", 2, cpus=2) == []     # 15 s: no notice
    # above the 60 s cost limit the estimate is printed too (the sweep runs with progress)
    sims = cost_notice(100, "simulate", 2, cpus=2)
    assert len(sims) == 1 and "about 100 s" in sims[0]
    # the CLI prints it on stderr before the sweep starts (Ctrl-C right after it)
    p, err = _start(["sweep", "--case", "5", "--param", "k", "1e4:1e6:1000000:log"], tmp_path)
    _wait_for(p, err, "will take about")
    os.killpg(p.pid, signal.SIGINT)
    p.wait(timeout=10)
    err.seek(0)
    text = err.read()
    assert "1000000 points (--what predict) will take about 25 min" in text


# ------------------------------------------------------------------ conditioning
def _poles_tf(m):
    return " ".join(repr(float(c)) for c in np.poly(-np.arange(1, m + 1)))


def _phase_crossings_hz(m, count):
    """First-harmonic crossings of G = 1/prod(p + k): sum atan(w/k) = j pi, j odd (the
    exact locus adds harmonics 3, 5, ... whose |G| is 3^-m, 5^-m ... smaller)."""
    from scipy.optimize import brentq

    k = np.arange(1, m + 1)
    return [brentq(lambda w: np.arctan(w / k).sum() - j * np.pi, 1e-9, 1e9) / (2 * np.pi)
            for j in range(1, 2 * count, 2)]


def test_degree_30_plant_gives_its_real_crossings():
    """Formerly predict ran past 120 s, and --no-sliding-orbits listed 72 "cycles" of
    amplitude ~1e-33 (unbalanced companion matrix, entries to 2.7e32)."""
    from castor_tsypkin import predict
    from castor_tsypkin.relay.system import tf_relay_system

    rs = tf_relay_system("1", _poles_tf(30))
    t0 = time.perf_counter()
    pred = predict(rs, band_hz=None)
    assert time.perf_counter() - t0 < 10.0
    got = [lc.frequency_hz for lc in pred.limit_cycles]
    # the odd-phase crossings up to 3 Hz (|G| from 2.4e-33 down to 1.3e-42); the two above
    # (5.25 and 11.4 Hz, |G| 8e-48 and 8e-57) are not resolved; no spurious one.  The
    # exact locus differs from the first harmonic by the harmonics: <= 1.5 % (0.134 vs
    # 0.132 Hz at the first, where |G(3jw)/G(jw)| is largest)
    ref = _phase_crossings_hz(30, 5)
    assert len(got) == 5
    np.testing.assert_allclose(got, ref, rtol=0.015)
    # ... and the prediction says so: the unresolved part of the band starts between the
    # last crossing reported and the first one that is not (the phase condition's 6th)
    (note,) = pred.notes
    f_lo = float(note.split()[1])
    assert ref[-1] < f_lo < _phase_crossings_hz(30, 6)[-1] and "not resolved" in note
    # amplitude ~ (4/pi) |G(j w)| d for a nearly sinusoidal output (harmonics 3^-30 smaller)
    k = np.arange(1, 31)
    for lc in pred.limit_cycles:
        g = 1 / np.prod(np.abs(1j * lc.omega + k))
        assert lc.amplitude_output == pytest.approx(4 / np.pi * g, rel=0.05)


def test_ill_conditioned_plant_refused_in_one_line(capsys):
    t0 = time.perf_counter()
    assert cli.main(["predict", "--tf", "1", _poles_tf(40)]) == 2
    assert time.perf_counter() - t0 < 10.0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "too ill-conditioned for double precision" in err
    assert err.startswith("castor-tsypkin: error: the loop of order 40")


def test_balancing_keeps_the_transfer_function():
    from castor_tsypkin.relay.conditioning import balanced
    from castor_tsypkin.relay.system import tf_relay_system

    rs = tf_relay_system("1 2", _poles_tf(12))
    den = np.poly(-np.arange(1, 13))
    for w in (0.1, 1.0, 7.0, 50.0):
        g_ss = rs.C @ np.linalg.solve(1j * w * np.eye(12) - rs.A, rs.B)
        g_tf = np.polyval([1, 2], 1j * w) / np.polyval(den, 1j * w)
        assert abs(g_ss - g_tf) <= 1e-9 * abs(g_tf)   # both well conditioned here
    # the scaling is by powers of two (exact): balancing the balanced matrix is identity
    A2, _, _ = balanced(rs.A, rs.B, rs.C)
    assert np.array_equal(A2, rs.A)
    assert np.abs(rs.A).max() < 1e6 < 4.8e8   # companion entries reach 12! = 4.8e8


# ------------------------------------------------------------------ no silent NaN
@pytest.mark.parametrize("argv", [
    ["predict", "--case", "5", "--relay-height", "1e308"],
    ["predict", "--tf", "1", "1 3 3 1", "--relay-height", "1e308", "--json"],
    ["simulate", "--tf", "1e300", "1 3 3 1"],
])
def test_overflowing_scale_is_an_error_not_nan(argv, capsys):
    """Formerly ``nan`` in the table with only numpy's overflow warning."""
    assert cli.main(argv) == 2
    out = capsys.readouterr()
    assert out.out == "" and out.err.count("\n") == 1
    assert "precision" in out.err and "nan" not in out.err.lower()


def test_largest_accepted_scale_gives_finite_numbers():
    """Just inside the limit the results are the d = 1 ones scaled by d (the loop is
    linear in d: amplitudes scale, frequencies do not); measured agreement 1e-11 at
    1e14, the tolerance 1e-9 leaves room for other BLAS roundings."""
    from castor_tsypkin import predict
    from castor_tsypkin.relay.system import MAX_LOOP_SCALE

    rs = _cube()
    big = _cube(d=MAX_LOOP_SCALE / 10)
    a, = predict(rs, band_hz=None, sliding_orbits=False).limit_cycles
    b, = predict(big, band_hz=None, sliding_orbits=False).limit_cycles
    assert b.frequency_hz == pytest.approx(a.frequency_hz, rel=1e-9)
    assert b.amplitude_output == pytest.approx(a.amplitude_output * MAX_LOOP_SCALE / 10, rel=1e-9)
    with pytest.raises(ValueError, match="relay_height must be <= 1e"):
        _cube(d=MAX_LOOP_SCALE * 10)


def test_sweep_table_prints_no_nan():
    """Formerly ``nan`` where there is no oscillation (v = 40 m/s of case 5)."""
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.studies.sweep import sweep

    res = sweep(paper_case(5), {"v": [20.0, 40.0]}, executor="serial")
    assert not res.has_oscillation[1] and np.isnan(res.frequency_hz[1])
    text = str(res)
    assert "nan" not in text.lower()
    row = next(ln for ln in text.splitlines() if ln.strip().startswith("40 "))
    assert row.split()[1:3] == ["no", "0"] and row.count("—") >= 3
    assert "no oscillation" in text


def test_report_orbitally_stable_column_has_no_none():
    from castor_tsypkin import predict
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.studies.paper import _stable_cell

    cells = [_stable_cell(lc) for lc in predict(paper_case(5), sliding_orbits=False).limit_cycles]
    assert "None" not in cells
    # case 5: six simple, unstable cycles (multipliers > 1) and two that are not simple
    assert cells == ["False"] * 6 + ["n/a (not simple)"] * 2


# ------------------------------------------------------------------ smaller defects
@pytest.mark.parametrize("form", [
    ["--param", "s", "-0.05:0.05:3"], ["--param", "s=-0.05:0.05:3"],
    ["--param=s=-0.05:0.05:3"], ["--param", "s", "-.05:.05:3"], ["--param", "s", "-5e-2:5e-2:3"],
])
def test_negative_range_start_accepted(form, capsys):
    """Formerly ``--param s -0.05:0.05:3`` was refused: argparse took the range for an
    option.  Every form gives the axis -0.05, 0, 0.05 (np.linspace)."""
    assert cli.main(["sweep", "--case", "5", *form, "--workers", "1", "--json"]) == 0
    import json

    d = json.loads(capsys.readouterr().out)
    assert d["axes"] == {"s": [-0.05, 0.0, 0.05]}


def test_negative_initial_state_list_accepted(capsys):
    """``--initial -1e-5,0,0`` was taken for an option like the ranges."""
    import json

    assert cli.main(["simulate", "--tf", "1", "1 3 3 1", "--initial", "-1e-5,0,0",
                     "--duration", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["initial_state"] == [-1e-5, 0.0, 0.0]


def test_malformed_param_is_one_line(capsys):
    assert cli.main(["sweep", "--case", "5", "--param", "s"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--param expects NAME" in err


def test_path_errors_name_the_option(tmp_path, capsys):
    """Formerly raw ``[Errno 21] Is a directory: '...'`` without the option."""
    assert cli.main(["predict", "--params", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err == f"castor-tsypkin: error: --params {tmp_path}: is a directory (a file is needed)\n"
    f = tmp_path / "afile"
    f.write_text("x")
    assert cli.main(["paper", "--quick", "--out", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"castor-tsypkin: error: --out {f}") and "a directory is needed" in err
    assert "Errno" not in err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs Linux /dev/full")
@pytest.mark.parametrize("argv, option", [
    (["predict", "--case", "5", "--no-sliding-orbits", "--plot", "/dev/full"], "--plot /dev/full"),
    (["simulate", "--case", "5", "--duration", "2", "--plot", "/dev/full"], "--plot /dev/full"),
    (["sweep", "--case", "5", "--param", "v", "10:30:2", "--workers", "1", "-o", "/dev/full"],
     "-o/--output /dev/full"),
])
def test_full_disk_names_the_option(argv, option, capsys):
    """A full disk (/dev/full: every write fails with ENOSPC); formerly the plot write
    failed silently (matplotlib reports nothing) or printed raw errno text."""
    assert cli.main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("sweep: ")]
    assert err == [f"castor-tsypkin: error: {option}: no space left on device"]


def test_full_stdout_is_one_line(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with open("/dev/full", "w") as full:
        p = subprocess.run([sys.executable, "-m", "castor_tsypkin", "cases", "--json"],
                           stdout=full, stderr=subprocess.PIPE, text=True, env=env, timeout=120)
    assert p.returncode == 2
    assert p.stderr == "castor-tsypkin: error: writing standard output: no space left on device\n"


def test_an_interrupt_inside_a_fork_callback_is_left_to_the_watchdog():
    """``os.fork`` runs the ``register_at_fork`` callbacks (logging's lock release) from
    multiprocessing's ``popen_fork``: a ``KeyboardInterrupt`` raised there is printed as
    "Exception ignored in ... _releaseLock" with a traceback (seen once in a CI run of
    the two-worker sweep test above), so the handler leaves it to the watchdog.  A frame
    called from a function compiled under popen_fork's file name stands in for one."""
    ns = {}
    exec(compile("def launch(callback):\n    return callback()\n",
                 "/usr/lib/python3/multiprocessing/popen_fork.py", "exec"), ns)
    frame = ns["launch"](lambda: sys._getframe())
    assert cli._in_fork_callback(frame)
    assert not cli._in_fork_callback(sys._getframe())
    assert not cli._in_fork_callback(None)
