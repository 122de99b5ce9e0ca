"""``castor-tsypkin paper --quick``: every file and section, and report numbers equal
the API's (predict / simulate, independent calls made here)."""
import re

import numpy as np
import pytest

from castor_tsypkin.analysis.prediction import predict
from castor_tsypkin.castor import FIG10, paper_case
from castor_tsypkin.cli import main
from castor_tsypkin.relay.simulation import simulate
from castor_tsypkin.studies.paper import markdown_to_html, wobble_cycle


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--quick", "--out", str(out)]) == 0
    return out, (out / "report.md").read_text()


def test_every_file_written(report):
    out, text = report
    assert (out / "report.html").stat().st_size > 1000
    imgs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(imgs) >= 20
    for name in imgs:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
    for name in ("fig10_comparison.png", "fig11_delta_case6.png", "map_k_v.png",
                 "map_alpha_tprime.png", "fig9_locus_case5.png"):
        assert name in imgs


def test_every_section(report):
    _, text = report
    for head in ("## Fig. 10", "### Deviations, explained", "## Fig. 9 analogues",
                 "## Fig. 11 analogues", "## Parameter studies", "## Design maps for case 5",
                 "**Lateral stiffness.**", "## Conclusion verdicts"):
        assert head in text, head
    for key in ("i", "ii", "iii", "iv", "v", "vi", "vii", "viii", "ix", "x", "xi"):
        assert re.search(rf"\*\*Verdict \({key}\): (agrees|partly|disagrees)\.\*\*", text), key
    for n in range(1, 26):
        assert re.search(rf"^\| {n} \| (ok|diverged|zeno) \|", text, re.M), n


def _fig10_row(text, case):
    """Cells after the case number: 0-4 paper, 5-6 truncated, 7-8 exact, 9-12 orbit,
    13-16 our simulation."""
    m = re.search(rf"^\| {case} \| ([^\n]+)\|$", text, re.M)
    return [None if c.strip() == "-" else float(c) for c in m.group(1).split("|")]


def test_fig10_numbers_equal_api(report):
    _, text = report
    for case in (1, 5):
        row = _fig10_row(text, case)
        # paper columns: the published values verbatim
        assert row[0:5] == [FIG10[case][k] for k in (
            "theory_amplitude_deg", "theory_frequency_hz", "sim_amplitude_deg",
            "sim_frequency_hz", "sim_sliding_percent")]
        lc = wobble_cycle(predict(paper_case(case)))
        # printed with 4 decimals (Hz) and 3 (deg): half a unit of the last digit
        assert abs(row[7] - np.degrees(lc.state_amplitude("theta"))) <= 5e-4
        assert abs(row[8] - lc.frequency_hz) <= 5e-5
        orb = lc.sliding_orbit
        assert abs(row[9] - np.degrees(orb.amplitude("theta"))) <= 5e-4
        assert abs(row[10] - orb.frequency_hz) <= 5e-5
        assert abs(row[11] - orb.sliding_percent) <= 0.05
        st = simulate(paper_case(case), initial="small").steady
        assert abs(row[13] - st.amplitude_deg) <= 5e-4
        assert abs(row[14] - st.frequency_hz) <= 5e-5


def test_truncated_column_equals_api(report):
    _, text = report
    N = int(re.search(r"\| N=(\d+) f \[Hz\]", text).group(1))
    row = _fig10_row(text, 1)
    p = predict(paper_case(1), harmonics=N, sliding_orbits=False)
    lc = min(p.limit_cycles, key=lambda c: abs(c.frequency_hz - 9.0235))
    assert abs(row[6] - lc.frequency_hz) <= 5e-5
    assert abs(row[5] - np.degrees(lc.state_amplitude("theta"))) <= 5e-4


def test_fig11_row_equals_simulate(report):
    _, text = report
    m = re.search(r"^\| 23 \| ok \| ([0-9.]+) \| ([0-9.]+) \|", text, re.M)
    st = simulate(paper_case(23), initial="paper", duration=4.0).steady   # quick: 4 s runs
    assert abs(float(m.group(1)) - st.amplitude_deg) <= 5e-4
    assert abs(float(m.group(2)) - st.frequency_hz) <= 5e-5


def test_markdown_to_html():
    h = markdown_to_html("# T\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n- x\n\n![i](f.png) **b**")
    assert "<h1>T</h1>" in h and "<td>1</td>" in h and "<li>x</li>" in h
    assert '<img alt="i" src="f.png"' in h and "<b>b</b>" in h


def test_paper_bad_workers(capsys, tmp_path):
    assert main(["paper", "--quick", "--workers", "0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def _curve_table(text, title):
    """``{type: [(row, value)]}`` of the bifurcation-curve table under a map's title."""
    sec = text.split(f"### {title}", 1)[1].split("\n### ", 1)[0].split("\n## ", 1)[0]
    out = {}
    for m in re.finditer(r"^\| (pitchfork|fold|period_doubling|neimark_sacker) \| "
                         r"([^|]+) \| ([^|]+) \|$", sec, re.M):
        out.setdefault(m.group(1), []).append((float(m.group(2)), float(m.group(3))))
    return out


def test_design_map_marks_the_bifurcation_curves(report):
    from dataclasses import replace

    from castor_tsypkin import sweep
    from castor_tsypkin.studies.continuation import continuation
    from castor_tsypkin.studies.design_maps import MAP_GRIDS, DesignMap, bifurcation_curves
    from castor_tsypkin.studies.paper import CURVE_STEPS

    _, text = report
    drawn = _curve_table(text, "case 5: lateral stiffness k vs speed v")
    # the curves drawn (the table is read back from the plotted markers) are the ones
    # bifurcation_curves returns for the quick (k, v) map, computed here again in this
    # process (the continuations depend on the map's base and axes only, not on its
    # sweep); the table prints 12 significant digits: 1e-11 relative
    nk, nv = MAP_GRIDS["kv"][1]
    res = sweep(paper_case(5), {"k": np.geomspace(1e4, 1e6, nk),
                                "v": np.linspace(5.0, 40.0, nv)}, what="predict",
                executor="serial")
    want = bifurcation_curves(DesignMap("kv", res, ""), steps=CURVE_STEPS, census=1,
                              doubling=False)
    assert want["row"] == "k" and want["along"] == "v"
    want = {k: sorted(p) for k, p in want["points"].items() if p}
    assert sorted(drawn) == sorted(want) and "pitchfork" in want
    for kind, pts in want.items():
        assert len(drawn[kind]) == len(pts)
        np.testing.assert_allclose(np.array(drawn[kind]), np.array(pts), rtol=1e-11)
    # a marked point is a located bifurcation of a one-parameter continuation at its
    # row run here with another grid (100 steps instead of 12): each is located to 1e-8
    # on the branch, so the two agree to 1e-8
    k, v = drawn["pitchfork"][0]
    d = continuation(replace(paper_case(5), k=k), "v", (5.0, 40.0), census=1,
                     doubling=False)
    assert min(abs(b.value - v) for b in d.of_type("pitchfork")) <= 1e-8
