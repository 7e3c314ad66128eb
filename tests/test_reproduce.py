"""``flexantenna reproduce``: the paper's tables beside ours, the figures, the report."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexantenna.cli import main
from flexantenna.design.tables import DesignTables
from flexantenna.experiments import paper_data
from flexantenna.experiments.campaign import CampaignError
from flexantenna.experiments.paper_tables import paper_campaign, table4, table5, table6
from flexantenna.params import BeamParams, SystemParams
from flexantenna.reports.render import render_html

# One worker runs the module under xdist: its tests share one reproduce run through the
# module-scoped fixture, and one of them runs it again.  The run is the paper's grid at one
# force target, the smallest (the largest relative errors), and at four of its seven
# contact points (the clamp's side, the peak of w1(lc), the tip's side): 32 experiments
# instead of 168.
pytestmark = pytest.mark.xdist_group("test_reproduce.reproduced")

FORCE_N = 0.05
"""The one force target the shared run has."""
CONTACTS = (0.3, 0.4, 0.8, 0.9)
"""Its contact points."""
CSV_MM = 1e-3
"""results.csv writes the candidates to 1 um (store.py, ``.3f``): the table inverted again
from the row's frequency (written in full) gives them to that rounding."""
AT_THE_PEAK_MM = 0.05 * 475
"""The contact error allowed at lc = 0.8, where the table's w1(lc) is flat (its peak, 64.80
Hz at 0.791): the candidates of a frequency 0.3 Hz below the peak lie within 12 mm of the
contact, of one 2 Hz below within 24 mm (5 % of L), the bound of the static estimate."""

FIGURES = {
    "fig4_w1_vs_contact.png",
    "fig5_alpha_beta.png",
    "fig11_impact_delay.png",
    "fig13_contact_points.png",
    "fig15_settling_time.png",
    "fig16_force_error.png",
    "figA1_frequencies.png",
    "figA2_truncation_coefficients.png",
    "fig15_controllers.png",
}


def test_paper_tables_are_transcribed_consistently() -> None:
    """The printed mean rows are the means of the printed rows (a check on the transcription)."""
    for axis in ("azimuth", "elevation"):
        rows4 = np.array([paper_data.TABLE4_MS[lc][axis] for lc in paper_data.CONTACTS])
        assert rows4.mean(axis=0) == pytest.approx(paper_data.TABLE4_MEAN[axis], abs=0.006)
        rows5 = np.array([paper_data.TABLE5_MM[lc][axis] for lc in paper_data.CONTACTS])
        assert np.abs(rows5[:, 1]).mean() == pytest.approx(
            paper_data.TABLE5_MEAN[axis][0], abs=0.006
        )
        assert rows5[:, 2].mean() == pytest.approx(paper_data.TABLE5_MEAN[axis][1], abs=0.006)
        # Table 5's |error| / L is the error's percentage, in every row.
        for lc in paper_data.CONTACTS:
            _, err, pct = paper_data.TABLE5_MM[lc][axis]
            assert 100 * abs(err) / paper_data.LENGTH_MM == pytest.approx(pct, abs=0.01)
        # The error is the mean estimate minus lc* = lc L, except at lc = 0.9, where the
        # printed estimates (409.89, 409.82 mm) do not match the printed errors (-17.51,
        # -18.64 mm): a typo in the paper, kept as printed (docs/reproduction.md).
        for lc in paper_data.CONTACTS:
            est, err, _ = paper_data.TABLE5_MM[lc][axis]
            consistent = abs(est - lc * paper_data.LENGTH_MM - err) <= 0.011
            assert consistent == (lc != 0.9), (lc, axis)
        rows6 = np.array([paper_data.TABLE6_S[lc][axis] for lc in paper_data.CONTACTS])
        assert rows6.mean() == pytest.approx(paper_data.TABLE6_MEAN_S[axis], abs=0.006)


