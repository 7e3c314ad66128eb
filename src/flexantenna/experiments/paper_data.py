"""The paper's measured results (Tables 4, 5 and 6 of Haro-Olmo et al. 2024), as printed.

They are only ever shown beside this project's numbers; nothing is fitted to them.
Each table is keyed by the contact point ``lambda_c``; the "mean" rows are the paper's
own (the mean over the ``lambda_c`` rows, which is how they come out of the printed rows).
"""

from __future__ import annotations

__all__ = [
    "CONTACTS",
    "FORCES_N",
    "IDEAL_SETTLING_S",
    "LENGTH_MM",
    "TABLE4_MEAN",
    "TABLE4_MS",
    "TABLE5_MEAN",
    "TABLE5_MM",
    "TABLE6_MEAN_S",
    "TABLE6_S",
]

CONTACTS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
FORCES_N = (0.05, 0.10, 0.15)
LENGTH_MM = 475.0
"""The prototype's rod length (Table 2), the L of Table 5's percentages."""
IDEAL_SETTLING_S = 0.135
"""The simulated ("ideal") settling time of the outer loop quoted in Sec. 7.3."""

TABLE4_MS: dict[float, dict[str, tuple[float, float]]] = {
    0.3: {"azimuth": (1.73, 1.34), "elevation": (2.01, 2.01)},
    0.4: {"azimuth": (1.59, 1.74), "elevation": (4.65, 2.95)},
    0.5: {"azimuth": (3.17, 3.63), "elevation": (2.00, 1.02)},
    0.6: {"azimuth": (1.84, 0.65), "elevation": (1.03, 1.02)},
    0.7: {"azimuth": (4.06, 2.96), "elevation": (1.01, 0.08)},
    0.8: {"azimuth": (2.33, 0.81), "elevation": (1.31, 0.61)},
    0.9: {"azimuth": (3.67, 3.04), "elevation": (2.64, 2.84)},
}
"""Table 4: impact-detection delay, (mean, sigma) in ms, per axis."""
TABLE4_MEAN = {"azimuth": (2.63, 2.02), "elevation": (2.09, 1.50)}

TABLE5_MM: dict[float, dict[str, tuple[float, float, float]]] = {
    0.3: {"azimuth": (153.90, 11.40, 2.40), "elevation": (153.90, 11.40, 2.40)},
    0.4: {"azimuth": (196.18, 6.18, 1.30), "elevation": (196.18, 6.18, 1.30)},
    0.5: {"azimuth": (245.10, 7.60, 1.60), "elevation": (245.10, 7.60, 1.60)},
    0.6: {"azimuth": (288.80, 3.80, 0.80), "elevation": (293.55, 8.55, 1.80)},
    0.7: {"azimuth": (333.45, 0.95, 0.20), "elevation": (335.67, 3.16, 0.67)},
    0.8: {"azimuth": (371.45, -8.55, 1.80), "elevation": (371.93, -8.08, 1.70)},
    0.9: {"azimuth": (409.89, -17.51, 3.69), "elevation": (409.82, -18.64, 3.92)},
}
"""Table 5: (mean estimated l_c in mm, mean error in mm, |error| / L in %), per axis."""
TABLE5_MEAN = {"azimuth": (8.00, 1.68), "elevation": (9.09, 1.91)}
"""Table 5's "mean errors": mean |error| (mm) and mean |error| / L (%)."""

TABLE6_S: dict[float, dict[str, tuple[float, float, float]]] = {
    0.3: {"azimuth": (0.53, 0.42, 0.27), "elevation": (0.49, 0.50, 0.34)},
    0.4: {"azimuth": (0.53, 0.42, 0.29), "elevation": (0.50, 0.43, 0.28)},
    0.5: {"azimuth": (0.52, 0.36, 0.18), "elevation": (0.53, 0.32, 0.20)},
    0.6: {"azimuth": (0.50, 0.22, 0.24), "elevation": (0.52, 0.24, 0.19)},
    0.7: {"azimuth": (0.47, 0.18, 0.29), "elevation": (0.51, 0.20, 0.37)},
    0.8: {"azimuth": (0.42, 0.34, 0.47), "elevation": (0.38, 0.24, 0.40)},
    0.9: {"azimuth": (0.22, 0.44, 0.54), "elevation": (0.34, 0.44, 0.51)},
}
"""Table 6: mean 5 % settling time (s) at |F*| = 0.05, 0.10, 0.15 N, per axis."""
TABLE6_MEAN_S = {"azimuth": 0.37, "elevation": 0.38}
