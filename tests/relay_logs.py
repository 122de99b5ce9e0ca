"""Relay-experiment logs for the autotuning tests, made by the event-exact delayed
simulator (:func:`castor_tsypkin.relay.delay.simulate_delayed`, every two-position
relay) and sampled every 0.01 s, optionally with Gaussian measurement noise."""
import numpy as np

from castor_tsypkin.relay.delay import simulate_delayed

DT = 0.01


def _on_grid(sim, dt):
    """The samples of a successful run on the grid ``k dt`` (the events dropped)."""
    assert sim.status == "ok"
    k = np.round(sim.t / dt)
    on = (k * dt == sim.t)
    t, idx = np.unique(sim.t[on], return_index=True)
    return t, sim.y[on][idx]


def simulated_log(rs, duration, dt=DT, noise=0.0, seed=0, start=0.0):
    """``(t, y, u)`` of the relay loop ``rs`` (any two-position relay, biased or not)
    from the toolkit's event-exact delayed simulator.

    ``u`` is the relay output: ``high`` before ``t = 0`` and flipping at each relay
    switch (the plant input ``w`` is ``u`` delayed by the dead time); ``y`` is the exact
    output on the grid ``k dt``; ``noise`` is the standard deviation of the added white
    noise, as a fraction of the steady amplitude.
    """
    hi, lo = rs.relay.high, rs.relay.low
    sim = simulate_delayed(rs, "small", duration, output_step=dt, level=hi)
    t, y = _on_grid(sim, dt)
    sw = np.array([e[0] for e in sim.events if e[1] == "relay"])
    u = np.where(np.searchsorted(sw, t, side="right") % 2 == 0, hi, lo)
    if noise:
        amp = sim.steady.amplitude_output
        y = y + np.random.default_rng(seed).normal(0.0, noise * amp, y.size)
    sel = t >= start
    return t[sel], y[sel], u[sel]


def write_csv(path, t, y, u, names=("t", "y", "u")):
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in zip(t, y, u):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    return path



def simulated_log_three_position(rs, duration, dt=DT, noise=0.0, seed=0, start=0.0):
    """``(t, y, u)`` of a three-position relay loop ``rs`` (dead zone > 0) from the
    event-exact delayed simulator, sampled every ``dt``.

    The run starts at ``y = -2 on`` with the relay at ``high`` (a dead-zone relay
    started inside its band never switches); ``u`` is the relay output, the plant input
    ``w`` of the simulator read a dead time later (``u(t) = w(t + tau)``, the last
    sample at or before ``t + tau``: ``w`` is piecewise constant and its switches fall
    between the samples).
    """
    tau = rs.delay
    C = np.asarray(rs.C, float)
    on, _ = rs.relay.thresholds
    x0 = -2.0 * on * C / float(C @ C)
    sim = simulate_delayed(rs, x0, duration + tau + 2 * dt, output_step=dt,
                           level=rs.relay.high)
    t, y = _on_grid(sim, dt)
    j = np.searchsorted(sim.t, t + tau, side="right") - 1
    u = sim.w[j]
    if noise:
        y = y + np.random.default_rng(seed).normal(0.0, noise * 0.5 * np.ptp(y[t > 0.5 * t[-1]]),
                                                   y.size)
    sel = (t >= start) & (t <= duration)
    return t[sel], y[sel], u[sel]
