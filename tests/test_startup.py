"""Start-up: what ``import castor_tsypkin`` and a castor's predict/simulate load.

python-control (~2.7 s to import), sympy (~0.8 s) and matplotlib (~1.2 s) are imported
where they are used, never by the package import or by a castor's prediction or
simulation.  These are checks of ``sys.modules`` in a fresh interpreter, not timings
(the measured times are in the README).
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
HEAVY = ("control", "sympy", "matplotlib")


def _run(code):
    """Run ``code`` in a fresh interpreter on this tree; its last stdout line as JSON."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    # generous timeout: the first run after installing compiles the numba kernels
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=1800)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


#: expression, in the child, of the heavy modules it has loaded
_LOADED = f"sorted(m for m in {HEAVY!r} if m in sys.modules)"


def test_package_import_loads_no_heavy_dependency():
    loaded = _run(f"import castor_tsypkin, sys, json; print(json.dumps({_LOADED}))")
    assert loaded == []


def test_public_names_import_without_heavy_dependencies():
    """The public names stay importable from the package (lazily) and resolving them
    loads the engine (numpy, scipy.linalg, numba) but none of the three."""
    code = ("import sys, json, castor_tsypkin\n"
            "from castor_tsypkin import (CastorParameters, LimitCycle, LocusResponse,\n"
            "    PeriodicOrbit, Prediction, RelaySystem, SimulationResult, SweepResult,\n"
            "    locus_crossings, paper_case, predict, simulate, sweep, tf_relay_system,\n"
            "    tsypkin_locus)\n"
            "names = [n for n in castor_tsypkin.__all__ if n != '__version__']\n"
            "ok = all(getattr(castor_tsypkin, n).__name__ == n for n in names)\n"
            f"print(json.dumps([ok, 'numba' in sys.modules, {_LOADED}]))")
    ok, numba_loaded, loaded = _run(code)
    assert ok and numba_loaded
    assert loaded == []


def test_unknown_attribute_is_an_attribute_error():
    import castor_tsypkin

    with pytest.raises(AttributeError, match="no_such_name"):
        castor_tsypkin.no_such_name  # noqa: B018


def test_castor_predict_and_simulate_need_no_sympy():
    """A castor's prediction (with sliding orbits) and simulation run without sympy,
    python-control or matplotlib, and give the numbers of the in-process run."""
    code = ("import sys, json\n"
            "from castor_tsypkin import paper_case, predict, simulate\n"
            "p = predict(paper_case(5))\n"
            "r = simulate(paper_case(5), 'small', 0.5)\n"
            "f = [lc.frequency_hz for lc in p.limit_cycles]\n"
            f"print(json.dumps([f, r.status, {_LOADED}]))")
    freqs, status, loaded = _run(code)
    assert loaded == []
    from castor_tsypkin import paper_case, predict, simulate

    assert freqs == [lc.frequency_hz for lc in predict(paper_case(5)).limit_cycles]
    assert status == simulate(paper_case(5), "small", 0.5).status


def test_predict_command_json_needs_no_sympy():
    """The whole ``predict --case 5 --json`` command, as ``python -m`` runs it."""
    code = ("import sys, json, runpy, io, contextlib\n"
            "sys.argv = ['castor_tsypkin', 'predict', '--case', '5', '--json']\n"
            "buf = io.StringIO()\n"
            "with contextlib.redirect_stdout(buf):\n"
            "    try:\n"
            "        runpy.run_module('castor_tsypkin', run_name='__main__')\n"
            "    except SystemExit as exc:\n"
            "        assert not exc.code, exc.code\n"
            "out = json.loads(buf.getvalue())\n"
            f"print(json.dumps([len(out['limit_cycles']), {_LOADED}]))")
    n_cycles, loaded = _run(code)
    assert loaded == []
    from castor_tsypkin import paper_case, predict

    assert n_cycles == len(predict(paper_case(5)).limit_cycles)


def test_cli_parser_loads_no_engine():
    """Building the CLI (every sub-command's help) loads neither the heavy three nor the
    relay engine (numba, scipy): ``cases`` and ``--help`` do not pay for them."""
    code = ("import sys, json\n"
            "from castor_tsypkin.cli import build_parser\n"
            "build_parser()\n"
            f"print(json.dumps([{_LOADED}, 'numba' in sys.modules, 'scipy' in sys.modules]))")
    loaded, numba_loaded, scipy_loaded = _run(code)
    assert loaded == [] and not numba_loaded and not scipy_loaded


# ------------------------------------------------------------------ the first run
def test_warm_up_dummy_packs_have_the_types_of_a_real_flow():
    """The parallel first-run compilation (``_numba.warmup``) compiles the flow driver
    for dummy packs: they must have the numba types of a real flow's packs (else the
    first prediction compiles the driver a second time)."""
    import numba

    from castor_tsypkin import paper_case
    from castor_tsypkin.relay._numba import warmup
    from castor_tsypkin.relay.filippov import FilippovFlow

    flow = FilippovFlow(paper_case(5).relay_system())
    real = tuple(numba.typeof(p) for p in flow.kernel_packs(None, 1.0))
    assert tuple(numba.typeof(p) for p in warmup.dummy_packs()) == real


def test_warm_up_fills_a_cold_cache_and_leaves_no_process():
    """``warm_up`` in a fresh interpreter with an empty numba cache: afterwards every
    kernel Python calls is cached (``is_compiled``), its helper process has exited
    (reaped: no child left), each kernel the helper compiled by signature holds exactly
    that one specialisation in the main process (the driver found the helper's in the
    cache: the signatures are the ones the driver uses), and a prediction in a second
    fresh interpreter compiles nothing (the cache serves every kernel)."""
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        code = ("import json, os\n"
                "from castor_tsypkin.relay import _numba\n"
                "from castor_tsypkin.relay._numba import warmup\n"
                "did = warmup.warm_up()\n"
                "kids = [p for p in os.listdir('/proc') if p.isdigit() and\n"
                "        open(f'/proc/{p}/stat').read().split()[3] == str(os.getpid())]\n"
                "same = [k.signatures == [t] for k, t in warmup.helper_signatures()]\n"
                "print(json.dumps([did, _numba.is_compiled(), kids, same]))")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, cwd=ROOT, timeout=1800)
        assert res.returncode == 0, res.stderr
        did, cached, kids, same = json.loads(res.stdout.strip().splitlines()[-1])
        assert did and cached and kids == []
        assert all(same), same
        code = ("import json\n"
                "from numba.core import event\n"
                "seen = []\n"
                "class L(event.Listener):\n"
                "    def on_start(self, ev): seen.append(1)\n"
                "    def on_end(self, ev): pass\n"
                "event.register('numba:compile', L())\n"
                "from castor_tsypkin import paper_case, predict\n"
                "predict(paper_case(5))\n"
                "print(json.dumps(len(seen)))")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, cwd=ROOT, timeout=1800)
        assert res.returncode == 0, res.stderr
        assert json.loads(res.stdout.strip().splitlines()[-1]) == 0
