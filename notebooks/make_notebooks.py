"""Generate notebooks/01-06 (stored without outputs)."""
from pathlib import Path

import nbformat as nbf

# the kernel's inline backend renders each figure once, as a PNG in the cell's output (Agg
# underneath; nothing is shown interactively), and closes it
HEAD = ("%matplotlib inline\n"
        "import matplotlib.pyplot as plt\nimport numpy as np\n")

def nb(cells):
    n = nbf.v4.new_notebook()
    n.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    n.cells = [nbf.v4.new_markdown_cell(c[1]) if c[0] == "md" else nbf.v4.new_code_cell(c[1]) for c in cells]
    return n

books = {
"01_derivation.ipynb": [
 ("md", "# 01 - Derivation of the castor model (sympy)\n\nThe equations of motion (20) are solved symbolically for the coefficients of (23), with the paper's misprints corrected (the theory page of the documentation gives each correction with its reason): the gravity term of (20b) gets its lever arm `s`, the labels of (21)/(22) are swapped, and the `c` printed in row 2, column 2 of A (30) is 0."),
 ("code", HEAD + "from castor_tsypkin.castor import derive_model, paper_case\nD = derive_model()\nD.coefficients"),
 ("md", "The loop transfer function `G(p)H(p) = q^T (pI - A)^{-1} u` and the consistency check (35): `q^T u = (mu R / v) [1/M_w + (t'+s)^2/(I_s+I_wo)] > 0`, so sliding (32) is possible."),
 ("code", "D.GH"),
 ("code", "p = paper_case(5)\nnum = D.numeric(p)\nprint('qTu =', p.qTu, '1/s')\nprint('GH num', num['GH']['num'])\nprint('GH den', num['GH']['den'])\nassert p.qTu > 0"),
 ("md", "The denominator is even in p (no damping): `alpha1 + alpha2 p^2 + alpha3 p^4`; the poles are undamped or come in +-pairs."),
 ("code", "np.linalg.eigvals(p.A)"),
],
"02_tsypkin_locus.ipynb": [
 ("md", "# 02 - The Tsypkin locus: crossings, truncation against exact, and the describing function's failure"),
 ("code", HEAD + "from castor_tsypkin.castor import paper_case\nfrom castor_tsypkin.relay.locus import tsypkin_locus\nfrom castor_tsypkin.relay.crossings import locus_crossings\nfrom castor_tsypkin.analysis.prediction import predict\np = paper_case(5)"),
 ("md", "Every crossing of the exact locus (N -> infinity) in 1-40 Hz, with its checks: the wobble crossing near 8.75 Hz slides at the switch (32), so the motion is a Filippov orbit with sliding."),
 ("code", "pred = predict(p)\nprint(pred)\nfig, ax = plt.subplots(figsize=(8, 6))\npred.plot(ax=ax)\nax.set_title('case 5: exact Tsypkin locus')\nfig.tight_layout()"),
 ("md", "Truncated sums converge like 1/N (relative degree one): the wobble crossing moves with N."),
 ("code", "rows = []\nfor N in (1, 3, 10, 100, 'exact'):\n    cr = [c for c in locus_crossings(p, harmonics=N) if 7 < c.frequency_hz < 10]\n    rows.append((N, [round(c.frequency_hz, 4) for c in cr]))\nrows"),
 ("md", "With the fundamental alone (the classical describing function, N = 1) there is no crossing near 8.7 Hz at all: the describing function misses the wobble."),
 ("code", "dfc = [c.frequency_hz for c in locus_crossings(p, harmonics=1)]\nprint('N=1 crossings [Hz]:', np.round(dfc, 3))\nassert not any(7 < f < 10 for f in dfc)"),
 ("code", "w = 2 * np.pi * np.geomspace(5, 15, 2000)\nfig, ax = plt.subplots(figsize=(8, 5))\nfor N in (1, 3, 10, 'exact'):\n    r = tsypkin_locus(p, w, harmonics=N)\n    ax.plot(r.frequency_hz, r.F.imag, label=f'N = {N}')\nax.axhline(0, color='k', lw=0.8)\nax.set_ylim(-0.05, 0.05)\nax.set_xlabel('frequency [Hz]'); ax.set_ylabel('Im F [-]'); ax.legend(); ax.set_title('case 5: Im F near the wobble crossing')\nfig.tight_layout()"),
],
"03_paper_fig10_fig11.ipynb": [
 ("md", "# 03 - The paper's Fig. 10 and Fig. 11\n\nFig. 10: theory vs simulation for cases 1, 2, 3, 5, 10; ours: exact Tsypkin cycle, sliding-aware orbit, exact Filippov simulation from 1e-5. (The full table with the truncated locus is in `castor-tsypkin paper`.)"),
 ("code", HEAD + "from castor_tsypkin.castor import paper_case, FIG10\nfrom castor_tsypkin.analysis.prediction import predict\nfrom castor_tsypkin.relay.simulation import simulate\nfrom castor_tsypkin.studies.paper import wobble_cycle"),
 ("code", "rows = []\nfor n in (1, 2, 3, 5, 10):\n    lc = wobble_cycle(predict(paper_case(n)))\n    orb = lc.sliding_orbit\n    st = simulate(paper_case(n), initial='small', duration=8).steady\n    rows.append((n, FIG10[n]['theory_frequency_hz'], round(lc.frequency_hz, 4), round(orb.frequency_hz, 4),\n                 FIG10[n]['sim_frequency_hz'], round(st.frequency_hz, 4), FIG10[n]['sim_amplitude_deg'], round(st.amplitude_deg, 3)))\nprint('case, paper theory f, exact f, orbit f, paper sim f, our sim f, paper sim amp, our sim amp')\nfor r in rows: print(r)"),
 ("md", "Fig. 11: theta(t) from the paper's initial conditions (cases 1-21: 0.2 rad, 0.01 m)."),
 ("code", "from castor_tsypkin.plotting.study_plot import fig11_grid, delta_plot\nsims = {n: simulate(paper_case(n), duration=3) for n in (1, 5, 6, 9, 10, 17)}\nfig = fig11_grid(sims, max_time_s=3).figure\nfig.tight_layout()\nfig, ax = plt.subplots(figsize=(9, 3.5))\ndelta_plot(sims[6], ax=ax)\nfig.tight_layout()"),
],
"04_design_study.ipynb": [
 ("md", "# 04 - Design study of case 5: lateral stiffness and speed\n\nThe paper's message: high lateral stiffness of the wheel mounting cures wobble. In this undamped model v acts only through sliding, so the map uses the sliding-aware orbits (`what='orbits'`)."),
 ("code", HEAD + "from castor_tsypkin.castor import paper_case\nfrom castor_tsypkin.studies import sweep"),
 ("code", "fast = sweep(paper_case(5), {'k': np.geomspace(1e4, 1e6, 40)}, executor='serial')\nprint(fast)\nfig, ax = plt.subplots(figsize=(8, 5)); fast.plot(ax=ax); fig.tight_layout()"),
 ("code", "m = sweep(paper_case(5), {'k': np.geomspace(2e4, 1e6, 4), 'v': [10, 20, 40]}, what='orbits', executor='serial')\nprint(m)\nfig, ax = plt.subplots(figsize=(8, 6)); m.plot(ax=ax); fig.tight_layout()\nnp.round(m.amplitude_deg, 3)"),
 ("md", "Read the map per speed: NaN means no bounded steady oscillation (at the softest k the motion leaves the small-angle range). From the first stiffness with a bounded wobble to k = 1e6 N/m the amplitude drops at every speed, though not always monotonically (another crossing can take over)."),
 ("code", "a = m.amplitude_deg\nfor j, v in enumerate(m.axes['v']):\n    col = a[:, j]\n    first = col[np.isfinite(col)][0]\n    print(f'v = {v:g} m/s: {first:.3g} deg -> {col[-1]:.3g} deg at k = 1e6 N/m')\n    assert col[-1] < first"),
],
"05_relay_autotuning.ipynb": [
 ("md", "# 05 - The relay autotuning experiment, predicted exactly\n\nA process with dead time `G(p) e^{-p tau}` under relay feedback (Astrom-Hagglund). The describing function reads the ultimate gain as `Ku = 4d/(pi a)` from the oscillation amplitude `a`; the exact delayed cycle gives the oscillation itself, and the phase crossover of `G(iw) e^{-iw tau}` the true ultimate point."),
 ("code", HEAD + "from castor_tsypkin.relay import tf_relay_system\nfrom castor_tsypkin.relay.autotune import relay_autotune, identify_fopdt\nfrom castor_tsypkin.relay.delay import simulate_delayed, fopdt_relay_cycle"),
 ("md", "FOPDT `1/(s+1) e^{-Ls}`: the exact oscillation matches the closed form `P = 2T ln(2e^{L/T}-1)`, `a = Kd(1-e^{-L/T})`, and the DF error of the ultimate gain depends on `L/T`."),
 ("code", "rows = []\nfor r in (0.05, 0.1, 0.2, 0.5, 1, 2, 5):\n    res = relay_autotune(tf_relay_system([1], [1, 1], delay=r))\n    P, a = fopdt_relay_cycle(1, 1, r)\n    assert abs(res.period_s / P - 1) < 1e-9 and abs(res.amplitude_output / a - 1) < 1e-9\n    rows.append((r, res.df_gain_error_percent, res.df_period_error_percent))\nprint('tau/T   DF error Ku [%]   DF error Tu [%]')\nfor r, eg, ep in rows:\n    print(f'{r:5g}   {eg:+10.2f}        {ep:+10.2f}')\nfig, ax = plt.subplots(figsize=(7, 4))\nax.semilogx([r[0] for r in rows], [r[1] for r in rows], 'o-', label='Ku')\nax.semilogx([r[0] for r in rows], [r[2] for r in rows], 's-', label='Tu')\nax.axhline(0, color='k', lw=0.5); ax.set_xlabel('tau / T'); ax.set_ylabel('DF error [%]'); ax.legend()\nfig.tight_layout()"),
 ("md", "A higher-order process, `1/(s+1)^3 e^{-0.5 s}`: the oscillation is nearly sinusoidal and the DF does much better. The event-exact simulator confirms the predicted oscillation."),
 ("code", "res = relay_autotune(tf_relay_system([1], [1, 3, 3, 1], delay=0.5))\nprint(res)\nsim = simulate_delayed(res.system, 'small', 20 * res.period_s)\nprint('simulated period', sim.steady.period_s, 'amplitude', sim.steady.amplitude_output)\nassert abs(sim.steady.period_s / res.period_s - 1) < 1e-8\nres.plot().figure.tight_layout()"),
 ("md", "The inverse problem: from a measured experiment (period, amplitude) and the static gain, the FOPDT model follows from the exact cycle conditions, not from the DF."),
 ("code", "true = tf_relay_system([2.0], [3.0, 1], relay_height=0.5, delay=1.2)\nst = simulate_delayed(true, 'small', 120).steady\nm = identify_fopdt(st.period_s, st.amplitude_output, 2.0, relay_height=0.5)\nprint(m)\nassert abs(m.T - 3.0) < 1e-6 and abs(m.L - 1.2) < 1e-6"),
],
"06_explorer.ipynb": [
 ("md", "# 06 - The explorer in a notebook\n\n`castor_tsypkin.explore(system)` returns the page that `castor-tsypkin explore` serves, as a Panel object: after `pn.extension()` a notebook displays it, with every field, the locus, the cycle table, the attractors and the waveform. Its `session` holds what the page shows. It needs the `explore` extra (Panel)."),
 ("code", "import panel as pn\npn.extension()\nimport castor_tsypkin as ct\napp = ct.explore(ct.paper_case(5))\napp"),
 ("md", "A field takes what a user types; `set_value` types it. The crossings follow at once (`predict` without the sliding orbits and the census), and the page shows the same numbers as `predict` gives for that stiffness."),
 ("code", "app.set_value('k', 1.5e5)\nshown = [r.frequency_hz for r in app.session.view.rows]\nexpect = [lc.frequency_hz for lc in ct.predict(ct.paper_case(5).replace(k=1.5e5), sliding_orbits=False, census=False).limit_cycles]\nassert shown == expect\n[round(f, 4) for f in shown]"),
 ("md", "A bad value is refused with the API's message, and the page keeps the last valid values."),
 ("code", "app.set_value('k', -5)\nprint(app.session.errors)\nassert app.session.values['k'] == 1.5e5\napp.close()"),
],
"07_autotune_from_log.ipynb": [
 ("md", "# 07 - From a relay log to the chosen PID\n\nA relay experiment on a process we pretend not to know, `1/((s+1)(0.4s+1)(0.1s+1)) e^{-0.6 s}`, logged every 0.01 s with Gaussian measurement noise of 1 % of the amplitude. The log is a CSV of `t, y, u` (deviation variables, the relay acting on `e = -y`). From it: the relay and the whole periods, the diagnostics, a model identified by the exact cycle conditions (not the describing function), the tuning rules with their robustness and exact closed-loop responses, and finally the same numbers on the true process."),
 ("code", HEAD + "import tempfile, os\nfrom castor_tsypkin.relay import tf_relay_system\nfrom castor_tsypkin.relay.delay import simulate_delayed\nfrom castor_tsypkin.relay.autotune import relay_autotune_log, ultimate_point\nfrom castor_tsypkin.relay.tuning import rule_table"),
 ("md", "The experiment: relay levels +-1, hysteresis 0.05 (the noise band). The event-exact simulator gives `y` on the 0.01 s grid; the relay output `u` flips at each relay switch; then the noise is added and the CSV written."),
 ("code", "true = tf_relay_system([1], np.polymul(np.polymul([1, 1], [0.4, 1]), [0.1, 1]), relay_height=1.0, hysteresis=0.05, delay=0.6)\nsim = simulate_delayed(true, 'small', 120.0, output_step=0.01)\nk = np.round(sim.t / 0.01)\non = k * 0.01 == sim.t\nt, idx = np.unique(sim.t[on], return_index=True)\ny = sim.y[on][idx]\nsw = np.array([e[0] for e in sim.events if e[1] == 'relay'])\nu = -1.0 * (-1.0) ** np.searchsorted(sw, t, side='right')\ny = y + np.random.default_rng(1).normal(0, 0.01 * sim.steady.amplitude_output, y.size)\npath = os.path.join(tempfile.mkdtemp(), 'relay_run.csv')\nwith open(path, 'w') as f:\n    f.write('t,y,u\\n')\n    for row in zip(t, y, u):\n        f.write(','.join(repr(float(v)) for v in row) + '\\n')\nprint(path, t.size, 'samples')"),
 ("md", "The whole pipeline is one call (the CLI is `castor-tsypkin autotune --log relay_run.csv --hysteresis 0.05`). `auto` fits the exact periodic waveform of each candidate model to every sample of the whole periods and takes the simplest one that fits as well as the best."),
 ("code", "res = relay_autotune_log(path, hysteresis=0.05, model='auto')\nprint(res)\ndg = res.diagnostics()\nprint({k: dg[k] for k in ('periods_used', 'period_spread_percent', 'noise_sigma', 'band_ok', 'fit_residual_relative', 'warnings')})\nassert dg['band_ok'] and res.identified.kind == 'sopdt'"),
 ("code", "art = res.plot(); plt.close(art.figure)"),
 ("md", "DF against exact. The describing function reads the ultimate gain off the amplitude, `4d/(pi a)`; the identified model gives it exactly (its phase crossover with the exact delay), and so does the true process. The DF is a few per cent off here (a smooth third-order process); for a lag-dominant first-order process it is 15-19 % off (notebook 05)."),
 ("code", "wu, ku_true, tu_true = ultimate_point(true)\nprint(f'Ku: DF {res.df_ultimate_gain:.5g}, identified model {res.ultimate_gain:.5g}, true {ku_true:.5g}')\nprint(f'Tu: DF {res.df_ultimate_period_s:.5g} s, identified model {res.ultimate_period_s:.5g} s, true {tu_true:.5g} s')\nassert abs(res.ultimate_gain / ku_true - 1) < 0.02"),
 ("md", "Choosing the PID. AMIGO aims at `Ms = 1.4`; SIMC with `tau_c = theta` at a smooth, robust loop; Ziegler-Nichols is fast but fragile (`Ms` above 2). The robustness on the true process (`true_plant`), which we know here, tells how much the model reduction costs."),
 ("code", "entries, responses, notes = rule_table(res.identified, true_plant=true)\nprint(f\"{'rule':16s} type      kp     ti     td |  Ms model  Ms true | IAE load model   true\")\nfor e in entries:\n    tp = e['true_plant']\n    print(f\"{e['rule']:16s} {e['type']:4s} {e['kp']:6.3f} {e['ti_s']:6.3f} {e['td_s']:6.3f} | {e['Ms']:8.3f} {tp['Ms']:8.3f} | {e['iae_load']:10.4f} {tp['iae_load']:8.4f}\")\nchosen = next(e for e in entries if e['rule'] == 'amigo' and e['type'] == 'PID')\nprint('chosen: AMIGO PID', {k: round(chosen[k], 4) for k in ('kp', 'ti_s', 'td_s', 'Ms', 'gain_margin', 'phase_margin_deg')})\nassert chosen['true_plant']['Ms'] < 1.6"),
 ("code", "from castor_tsypkin.plotting.autotune_plot import tuning_response_plot\nfig, axes = plt.subplots(1, 2, figsize=(11, 4))\ntuning_response_plot(responses, axes=axes, true_plant=True)\nplt.close(fig)"),
],
}
out = Path(__file__).resolve().parent
for name, cells in books.items():
    nbf.write(nb(cells), out / name)
print("written", list(books))
