"""The model report (the main job of `make demo` for now)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexantenna.beam.curves import frequency_curves
from flexantenna.params import LumpedLayout
from flexantenna.plots.model import plot_fig4, plot_fig_a1
from flexantenna.reports.model import write_model_report


def test_report_writes_figures_and_summary(tmp_path: Path) -> None:
    summary = write_model_report(tmp_path)
    for name in summary["figures"]:
        data = (tmp_path / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    on_disk = json.loads((tmp_path / "model_summary.json").read_text())
    assert on_disk["paper_layout"]["mse"] == pytest.approx(0.00802, abs=5e-5)
    assert on_disk["fitted_layout"]["mse"] <= on_disk["paper_layout"]["mse"]
    assert on_disk["free"]["exact"][0] == pytest.approx(3.5160, abs=1e-4)
    row = next(r for r in on_disk["contact_w1"] if r["contact_nd"] == 0.5)
    assert row["exact_w1"] == pytest.approx(math.pi**2) and row["model_w1"] == pytest.approx(
        9.942, abs=1e-3
    )


def test_figures_have_the_expected_content() -> None:
    curves = frequency_curves([LumpedLayout((1.0,), (1.0,)), LumpedLayout()], step=0.01)
    assert curves.exact.shape == (100, 3)
    assert curves.models[0].frequencies.shape == (100, 1)
    fig = plot_fig4(curves)
    ax = fig.axes[0]
    assert "lambda_c" in ax.get_xlabel() and "omega_1" in ax.get_ylabel()
    assert len(ax.lines) == 3
    fig_a1 = plot_fig_a1(curves)
    assert len(fig_a1.axes) == 3
    # The one-mass model has a single frequency: it appears only in panel (a).
    assert [len(a.lines) for a in fig_a1.axes] == [3, 2, 2]
    y = fig_a1.axes[0].lines[2].get_ydata()
    assert np.nanmax(np.asarray(y, dtype=float)) == pytest.approx(21.9, abs=0.3)