def _row(axis: str, lc: float, force: float, **values: Any) -> dict[str, Any]:
    row: dict[str, Any] = {
        "axis": axis,
        "contact_nd": lc,
        "force_n": force,
        "false_impacts": 0,
        "settled": True,
        "final_state": "completed",
        "impact_delay_ms": None,
        "contact_estimate_mm": None,
        "contact_error_mm": None,
        "settling_time_s": None,
    }
    row.update(values)
    return row


@pytest.mark.parametrize("beam", [BeamParams(), BeamParams(length_m=1.3)], ids=["L0.475", "L1.3"])
def test_tables_aggregate_as_the_paper_does(beam: BeamParams) -> None:
    L_mm = beam.length_m * 1e3
    rows = [
        _row(
            "azimuth",
            0.3,
            0.05,
            impact_delay_ms=1.0,
            contact_estimate_mm=0.3 * L_mm + 2,
            contact_error_mm=2.0,
            settling_time_s=0.2,
        ),
        _row(
            "azimuth",
            0.3,
            0.15,
            impact_delay_ms=3.0,
            contact_estimate_mm=0.3 * L_mm + 4,
            contact_error_mm=4.0,
            settling_time_s=0.4,
        ),
        _row(
            "azimuth",
            0.6,
            0.05,
            impact_delay_ms=2.0,
            contact_estimate_mm=0.6 * L_mm - 6,
            contact_error_mm=-6.0,
            settling_time_s=0.3,
        ),
        _row("azimuth", 0.6, 0.15, impact_delay_ms=math.nan, settled=False, settling_time_s=1.4),
        _row(
            "elevation",
            0.3,
            0.05,
            impact_delay_ms=0.5,
            contact_estimate_mm=0.3 * L_mm,
            contact_error_mm=0.0,
            settling_time_s=0.1,
        ),
    ]
    t4 = table4(rows)
    assert t4.column("az_delay_mean_ms") == [2.0, 2.0, 2.0]  # rows, then the mean of rows
    assert t4.column("az_delay_sigma_ms")[0] == pytest.approx(math.sqrt(2.0))  # sample sigma
    assert t4.column("az_delay_sigma_ms")[1] is None  # one delay only (the NaN is left out)
    assert t4.column("az_n") == [2, 1, 3]
    assert t4.column("az_delay_mean_ms_paper") == [1.73, 1.84, 2.63]
    assert t4.column("el_delay_mean_ms")[:2] == [0.5, None]
    t5 = table5(rows, beam.length_m)
    assert t5.column("lc_star_mm")[:2] == pytest.approx([0.3 * L_mm, 0.6 * L_mm])
    assert t5.column("az_error_mm") == [3.0, -6.0, 4.5]  # the mean row: mean |error|
    assert t5.column("az_error_pct_L")[1] == pytest.approx(600.0 / L_mm)
    assert t5.column("az_estimate_mm_paper")[0] == 153.90
    t6 = table6(rows)
    assert t6.column("az_F0.05_s") == [0.2, 0.3, 0.25]
    assert t6.column("az_F0.15_s") == [0.4, None, 0.4]  # the unsettled run is not averaged
    assert t6.column("az_F0.15_s_paper")[:2] == [0.27, 0.24]
    assert "1 experiments did not settle" in t6.notes
    md = t4.to_markdown()
    assert "| 0.30 | 2.00 | 1.73 |" in md and md.count("\n|") == 2 + 3


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    argv = ["reproduce", "--repeats", "1", "--forces", str(FORCE_N), "--out", str(out)]
    argv += ["--contacts", *map(str, CONTACTS)]
    argv += ["--workers", "2", "--json"]
    assert main(argv) == 0
    return out


