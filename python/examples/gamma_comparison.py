"""The γ comparison of docs/results.md (docs/figures/0.1ms-rbl-gamma.png) from Python: RBL's
tracking errors on the paper's arm for γ = 1.0, 0.3 and 0.15 at ts = 0.1 ms, drawn with
matplotlib. Run it as a script (python examples/gamma_comparison.py [OUT.png]) or paste
its cells into a notebook, where each result also shows itself as a table.

Needs: pip install ./python matplotlib
"""

import sys

import matplotlib

matplotlib.use("Agg")  # a file, not a window; drop this line in a notebook
import matplotlib.pyplot as plt
import numpy as np

import rled

# %% The paper's §5 scenario (two-link arm, 250 g payload, w = [1.0, 0.1] sin(1.5πt) N·m),
# near the continuous-time limit the proof speaks of.
base = rled.Scenario.default().with_(controller="rbl", ts=1e-4)
gammas = [1.0, 0.3, 0.15]
runs = {g: rled.simulate(base.with_(gamma=g)) for g in gammas}

# %% The numbers: the L2 gain achieved, the spec, the steady-state error and the voltage.
print(f"rled {rled.__version__}: RBL on the paper's arm, ts = 0.1 ms, horizon 10 s")
print(f"{'γ':>6} {'‖z‖/‖w‖':>10} {'γ_eff':>10} {'spec':>6} {'max|e| (t ≥ 5 s), rad':>26} {'peak |v|, V':>18}")
for g, r in runs.items():
    s = r.summary
    ss = s["steady_state"]["max_abs_e"]
    print(
        f"{g:>6} {s['l2']['ratio']:>10.4g} {s['l2']['gamma_eff']:>10.4g} "
        f"{'holds' if s['spec_holds'] else 'FAILS':>6} "
        f"{'[' + ', '.join(f'{x:.2e}' for x in ss) + ']':>26} "
        f"{'[' + ', '.join(f'{x:.1f}' for x in s['peak_voltage']) + ']':>18}"
    )

# %% The figure: e1 and e2 against t, one line per γ (the trace is numpy, rad and s).
fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
for g, r in runs.items():
    tr = r.trace
    for j, ax in enumerate(axes):
        ax.plot(tr.t, tr.e[:, j], lw=1, label=f"γ = {g}")
for j, ax in enumerate(axes):
    ax.set_ylabel(f"e{j + 1}, rad")
    ax.grid(alpha=0.3)
# The legend above the plots, off the data.
handles, labels = axes[0].get_legend_handles_labels()
fig.legend(handles, labels, loc="upper center", ncol=len(gammas), frameon=False, bbox_to_anchor=(0.5, 0.94))
axes[-1].set_xlabel("t, s")
fig.suptitle("RBL tracking errors shrink as γ falls (ts = 0.1 ms)")
fig.tight_layout(rect=(0, 0, 1, 0.9))
out = sys.argv[1] if len(sys.argv) > 1 else "gamma_comparison.png"
fig.savefig(out, dpi=120)
print(f"wrote {out}")
assert all(np.isfinite(r.trace.e).all() for r in runs.values())
