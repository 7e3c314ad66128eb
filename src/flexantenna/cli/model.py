"""The model and design commands: fit, score, modes, design, tables, twin modes, report."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import UserError
from .common import (
    DEFAULTS_FORMATTER,
    EXIT_OK,
    add_command,
    add_realtime_options,
    contact_point,
    floats,
    headless,
    host,
    number,
    out_dir,
    params_of,
    port,
    positive_int,
    print_json,
    progress_on,
    seed,
)

if TYPE_CHECKING:
    from ..params import LumpedLayout

__all__ = ["add_commands"]

TRUNCATIONS = ("high_frequency", "static")
"""The choices of ``--truncation``: ``flexantenna.linear.TRUNCATIONS``, written out so that
building the parser imports no numerical code (a test checks that the two agree)."""


def _layout(args: argparse.Namespace) -> LumpedLayout:
    from ..params import LumpedLayout

    masses, positions = args.masses, args.positions
    if (masses is None) != (positions is None):
        raise UserError("give both --masses and --positions, or neither")
    if masses is None:
        return params_of(args).layout
    return LumpedLayout(masses, positions)


def _cmd_fit(args: argparse.Namespace) -> int:
    from ..beam.fit import fit_layout

    result = fit_layout(args.masses, method=args.method, seed=args.seed, progress=progress_on(args))
    lay = result.layout
    if args.json:
        print_json(
            {
                "masses": list(lay.masses),
                "positions": list(lay.positions),
                "mse": result.mse,
                "mse_fine": result.mse_fine,
                "method": result.method,
                "evaluations": result.evaluations,
                "wall_time_s": result.wall_time_s,
                **_mse_note(result.mse),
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
        if not math.isfinite(result.mse):
            print(f"({NO_MODE_NOTE})")
    return EXIT_OK


NO_MODE_NOTE = (
    "infinite, null in JSON: at some contact point the model keeps no vibration mode "
    "(a single mass at the tip has none once the rod is pinned inside it)"
)


def _mse_note(mse: float) -> dict[str, str]:
    """Why the MSE is null, for the JSON (nothing where it is finite)."""
    return {} if math.isfinite(mse) else {"mse_note": NO_MODE_NOTE}


def _cmd_score(args: argparse.Namespace) -> int:
    from ..beam.fit import FINE_GRID_STEP, score_layout
    from ..params import LumpedLayout

    layout = LumpedLayout(args.masses, args.positions)
    mse = score_layout(layout)
    mse_fine = score_layout(layout, step=FINE_GRID_STEP)
    if args.json:
        print_json({"mse": mse, "mse_fine": mse_fine, **_mse_note(mse)})
    else:
        print(f"MSE        {mse:.6g}   (eq. 66, contact step 0.01)")
        print(f"MSE fine   {mse_fine:.6g}   (contact step 0.001)")
        if not math.isfinite(mse):
            print(f"({NO_MODE_NOTE})")
    return EXIT_OK


def _cmd_modes(args: argparse.Namespace) -> int:
    from ..beam.exact import exact_frequencies
    from ..beam.lumped import LumpedBeam

    beam = LumpedBeam(_layout(args))
    if args.contact is None:
        model = beam.free()
        exact = exact_frequencies(None)
    else:
        model = beam.contact(args.contact)
        exact = exact_frequencies(args.contact)
    if args.json:
        print_json(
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
    return EXIT_OK


def _cmd_design(args: argparse.Namespace) -> int:
    from ..design.point import design_point
    from ..units import DEG

    if not -90.0 <= args.theta_e_deg <= 90.0:
        raise UserError(f"--theta-e-deg {args.theta_e_deg:g} must lie in [-90, 90]")
    point = design_point(
        params_of(args),
        args.contact,
        theta_e_rad=args.theta_e_deg * DEG,
        truncation=args.truncation,
    )
    data = point.as_json()
    if args.json:
        print_json(data)
        return EXIT_OK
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
    print(f"  K_c (rad/N m), a_c   {data['Kc_rad_per_nm']:.4f}, {data['ac_per_s']:.2f} 1/s")
    print(f"  a_c eps              {data['ac_eps']:.3f}   robust: {data['robust']}")
    print(
        f"  settling time (5 %)  {data['settling_time_s']:.3f} s first-mode plant, "
        f"{data['settling_time_full_s']:.3f} s full lumped plant"
    )
    return EXIT_OK


def _cmd_tables(args: argparse.Namespace) -> int:
    from ..design.config import ControllerConfig
    from ..design.tables import DesignTables

    params = params_of(args)
    tables = DesignTables.compute(params, truncation=args.truncation)
    # The sensor's range comes from the parameter file's [twin.sensor] (the DAQ's, on a rig).
    config = ControllerConfig.design(
        params, sensor_range=params.twin.sensor.range_ft, tables=tables
    )
    path = config.save(args.out)
    print(
        f"wrote {path}: K_c, a_c on {tables.kc_rad_per_nm.shape} (lc x theta_e), "
        f"w1 -> lc with its peak at lc={tables.contact_nd[tables.peak_index]:.3f}, "
        "the robot and the sensor range (ControllerConfig.load reads it)"
    )
    return EXIT_OK


def _cmd_twin_serve(args: argparse.Namespace) -> int:
    from ..experiments.scenario import Scenario
    from ..experiments.serve import TwinServer, serve_until_done

    for name in ("drop", "drop_commands"):
        value = getattr(args, name)
        if not (math.isfinite(value) and 0 <= value < 1):
            flag = "--" + name.replace("_", "-")
            raise UserError(f"twin serve: {flag}={value!r} must lie in [0, 1)")
    scenario = Scenario(
        axis=args.axis,
        contact_nd=args.contact,
        theta_e_rad=math.radians(args.theta_e_deg),
        seed=args.seed,
    )
    try:
        server = TwinServer(
            params_of(args),
            scenario,
            host=args.host,
            rdt_port=args.rdt_port,
            http_port=args.http_port,
            motor_port=args.motor_port,
            with_object=not args.no_object,
        )
    except OSError as exc:
        raise UserError(f"twin serve: cannot bind on {args.host} ({exc.strerror or exc})") from None
    server.box.drop = args.drop
    server.drop_commands = args.drop_commands
    print(json.dumps(server.ports()), flush=True)
    serve_until_done(server, args.runs, priority=args.rt_priority, lock_memory=args.lock_memory)
    print(json.dumps(server.stats()), flush=True)
    return EXIT_OK


def _cmd_twin_modes(args: argparse.Namespace) -> int:
    import numpy as np

    from ..beam.exact import exact_frequencies
    from ..params import BeamParams
    from ..twin.modes import twin_frequencies_nd

    params = params_of(args)
    twin = twin_frequencies_nd(params, args.contact)
    model, rod = params.beam, params.twin_beam

    def exact_of(beam: BeamParams) -> np.ndarray:
        # On the controller's time scale, as the twin's are.
        w = exact_frequencies(
            args.contact, tip_mass_nd=beam.tip_mass_nd, clamp_stiffness_nd=beam.clamp_stiffness_nd
        )
        return np.asarray(w * model.scales.time_s / beam.scales.time_s)

    exact = exact_of(model)
    own = exact_of(rod) if rod != model else None
    if args.json:
        out = {"contact": args.contact, "twin": twin.tolist(), "exact": exact.tolist()}
        print_json(out if own is None else {**out, "exact_twin_rod": own.tolist()})
    else:
        where = "free" if args.contact is None else f"rigid object at lc={args.contact:g}"
        print(f"twin rod, motor held, {where}; nondimensional w = omega T (the model's T)")
        print("twin   " + "  ".join(f"{w:10.4f}" for w in twin))
        print("exact  " + "  ".join(f"{w:10.4f}" for w in exact) + "   (the model's [beam])")
        if own is not None:
            line = "  ".join(f"{w:10.4f}" for w in own)
            print("exact  " + line + "   (the twin's own rod, [twin.rod])")
    return EXIT_OK


def _cmd_report(args: argparse.Namespace) -> int:
    from ..reports.design import write_design_figures
    from ..reports.model import write_model_report

    headless()

    params = params_of(args)
    summary = write_model_report(args.out, params, progress=progress_on(args))
    design_figures = write_design_figures(args.out, params)
    paper = summary["paper_layout"]
    fitted = summary["fitted_layout"]
    names = [*summary["figures"], *design_figures]
    print(f"wrote {', '.join(names)} and model_summary.json to {args.out}")
    print(f"paper's 3-mass model: MSE {paper['mse']:.5f} (fine {paper['mse_fine']:.5f})")
    print(f"fitted 3-mass model:  MSE {fitted['mse']:.5f} (fine {fitted['mse_fine']:.5f})")
    return EXIT_OK


def add_commands(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], common: argparse.ArgumentParser
) -> None:
    """Register the model and design commands.

    Parameters
    ----------
    sub : argparse subparsers
        Where to add them.
    common : argparse.ArgumentParser
        The options every command has (``-v``, ``-q``).
    """

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        return add_command(sub, common, name, help_text)

    p = add("fit", "fit n lumped masses to the exact w1(lc) (eq. 66)")
    p.add_argument(
        "--masses", type=positive_int, required=True, metavar="N", help="number of masses"
    )
    p.add_argument(
        "--method",
        choices=("optimize", "grid"),
        default="optimize",
        help="optimize (fast) or grid (the paper's exhaustive search, n <= 3)",
    )
    p.add_argument("--seed", type=seed, default=0, help="seed of the optimiser's random starts")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_fit)

    p = add("score", "evaluate eq. (66) for a given layout")
    p.add_argument("--masses", type=floats, required=True, metavar="M1,M2,...")
    p.add_argument("--positions", type=floats, required=True, metavar="L1,L2,...")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_score)

    p = add("modes", "natural frequencies of the lumped model and the exact beam")
    p.add_argument(
        "--contact",
        type=contact_point,
        metavar="LC",
        help="rigid contact point in [0.001, 1]; free if omitted",
    )
    p.add_argument("--masses", type=floats, metavar="M1,M2,...", help="default: the paper's model")
    p.add_argument("--positions", type=floats, metavar="L1,L2,...")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file (its layout)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_modes)

    p = add("design", "plant, PI force controller and closed loop at one contact")
    p.add_argument(
        "--contact",
        type=contact_point,
        required=True,
        metavar="LC",
        help="contact point in [0.001, 1]",
    )
    p.add_argument(
        "--theta-e-deg",
        type=number,
        default=0.0,
        metavar="TH",
        help="angle of the contacted surface (deg, -90 ... 90)",
    )
    p.add_argument(
        "--truncation",
        choices=TRUNCATIONS,
        default="high_frequency",
        help="first-mode truncation: the paper's d or the DC-matched 'static'",
    )
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_design)

    p = add("tables", "compute and save the controller: K_c, a_c, w1 -> lc, sensor range (.npz)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="output .npz file")
    p.add_argument("--truncation", choices=TRUNCATIONS, default="high_frequency")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.set_defaults(func=_cmd_tables)

    p = add("twin", "the digital twin")
    twin_sub = p.add_subparsers(dest="twin_command", required=True, metavar="TWIN_COMMAND")
    q = twin_sub.add_parser(
        "modes",
        help="the twin rod's own natural frequencies (motor held)",
        parents=[common],
        formatter_class=DEFAULTS_FORMATTER,
    )
    q.add_argument(
        "--contact", type=contact_point, metavar="LC", help="rigid object at lc in [0.001, 1]"
    )
    q.add_argument("--params", metavar="FILE", help="TOML parameter file")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=_cmd_twin_modes)
    q = twin_sub.add_parser(
        "serve",
        help="the twin as hardware: a Net F/T box (RDT, netftapi2.xml) and a motor link, in "
        "real time",
        parents=[common],
        formatter_class=DEFAULTS_FORMATTER,
    )
    q.add_argument("--axis", choices=("azimuth", "elevation"), default="azimuth")
    q.add_argument("--contact", type=number, default=0.9, metavar="LC", help="object at lc")
    q.add_argument("--theta-e-deg", type=number, default=math.degrees(0.08),
                   metavar="DEG", help="rod angle at which it touches (deg)")  # fmt: skip
    q.add_argument("--seed", type=seed, default=0, help="seed of the sensor noise")
    q.add_argument("--params", metavar="FILE", help="TOML parameter file")
    q.add_argument(
        "--host", type=host, default="127.0.0.1", help="address to bind (loopback by default)"
    )
    for name, what in (("rdt", "Net F/T RDT (UDP)"), ("http", "netftapi2.xml (HTTP)"),
                       ("motor", "motor link (UDP)")):  # fmt: skip
        q.add_argument(f"--{name}-port", type=port, default=0, help=f"{what}; 0 picks a free one")
    q.add_argument("--runs", type=positive_int, metavar="N", help="exit after N runs")
    add_realtime_options(q)
    q.add_argument("--no-object", action="store_true",
                   help="nothing to touch (for calibrate --hil: free sweeps)")  # fmt: skip
    q.add_argument(
        "--drop",
        type=number,
        default=0.0,
        metavar="FRACTION",
        help="drop this fraction of RDT records (fault injection)",
    )
    q.add_argument("--drop-commands", type=number, default=0.0, metavar="FRACTION",
                   help="ignore this fraction of motor commands (fault injection)")  # fmt: skip
    q.set_defaults(func=_cmd_twin_serve)

    p = add("report", "model and design report: figures 4, 5, A1, A2, step responses")
    p.add_argument("--out", default="out", type=out_dir, metavar="DIR", help="output directory")
    p.add_argument("--params", metavar="FILE", help="TOML parameter file")
    p.set_defaults(func=_cmd_report)
