"""The lumped-mass model (Sec. 3-4): fit three masses to the exact beam, compare, draw Fig. 4.

python examples/model_and_fit.py [OUT_DIR]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # a script that only writes files chooses its backend itself

import flexantenna as fa
from flexantenna.beam import LumpedBeam, frequency_curves, score_layout
from flexantenna.params import LumpedLayout
from flexantenna.plots import plot_fig4

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
out.mkdir(parents=True, exist_ok=True)

fit = fa.fit_layout(3, seed=0)  # eq. (66), multi-start optimiser
print("fitted masses   ", ", ".join(f"{m:.3f}" for m in fit.layout.masses))
print("fitted positions", ", ".join(f"{p:.3f}" for p in fit.layout.positions))
paper = LumpedLayout()  # the paper's three masses
print(f"MSE {fit.mse:.5f}; the paper's layout: {score_layout(paper):.5f}")
for lc in (0.3, 0.6, 0.9):
    model = LumpedBeam(paper).contact(lc).frequencies_nd[0]
    exact = fa.exact_frequencies(lc)[0]
    print(f"lc = {lc}: w1 model {model:.3f}, exact {exact:.3f} ({model / exact - 1:+.2%})")

curves = frequency_curves([paper, fit.layout], labels=["paper's layout", "fitted here"])
plot_fig4(curves).savefig(out / "fig4.png", dpi=100)
print(f"wrote {out / 'fig4.png'}")
