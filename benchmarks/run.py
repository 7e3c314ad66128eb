"""Speed and accuracy benchmarks: ``make bench`` writes a flat JSON object of numbers.

Each benchmark is a function returning ``{key: number}``; targets are printed next to the
measurements, never asserted (tests check correctness; benchmarks measure).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

from flexantenna.beam.fit import FINE_GRID_STEP, fit_layout, score_layout
from flexantenna.control import ExperimentSettings, Supervisor
from flexantenna.design import DesignTables, sample_robustness
from flexantenna.experiments.campaign import run_campaign
from flexantenna.experiments.prepare import calibrated_params, controller_config
from flexantenna.params import LumpedLayout, SystemParams
from flexantenna.twin import DigitalTwin, place_cylinder

Benchmark = Callable[[], dict[str, float]]

GOALS: dict[str, tuple[str, float | tuple[float, float]]] = {
    "fit_n3_optimize_s": ("<=", 2.0),
    "fit_n3_grid_s": ("<=", 120.0),
    # The fit beats the paper's exhaustive grid, and the grid the paper's layout.
    "fit_n3_optimize_over_grid_mse": ("<=", 1.0),
    "fit_n3_grid_over_paper_mse": ("<=", 1.0),
    "fit_n5_over_n4_mse": ("<=", 1.0),  # more masses fit better
    "twin_realtime_factor": (">=", 100.0),
    "twin_event_step_max_us": ("<=", 500.0),  # half the sample time
    "tick_mean_us": ("<=", 50.0),
    "tick_p99_us": ("<=", 100.0),
    "tick_max_us": ("<=", 500.0),
    "campaign_paper_grid_s": ("<=", 60.0),
    "loop_deadline_rate_hz": (">=", 999.0),
    "hil_runs_completed_fraction": (">=", 1.0),
    "hil_link_lost_ended_after_max_s": ("<=", 0.5),
    "hil_link_lost_fraction": (">=", 1.0),
    "pool_workers_exit_after_parent_killed_max_s": ("<=", 0.5),
    "detect_cusum_x1_delay_mean_ms": ("<=", 1.0),
    "detect_cusum_x1_delay_max_ms": ("<=", 2.0),
    "detect_cusum_x2_delay_mean_ms": ("<=", 1.0),
    "detect_cusum_x2_delay_max_ms": ("<=", 2.0),
    "detect_cusum_x2_false_in_free": ("<=", 0.0),
    "force_fast_settling_mean_s": ("<=", 0.12),
    "force_fast_settling_max_s": ("<=", 0.15),
    "force_fast_instant_max_s": ("<=", 0.3),
    "force_fast_force_error_max_pct": ("<=", 2.0),
    "force_fast_rod_0.005_contact_lost_runs": ("<=", 0.0),
    "force_fast_rod_0.005_settling_max_s": ("<=", 0.2),
    "force_kick_below_half_bound_runs": ("<=", 0.0),
    "force_robustness_unstable": ("<=", 0.0),
    # The static probe on the fine grid (contact estimate_probe): every run within 1 mm, the
    # reported uncertainty honest (90-98 % within two of it), ready soon after the impact,
    # the force within 1 %.
    "contact_probe_max_error_mm": ("<=", 1.0),
    "contact_probe_within_2sigma": ("in", (0.90, 0.98)),
    "contact_probe_ready_max_s": ("<=", 0.3),
    "contact_probe_force_error_max_pct": ("<=", 1.0),
    "cli_help_s": ("<=", 0.5),
    "cli_help_slowest_command_s": ("<=", 0.5),
}


def bench_fit() -> dict[str, float]:
    """Wall time of the default n = 3 fit and of the paper's exhaustive grid."""
    # Warm the cached exact reference tables (0.01 and 0.001 contact grids): reference
    # data computed once per process, not work of the fit.
    score_layout(LumpedLayout())
    score_layout(LumpedLayout(), step=FINE_GRID_STEP)
    t0 = time.perf_counter()
    opt = fit_layout(3)
    t_opt = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = fit_layout(3, method="grid", progress=True)
    t_grid = time.perf_counter() - t0
    return {
        "fit_n3_optimize_s": t_opt,
        "fit_n3_grid_s": t_grid,
        "fit_n3_optimize_mse": opt.mse,
        "fit_n3_grid_mse": grid.mse,
        "paper_n3_mse": score_layout(LumpedLayout()),
        "fit_n3_optimize_over_grid_mse": opt.mse / grid.mse,
        "fit_n5_over_n4_mse": fit_layout(5).mse / fit_layout(4).mse,
        "fit_n3_grid_over_paper_mse": grid.mse / score_layout(LumpedLayout()),
    }


