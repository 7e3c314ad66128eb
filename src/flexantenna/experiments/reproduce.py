"""Reproduce the paper (``flexantenna reproduce``): its grid of experiments on the twin,
Tables 4, 5 and 6 beside the paper's, the figures, and one report.

Output directory::

    DIR/campaign/        the campaign's results (a resumable Parquet dataset, see .store)
    DIR/tables/          table4.csv, table4.md, table5.*, table6.*
    DIR/figures/         fig4, fig5, fig11, fig13, fig15, fig16, figA1, figA2 (PNG)
    DIR/summary.json     the headline numbers, ours and the paper's
    DIR/params.toml      the robot that was simulated
    DIR/report.md        tables, figures, parameters and versions together
    DIR/report.html      the same, one self-contained page
"""

from __future__ import annotations

import base64
import csv
import datetime as _dt
import html
import importlib.metadata
import importlib.resources
import json
import math
import platform
import re
import subprocess
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .. import __version__
from ..jsonutil import jsonable
from ..params import LumpedLayout, SystemParams, params_to_dict
from . import paper_data
from .campaign import Campaign, CampaignReport, load_campaign, run_campaign

__all__ = [
    "ResultTable",
    "paper_campaign",
    "reproduce",
    "table4",
    "table5",
    "table6",
]

Row = Mapping[str, Any]
AXES = ("azimuth", "elevation")
_SHORT = {"azimuth": "az", "elevation": "el"}


def paper_campaign(repeats: int = 1, params: SystemParams | None = None) -> Campaign:
    """The paper's grid (``campaigns/paper.toml``) with ``repeats`` repetitions per cell."""
    ref = importlib.resources.files("flexantenna") / "campaigns" / "paper.toml"
    with importlib.resources.as_file(ref) as path:
        campaign = load_campaign(path, params=params)
    return campaign.with_repetitions(repeats)


@dataclass(frozen=True)
class ResultTable:
    """A table of ours beside the paper's.

    Attributes
    ----------
    name : str
        File stem (``table4``).
    title : str
    columns : tuple of str
        Machine names (the CSV header); ``*_paper`` columns hold the paper's numbers.
    labels : tuple of str
        Human headers (the Markdown header).
    rows : tuple of tuple
        Values; None where there is none (no experiment, or no paper number).
    notes : str
        How the numbers were computed.
    """

    name: str
    title: str
    columns: tuple[str, ...]
    labels: tuple[str, ...]
    rows: tuple[tuple[Any, ...], ...]
    notes: str

    def write_csv(self, path: str | Path) -> Path:
        """Write the CSV (machine header, full precision)."""
        path = Path(path)
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for row in self.rows:
                w.writerow(["" if v is None else v for v in row])
        return path

    def to_markdown(self, digits: int = 2) -> str:
        """A Markdown table (with the title and notes)."""

        def cell(v: Any) -> str:
            if v is None:
                text = "-"
            elif isinstance(v, float):
                text = f"{v:.{digits}f}"
            else:
                text = str(v)
            return text.replace("|", "\\|")  # a pipe in a cell would split it

        lines = [f"**{self.title}**", ""]
        lines.append("| " + " | ".join(cell(v) for v in self.labels) + " |")
        lines.append("|" + "|".join("---:" for _ in self.labels) + "|")
        for row in self.rows:
            lines.append("| " + " | ".join(cell(v) for v in row) + " |")
        lines += ["", self.notes, ""]
        return "\n".join(lines)

    def column(self, name: str) -> list[Any]:
        """One column's values."""
        i = self.columns.index(name)
        return [row[i] for row in self.rows]


def _values(rows: Sequence[Row], name: str, **match: Any) -> np.ndarray:
    out = []
    for r in rows:
        if all(r[k] == v for k, v in match.items()):
            v = r[name]
            if v is not None and math.isfinite(v):
                out.append(float(v))
    return np.asarray(out, dtype=float)


