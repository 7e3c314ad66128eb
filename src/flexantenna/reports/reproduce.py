"""Reproduce the paper (``flexantenna reproduce``): its grid of experiments on the twin,
Tables 4, 5 and 6 beside the paper's, the figures, and one report.

Output directory::

    DIR/campaign/        the campaign's results (a resumable Parquet dataset)
    DIR/tables/          table4.csv, table4.md, table5.*, table6.*
    DIR/figures/         fig4, fig5, fig11, fig13, fig15, fig16, figA1, figA2 (PNG)
    DIR/summary.json     the headline numbers, ours and the paper's
    DIR/params.toml      the robot that was simulated
    DIR/report.md        tables, figures, parameters and versions together
    DIR/report.html      the same, one self-contained page
"""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from ..beam.curves import PAPER_N2_LAYOUTS, frequency_curves
from ..experiments.campaign import Campaign, CampaignReport, ResultStore, run_campaign
from ..experiments.force_tables import controllers_table, fast_rows
from ..experiments.paper_tables import (
    ResultTable,
    headline,
    paper_campaign,
    table4,
    table5,
    table6,
)
from ..experiments.procedures import probe_rows, procedures_table, split_procedures
from ..files import write_text
from ..jsonutil import jsonable
from ..linear.curves import truncation_curves
from ..params import LumpedLayout, SystemParams, params_to_dict
from ..plots.campaign import plot_fig4_measured, plot_fig11, plot_fig13, plot_fig15, plot_fig16
from ..plots.design import plot_fig5, plot_fig_a2
from ..plots.force import plot_fig15_controllers
from ..plots.model import plot_fig_a1
from ..twin.modes import twin_frequencies_nd
from .files import save_figures
from .render import render_html, versions

__all__ = ["reproduce"]

Row = Mapping[str, Any]


def _figures(
    out: Path,
    params: SystemParams,
    rows: Sequence[Row],
    project: Sequence[Row],
    fast: Sequence[Row] = (),
    probe: Sequence[Row] = (),
) -> dict[str, str]:
    """Write the eight figures; return file name -> caption."""
    L = params.beam.length_m
    T = params.beam.scales.time_s
    lc_twin = np.linspace(0.05, 1.0, 96)
    w_twin = np.array([twin_frequencies_nd(params, float(lc), modes=1)[0] for lc in lc_twin])
    curves4 = frequency_curves([params.layout], labels=["the controller's lumped-mass model"])
    curves_a1 = frequency_curves([LumpedLayout((1.0,), (1.0,)), *PAPER_N2_LAYOUTS, LumpedLayout()])
    trunc = truncation_curves(params)
    makers: dict[str, tuple[Callable[[], Any], str]] = {
        "fig4_w1_vs_contact.png": (
            lambda: plot_fig4_measured(curves4, lc_twin, w_twin, rows, time_scale_s=T, length_m=L),
            "Fig. 4: first frequency against the contact point: the exact beam, the "
            "controller's model (what the estimator's table holds), the twin's rod, and "
            "what each experiment's estimator measured.",
        ),
        "fig5_alpha_beta.png": (
            lambda: plot_fig5(trunc),
            "Fig. 5: the truncated plant's pole α and zero β along λc (α > β everywhere).",
        ),
        "fig11_impact_delay.png": (
            lambda: plot_fig11(rows),
            "Fig. 11: histogram of the impact-detection delay.",
        ),
        "fig13_contact_points.png": (
            lambda: plot_fig13(rows, L, project, probe),
            "Fig. 13: estimated against real contact point, every experiment, with the "
            "paper's means (left; crosses: this project's procedure on the same runs); the "
            "error along the rod of both procedures, with this project's own uncertainty, "
            "and of this project's procedure with the static probe (plus signs; right).",
        ),
        "fig15_settling_time.png": (
            lambda: plot_fig15(rows),
            "Fig. 15: histogram of the force settling time.",
        ),
        "fig16_force_error.png": (
            lambda: plot_fig16(rows),
            "Fig. 16: mean force error per contact point and target: the force the twin "
            "really applied (bars), the paper's formula from the contact estimate (dots), "
            "and that formula on the paper's Table 5 (crosses).",
        ),
        "figA1_frequencies.png": (
            lambda: plot_fig_a1(curves_a1),
            "Fig. A1: the first three frequencies of the 1-, 2- and 3-mass models and the "
            "exact beam.",
        ),
        "figA2_truncation_coefficients.png": (
            lambda: plot_fig_a2(trunc),
            "Fig. A2: the first-mode truncation coefficients a, b, c, d along λc.",
        ),
    }
    if fast:
        makers["fig15_controllers.png"] = (
            lambda: plot_fig15_controllers(rows, fast),
            "Fig. 15 of both controllers on the same runs: the paper's PI and the fast "
            "controller (docs/force-control.md).",
        )
    save_figures({name: make() for name, (make, _) in makers.items()}, out)
    return {name: caption for name, (_, caption) in makers.items()}


