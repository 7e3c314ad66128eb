"""The controller design (Sec. 5-6): the plant at one contact, the robust PI, the whole
controller as one file a real rig can load.

    python examples/design.py [OUT_DIR]
"""

import sys
from pathlib import Path

import flexantenna as fa
from flexantenna.design import design_point

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
out.mkdir(parents=True, exist_ok=True)
params = fa.SystemParams()  # the paper's prototype

plant = fa.contact_transfer(params, 0.9)  # G(s) at lc = 0.9, theta_e = 0
print(f"alpha = {plant.alpha_rad_s:.1f} rad/s > beta = {plant.beta_rad_s:.1f} rad/s")
pi = fa.design_force_pi(
    plant.alpha_rad_s,
    plant.beta_rad_s,
    plant.ka_nm_per_rad,
    eps_s=params.control.inner_time_constant_s,
    pole_rad_s=params.control.outer_pole_rad_s,
)
print(f"K_c = {pi.kc_rad_per_nm:.4f} rad/(N m), a_c = {pi.ac_per_s:.2f} 1/s, robust: {pi.robust}")

point = design_point(params, 0.9)  # the same PI, and its closed loop
print(f"settling (5 %): {point.settling_time_s:.3f} s truncated plant, "
      f"{point.settling_time_full_s:.3f} s full lumped plant")  # fmt: skip

# Everything the runtime needs, computed once; the supervisor loads it and designs nothing.
config = fa.ControllerConfig.design(params, sensor_range=params.twin.sensor.range_ft)
path = config.save(out / "controller.npz")
loaded = fa.ControllerConfig.load(path, expected=params)
gains = loaded.tables.gains(0.9, 0.0)
print(f"wrote {path}; its K_c at lc = 0.9: {gains.kc_rad_per_nm:.4f}")
