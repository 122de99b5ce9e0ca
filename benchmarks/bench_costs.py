"""The cost model of relay/domains.py against the measured wall time.

``python benchmarks/bench_costs.py [--quick]``

Each line runs one representative computation, times it (median of the repeats after a
warm-up) and prints the estimate of :mod:`castor_tsypkin.relay.domains` beside it, with
the ratio measured / estimated.  The estimates decide only whether a command is refused
above its 60 s limit (``--force`` lets it run), so they need to be right to a factor of a
few, not to a per cent; this benchmark is how the constants ``domains.SECONDS`` were set
and how to check them on another machine (the load average is printed: the machine is
shared, and load inflates every measured time).
"""
from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys

import numpy as np
from _common import timeit


def cases():
    """``(name, run, estimate)`` triples: ``run()`` does the work, ``estimate()``
    returns the :class:`~castor_tsypkin.relay.domains.Cost`."""
    from castor_tsypkin.analysis.prediction import predict
    from castor_tsypkin.castor import paper_case
    from castor_tsypkin.relay import domains
    from castor_tsypkin.relay.crossings import locus_crossings
    from castor_tsypkin.relay.simulation import simulate
    from castor_tsypkin.relay.system import tf_relay_system
    from castor_tsypkin.studies.continuation import continuation

    c5 = paper_case(5).relay_system()
    fopdt = tf_relay_system("1", "1 1", delay=0.5)
    plain = tf_relay_system("1", "1 3 3 1")

    def pred_cost(rs, band, harmonics="exact"):
        found = locus_crossings(rs, band, harmonics=harmonics)
        return domains.prediction_cost(rs, band, harmonics, [c.omega for c in found])

    big = tf_relay_system("1", " ".join(["1"] + ["0"] * 299 + ["2"]))
    return [
        ("predict case 5", lambda: predict(c5), lambda: pred_cost(c5, (1.0, 40.0))),
        ("predict case 5, fmin 0.006 Hz", lambda: predict(c5, band_hz=(0.006, 40.0)),
         lambda: pred_cost(c5, (0.006, 40.0))),
        ("predict case 5, 3000 harmonics", lambda: predict(c5, harmonics=3000,
                                                           census=False),
         lambda: pred_cost(c5, (1.0, 40.0), 3000)),
        ("simulate case 5, 200 s", lambda: simulate(c5, "paper", 200.0),
         lambda: domains.simulation_cost(c5, 200.0)),
        ("simulate FOPDT tau 0.5, 200 s", lambda: simulate(fopdt, "small", 200.0),
         lambda: domains.simulation_cost(fopdt, 200.0)),
        ("predict FOPDT tau 0.5", lambda: predict(fopdt, band_hz=(0.0016, 4.0)),
         lambda: domains.delayed_prediction_cost(fopdt, (0.0016, 4.0))),
        ("eigendecomposition, 300 states", lambda: np.linalg.cond(np.linalg.eig(big.A)[1]),
         lambda: domains.order_cost(300)),
        ("continue 1/(p+1)^3, relay_height, 20 steps",
         lambda: continuation(plain, "relay_height", (1.0, 1.2), steps=20),
         lambda: domains.continuation_cost(plain, 20, 2)),
    ]


def run(quick=False) -> dict:
    """Measured and estimated seconds of every case, and their ratio."""
    repeats = 1 if quick else 3
    out = {}
    for name, work, estimate in cases():
        measured = timeit(work, repeats)[0]
        est = estimate().seconds
        out[name] = {"measured_s": measured, "estimated_s": est, "ratio": measured / est}
    return out


def main(argv=None):
    quick = "--quick" in (argv if argv is not None else sys.argv[1:])
    load0 = os.getloadavg()[0]
    res = run(quick)
    print(f"load average {load0:.2f} -> {os.getloadavg()[0]:.2f}")
    print(f"{'case':46s} {'measured [s]':>13s} {'estimated [s]':>14s} {'ratio':>7s}")
    for name, r in res.items():
        print(f"{name:46s} {r['measured_s']:13.3g} {r['estimated_s']:14.3g} {r['ratio']:7.2f}")


if __name__ == "__main__":
    main()