def test_reproduce_writes_tables_figures_and_report(reproduced: Path) -> None:
    out = reproduced
    for t in ("table4", "table5", "table6"):
        assert (out / "tables" / f"{t}.csv").stat().st_size > 0
        assert (out / "tables" / f"{t}.md").read_text().startswith(f"**Table {t[-1]}.")
    assert {p.name for p in (out / "figures").glob("*.png")} == FIGURES
    assert all((out / "figures" / f).stat().st_size > 20_000 for f in FIGURES)
    md = (out / "report.md").read_text()
    for f in FIGURES:
        assert f"](figures/{f})" in md
    assert "Table 4." in md and "Table 5." in md and "Table 6." in md
    assert "flexantenna 0." in md and "numpy" in md and "[beam]" in md
    html = (out / "report.html").read_text()
    assert html.count('src="data:image/png;base64,') == len(FIGURES)
    assert "<table>" in html and 'src="figures/' not in html
    # Every row of every table has as many cells as its header (a stray pipe would split one).
    for table in re.findall(r"<table>(.*?)</table>", html, re.S):
        widths = {
            len(re.findall(r"<t[hd][ >]", row))
            for row in re.findall(r"<tr>(.*?)</tr>", table, re.S)
        }
        assert len(widths) == 1, widths
    summary = json.loads((out / "summary.json").read_text())
    # The paper's grid three times: its procedure, this project's, and this project's with
    # the fast force controller, on the same runs.
    assert summary["campaign"]["total"] == 32 and summary["campaign"]["failed"] == {}
    assert f"--forces {FORCE_N:g}" in md
    assert set(summary["headline_project"]) == {"azimuth", "elevation"}
    assert set(summary["headline_fast"]) == {"azimuth", "elevation"}
    assert set(summary["headline_probe"]) == {"azimuth", "elevation"}
    assert "with the static probe" in md
    assert (out / "tables" / "table5_procedures.md").read_text().startswith("**Table 5, both")
    assert (out / "tables" / "table6_controllers.md").read_text().startswith("**Table 6, both")


