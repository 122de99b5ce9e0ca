"""Timing of ``relay_autotune`` against a simulation of the relay experiment to steady
state, in one run, plus the DF error table of the README.

``python benchmarks/autotune_timing.py`` (standalone; not part of ``run.py``).  Each
autotune is timed as the median of 7 calls after a warm-up, each simulation (20 periods
of the predicted oscillation, from the small start, which is periodic to 1e-6 by then)
as the median of 3, interleaved on this shared machine.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from castor_tsypkin.relay.autotune import relay_autotune  # noqa: E402
from castor_tsypkin.relay.delay import simulate_delayed  # noqa: E402
from castor_tsypkin.relay.system import tf_relay_system  # noqa: E402

PROCESSES = [("1/(s+1) e^{-0.5s}", [1], [1, 1], 0.5),
             ("1/(s+1)^3 e^{-0.5s}", [1], [1, 3, 3, 1], 0.5),
             ("1/((s+1)(0.5s+1)) e^{-0.3s}", [1], [0.5, 1.5, 1], 0.3)]


def main():
    print("| process | autotune [ms] | simulation to steady state [ms] (simulated s) | "
          "ratio | period: sim / exact - 1 | amplitude: sim / exact - 1 |")
    print("|---|---|---|---|---|---|")
    for name, num, den, tau in PROCESSES:
        rs = tf_relay_system(num, den, delay=tau)
        res = relay_autotune(rs)
        simulate_delayed(rs, "small", 20 * res.period_s)
        ta, ts = [], []
        for i in range(7):
            t0 = time.perf_counter()
            res = relay_autotune(rs)
            ta.append(time.perf_counter() - t0)
            if i % 2 == 0 and len(ts) < 3:
                t0 = time.perf_counter()
                sim = simulate_delayed(rs, "small", 20 * res.period_s)
                ts.append(time.perf_counter() - t0)
        st = sim.steady
        a, s = float(np.median(ta)), float(np.median(ts))
        print(f"| {name} | {1e3 * a:.1f} | {1e3 * s:.1f} ({20 * res.period_s:.1f} s) | "
              f"{s / a:.1f}x | {st.period_s / res.period_s - 1:.1e} | "
              f"{st.amplitude_output / res.amplitude_output - 1:.1e} |")
    print(f"\nload average: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
