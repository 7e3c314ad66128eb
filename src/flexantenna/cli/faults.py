"""``flexantenna faults``: the fault campaign on the twin in process and over the wire."""

from __future__ import annotations

import argparse

from .common import EXIT_ABORTED, EXIT_OK, headless, params_of, print_json, progress_on

__all__ = ["cmd_faults"]


def cmd_faults(args: argparse.Namespace) -> int:
    """Run the campaign, write its table, figure and JSON; exit 3 if a run is not safe.

    Parameters
    ----------
    args : argparse.Namespace
        The command's options.
    """
    from ..experiments.faults import run_faults
    from ..reports.faults import write_faults

    headless()
    params = params_of(args)
    outcomes = run_faults(params, quick=args.quick, progress=progress_on(args))
    wire: list[dict[str, object]] = []  # (the azimuth at lc 0.7, as twin serve places it)
    if not (args.quick or args.no_wire):  # a served twin in another process, in real time
        from tqdm import tqdm

        from ..experiments.prepare import calibrated_params
        from ..experiments.wire_faults import run_wire_case, wire_cases

        p = params
        if not p.control.impact_threshold_calibrated:
            p, _ = calibrated_params(params, axis="azimuth")
        cases = tqdm(wire_cases(), desc="over the wire", unit="case", disable=not progress_on(args))
        wire = [run_wire_case(p, case).row("azimuth", 0.7) for case in cases]
    names = write_faults(outcomes, args.out, wire)
    rows = [o.row() for o in outcomes] + wire
    unsafe = [r for r in rows if not r["safe"]]
    if args.json:
        print_json({"runs": len(rows), "safe": len(rows) - len(unsafe), "rows": rows})
    else:
        print(f"{len(rows) - len(unsafe)} of {len(rows)} runs safe; wrote {', '.join(names)}")
        for r in unsafe:
            print(f"  not safe: {r['case']} ({r['axis']}, lc={r['contact_nd']}): {r['reason']}")
    return EXIT_OK if not unsafe else EXIT_ABORTED