def bench_robustness() -> dict[str, float]:
    """The full sampled robustness check of the paper's PI: 20,000 perturbed, mistuned loops."""
    t0 = time.perf_counter()
    report = sample_robustness(SystemParams(), 20_000, seed=2024)
    return {
        "robustness_samples": float(report.n_samples),
        "robustness_in_condition": float(report.n_condition),
        "robustness_stable_in_condition": float(report.n_stable_given_condition),
        "robustness_unstable_outside": float(report.n_unstable_outside),
        "robustness_worst_real_part": report.worst_real_part,
        "robustness_s": time.perf_counter() - t0,
    }


def bench_design() -> dict[str, float]:
    """Time to compute the runtime tables (1000 contact points x 181 angles)."""
    t0 = time.perf_counter()
    DesignTables.compute(SystemParams())
    return {"design_tables_s": time.perf_counter() - t0}


def bench_twin() -> dict[str, float]:
    """Real-time factor of the twin: 3 s, both planes moving, contact, sensor at 1 kHz."""
    params = SystemParams()
    obj = place_cylinder(params, "azimuth", 0.9, theta_e_rad=0.1)
    twin = DigitalTwin(params, [obj], seed=1)
    n = 3000
    best = float("inf")
    for _ in range(3):
        twin.reset()
        t0 = time.perf_counter()
        for k in range(n):
            # Azimuth: sweep into the object and push; elevation: a slow oscillation.
            twin.step(0.6 if k < 1500 else 0.45, 0.5 * math.sin(2 * math.pi * k / 1000))
        best = min(best, time.perf_counter() - t0)
    assert twin.ground_truth().first_contact_s[0] is not None
    return {
        "twin_realtime_factor": n * params.control.sample_time_s / best,
        "twin_step_us": best / n * 1e6,
    }


