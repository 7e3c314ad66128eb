"""The rig commands: identify, hardware calibration; and how run and calibrate reach a rig."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..errors import UserError
from .common import (
    EXIT_ABORTED,
    EXIT_OK,
    add_command,
    add_realtime_options,
    params_of,
    port,
    positive_int,
    print_json,
)

__all__ = ["add_commands", "add_free_sweep_options", "rig_of", "run_on_rig_cli"]


def add_free_sweep_options(p: argparse.ArgumentParser) -> None:
    """The options of a command that sweeps free and writes a parameter file (calibrate,
    identify): where to sweep (the twin, ``--hardware`` or ``--hil``) and what to write.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command.
    """
    p.add_argument(
        "--axis", choices=("azimuth", "elevation"), default="azimuth", help="the axis that sweeps"
    )
    p.add_argument("--params", metavar="FILE", help="TOML parameter file to start from")
    p.add_argument("--out", type=Path, required=True, metavar="FILE", help="TOML file to write")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--hardware", type=Path, metavar="FILE",
                   help="sweep the rig of FILE's [hardware] section (object removed)")  # fmt: skip
    p.add_argument("--hil", metavar="HOST", help="sweep a served twin (twin serve --no-object)")
    for name in ("rdt", "http", "motor"):
        p.add_argument(f"--{name}-port", type=port, metavar="PORT", help=f"--hil: its {name} port")
    add_realtime_options(p)


def rig_of(args: argparse.Namespace, sample_time_s: float) -> Any:
    """The rig of ``--hardware FILE``, or a served twin's of ``--hil HOST``.

    Parameters
    ----------
    args : argparse.Namespace
        The command's options (``hardware``, or ``hil`` and the ports).
    sample_time_s : float
        The loop's period (s).
    """
    from ..params.hardware import HardwareParams
    from ..params.toml_io import load_hardware
    from ..rig.connect import open_rig

    if args.hardware is not None:
        return open_rig(load_hardware(args.hardware), sample_time_s)
    missing = [
        f"--{n}-port" for n in ("rdt", "http", "motor") if getattr(args, f"{n}_port") is None
    ]
    if missing:
        raise UserError(f"--hil needs {', '.join(missing)} (the ports twin serve printed)")
    hw = HardwareParams(sensor="netft", motors="udp", netft_host=args.hil,
                        netft_rdt_port=args.rdt_port, netft_http_port=args.http_port,
                        motor_host=args.hil, motor_port=args.motor_port)  # fmt: skip
    return open_rig(hw, sample_time_s)


def run_on_rig_cli(args: argparse.Namespace, settings: Any) -> int:
    """``run --hardware``: the experiment on the rig, its files and its summary.

    Parameters
    ----------
    args : argparse.Namespace
        The command's options.
    settings : ExperimentSettings
        The procedure.
    """
    from ..experiments.rig_run import run_on_rig, write_rig_run
    from .summary import late_loop_advice, link_lost_line, print_run

    params = params_of(args)
    backend = rig_of(args, params.control.sample_time_s)
    rt = {"priority": args.rt_priority, "lock_memory": args.lock_memory}
    run = run_on_rig(params, backend, args.axis, settings, **rt)
    names = write_rig_run(run, getattr(backend, "raw", None), args.out, params)
    status = EXIT_OK if run.metrics.final_state == "completed" else EXIT_ABORTED
    if args.json:
        print_json(run.summary)
    else:
        print(f"wrote {', '.join(names)} to {args.out}")
        print_run(run.metrics, settings.force_n, truth=False)
    if run.metrics.final_state == "late_loop":
        print(late_loop_advice(run.summary, settings.max_late_ticks, **rt), file=sys.stderr)
    if run.metrics.final_state == "link_lost":
        print(link_lost_line(run.summary), file=sys.stderr)
    return status


def _cmd_identify(args: argparse.Namespace) -> int:
    from ..experiments.identify import (
        identification_json,
        identified_params,
        identify_on,
        presses_from_runs,
        presses_on_twin,
    )
    from ..params import save_params
    from ..rig.rtloop import realtime

    params = params_of(args)
    on_rig = args.hardware is not None or args.hil is not None
    if args.press and on_rig:
        raise UserError(
            "identify --press places its objects on the twin only; on a rig, press with "
            "flexantenna run --probe on rigid objects and pass those runs with --press-runs"
        )
    if args.press and args.press_runs:
        raise UserError("identify: --press or --press-runs, not both")
    presses = (
        presses_on_twin(params, args.press, axis=args.axis)
        if args.press
        else presses_from_runs(args.press_runs)
    )
    if on_rig:
        rig = rig_of(args, params.control.sample_time_s)
        with realtime(priority=args.rt_priority, lock_memory=args.lock_memory):
            # One rig, every sweep.
            ident = identify_on(params, lambda i: rig, axis=args.axis, presses=presses)
    else:
        ident = identify_on(params, axis=args.axis, presses=presses)
    save_params(identified_params(params, ident), args.out)
    if args.json:
        print_json({**identification_json(ident, params), "out": str(args.out)})
        return EXIT_OK
    T0 = params.beam.scales.time_s
    print(f"time scale T = {ident.time_scale_s * 1e3:.4f} ms +- {ident.time_scale_std_s * 1e3:.4f}"
          f" (model {T0 * 1e3:.4f} ms)")  # fmt: skip
    beam = params.beam
    print(f"EI = {ident.flexural_rigidity_n_m2:.5g} N m^2 (model {beam.flexural_rigidity_nm2:.5g}),"
          f" rho = {ident.density_kg_m:.5g} kg/m +- {ident.density_std_kg_m:.2g}"
          f" (model {beam.linear_density_kg_m:.5g})")  # fmt: skip
    print(
        f"damping ratio {ident.damping_ratio:.4f}; fit residual {ident.residual_nm * 1e3:.3f} mN m"
    )
    if ident.static is not None:
        st = ident.static
        clamp = (
            f"a clamp of {1 / st.clamp_compliance_rad_per_nm:.4g} N m/rad"
            if st.clamp_compliance_rad_per_nm > 0
            else "a rigid clamp"
        )
        print(f"EI from {st.presses} presses: +- {st.flexural_rigidity_std_n_m2:.2g} N m^2, "
              f"{clamp}; the density is EI T^2 / L^4")  # fmt: skip
    tip = ident.tip_mass
    if tip is not None and tip.resolved:
        print(f"the sweeps see a tip mass of {tip.tip_mass_nd:.3f} +- {tip.tip_mass_std_nd:.3f} "
              "of the rod's mass (not written: weigh it, declare [beam] tip_mass_kg)")  # fmt: skip
    print(f"wrote {args.out}: [beam] is the identified rod; run --params {args.out}")
    return EXIT_OK


def _cmd_hardware_calibration(args: argparse.Namespace) -> int:
    from ..rig.atical import read_calibration

    cal = read_calibration(args.file, args.index)
    if args.json:
        print_json(cal.to_json())
        return EXIT_OK
    print(f"{cal.path}: serial {cal.serial}, body style {cal.body_style}, family {cal.family}")
    print(f"calibration {cal.part_number} of {cal.cal_date}, in {cal.force_units} and "
          f"{cal.torque_units} (read from the {cal.source} rows)")  # fmt: skip
    print("matrix from gauge volts to Fx Fy Fz (N/V) and Tx Ty Tz (N m/V):")
    for name, row in zip(("Fx", "Fy", "Fz", "Tx", "Ty", "Tz"), cal.matrix_si, strict=True):
        print(f"  {name} " + " ".join(f"{v:12.5e}" for v in row))
    return EXIT_OK


def add_commands(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], common: argparse.ArgumentParser
) -> None:
    """Add identify and hardware to ``sub``.

    Parameters
    ----------
    sub : argparse subparsers
        Where to add them.
    common : argparse.ArgumentParser
        The options every command has (``-v``, ``-q``).
    """

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        return add_command(sub, common, name, help_text)

    p = add("identify", "the rod's EI and density from free sweeps; write them as [beam]")
    add_free_sweep_options(p)
    p.add_argument(
        "--press",
        type=float,
        nargs="+",
        default=(),
        metavar="LC",
        help="first press on a rigid object at each contact point (fraction of the rod's "
        "length) of the twin: EI and the clamp from their static compliance",
    )
    p.add_argument(
        "--press-runs",
        type=Path,
        nargs="+",
        default=(),
        metavar="RUN",
        help="the same from earlier runs with the static probe on rigid objects (each run's "
        "directory or summary.json: flexantenna run --probe, on the rig or the twin)",
    )
    p.set_defaults(func=_cmd_identify)

    p = add("hardware", "the rig's hardware: read an ATI calibration file")
    hw_sub = p.add_subparsers(dest="hardware_command", required=True, metavar="HARDWARE_COMMAND")
    q = hw_sub.add_parser(
        "calibration",
        help="what an ATI .cal file says: serial, body style, units, the 6 x 6 matrix in SI",
        parents=[common],
    )
    q.add_argument("file", type=Path, metavar="FILE.cal")
    q.add_argument("--index", type=positive_int, default=1, help="which calibration in the file")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=_cmd_hardware_calibration)
