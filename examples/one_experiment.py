"""One three-stage experiment on the digital twin (Sec. 7): sweep, impact, contact point,
force control; its metrics and its figure.

    python examples/one_experiment.py [OUT_DIR]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import flexantenna as fa
from flexantenna.plots import plot_run

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
out.mkdir(parents=True, exist_ok=True)

params = fa.SystemParams()
scenario = fa.Scenario(axis="azimuth", contact_nd=0.7, seed=1)  # the world: where the object is
settings = fa.ExperimentSettings(force_n=0.1)  # the procedure: push with 0.1 N
result = fa.run_scenario(params, scenario, settings=settings)  # calibrates the threshold first

m = result.metrics
print(f"final state     {m.final_state}")
print(f"impact delay    {m.impact_delay_ms:.2f} ms")
print(f"contact point   {m.contact_estimate_mm:.1f} mm (true {m.contact_true_mm:.1f} mm)")
print(f"force           {m.force_mean_n:.4f} N ({m.force_error_pct:+.2f} %)")
print(f"settling time   {m.settling_time_s:.3f} s")

table = result.to_arrow()  # the time series, one column each
print(f"{table.num_rows} samples, columns: {', '.join(table.column_names[:4])}, ...")
plot_run(result, title="azimuth, lc = 0.7, F* = 0.1 N").savefig(out / "experiment.png", dpi=100)
print(f"wrote {out / 'experiment.png'}")