def bench_twin_events(runs: int = 5) -> dict[str, float]:
    """The twin's worst step over 2 s with an impact (the azimuth sweeps into an object and
    pushes, the elevation oscillates: touches, releases, the motors stopping), each run on
    a new twin: with its modes precomputed, as ``twin serve`` builds it, and without.

    Each step's cost is the thread's CPU time (``time.thread_time``), so that another
    process taking the core does not count, with the garbage collector off as in the
    served loop (``rig.rtloop.realtime``).  Reported: the least over the runs of each
    run's worst step (with the modes precomputed, and without: the stall at the impact),
    the median step, and the worst step's ratio to the median.
    """
    params = SystemParams()
    obj = place_cylinder(params, "azimuth", 0.9, theta_e_rad=0.1)
    clock = time.thread_time
    out: dict[str, float] = {}
    for precompute, key in ((True, "twin_event_step_max_us"), (False, "twin_lazy_step_max_us")):
        worst, medians = [], []
        for _ in range(runs):
            twin = DigitalTwin(params, [obj], seed=1, precompute_modes=precompute)
            costs = []
            gc.disable()
            try:
                for k in range(2000):
                    t0 = clock()
                    twin.step(0.6 if k < 1500 else 0.45, 0.5 * math.sin(2 * math.pi * k / 1000))
                    costs.append(clock() - t0)
            finally:
                gc.enable()
            assert twin.ground_truth().first_contact_s[0] is not None
            costs.sort()
            worst.append(costs[-1] * 1e6)
            medians.append(costs[len(costs) // 2] * 1e6)
        out[key] = min(worst)
        if precompute:
            out["twin_step_median_us"] = sorted(medians)[runs // 2]
            out["twin_event_step_ratio"] = min(worst) / out["twin_step_median_us"]
    return out


def bench_tick() -> dict[str, float]:
    """Cost of the full supervisor step (CPython) over a default experiment, in a loop paced
    at 1 kHz as the rig's (``rig.rtloop``: deadlines, the collector frozen, fast thread
    switches), the twin stepped between ticks.  The tick alone is timed: work the stages
    do beside the loop (the estimate, the force law's design) has the loop's sleep."""
    from flexantenna.rig.rtloop import DeadlineTimer, realtime

    params, _ = calibrated_params(SystemParams())
    twin = DigitalTwin(params, [place_cylinder(params, "azimuth", 0.9, theta_e_rad=0.08)], seed=0)
    sup = Supervisor(controller_config(params), ExperimentSettings(), axis="azimuth")
    costs: list[float] = []
    cpu: list[float] = []
    timer = DeadlineTimer(params.control.sample_time_s)
    with realtime():
        sample = twin.reset()
        sup.start(twin, sample)
        while sup.stage != "done":
            timer.wait()
            t0, c0 = time.perf_counter(), time.thread_time()
            volts = sup.tick(sample)
            cpu.append(time.thread_time() - c0)
            costs.append(time.perf_counter() - t0)
            sample = twin.step(*volts)
    us = sorted(c * 1e6 for c in costs)
    cpu_us = sorted(c * 1e6 for c in cpu)
    # The wall time holds whatever preempted the loop; the thread's CPU time, the tick's
    # own work (its resolution is the clock's, about a microsecond here).
    return {
        "tick_mean_us": sum(us) / len(us),
        "tick_p99_us": us[int(0.99 * (len(us) - 1))],
        "tick_max_us": us[-1],
        "tick_cpu_p99_us": cpu_us[int(0.99 * (len(cpu_us) - 1))],
        "tick_cpu_max_us": cpu_us[-1],
        "tick_late_ticks": float(timer.stats.late_ticks),
    }


def bench_campaign() -> dict[str, float]:
    """Wall time of the paper's grid (42 experiments, one repetition): all cores, one core,
    and a local Dask cluster.

    Each run starts from an empty directory, so it includes the two threshold
    calibrations and, with 2 workers, starting the process pool.
    """
    import tempfile

    from flexantenna.experiments.campaign import ResultStore
    from flexantenna.experiments.campaign.executors import default_workers
    from flexantenna.experiments.paper_tables import paper_campaign

    campaign = paper_campaign(1)
    cores = default_workers()
    out: dict[str, float] = {"campaign_cores": float(cores)}
    steady: dict[int, float] = {}
    for workers, key in ((cores, "campaign_paper_grid_s"), (1, "campaign_paper_grid_1worker_s")):
        with tempfile.TemporaryDirectory() as tmp:
            done: list[float] = []
            t0 = time.perf_counter()
            report = run_campaign(
                campaign,
                tmp,
                workers=workers,
                progress=False,
                on_result=lambda _, done=done: done.append(time.perf_counter()),
            )
            out[key] = time.perf_counter() - t0
            assert not report.failed, report.failed
            # Experiments per second once running (first to last result): the start-up
            # (spawning and importing, calibrating) is left out.
            steady[workers] = (len(done) - 1) / (done[-1] - done[0])
            if workers == 1:
                rows = ResultStore(tmp).table().column("wall_time_s").to_pylist()
                out["campaign_experiment_mean_s"] = sum(rows) / len(rows)
    # The same grid on a Dask cluster of as many single-threaded workers (started before
    # the clock; the workers import flexantenna at their first task, inside it).
    from distributed import LocalCluster

    with (
        LocalCluster(
            n_workers=cores, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        tempfile.TemporaryDirectory() as tmp,
    ):
        t0 = time.perf_counter()
        report = run_campaign(campaign, tmp, scheduler=cluster.scheduler_address, progress=False)
        out["campaign_paper_grid_dask_s"] = time.perf_counter() - t0
        assert not report.failed, report.failed
    out["campaign_speedup"] = out["campaign_paper_grid_1worker_s"] / out["campaign_paper_grid_s"]
    out["campaign_speedup_steady"] = steady[cores] / steady[1]
    out["campaign_parallel_efficiency_steady"] = out["campaign_speedup_steady"] / cores
    return out


def bench_loop() -> dict[str, float]:
    """A 1 ms loop on this machine: relative sleeps against absolute deadlines (2 s each)."""
    from flexantenna.rig.rtloop import DeadlineTimer, realtime

    out: dict[str, float] = {}
    n = 2000
    t0 = time.monotonic()
    for _ in range(n):
        time.sleep(1e-3)
    out["loop_relative_sleep_rate_hz"] = n / (time.monotonic() - t0)
    timer = DeadlineTimer(1e-3)
    with realtime():
        t0 = timer.wait()
        for _ in range(n):
            last = timer.wait()
    out["loop_deadline_rate_hz"] = n / (last - t0)
    summary = timer.stats.summary()
    out["loop_deadline_p99_us"] = float(summary["loop_period_p99_us"])
    out["loop_deadline_max_us"] = float(summary["loop_period_max_us"])
    out["loop_deadline_late_ticks"] = float(summary["late_ticks"])
    return out


def bench_hil(runs: int = 5) -> dict[str, float]:
    """The default experiment on a served twin over loopback, default settings, ``runs``
    times: how often it completes, and its loop timing (worst of the runs)."""
    import os
    import subprocess
    import sys

    cli = [sys.executable, "-m", "flexantenna.cli"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done, worst_max, worst_p99, late = 0, 0.0, 0.0, 0.0
    for _ in range(runs):
        server = subprocess.Popen([*cli, "twin", "serve", "--runs", "1"], stdout=subprocess.PIPE,
                                  text=True, env=env)  # fmt: skip
        try:
            assert server.stdout is not None
            ports = json.loads(server.stdout.readline())
            cmd = [*cli, "run", "--hil", "127.0.0.1", "--json", "--out", "out/bench_hil"]
            for name in ("rdt", "http", "motor"):
                cmd += [f"--{name}-port", str(ports[f"{name}_port"])]
            s = json.loads(subprocess.run(cmd, capture_output=True, text=True).stdout)
        finally:
            server.terminate()
            server.wait()
        done += s["final_state"] == "completed"
        worst_max = max(worst_max, s["loop_period_max_us"])
        worst_p99 = max(worst_p99, s["loop_period_p99_us"])
        late = max(late, s["late_ticks"])
    return {
        "hil_runs_completed_fraction": done / runs,
        "hil_loop_period_p99_us_worst": worst_p99,
        "hil_loop_period_max_us_worst": worst_max,
        "hil_late_ticks_worst": late,
    }


def bench_link_lost(runs: int = 3) -> dict[str, float]:
    """The plant killed (SIGKILL) and stopped for 200 ms (SIGSTOP) in stage 3, ``runs``
    times each (the fault campaign's cases over the wire): how often the controller ended
    ``link_lost`` with its files, and the longest it took from the fault to its files."""
    from flexantenna.experiments.wire_faults import run_wire_case, wire_cases

    params, _ = calibrated_params(SystemParams())
    cases = [c for c in wire_cases() if c.act in ("kill", "stop")]
    after, lost = [], 0
    for case in cases * runs:
        out = run_wire_case(params, case)
        lost += out.summary["final_state"] == "link_lost" and out.safe
        after.append(out.ended_after_fault_s)
    return {
        "hil_link_lost_fraction": lost / len(after),
        "hil_link_lost_ended_after_max_s": max(after),
        "hil_link_lost_ended_after_median_s": statistics.median(after),
    }


def bench_pool_exit(runs: int = 5) -> dict[str, float]:
    """A campaign's pool of two workers, its parent SIGKILLed while they compute: how long
    until both are gone (``runs`` times; the worst)."""
    import os
    import signal
    import subprocess
    import sys
    import tempfile

    script = Path(tempfile.mkdtemp()) / "parent.py"
    script.write_text(
        "import time\n"
        "from flexantenna.experiments.campaign import PoolExecutor\n"
        "if __name__ == '__main__':\n"
        "    ex = PoolExecutor(2)\n"
        "    ex.start()\n"
        "    list(ex.map(time.sleep, [(0.01,), (0.01,)]))\n"
        "    print(' '.join(map(str, ex._pool._processes)), flush=True)\n"
        "    list(ex.map(time.sleep, [(60,), (60,)]))\n"
    )

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
            with open(f"/proc/{pid}/stat") as f:
                return f.read().split()[2] != "Z"
        except OSError:
            return False

    worst = 0.0
    for _ in range(runs):
        proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE,
                                text=True, start_new_session=True)  # fmt: skip
        assert proc.stdout is not None
        pids = [int(p) for p in proc.stdout.readline().split()]
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        while any(alive(p) for p in pids) and time.monotonic() - t0 < 10:
            time.sleep(0.005)
        worst = max(worst, time.monotonic() - t0)
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return {"pool_workers_exit_after_parent_killed_max_s": worst}


def bench_detection(free_runs: int = 1000) -> dict[str, float]:
    """The impact detector's goal: delays over the fine grid (both axes, 3 seeds) at
    the default and twice the default F/T noise, and false impacts in ``free_runs`` free
    sweeps at twice the noise; the default CUSUM test and the paper's rate test (its
    threshold calibrated at each noise, as a user would)."""
    from flexantenna.experiments.detection import detection_study, with_noise_scale

    out: dict[str, float] = {}
    for scale in (1.0, 2.0):
        p = with_noise_scale(SystemParams(), scale)
        for name in ("cusum", "paper"):
            settings = ExperimentSettings(detector=name)
            if name == "paper":
                p, _ = calibrated_params(p, settings)
            study = detection_study(p, settings, free_runs=free_runs if scale == 2.0 else 0)
            for key, value in study.summary().items():
                out[f"detect_{name}_x{scale:g}_{key}"] = value
    return out


def bench_force() -> dict[str, float]:
    """The fast force controller's goal: its grid (``campaigns/force.toml``, both controllers,
    a rod damped to 0.005, soft contacts, the kick test), and the fast loop's sampled
    robustness on the twin's model (1728 plants)."""
    import importlib.resources
    import tempfile

    from flexantenna.experiments.campaign import ResultStore, load_campaign
    from flexantenna.experiments.force_robustness import sampled_robustness
    from flexantenna.experiments.force_tables import force_control_by_grid

    ref = importlib.resources.files("flexantenna") / "campaigns" / "force.toml"
    with importlib.resources.as_file(ref) as path, tempfile.TemporaryDirectory() as tmp:
        campaign = load_campaign(path)
        run_campaign(campaign, Path(tmp), workers=2)
        rows = ResultStore(Path(tmp)).table().to_pylist()
    grids = force_control_by_grid(rows)
    out: dict[str, float] = {}

    def worst(grid: str, key: str, absolute: bool = False) -> float:
        vals = [
            abs(float(r[key])) if absolute else float(r[key])
            for r in rows
            if r["grid"] == grid and r["final_state"] == "completed" and r[key] is not None
        ]
        return max(vals) if vals else math.nan

    for name in ("paper", "fast"):
        g = grids[name]
        out[f"force_{name}_completed_runs"] = g["completed"]
        out[f"force_{name}_settling_mean_s"] = g["settling_mean_s"]
        out[f"force_{name}_settling_max_s"] = g["settling_max_s"]
        out[f"force_{name}_within_0.15_s_runs"] = g["within_settling_goal"]
        out[f"force_{name}_instant_max_s"] = worst(name, "settling_time_instant_s")
        out[f"force_{name}_within_instant_goal_runs"] = g["within_instant_goal"]
        out[f"force_{name}_force_error_max_pct"] = worst(name, "force_error_pct", True)
        low = grids[f"{name}_rod_damping_0.005"]
        out[f"force_{name}_rod_0.005_contact_lost_runs"] = low["contact_lost_runs"]
        out[f"force_{name}_rod_0.005_settling_max_s"] = worst(
            f"{name}_rod_damping_0.005", "settling_time_s"
        )
    kicks = grids["kick_fast"]["kick"]
    out["force_kick_below_half_bound_runs"] = sum(
        k["gain"] < k["half_actuator_bound"] for k in kicks
    )
    cases = sampled_robustness(SystemParams())
    out["force_robustness_plants"] = len(cases)
    out["force_robustness_unstable"] = sum(not c.stable for c in cases)
    return out


def bench_cli(runs: int = 5) -> dict[str, float]:
    """Wall time of ``flexantenna --help`` and of every command's ``--help``, each a whole
    new process (the installed entry point), median of ``runs``; the slowest command's."""
    import argparse as ap
    import shutil
    import statistics
    import subprocess
    import sys

    from flexantenna.cli import build_parser

    def commands(parser: ap.ArgumentParser, prefix: list[str]) -> list[list[str]]:
        found: list[list[str]] = []
        for action in parser._actions:
            if isinstance(action, ap._SubParsersAction):
                for name, sub in action.choices.items():
                    found += [[*prefix, name], *commands(sub, [*prefix, name])]
        return found

    script = shutil.which("flexantenna", path=str(Path(sys.executable).parent))
    exe = [script] if script else [sys.executable, "-m", "flexantenna.cli"]

    def median_s(argv: list[str]) -> float:
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            subprocess.run([*exe, *argv, "--help"], stdout=subprocess.DEVNULL, check=True)
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    slowest = max(median_s(argv) for argv in commands(build_parser(), []))
    return {"cli_help_s": median_s([]), "cli_help_slowest_command_s": slowest}


def bench_contact(grid: str = "probe", prefix: str = "contact_probe") -> dict[str, float]:
    """The static probe's contact estimate over the fine grid (``estimation.toml``'s
    ``probe`` grid, three repetitions (seeds), both axes, 0.05 and 0.3 N): each channel's
    largest error, how many runs lie within two of their reported uncertainty, when the
    estimate was ready, the force error."""
    import dataclasses
    import importlib.resources
    import tempfile

    import numpy as np

    from flexantenna.experiments.campaign import ResultStore, load_campaign

    ref = importlib.resources.files("flexantenna") / "campaigns" / "estimation.toml"
    with importlib.resources.as_file(ref) as path:
        full = load_campaign(path)
    campaign = dataclasses.replace(
        full, grids=tuple(g for g in full.grids if g.name == grid)
    ).with_repetitions(3)
    with tempfile.TemporaryDirectory() as tmp:
        report = run_campaign(campaign, tmp, progress=True)
        rows = ResultStore(tmp).table().to_pylist()
    done = [r for r in rows if r["final_state"] == "completed"]

    def column(name: str, sel: list[dict[str, object]]) -> np.ndarray:
        values = [r[name] for r in sel]
        return np.array([math.nan if v is None else v for v in values], dtype=float)

    true = column("contact_true_mm", rows)
    err = column("contact_error_mm", rows)
    sigma = column("contact_uncertainty_mm", rows)
    out = {
        f"{prefix}_runs": float(len(rows)),
        f"{prefix}_completed_fraction": len(done) / max(len(rows), 1),
        f"{prefix}_failed": float(len(report.failed)),
        f"{prefix}_max_error_mm": float(np.nanmax(np.abs(err))),
        f"{prefix}_mean_error_mm": float(np.nanmean(np.abs(err))),
        f"{prefix}_within_2sigma": float(np.mean(np.abs(err) <= 2 * sigma)),
        f"{prefix}_error_over_sigma_spread": float(np.nanstd(err / sigma)),
        f"{prefix}_ready_max_s": float(np.nanmax(column("estimate_ready_s", rows))),
        f"{prefix}_ready_median_s": float(np.nanmedian(column("estimate_ready_s", rows))),
        f"{prefix}_force_error_max_pct": float(np.nanmax(np.abs(column("force_error_pct", done)))),
        f"{prefix}_agree_fraction": float(np.mean([bool(r["channels_agree"]) for r in rows])),
    }
    for channel in ("frequency", "lever", "compliance"):
        e = column(f"contact_{channel}_mm", rows) - true
        out[f"{prefix}_{channel}_max_error_mm"] = float(np.nanmax(np.abs(e)))
    peak = (true >= 0.74 * 475) & (true <= 0.84 * 475)
    out[f"{prefix}_peak_max_error_mm"] = float(np.nanmax(np.abs(err[peak])))
    return out


def bench_contact_ramp() -> dict[str, float]:
    """The same grid with the probe measured along its turn (``probe_ramp``)."""
    return bench_contact("probe_ramp", "contact_ramp")


def bench_identify(seeds: int = 8) -> dict[str, float]:
    """``identify`` on the nominal twin, on the azimuth, with ``seeds`` different sensor
    noises: the spread of the density's error and of that error over its reported
    deviation (1 when the deviation is right)."""
    from flexantenna.experiments.identify import identify_on
    from flexantenna.twin import DigitalTwin

    params = SystemParams()
    true = params.twin_beam.linear_density_kg_m
    errors, z = [], []
    for k in range(seeds):

        def twin(i: int, k: int = k) -> DigitalTwin:
            return DigitalTwin(params, seed=50_000 + 100 * k + i)

        ident = identify_on(params, twin, axis="azimuth")
        errors.append(ident.density_kg_m / true - 1)
        z.append((ident.density_kg_m - true) / ident.density_std_kg_m)
    return {
        "identify_density_error_sd_pct": 100 * statistics.stdev(errors),
        "identify_density_error_max_pct": 100 * max(map(abs, errors)),
        "identify_density_z_sd": statistics.stdev(z),
    }


BENCHMARKS: dict[str, Benchmark] = {
    "contact": bench_contact,
    "contact_ramp": bench_contact_ramp,
    "force": bench_force,
    "detection": bench_detection,
    "loop": bench_loop,
    "hil": bench_hil,
    "link_lost": bench_link_lost,
    "pool_exit": bench_pool_exit,
    "campaign": bench_campaign,
    "tick": bench_tick,
    "twin": bench_twin,
    "twin_events": bench_twin_events,
    "fit": bench_fit,
    "identify": bench_identify,
    "design": bench_design,
    "robustness": bench_robustness,
    "cli": bench_cli,
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("out/bench.json"))
    parser.add_argument("--only", choices=sorted(BENCHMARKS), action="append")
    args = parser.parse_args()
    results: dict[str, float] = {}
    for name in args.only or BENCHMARKS:
        print(f"[bench] {name} ...", flush=True)
        results.update(BENCHMARKS[name]())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"[bench] machine: {platform.machine()}, Python {platform.python_version()}")
    for key, value in sorted(results.items()):
        goal = GOALS.get(key)
        verdict = ""
        if goal is not None:
            op, target = goal
            if isinstance(target, tuple):
                ok = target[0] <= value <= target[1]
                text = f"in [{target[0]:g}, {target[1]:g}]"
            else:
                ok = value <= target if op == "<=" else value >= target
                text = f"{op} {target:g}"
            verdict = f"   goal {text}: {'met' if ok else 'MISSED'}"
        print(f"  {key:28s} {value:12.6g}{verdict}")
    print(f"[bench] wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