def test_reproduced_tables_match_the_raw_results(reproduced: Path) -> None:
    """Recompute cells of Tables 4-6 straight from results.csv, a second route."""
    with open(reproduced / "campaign" / "results.csv", newline="") as f:
        every = list(csv.DictReader(f))
    grids = {"paper", "project", "probe", "fast"}
    assert len(every) == 32 and {r["grid"] for r in every} == grids
    raw = [r for r in every if r["grid"] == "paper"]
    project = [r for r in every if r["grid"] == "project"]
    fast = [r for r in every if r["grid"] == "fast"]
    probe = [r for r in every if r["grid"] == "probe"]
    assert len(raw) == len(project) == len(fast) == len(probe) == 8
    # The same scenarios and noise seeds.
    key = ("axis", "contact_nd", "force_n", "seed")
    assert sorted(tuple(r[k] for k in key) for r in raw) == sorted(
        tuple(r[k] for k in key) for r in project
    )
    assert {(r["axis"], float(r["contact_nd"]), float(r["force_n"])) for r in raw} == {
        (a, lc, f) for a in ("azimuth", "elevation") for lc in CONTACTS for f in (FORCE_N,)
    }
    assert {r["final_state"] for r in raw} == {"completed"}

    def table(name: str) -> list[dict[str, str]]:
        with open(reproduced / "tables" / f"{name}.csv", newline="") as f:
            return list(csv.DictReader(f))

    t4, t5, t6 = table("table4"), table("table5"), table("table6")
    both = table("table5_procedures")
    # Table 6 of both controllers, from the raw rows: the fast grid's mean settling per cell.
    controllers = table("table6_controllers")
    for lc in (0.4, 0.9):
        row = next(r for r in controllers if r["lambda_c"] == str(lc))
        sel = [
            float(r["settling_time_s"])
            for r in fast
            if r["axis"] == "azimuth" and float(r["contact_nd"]) == lc and r["settled"] == "true"
        ]
        assert float(row["az_fast_s"]) == pytest.approx(np.mean(sel))
        assert float(row["az_fast_s"]) < float(row["az_paper_s"])
    for lc in (0.3, 0.8):
        row5 = next(r for r in t5 if r["lambda_c"] == str(lc))
        row = next(r for r in both if r["lambda_c"] == str(lc))
        assert float(row["az_error_mm_paper_procedure"]) == pytest.approx(
            float(row5["az_error_mm"])
        )
        sel = [r for r in project if r["axis"] == "azimuth" and float(r["contact_nd"]) == lc]
        assert float(row["az_error_mm_project"]) == pytest.approx(
            np.mean([float(r["contact_error_mm"]) for r in sel])
        )
    for lc in (0.4, 0.8):
        row = next(r for r in both if r["lambda_c"] == str(lc))
        sel = [r for r in probe if r["axis"] == "elevation" and float(r["contact_nd"]) == lc]
        assert float(row["el_error_mm_probe"]) == pytest.approx(
            np.mean([float(r["contact_error_mm"]) for r in sel])
        )
    # The probe's estimate: within a millimetre and fused from every channel, the peak
    # (lc 0.8) included.
    for r in probe:
        assert r["final_state"] == "completed" and r["estimate_source"] == "fused"
        assert abs(float(r["contact_error_mm"])) <= 1.0
    for r in project:
        assert r["final_state"] == "completed" and r["false_impacts"] == "0"
        assert float(r["contact_uncertainty_mm"]) > 0
    for lc in (0.3, 0.9):
        sel = [r for r in raw if r["axis"] == "elevation" and float(r["contact_nd"]) == lc]
        row4 = next(r for r in t4 if r["lambda_c"] == str(lc))
        assert float(row4["el_delay_mean_ms"]) == pytest.approx(
            np.mean([float(r["impact_delay_ms"]) for r in sel])
        )
        assert float(row4["el_delay_mean_ms_paper"]) == paper_data.TABLE4_MS[lc]["elevation"][0]
        row5 = next(r for r in t5 if r["lambda_c"] == str(lc))
        assert float(row5["el_estimate_mm"]) == pytest.approx(
            np.mean([float(r["contact_estimate_mm"]) for r in sel])
        )
        row6 = next(r for r in t6 if r["lambda_c"] == str(lc))
        assert float(row6[f"el_F{FORCE_N:g}_s"]) == pytest.approx(float(sel[0]["settling_time_s"]))
        assert float(row6[f"el_F{FORCE_N:g}_s_paper"]) == paper_data.TABLE6_S[lc]["elevation"][0]
    # The paper's table (its lumped model's w1(lc)), which the raw grid inverts.
    tables = DesignTables.compute(SystemParams(), theta_step_deg=90.0)
    L_mm = 1e3 * tables.params.beam.length_m
    peak_mm = L_mm * float(tables.contact_nd[np.argmax(tables.w1_rad_s)])

    def w1_table(contact_mm: float) -> float:
        return float(np.interp(contact_mm / L_mm, tables.contact_nd, tables.w1_rad_s))

    # Issue D's bounds on force, settling and contact, on every experiment of the grid.
    for r in raw:
        assert r["settled"] == "true" and float(r["settling_time_s"]) <= 0.5
        # No false impact; the detector fires within a few samples (Table 4 has them all).
        assert 0 < float(r["impact_delay_ms"]) <= 5
        est, true = float(r["contact_estimate_mm"]), float(r["contact_true_mm"])
        # The loop pushes F* times the estimated lever arm, so the force it holds is off by
        # the estimate's error (to first order) and by the loop's own: that one is issue D's
        # 5 % everywhere, and so is the whole error where the estimate is within 2 % of L.
        force_error = float(r["force_error_pct"])
        assert abs(force_error - 100 * (1 - est / true)) <= 5
        if float(r["contact_nd"]) != 0.8:
            assert abs(force_error) <= 5
        if float(r["contact_nd"]) != 0.8:
            assert abs(est - true) <= 9.5  # 2 % of L
            continue
        # At lc = 0.8, beside the peak of the table's w1(lc) (0.791 on the paper's lumped
        # table), one frequency gives two candidates, one on each side of the peak, and the
        # estimate is one of them (Table 5 shows the error this leaves, as the paper's
        # does); or, with no candidate or one the lever arm contradicts, the static
        # estimate.  Whether the candidates bracket the contact is a decision on a
        # boundary (the frequency measured against w1(0.8), 0.1 Hz below the peak; one
        # rounding flips it), so it is tested as what it is, the same both ways.
        cands = [float(c) for c in r["contact_candidates_mm"].split(";") if c]
        if r["estimate_source"] == "frequency":
            w1 = 2 * math.pi * float(r["frequency_hz"])
            assert len(cands) == 2 and min(cands) <= peak_mm <= max(cands)
            table_cands = tables.contact_candidates(w1, table="paper")
            again = [L_mm * c for c in (table_cands.rising_nd, table_cands.falling_nd) if c]
            assert cands == pytest.approx(again, abs=CSV_MM)
            assert (min(cands) < true < max(cands)) == (w1 < w1_table(true))
            assert min(abs(est - c) for c in cands) < 2e-3
        else:
            assert r["estimate_source"].startswith("static")
            assert est == pytest.approx(float(r["contact_static_mm"]))
        assert abs(est - true) <= AT_THE_PEAK_MM


