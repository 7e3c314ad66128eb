"""The ``flexantenna`` command line.  No logic of its own: it parses, calls, prints.

User errors (bad numbers, bad files) print one line ``flexantenna: error: ...`` and exit
with status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .jsonutil import jsonable
from .params import LumpedLayout, ParameterError, SystemParams, load_params

__all__ = ["main"]


class UserError(Exception):
    """An error in what the user asked for; reported in one line, exit status 2."""


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a comma-separated list of numbers"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r} holds a value that is not finite")
    return values


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def _print_json(obj: dict[str, Any]) -> None:
    print(json.dumps(jsonable(obj), allow_nan=False))


def _params(args: argparse.Namespace) -> SystemParams:
    path = getattr(args, "params", None)
    return load_params(path) if path else SystemParams()


def _layout(args: argparse.Namespace) -> LumpedLayout:
    masses, positions = args.masses, args.positions
    if (masses is None) != (positions is None):
        raise UserError("give both --masses and --positions, or neither")
    if masses is None:
        return _params(args).layout
    return LumpedLayout(masses, positions)


def _cmd_fit(args: argparse.Namespace) -> int:
    from .beam.fit import fit_layout

    result = fit_layout(args.masses, method=args.method, seed=args.seed, progress=not args.json)
    lay = result.layout
    if args.json:
        _print_json(
            {
                "masses": list(lay.masses),
                "positions": list(lay.positions),
                "mse": result.mse,
                "mse_fine": result.mse_fine,
                "method": result.method,
                "evaluations": result.evaluations,
                "wall_time_s": result.wall_time_s,
            }
        )
    else:
        print(
            f"method     {result.method} ({result.evaluations} layouts, {result.wall_time_s:.2f} s)"
        )
        print("masses     " + ", ".join(f"{m:.6f}" for m in lay.masses))
        print("positions  " + ", ".join(f"{p:.6f}" for p in lay.positions))
        print(f"MSE        {result.mse:.6g}   (eq. 66, contact step 0.01)")
        print(f"MSE fine   {result.mse_fine:.6g}   (contact step 0.001)")
    return 0


def _cmd_score(args: argparse.Namespace) -> int:
    from .beam.fit import FINE_GRID_STEP, score_layout

    layout = LumpedLayout(args.masses, args.positions)
    mse = score_layout(layout)
    mse_fine = score_layout(layout, step=FINE_GRID_STEP)
    if args.json:
        _print_json({"mse": mse, "mse_fine": mse_fine})
    else:
        print(f"MSE        {mse:.6g}   (eq. 66, contact step 0.01)")
        print(f"MSE fine   {mse_fine:.6g}   (contact step 0.001)")
        if not math.isfinite(mse):
            print("(infinite: at some contact point the model keeps no vibration mode)")
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    from .beam.exact import exact_frequencies
    from .beam.lumped import LumpedBeam

    beam = LumpedBeam(_layout(args))
    if args.contact is None:
        model = beam.free()
        exact = exact_frequencies(None)
    else:
        model = beam.contact(args.contact)
        exact = exact_frequencies(args.contact)
    if args.json:
        _print_json(
            {
                "contact": args.contact,
                "kind": model.kind,
                "model": model.frequencies_nd.tolist(),
                "exact": exact.tolist(),
            }
        )
    else:
        where = (
            "free"
            if args.contact is None
            else f"rigid contact at lc={args.contact:g} ({model.kind})"
        )
        print(f"{where}; nondimensional frequencies w = omega T")
        print("model  " + "  ".join(f"{w:10.4f}" for w in model.frequencies_nd))
        print("exact  " + "  ".join(f"{w:10.4f}" for w in exact))
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    from .experiments.design_report import design_point
    from .units import DEG

    if not -90.0 <= args.theta_e_deg <= 90.0:
        raise UserError(f"--theta-e-deg {args.theta_e_deg:g} must lie in [-90, 90]")
    point = design_point(
        _params(args), args.contact, theta_e_rad=args.theta_e_deg * DEG, truncation=args.truncation
    )
    data = point.as_json()
    if args.json:
        _print_json(data)
        return 0
    print(
        f"rigid contact at lc={args.contact:g}, theta_e={args.theta_e_deg:g} deg "
        f"({args.truncation} truncation)"
    )
    print(
        f"  a, b, c, d (nondim)  {data['a_nd']:.4f}, {data['b_nd']:.4f}, "
        f"{data['c_nd']:.4f}, {data['d_nd']:.4f}"
    )
    print(f"  alpha, beta (rad/s)  {data['alpha_rad_s']:.2f}, {data['beta_rad_s']:.2f}")
    print(f"  K_a (N m/rad)        {data['Ka_nm_per_rad']:.4f}")
    print(f"  K_c (rad/N m), a_c   {data['Kc']:.4f}, {data['ac_per_s']:.2f} 1/s")
    print(f"  a_c eps              {data['ac_eps']:.3f}   robust: {data['robust']}")
    print(
        f"  settling time (5 %)  {data['settling_time_s']:.3f} s first-mode plant, "
        f"{data['settling_time_full_s']:.3f} s full lumped plant"
    )
    return 0


def _cmd_tables(args: argparse.Namespace) -> int:
    from .design.tables import DesignTables

    tables = DesignTables.compute(_params(args), truncation=args.truncation)
    tables.save(args.out)
    print(
        f"wrote {args.out}: K_c, a_c on {tables.kc_rad_per_nm.shape} (lc x theta_e), "
        f"w1 -> lc with its peak at lc={tables.contact_nd[tables.peak_index]:.3f}"
    )
    return 0


def _cmd_twin_modes(args: argparse.Namespace) -> int:
    from .beam.exact import exact_frequencies
    from .twin.modes import twin_frequencies_nd

    params = _params(args)
    twin = twin_frequencies_nd(params, args.contact)
    exact = exact_frequencies(args.contact)
    if args.json:
        _print_json({"contact": args.contact, "twin": twin.tolist(), "exact": exact.tolist()})
    else:
        where = "free" if args.contact is None else f"rigid object at lc={args.contact:g}"
        print(f"twin rod, motor held, {where}; nondimensional w = omega T")
        print("twin   " + "  ".join(f"{w:10.4f}" for w in twin))
        print("exact  " + "  ".join(f"{w:10.4f}" for w in exact))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .experiments.run import Scenario, run_scenario, write_run

    scenario = Scenario(axis=args.axis, contact_nd=args.contact, force_n=args.force, seed=args.seed)
    result = run_scenario(_params(args), scenario, progress=not args.json)
    names = write_run(result, args.out)
    if args.json:
        _print_json(result.summary)
        return 0
    s = result.summary
    print(f"wrote {', '.join(names)} to {args.out}")
    print(f"final state       {s['final_state']}")
    print(f"impact delay      {s['impact_delay_ms']:.2f} ms  (false impacts: {s['false_impacts']})")
    print(
        f"contact point     {s['contact_estimate_mm']:.1f} mm, true {s['contact_true_mm']:.1f} mm "
        f"(error {s['contact_error_mm']:+.1f} mm)"
    )
    if math.isfinite(s.get("force_mean_n", math.nan)):
        print(
            f"force             {s['force_mean_n']:.4f} N, target {s['force_target_n']:g} N "
            f"(error {s['force_error_pct']:+.2f} %)"
        )
        print(f"settling time     {s['settling_time_s']:.3f} s (5 % band, from stage 3)")
    print("(scored on the twin's ground truth; summary.json also has the measured-signal metrics)")
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from .control.supervisor import ExperimentSettings
    from .experiments.run import calibrated_params
    from .params import save_params

    params = _params(args)
    calibrated, cal = calibrated_params(params, ExperimentSettings(axis=args.axis))
    save_params(calibrated, args.out)
    if args.json:
        _print_json(
            {
                "threshold_nm_s": cal.threshold_nm_s,
                "max_free_rate_nm_s": cal.max_free_rate_nm_s,
                "margin": cal.margin,
                "sweeps": cal.sweeps,
            }
        )
    else:
        print(f"largest |d|r|/dt| in {cal.sweeps} free sweeps: {cal.max_free_rate_nm_s:.3f} N m/s")
        print(f"threshold = {cal.margin:g} x that = {cal.threshold_nm_s:.3f} N m/s")
        print(f"saved to {args.out}")
    return 0


def _one_executor(args: argparse.Namespace) -> None:
    if args.workers is not None and args.scheduler is not None:
        raise UserError(
            "give --workers (this machine) or --scheduler (a Dask cluster), not both; "
            "a cluster's size is set by its workers"
        )


def _cmd_campaign(args: argparse.Namespace) -> int:
    from .experiments.campaign import load_campaign, run_campaign
    from .experiments.store import ResultStore

    _one_executor(args)
    campaign = load_campaign(args.file, params=_params(args))
    out = args.out if args.out is not None else Path("out") / campaign.name
    try:
        report = run_campaign(
            campaign, out, workers=args.workers, scheduler=args.scheduler, progress=not args.json
        )
    except KeyboardInterrupt:
        n = len(ResultStore(out).keys() & {e.key for e in campaign.experiments()})
        print(
            f"flexantenna: interrupted; {n} experiments of {campaign.name!r} are stored in "
            f"{out}; run the same command again to finish the rest",
            file=sys.stderr,
        )
        return 130
    store = ResultStore(out)
    keys = [e.key for e in campaign.experiments() if e.key not in report.failed]
    csv = store.write_csv(out / "results.csv", keys)
    if args.json:
        _print_json(report.as_dict())
    else:
        print(
            f"{campaign.name}: {report.total} experiments; {report.done_before} were done, "
            f"{report.ran} ran now ({report.executor}), {len(report.failed)} failed; "
            f"{report.wall_time_s:.1f} s"
        )
        print(f"results: {store.results} (Parquet dataset), {csv}")
    if report.failed:
        for key, why in report.failed.items():
            print(f"flexantenna: failed: {key}: {why}", file=sys.stderr)
        print(
            f"flexantenna: {len(report.failed)} failed (listed in {out / 'failures.jsonl'}); "
            "the same command runs them again",
            file=sys.stderr,
        )
        return 1
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .experiments.reproduce import reproduce

    _one_executor(args)
    argv = ["flexantenna reproduce", f"--repeats {args.repeats}", f"--out {args.out}"]
    if args.scheduler:
        argv.append(f"--scheduler {args.scheduler}")
    if args.workers:
        argv.append(f"--workers {args.workers}")
    if args.params:
        argv.append(f"--params {args.params}")
    try:
        summary = reproduce(
            args.out,
            repeats=args.repeats,
            workers=args.workers,
            scheduler=args.scheduler,
            params=_params(args),
            progress=not args.json,
            command=" ".join(argv),
        )
    except KeyboardInterrupt:
        print(
            f"flexantenna: interrupted; the finished experiments are stored in "
            f"{args.out / 'campaign'}; run the same command again to finish the rest",
            file=sys.stderr,
        )
        return 130
    if args.json:
        _print_json(summary)
    else:
        camp = summary["campaign"]
        print(
            f"{camp['total']} experiments ({camp['done_before']} were done, {camp['ran']} ran "
            f"now on {camp['executor']}, {len(camp['failed'])} failed) in "
            f"{camp['wall_time_s']:.1f} s"
        )
        for axis, h in summary["headline"].items():
            d, c, t = h["impact_delay_ms"], h["contact_abs_error_mm"], h["settling_time_s"]

            def f(x: Any, fmt: str) -> str:
                return "-" if x is None else format(x, fmt)

            print(
                f"{axis:9s}  delay {f(d['ours'], '.2f')} ms (paper {d['paper']:.2f})  "
                f"|contact error| {f(c['ours'], '.2f')} mm (paper {c['paper']:.2f})  "
                f"settling {f(t['ours'], '.3f')} s (paper {t['paper']:.2f})"
            )
        print(f"wrote {args.out / 'report.md'}, {args.out / 'report.html'}, tables/ and figures/")
    return 1 if summary["campaign"]["failed"] else 0


def _cmd_report(args: argparse.Namespace) -> int:
    from .experiments.design_report import write_design_figures
    from .experiments.model_report import write_model_report

    params = _params(args)
    summary = write_model_report(args.out, params, progress=True)
    design_figures = write_design_figures(args.out, params)
    paper = summary["paper_layout"]
    fitted = summary["fitted_layout"]
    names = [*summary["figures"], *design_figures]
    print(f"wrote {', '.join(names)} and model_summary.json to {args.out}")
    print(f"paper's 3-mass model: MSE {paper['mse']:.5f} (fine {paper['mse_fine']:.5f})")
    print(f"fitted 3-mass model:  MSE {fitted['mse']:.5f} (fine {fitted['mse_fine']:.5f})")
    return 0


def _campaign_options(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument(
        "--out", type=Path, metavar="DIR", help=f"results directory (default {out_default})"
    )
    p.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="local worker processes (default: the cores; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster: the scheduler's address, e.g. tcp://10.0.0.5:8786",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        help="TOML parameter file (the robot; a campaign file's own params_file comes first)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(
        prog="flexantenna",
        description="Force control of flexible-link haptic antennas (Haro-Olmo et al. 2024).",
    )
    parser.add_argument("--version", action="version", version=f"flexantenna {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("fit", help="fit n lumped masses to the exact w1(lc) (eq. 66)")
    p.add_argument(
        "--masses", type=_positive_int, required=True, metavar="N", help="number of masses"
    )
    p.add_argument(
        "--method",
        choices=("optimize", "grid"),
        default="optimize",
        help="optimize (default, fast) or grid (the paper's exhaustive search, n <= 3)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser's random starts")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_fit)

    p = sub.add_parser("score", help="evaluate eq. (66) for a given layout")
    p.add_argument("--masses", type=_floats, required=True, metavar="M1,M2,...")
    p.add_argument("--positions", type=_floats, required=True, metavar="L1,L2,...")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_score)

    p = sub.add_parser("modes", help="natural frequencies of the lumped model and the exact beam")
    p.add_argument(
        "--contact",
        type=_number,
        metavar="LC",
        help="rigid contact point in (0, 1]; free if omitted",
    )
    p.add_argument("--masses", type=_floats, metavar="M1,M2,...", help="default: the paper's model")
    p.add_argument("--positions", type=_floats, metavar="L1,L2,...")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file (its layout)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_modes)

    from .linear.transfer import TRUNCATIONS

    p = sub.add_parser("design", help="plant, PI force controller and closed loop at one contact")
    p.add_argument(
        "--contact", type=_number, required=True, metavar="LC", help="contact point in (0, 1]"
    )
    p.add_argument(
        "--theta-e-deg",
        type=_number,
        default=0.0,
        metavar="TH",
        help="angle of the contacted surface (deg, -90 ... 90)",
    )
    p.add_argument(
        "--truncation",
        choices=TRUNCATIONS,
        default="high_frequency",
        help="first-mode truncation: the paper's d (default) or DC-matched 'static'",
    )
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("tables", help="compute and save the runtime tables (K_c, a_c, w1 -> lc)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="output .npz file")
    p.add_argument("--truncation", choices=TRUNCATIONS, default="high_frequency")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.set_defaults(func=_cmd_tables)

    p = sub.add_parser("run", help="the complete three-stage experiment on the twin")
    p.add_argument("--axis", choices=("azimuth", "elevation"), default="azimuth")
    p.add_argument(
        "--contact",
        type=_number,
        default=0.9,
        metavar="LC",
        help="where the object stands, as a contact point in [0.05, 1] (default 0.9)",
    )
    p.add_argument("--force", type=_number, default=0.15, metavar="N", help="force target (N)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor noise")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.add_argument("--out", type=Path, default=Path("out"), metavar="DIR", help="output directory")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser(
        "calibrate", help="calibrate the impact threshold on free sweeps; save params"
    )
    p.add_argument("--axis", choices=("azimuth", "elevation"), default="azimuth")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file to start from")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="TOML file to write")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_calibrate)

    p = sub.add_parser("twin", help="the digital twin")
    twin_sub = p.add_subparsers(dest="twin_command", required=True, metavar="TWIN_COMMAND")
    q = twin_sub.add_parser("modes", help="the twin rod's own natural frequencies (motor held)")
    q.add_argument("--contact", type=_number, metavar="LC", help="rigid object at lc in (0, 1]")
    q.add_argument("--params", metavar="FILE", help="TOML parameter file")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=_cmd_twin_modes)

    p = sub.add_parser(
        "campaign", help="run a campaign file's grids of experiments (locally or on Dask)"
    )
    p.add_argument("file", type=Path, metavar="FILE", help="campaign file (TOML)")
    _campaign_options(p, "out/<campaign name>")
    p.add_argument("--json", action="store_true", help="print one JSON object at the end")
    p.set_defaults(func=_cmd_campaign)

    p = sub.add_parser(
        "reproduce",
        help="the paper's grid on the twin: Tables 4-6, Figs. 4, 5, 11, 13, 15, 16, A1, A2, report",
    )
    p.add_argument(
        "--repeats", type=_positive_int, default=1, metavar="N", help="repetitions per cell"
    )
    _campaign_options(p, "out/reproduce")
    p.add_argument("--json", action="store_true", help="print summary.json at the end")
    p.set_defaults(func=_cmd_reproduce, out_default=Path("out/reproduce"))

    p = sub.add_parser(
        "report", help="model and design report: figures 4, 5, A1, A2, step responses"
    )
    p.add_argument("--out", default="out", type=Path, metavar="DIR", help="output directory")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.set_defaults(func=_cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "out", "") is None and hasattr(args, "out_default"):
        args.out = args.out_default
    try:
        status: int = args.func(args)
    except (UserError, ParameterError, ValueError, OSError) as exc:
        print(f"flexantenna: error: {exc}", file=sys.stderr)
        return 2
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
