"""The experiment commands: run, calibrate, campaign, reproduce."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from ..errors import UserError
from .common import (
    EXIT_ABORTED,
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    add_command,
    add_realtime_options,
    headless,
    host,
    number,
    one_executor,
    out_dir,
    params_of,
    port,
    positive_int,
    print_json,
    progress_on,
    seed,
)
from .faults import cmd_faults
from .rig import add_free_sweep_options, rig_of, run_on_rig_cli
from .summary import late_loop_advice, link_lost_line, print_run

__all__ = ["add_commands"]


def _cmd_run(args: argparse.Namespace) -> int:
    from ..control.settings import ExperimentSettings
    from ..experiments.prepare import load_settings
    from ..experiments.rig_run import RigRun, write_rig_run
    from ..experiments.run import run_scenario
    from ..experiments.scenario import Scenario
    from ..reports.run import write_run

    headless()
    scenario = Scenario(axis=args.axis, contact_nd=args.contact, seed=args.seed, kick_n_s=args.kick)
    if args.settings == "":
        raise UserError("run: --settings needs a file (an empty path was given)")
    settings = load_settings(args.settings) if args.settings is not None else ExperimentSettings()
    if args.force is not None:
        settings = dataclasses.replace(settings, force_n=args.force)
    if args.probe is not None:
        settings = dataclasses.replace(settings, probe_force_n=args.probe)
    given = ("rdt", "http", "motor")
    stray = [f"--{n}-port" for n in given if getattr(args, f"{n}_port") is not None]
    if stray and args.hil is None:
        verb = "is" if len(stray) == 1 else "are"
        raise UserError(f"run: {', '.join(stray)} {verb} for --hil HOST (a served twin) only")
    if args.kick and (args.hil is not None or args.hardware is not None):
        raise UserError("run: --kick strikes the twin in process; it cannot strike a robot")
    if args.hardware is not None:
        return run_on_rig_cli(args, settings)
    if args.hil is not None:
        from ..experiments.hil_run import run_hil

        missing = [
            f"--{n}-port" for n in ("rdt", "http", "motor") if getattr(args, f"{n}_port") is None
        ]
        if missing:
            raise UserError(f"run --hil needs {', '.join(missing)} (the ports twin serve printed)")
        result = run_hil(
            params_of(args),
            args.hil,
            motor_port=args.motor_port,
            rdt_port=args.rdt_port,
            http_port=args.http_port,
            settings=settings,
            priority=args.rt_priority,
            lock_memory=args.lock_memory,
        )
    else:
        result = run_scenario(
            params_of(args), scenario, settings=settings, progress=progress_on(args)
        )
    if isinstance(result, RigRun):  # over the wire, the link lost: the controller's record
        names = write_rig_run(result, result.raw, args.out, params_of(args))
    else:
        names = write_run(result, args.out)
    state = result.metrics.final_state
    status = EXIT_OK if state == "completed" else EXIT_ABORTED
    if args.json:
        print_json(result.summary)
    else:
        print(f"wrote {', '.join(names)} to {args.out}")
        print_run(result.metrics, settings.force_n, truth=not isinstance(result, RigRun))
        if status != EXIT_OK:
            print(f"flexantenna: the experiment ended in {state!r}", file=sys.stderr)
    if state == "link_lost":
        print(link_lost_line(result.summary), file=sys.stderr)
    if state == "late_loop" and args.hil is not None:  # (the twin in process is never late)
        advice = late_loop_advice(
            result.summary, settings.max_late_ticks,
            priority=args.rt_priority, lock_memory=args.lock_memory,
        )  # fmt: skip
        print(advice, file=sys.stderr)
    return status


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from ..experiments.prepare import calibrated_params
    from ..params import save_params

    params = params_of(args)
    if args.hardware is not None or args.hil is not None:
        from ..control.settings import ExperimentSettings
        from ..experiments.rig_run import calibrate_on_rig

        backend = rig_of(args, params.control.sample_time_s)
        rt = {"priority": args.rt_priority, "lock_memory": args.lock_memory}
        calibrated, cal = calibrate_on_rig(
            params, backend, args.axis, ExperimentSettings(), sweeps=args.sweeps, **rt
        )
    else:
        calibrated, cal = calibrated_params(params, axis=args.axis, sweeps=args.sweeps)
    save_params(calibrated, args.out)
    if args.json:
        print_json(
            {
                "threshold_nm_s": cal.threshold_nm_s,
                "max_free_rate_nm_s": cal.max_free_rate_nm_s,
                "margin": cal.margin,
                "sweeps": cal.sweeps,
                "model_error_nm": cal.model_error_nm,
            }
        )
    else:
        print(f"largest |d|r|/dt| in {cal.sweeps} free sweeps: {cal.max_free_rate_nm_s:.3f} N m/s")
        print(f"threshold = {cal.margin:g} x that = {cal.threshold_nm_s:.3f} N m/s")
        print(f"free model's error for the CUSUM test: {cal.model_error_nm * 1e3:.3f} mN m")
        print(f"saved to {args.out}")
    return EXIT_OK


def _cmd_campaign(args: argparse.Namespace) -> int:
    from ..experiments.campaign import ResultStore, load_campaign, run_campaign

    one_executor(args)
    campaign = load_campaign(args.file, params=params_of(args))
    out = args.out if args.out is not None else Path("out") / campaign.name
    try:
        report = run_campaign(
            campaign,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=progress_on(args),
        )
    except KeyboardInterrupt:
        n = len(ResultStore(out).keys() & {e.key for e in campaign.experiments()})
        print(
            f"flexantenna: interrupted; {n} experiments of {campaign.name!r} are stored in "
            f"{out}; run the same command again to finish the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    from ..reports.campaign import write_campaign_outputs

    store = ResultStore(out)
    keys = [e.key for e in campaign.experiments() if e.key not in report.failed]
    csv = store.write_csv(out / "results.csv", keys)
    stats = write_campaign_outputs(out, store.table(keys).to_pylist())
    if args.json:
        print_json({**report.as_dict(), "contact_errors": stats})
    else:
        print(
            f"{campaign.name}: {report.total} experiments; {report.done_before} were done, "
            f"{report.ran} ran now ({report.executor}), {len(report.failed)} failed; "
            f"{report.wall_time_s:.1f} s"
        )
        for grid, st in stats.items():
            print(
                f"  {grid}: |contact error| mean {st['mean_abs_error_mm']:.2f} mm, max "
                f"{st['max_abs_error_mm']:.2f} mm, {100 * st['within_1mm']:.0f} % within 1 mm, "
                f"{100 * st['covered_by_uncertainty']:.0f} % within their uncertainty"
            )
        print(f"results: {store.results} (Parquet dataset), {csv}, figures/contact_error.png")
    if report.failed:
        for key, why in report.failed.items():
            print(f"flexantenna: failed: {key}: {why}", file=sys.stderr)
        print(
            f"flexantenna: {len(report.failed)} failed (listed in {out / 'failures.jsonl'}); "
            "the same command runs them again",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..reports.reproduce import reproduce

    headless()
    one_executor(args)
    argv = ["flexantenna reproduce", f"--repeats {args.repeats}", f"--out {args.out}"]
    if args.forces:
        argv.append("--forces " + " ".join(f"{f:g}" for f in args.forces))
    if args.contacts:
        argv.append("--contacts " + " ".join(f"{c:g}" for c in args.contacts))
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
            forces_n=args.forces,
            contacts_nd=args.contacts,
            workers=args.workers,
            scheduler=args.scheduler,
            params=params_of(args),
            progress=progress_on(args),
            command=" ".join(argv),
        )
    except KeyboardInterrupt:
        print(
            f"flexantenna: interrupted; the finished experiments are stored in "
            f"{args.out / 'campaign'}; run the same command again to finish the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if args.json:
        print_json(summary)
    else:
        camp = summary["campaign"]
        print(
            f"{camp['total']} experiments ({camp['done_before']} were done, {camp['ran']} ran "
            f"now on {camp['executor']}, {len(camp['failed'])} failed) in "
            f"{camp['wall_time_s']:.1f} s"
        )

        def f(x: Any, fmt: str) -> str:
            return "-" if x is None else format(x, fmt)

        for title, key in (
            ("the paper's procedure", "headline"),
            ("this project's", "headline_project"),
            ("this project's, with the fast force controller", "headline_fast"),
        ):
            if not summary.get(key):
                continue
            print(f"{title}:")
            for axis, h in summary[key].items():
                d, c, t = h["impact_delay_ms"], h["contact_abs_error_mm"], h["settling_time_s"]
                print(
                    f"  {axis:9s}  delay {f(d['ours'], '.2f')} ms (paper {d['paper']:.2f})  "
                    f"|contact error| {f(c['ours'], '.2f')} mm (paper {c['paper']:.2f})  "
                    f"settling {f(t['ours'], '.3f')} s (paper {t['paper']:.2f})"
                )
        print(f"wrote {args.out / 'report.md'}, {args.out / 'report.html'}, tables/ and figures/")
    return EXIT_FAILED if summary["campaign"]["failed"] else EXIT_OK


def _campaign_options(p: argparse.ArgumentParser, out_default: str) -> None:
    p.add_argument(
        "--out", type=out_dir, metavar="DIR", help=f"results directory (default: {out_default})"
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        metavar="N",
        help="local worker processes (default: the cores; 1 runs in this process)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on a Dask cluster: the scheduler's address, e.g. tcp://HOST:8786",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        help="TOML parameter file (the robot; a campaign file's own params_file comes first)",
    )


def add_commands(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], common: argparse.ArgumentParser
) -> None:
    """Register the experiment commands.

    Parameters
    ----------
    sub : argparse subparsers
        Where to add them.
    common : argparse.ArgumentParser
        The options every command has (``-v``, ``-q``).
    """

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        return add_command(sub, common, name, help_text)

    p = add("run", "the complete three-stage experiment on the twin (exit 3 if it aborts)")
    p.add_argument(
        "--axis",
        choices=("azimuth", "elevation"),
        default="azimuth",
        help="the plane the object stands in (the axis that sweeps)",
    )
    p.add_argument(
        "--contact",
        type=number,
        default=0.9,
        metavar="LC",
        help="where the object stands, as a contact point in [0.05, 1]",
    )
    p.add_argument(
        "--force",
        type=number,
        metavar="N",
        help="force target (N); default: the settings' (0.15 N unless --settings says)",
    )
    p.add_argument(
        "--probe",
        type=number,
        metavar="N",
        help="the static probe after the hold, pressing to this force (N; 0: none): the "
        "contact point from the lever arm and the rotational compliance with the frequency, "
        "and the object's stiffness",
    )
    p.add_argument(
        "--settings",
        metavar="FILE",
        help="TOML file of ExperimentSettings (the procedure: speeds, windows, limits)",
    )
    p.add_argument("--seed", type=seed, default=0, help="seed of the sensor noise")
    p.add_argument(
        "--kick",
        type=number,
        default=0.0,
        metavar="N_S",
        help="the kick test: strike the rod's tip with this impulse (N s) 0.6 s into stage 3 "
        "and report the ring's damping (0: no kick; the twin in process only)",
    )
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.add_argument(
        "--out", type=out_dir, default=Path("out"), metavar="DIR", help="output directory"
    )
    p.add_argument("--json", action="store_true", help="print summary.json on stdout")
    p.add_argument(
        "--hil",
        type=host,
        metavar="HOST",
        help="run on a served twin (flexantenna twin serve) over the wire; its scenario, "
        "not --axis/--contact/--seed, says where the object is",
    )
    for name in ("rdt", "http", "motor"):
        p.add_argument(f"--{name}-port", type=port, metavar="PORT", help=f"--hil: its {name} port")
    p.add_argument(
        "--hardware",
        metavar="FILE",
        type=Path,
        help="run on the rig of FILE's [hardware] section (needs --params with a threshold "
        "calibrated on it; no ground truth)",
    )
    add_realtime_options(p)
    p.set_defaults(func=_cmd_run)

    p = add("calibrate", "calibrate the impact threshold on free sweeps; save params")
    add_free_sweep_options(p)
    p.add_argument(
        "--sweeps",
        type=positive_int,
        default=4,
        metavar="N",
        help="free sweeps the threshold and the CUSUM detector's model error are taken over",
    )
    p.set_defaults(func=_cmd_calibrate)

    p = add("campaign", "run a campaign file's grids of experiments (locally or on Dask)")
    p.add_argument("file", type=Path, metavar="FILE", help="campaign file (TOML)")
    _campaign_options(p, "out/<campaign name>")
    p.add_argument("--json", action="store_true", help="print one JSON object at the end")
    p.set_defaults(func=_cmd_campaign)

    p = add(
        "reproduce",
        "the paper's grid on the twin: Tables 4-6, Figs. 4, 5, 11, 13, 15, 16, A1, A2, report",
    )
    p.add_argument(
        "--repeats", type=positive_int, default=1, metavar="N", help="repetitions per cell"
    )
    p.add_argument(
        "--forces", type=float, nargs="+", metavar="N",
        help="force targets to run (N; default: the paper's 0.05 0.10 0.15); every table "
        "keeps its rows, each the mean of fewer experiments",
    )  # fmt: skip
    p.add_argument(
        "--contacts", type=float, nargs="+", metavar="LC",
        help="contact points lc/L to run (default: the paper's 0.3 ... 0.9); the tables "
        "then have these rows",
    )  # fmt: skip
    _campaign_options(p, "out/reproduce")
    p.add_argument("--json", action="store_true", help="print summary.json at the end")
    p.set_defaults(func=_cmd_reproduce, out_default=Path("out/reproduce"))

    p = add(
        "faults",
        "the fault campaign on the twin, and over the wire: how every fault ends (exit 3 if "
        "one is unsafe)",
    )
    p.add_argument("--out", type=out_dir, default=Path("out/faults"), metavar="DIR")
    p.add_argument(
        "--quick", action="store_true", help="a reduced campaign (10 runs on the twin in process)"
    )
    p.add_argument("--no-wire", action="store_true",
                   help="leave out the cases over the wire (a served twin, real time)")  # fmt: skip
    p.add_argument("--params", metavar="FILE", help="TOML parameter file (the nominal robot)")
    p.add_argument("--json", action="store_true", help="print the table as one JSON object")
    p.set_defaults(func=cmd_faults)