def test_reproduce_again_reuses_every_experiment(
    reproduced: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    before = (reproduced / "tables" / "table4.csv").read_text()
    argv = ["reproduce", "--forces", str(FORCE_N), "--out", str(reproduced), "--workers", "2"]
    argv += ["--contacts", *map(str, CONTACTS)]
    assert main([*argv, "--json"]) == 0
    camp = json.loads(capsys.readouterr().out)["campaign"]
    assert (camp["done_before"], camp["ran"]) == (32, 0)
    assert (reproduced / "tables" / "table4.csv").read_text() == before


def test_paper_campaign_is_the_papers_grid() -> None:
    c = paper_campaign(3)
    exps = c.experiments()
    assert [g.name for g in c.grids] == ["paper", "project", "probe", "fast"]
    assert len(exps) == 4 * 7 * 3 * 2 * 3
    assert {e.settings().probe_force_n for e in exps if e.grid == "probe"} == {0.6}
    assert {e.settings().probe_force_n for e in exps if e.grid != "probe"} == {0.0}
    assert {e.settings().controller for e in exps if e.grid == "fast"} == {"fast"}
    assert {e.settings().controller for e in exps if e.grid != "fast"} == {"paper"}
    assert {e.scenario.contact_nd for e in exps} == set(paper_data.CONTACTS)
    assert {e.settings().force_n for e in exps} == set(paper_data.FORCES_N)
    fewer = c.with_forces([0.1])
    assert [e.key for e in fewer.experiments()] == [
        e.key for e in exps if e.settings().force_n == 0.1
    ]
    for bad in ([], [0.1, 0.1], [-0.1], [math.nan], [1e6]):
        with pytest.raises(CampaignError, match="force target"):
            c.with_forces(bad)
    assert {e.scenario.contact_nd for e in c.with_contacts([0.8]).experiments()} == {0.8}
    for bad_lc in ([], [0.8, 0.8], [0.0], [1.5], [math.nan]):
        with pytest.raises(CampaignError, match="contact point"):
            c.with_contacts(bad_lc)


def test_html_embeds_figures_and_keeps_missing_links(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"\x89PNG fake")
    html = render_html("# T\n\n![a](a.png)\n\n![b](b.png)\n\n| x |\n|---|\n| 1 |\n", tmp_path)
    assert 'src="data:image/png;base64,iVBORyBmYWtl"' in html
    assert 'src="b.png"' in html and "<table>" in html and "<h1>T</h1>" in html
