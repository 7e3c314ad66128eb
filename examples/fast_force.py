"""The paper's PI and the fast force controller on the same experiment, with a kick on the
rod in stage 3 (docs/force-control.md): settling, the ring's damping, and a
figure of both forces.

    python examples/fast_force.py [OUT_DIR]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import flexantenna as fa

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
out.mkdir(parents=True, exist_ok=True)

params, _ = fa.calibrated_params(fa.SystemParams(), fa.ExperimentSettings())  # once for both
scenario = fa.Scenario(axis="elevation", contact_nd=0.5, seed=0, kick_n_s=6e-5)
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
for controller in ("paper", "fast"):
    settings = fa.ExperimentSettings(force_n=0.3, controller=controller)
    result = fa.run_scenario(params, scenario, settings=settings)
    m = result.metrics
    print(
        f"{controller:5s}  settling {m.settling_time_s:.3f} s  force error "
        f"{m.force_error_pct:+.2f} %  ring after the kick: damping "
        f"{m.pinned_mode_damping_ratio:.4f} (the rod's own {m.rod_damping_ratio:.4f})"
    )
    t, f = result.series["time_s"], result.series["true_contact_force_1ms_n"]
    stage3 = result.series["stage"] >= 3
    start = t[np.argmax(stage3)]
    ax.plot(t[stage3] - start, f[stage3], lw=0.8, label=f"{controller} controller")
ax.axhline(0.3, color="k", ls="--", lw=0.8, label="target 0.3 N")
ax.set_xlabel("time in stage 3 (s)")
ax.set_ylabel("true contact force (N)")
ax.set_title("elevation, lc = 0.5: the transition, then a kick on the rod at 0.6 s")
ax.legend()
fig.savefig(out / "fast_force.png", dpi=100)
print(f"wrote {out / 'fast_force.png'}")