def _mean(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if x.size else None


def _std(x: np.ndarray) -> float | None:
    return float(np.std(x, ddof=1)) if x.size > 1 else None


def _mean_of(values: Sequence[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def _contacts(rows: Sequence[Row]) -> list[float]:
    return sorted({float(r["contact_nd"]) for r in rows})


def table4(rows: Sequence[Row]) -> ResultTable:
    """Table 4: mean and sigma of the impact-detection delay per contact point and axis."""
    columns = ["lambda_c"]
    labels = ["λc"]
    for a in AXES:
        s = _SHORT[a]
        columns += [
            f"{s}_delay_mean_ms",
            f"{s}_delay_mean_ms_paper",
            f"{s}_delay_sigma_ms",
            f"{s}_delay_sigma_ms_paper",
            f"{s}_n",
        ]
        labels += [f"{a} Δti (ms)", "paper", "σ (ms)", "paper", "n"]
    body = []
    for lc in _contacts(rows):
        row: list[Any] = [lc]
        for a in AXES:
            d = _values(rows, "impact_delay_ms", axis=a, contact_nd=lc)
            paper = paper_data.TABLE4_MS.get(lc, {}).get(a, (None, None))
            row += [_mean(d), paper[0], _std(d), paper[1], int(d.size)]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean"]
    for k, a in enumerate(AXES):
        base = 1 + 5 * k
        mean_row += [
            _mean_of([r[base] for r in body]),
            paper_data.TABLE4_MEAN[a][0],
            _mean_of([r[base + 2] for r in body]),
            paper_data.TABLE4_MEAN[a][1],
            sum(r[base + 4] for r in body),
        ]
    body.append(tuple(mean_row))
    notes = (
        "Delay between the true first contact (interpolated inside the twin's substep) and "
        "the detector's trigger, over every force and repetition at that contact point; "
        "σ is the sample standard deviation. The mean row is the mean of the rows above, "
        "as the paper's is. "
        + (
            f"{false} experiments had a false impact (a trigger before the contact); their "
            "delays are negative and are in the means."
            if (false := sum(int(r["false_impacts"] or 0) for r in rows))
            else "No experiment had a false impact (a trigger before the contact)."
        )
    )
    return ResultTable(
        "table4",
        "Table 4. Stage 1: delay in detecting the contact instant",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def table5(rows: Sequence[Row], length_m: float) -> ResultTable:
    """Table 5: mean estimated contact point and its error per contact point and axis."""
    L_mm = length_m * 1e3
    columns = ["lambda_c", "lc_star_mm"]
    labels = ["λc", "lc* (mm)"]
    for a in AXES:
        s = _SHORT[a]
        columns += [
            f"{s}_estimate_mm",
            f"{s}_estimate_mm_paper",
            f"{s}_error_mm",
            f"{s}_error_mm_paper",
            f"{s}_error_pct_L",
            f"{s}_error_pct_L_paper",
        ]
        labels += [f"{a} lc (mm)", "paper", "error (mm)", "paper", "|error|/L (%)", "paper"]
    body = []
    for lc in _contacts(rows):
        row: list[Any] = [lc, lc * L_mm]
        for a in AXES:
            est = _values(rows, "contact_estimate_mm", axis=a, contact_nd=lc)
            err = _values(rows, "contact_error_mm", axis=a, contact_nd=lc)
            e = _mean(err)
            paper = paper_data.TABLE5_MM.get(lc, {}).get(a, (None, None, None))
            row += [
                _mean(est),
                paper[0],
                e,
                paper[1],
                100.0 * abs(e) / L_mm if e is not None else None,
                paper[2],
            ]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean |error|", None]
    for k, a in enumerate(AXES):
        base = 2 + 6 * k
        errs = [abs(r[base + 2]) for r in body if r[base + 2] is not None]
        mean_row += [
            None,
            None,
            _mean_of(errs),
            paper_data.TABLE5_MEAN[a][0],
            _mean_of([r[base + 4] for r in body]),
            paper_data.TABLE5_MEAN[a][1],
        ]
    body.append(tuple(mean_row))
    notes = (
        "lc* = λc L is where the object stands; the error is the estimate minus the twin's "
        "true contact point (the rod's deflection moves it by a fraction of a millimetre), "
        "averaged over every force and repetition. The last row is the mean of the absolute "
        "errors, as the paper's 'mean errors' row is."
    )
    return ResultTable(
        "table5",
        "Table 5. Stage 2: estimated contact point and its error",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def table6(rows: Sequence[Row]) -> ResultTable:
    """Table 6: mean 5 % settling time of the force per contact point, force and axis."""
    forces = sorted({float(r["force_n"]) for r in rows})
    columns = ["lambda_c"]
    labels = ["λc"]
    for a in AXES:
        for f in forces:
            columns += [f"{_SHORT[a]}_F{f:g}_s", f"{_SHORT[a]}_F{f:g}_s_paper"]
            labels += [f"{a} {f:g} N (s)", "paper"]
    body = []
    unsettled = 0
    for lc in _contacts(rows):
        row: list[Any] = [lc]
        for a in AXES:
            for f in forces:
                sel = [
                    r
                    for r in rows
                    if r["axis"] == a and r["contact_nd"] == lc and r["force_n"] == f
                ]
                unsettled += sum(1 for r in sel if not r["settled"])
                ts = [r["settling_time_s"] for r in sel if r["settled"]]
                paper = paper_data.TABLE6_S.get(lc, {}).get(a)
                p = (
                    paper[paper_data.FORCES_N.index(f)]
                    if paper and f in paper_data.FORCES_N
                    else None
                )
                row += [_mean_of(ts), p]
        body.append(tuple(row))
    mean_row: list[Any] = ["mean"]
    for i in range(1, len(columns)):
        mean_row.append(_mean_of([r[i] for r in body]))
    body.append(tuple(mean_row))
    ours = {
        a: _mean_of([r["settling_time_s"] for r in rows if r["axis"] == a and r["settled"]])
        for a in AXES
    }
    notes = (
        "Time from the start of stage 3 until the true contact force, averaged over one "
        "period of the pinned mode, stays within 5 % of its final value (the mean of the "
        "last 0.5 s). Mean over all cells: "
        + ", ".join(
            f"{a} {ours[a]:.3f} s (paper {paper_data.TABLE6_MEAN_S[a]:.2f} s)"
            if ours[a] is not None
            else f"{a} -"
            for a in AXES
        )
        + f"; the paper's simulated ideal is {paper_data.IDEAL_SETTLING_S} s. "
        + (
            f"{unsettled} experiments did not settle and are not in the means."
            if unsettled
            else "Every experiment settled."
        )
    )
    return ResultTable(
        "table6",
        "Table 6. Stage 3: settling time of the force",
        tuple(columns),
        tuple(labels),
        tuple(body),
        notes,
    )


def _headline(rows: Sequence[Row], t4: ResultTable, t5: ResultTable) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for a in AXES:
        s = _SHORT[a]
        sel = [r for r in rows if r["axis"] == a]
        mean4 = t4.rows[-1]
        mean5 = t5.rows[-1]
        settled = _values([r for r in sel if r["settled"]], "settling_time_s")
        force_err = _values(sel, "force_error_pct")
        out[a] = {
            "experiments": len(sel),
            "completed": sum(1 for r in sel if r["final_state"] == "completed"),
            "false_impacts": sum(int(r["false_impacts"] or 0) for r in sel),
            "impact_delay_ms": {
                "ours": mean4[t4.columns.index(f"{s}_delay_mean_ms")],
                "paper": paper_data.TABLE4_MEAN[a][0],
            },
            "contact_abs_error_mm": {
                "ours": mean5[t5.columns.index(f"{s}_error_mm")],
                "paper": paper_data.TABLE5_MEAN[a][0],
            },
            "settling_time_s": {
                "ours": _mean(settled),
                "paper": paper_data.TABLE6_MEAN_S[a],
                "settled": int(settled.size),
            },
            "force_abs_error_pct": {"ours": _mean(np.abs(force_err))},
        }
    return out


def _versions() -> dict[str, str]:
    out = {"flexantenna": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "control", "matplotlib", "pyarrow", "dask", "distributed"):
        try:
            out[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:  # pragma: no cover
            out[pkg] = "not installed"
    try:
        here = Path(__file__).resolve().parent
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        if commit.returncode == 0:
            out["git_commit"] = commit.stdout.strip() + (
                " (modified)" if dirty.stdout.strip() else ""
            )
    except (OSError, subprocess.SubprocessError):  # pragma: no cover - no git
        pass
    return out


def _figures(out: Path, params: SystemParams, rows: Sequence[Row]) -> dict[str, str]:
    """Write the eight figures; return file name -> caption."""
    from ..plots.campaign import plot_fig4_measured, plot_fig11, plot_fig13, plot_fig15, plot_fig16
    from ..plots.design import plot_fig5, plot_fig_a2
    from ..plots.model import plot_fig_a1
    from ..twin.modes import twin_frequencies_nd
    from .design_report import truncation_curves
    from .model_report import PAPER_N2_LAYOUTS, frequency_curves

    out.mkdir(parents=True, exist_ok=True)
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
            lambda: plot_fig13(rows, L),
            "Fig. 13: estimated against real contact point, every experiment, with the "
            "paper's means.",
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
    import matplotlib.pyplot as plt

    captions = {}
    for name, (make, caption) in makers.items():
        fig = make()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        captions[name] = caption
    return captions


def _report_md(
    report: CampaignReport,
    params: SystemParams,
    tables: Sequence[ResultTable],
    captions: Mapping[str, str],
    headline: Mapping[str, Any],
    versions: Mapping[str, str],
    command: str,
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


_HTML = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: system-ui, sans-serif; max-width: 72rem; margin: 2rem auto; padding: 0 1rem;
       line-height: 1.45; color: #222; }}
table {{ border-collapse: collapse; margin: 0.5rem 0 1rem; font-size: 0.85rem; }}
th, td {{ border: 1px solid #ccc; padding: 0.2rem 0.45rem; text-align: right; }}
th {{ background: #f2f2f2; }}
img {{ max-width: 100%; border: 1px solid #eee; }}
pre {{ background: #f7f7f7; padding: 0.6rem; overflow-x: auto; font-size: 0.8rem; }}
code {{ background: #f4f4f4; padding: 0 0.2rem; }}
</style></head><body>
{body}
</body></html>
"""


def render_html(markdown_text: str, base_dir: Path) -> str:
    """The report as one self-contained HTML page (figures embedded)."""
    import markdown

    body = markdown.markdown(markdown_text, extensions=["tables", "fenced_code"])

    def embed(m: re.Match[str]) -> str:
        path = base_dir / html.unescape(m.group(1))
        if not path.is_file():
            return m.group(0)
        data = base64.b64encode(path.read_bytes()).decode()
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', embed, body)
    title = "flexantenna reproduction report"
    return _HTML.format(title=title, body=body)


def reproduce(
    out_dir: str | Path,
    *,
    repeats: int = 1,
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
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    params = params if params is not None else SystemParams()
    campaign = campaign if campaign is not None else paper_campaign(repeats, params)
    report = run_campaign(
        campaign, out / "campaign", workers=workers, scheduler=scheduler, progress=progress
    )
    from .store import ResultStore

    store = ResultStore(out / "campaign")
    keys = [e.key for e in campaign.experiments() if e.key not in report.failed]
    store.write_csv(out / "campaign" / "results.csv", keys)
    rows = store.table(keys).to_pylist()
    run_params = campaign.experiments()[0].params()
    tables = [table4(rows), table5(rows, run_params.beam.length_m), table6(rows)]
    (out / "tables").mkdir(exist_ok=True)
    for t in tables:
        t.write_csv(out / "tables" / f"{t.name}.csv")
        (out / "tables" / f"{t.name}.md").write_text(t.to_markdown() + "\n", encoding="utf-8")
    captions = _figures(out / "figures", run_params, rows)
    headline = _headline(rows, tables[0], tables[1])
    versions = _versions()
    (out / "params.toml").write_text(tomli_w.dumps(params_to_dict(run_params)), encoding="utf-8")
    md = _report_md(report, run_params, tables, captions, headline, versions, command)
    (out / "report.md").write_text(md, encoding="utf-8")
    (out / "report.html").write_text(render_html(md, out), encoding="utf-8")
    summary = {
        "campaign": report.as_dict(),
        "headline": headline,
        "versions": versions,
        "tables": [f"tables/{t.name}.{ext}" for t in tables for ext in ("csv", "md")],
        "figures": [f"figures/{n}" for n in captions],
        "report": ["report.md", "report.html"],
    }
    (out / "summary.json").write_text(json.dumps(jsonable(summary), indent=2) + "\n")
    return summary