def _report_md(
    report: CampaignReport,
    params: SystemParams,
    tables: Sequence[ResultTable],
    captions: Mapping[str, str],
    headline: Mapping[str, Any],
    versions: Mapping[str, str],
    command: str,
    project: Mapping[str, Any] | None = None,
    probe: Mapping[str, Any] | None = None,
) -> str:
    c = report.campaign
    lines = [
        "# flexantenna: reproduction of Haro-Olmo et al., Biomimetics 2024, 9, 414",
        "",
        f"Generated {_dt.datetime.now(_dt.UTC).strftime('%Y-%m-%d %H:%M UTC')} by `{command}`.",
        "",
        "Every number of ours is from the digital twin (a simulated robot), scored on its "
        "ground truth; the paper's are from its prototype. `docs/reproduction.md` explains "
        "each difference and what the twin does and does not model.",
        "",
        "## Run",
        "",
        f"- Campaign `{c.name}`: {c.description}",
        f"- {report.total} experiments ({c.grids[0].repetitions} per cell); "
        f"{report.done_before} found done, {report.ran} run now on {report.executor}, "
        f"{len(report.failed)} failed; {report.wall_time_s:.1f} s.",
        "- Results: `campaign/results/` (Parquet dataset, one row per experiment) and "
        "`campaign/results.csv`.",
        "- Software: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + ".",
        "",
        "## Headline",
        "",
        "| | azimuth, ours | azimuth, paper | elevation, ours | elevation, paper |",
        "|---|---:|---:|---:|---:|",
    ]

    def num(x: Any, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    for label, key, fmt in (
        ("impact delay, mean (ms)", "impact_delay_ms", ".2f"),
        ("contact point, mean abs. error (mm)", "contact_abs_error_mm", ".2f"),
        ("settling time, mean (s)", "settling_time_s", ".3f"),
    ):
        az, el = headline["azimuth"][key], headline["elevation"][key]
        lines.append(
            f"| {label} | {num(az['ours'], fmt)} | {num(az['paper'], fmt)} "
            f"| {num(el['ours'], fmt)} | {num(el['paper'], fmt)} |"
        )
    az, el = headline["azimuth"], headline["elevation"]
    lines.append(
        f"| force, mean abs. error (%) | {num(az['force_abs_error_pct']['ours'], '.2f')} | "
        f"- | {num(el['force_abs_error_pct']['ours'], '.2f')} | - |"
    )
    lines.append(
        f"| completed / experiments | {az['completed']} / {az['experiments']} | | "
        f"{el['completed']} / {el['experiments']} | |"
    )
    if project:
        head = ["| | azimuth | elevation |", "|---|---:|---:|"]
        if probe:
            head = [
                "| | azimuth | elevation | azimuth, with the probe | elevation, with the probe |",
                "|---|---:|---:|---:|---:|",
            ]
        lines += [
            "",
            "The same runs with this project's defaults (the exact beam's frequency table; "
            "the CUSUM impact test)" + (", and with the static probe after the hold:" if probe
                                        else ":"),
            "",
            *head,
        ]  # fmt: skip
        for label, key, fmt in (
            ("impact delay, mean (ms)", "impact_delay_ms", ".2f"),
            ("contact point, mean abs. error (mm)", "contact_abs_error_mm", ".2f"),
            ("settling time, mean (s)", "settling_time_s", ".3f"),
        ):
            az, el = project["azimuth"][key]["ours"], project["elevation"][key]["ours"]
            line = f"| {label} | {num(az, fmt)} | {num(el, fmt)} |"
            if probe:
                paz, pel = probe["azimuth"][key]["ours"], probe["elevation"][key]["ours"]
                line += f" {num(paz, fmt)} | {num(pel, fmt)} |"
            lines.append(line)
    lines += ["", "## Tables", ""]
    for t in tables:
        lines += [t.to_markdown(), f"CSV: `tables/{t.name}.csv`", ""]
    lines += ["## Figures", ""]
    for name, caption in captions.items():
        lines += [f"![{name}](figures/{name})", "", caption, ""]
    if report.failed:
        lines += ["## Failed experiments", ""]
        lines += [f"- `{k}`: {v}" for k, v in report.failed.items()]
        lines.append("")
    grid = c.grids[0]
    lines += [
        "## Parameters",
        "",
        "The experiment settings (`ExperimentSettings`, the same for every experiment):",
        "",
        "```json",
        json.dumps(json.loads(grid.settings_json), indent=2),
        "```",
        "",
        "The robot (`params.toml`; the impact threshold is calibrated per axis, see "
        "`campaign/calibrations.json`):",
        "",
        "```toml",
        tomli_w.dumps(params_to_dict(params)).strip(),
        "```",
        "",
    ]
    return "\n".join(lines)


def reproduce(
    out_dir: str | Path,
    *,
    repeats: int = 1,
    forces_n: Sequence[float] | None = None,
    contacts_nd: Sequence[float] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    params: SystemParams | None = None,
    progress: bool = True,
    campaign: Campaign | None = None,
    command: str = "flexantenna reproduce",
) -> dict[str, Any]:
    """Run the paper's grid (or ``campaign``), then write tables, figures and the report.

    Returns the ``summary.json`` content.  Re-running with the same ``out_dir`` reuses
    every experiment already stored there.

    Parameters
    ----------
    out_dir : str or Path
        The output directory (see the module docstring).
    repeats : int
        Repetitions per cell of the paper's grid.
    forces_n : sequence of float, optional
        The force targets of the paper's grid to run (N; default: the paper's three).
        Every table keeps its rows with fewer: their means are over fewer experiments.
    contacts_nd : sequence of float, optional
        The contact points ``lc / L`` of the paper's grid to run (default: its seven);
        the tables then have these rows.
    workers : int, optional
        Local processes.
    scheduler : str, optional
        A Dask scheduler's address.
    params : SystemParams, optional
        The robot (default: the prototype).
    progress : bool
        Show progress bars.
    campaign : Campaign, optional
        Another campaign than the paper's grid.
    command : str
        The command line, for the report.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = params if params is not None else SystemParams()
    campaign = campaign if campaign is not None else paper_campaign(repeats, params)
    if forces_n is not None:
        campaign = campaign.with_forces(forces_n)
    if contacts_nd is not None:
        campaign = campaign.with_contacts(contacts_nd)
    report = run_campaign(
        campaign, out / "campaign", workers=workers, scheduler=scheduler, progress=progress
    )
    store = ResultStore(out / "campaign")
    keys = [e.key for e in campaign.experiments() if e.key not in report.failed]
    store.write_csv(out / "campaign" / "results.csv", keys)
    all_rows = store.table(keys).to_pylist()
    paper_rows, project = split_procedures(all_rows)
    probe = probe_rows(all_rows)
    fast = fast_rows(all_rows)
    # A campaign of other grids than the paper's two: every row is "the paper's".
    rows = paper_rows if paper_rows else all_rows
    run_params = campaign.experiments()[0].params()
    L = run_params.beam.length_m
    tables = [table4(rows), table5(rows, L), table6(rows)]
    if project:
        tables.append(procedures_table(rows, project, L, probe))
    if fast:
        tables.append(controllers_table(rows, fast))
    (out / "tables").mkdir(exist_ok=True)
    for t in tables:
        write_text(out / "tables" / f"{t.name}.csv", t.to_csv())
        write_text(out / "tables" / f"{t.name}.md", t.to_markdown() + "\n")
    captions = _figures(out / "figures", run_params, rows, project, fast, probe)
    head = headline(rows, tables[0], tables[1])
    head_project = headline(project, table4(project), table5(project, L)) if project else None
    head_fast = headline(fast, table4(fast), table5(fast, L)) if fast else None
    head_probe = headline(probe, table4(probe), table5(probe, L)) if probe else None
    vers = versions()
    write_text(out / "params.toml", tomli_w.dumps(params_to_dict(run_params)))
    md = _report_md(
        report, run_params, tables, captions, head, vers, command, head_project, head_probe
    )
    write_text(out / "report.md", md)
    write_text(out / "report.html", render_html(md, out))
    summary = {
        "campaign": report.as_dict(),
        "headline": head,
        "headline_project": head_project,
        "headline_fast": head_fast,
        "headline_probe": head_probe,
        "versions": vers,
        "tables": [f"tables/{t.name}.{ext}" for t in tables for ext in ("csv", "md")],
        "figures": [f"figures/{n}" for n in captions],
        "report": ["report.md", "report.html"],
    }
    write_text(out / "summary.json", json.dumps(jsonable(summary), indent=2) + "\n")
    return summary
