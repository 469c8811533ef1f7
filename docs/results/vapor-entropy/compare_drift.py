"""Q on the data's actions, the policy's advantage over them and the policy's entropy against updates, for the
time-cost critic (entropy target -3) and this one (target 0).
Usage: python compare_drift.py TIME_COST_METRICS ENTROPY_METRICS OUT.png"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def rows(path):
    return [json.loads(line) for line in open(path) if line.strip()]


runs = {"entropy target -3 (vapor-time-cost)": rows(sys.argv[1]), "entropy target 0 (here)": rows(sys.argv[2])}
fig, axes = plt.subplots(1, 3, figsize=(14, 4))
for label, rs in runs.items():
    x = [r["update"] for r in rs]
    axes[0].plot(x, [r["q_data"] for r in rs], label=label)
    axes[1].plot(x, [r["q_policy"] - r["q_data"] for r in rs], label=label)
    axes[2].plot(x, [r["entropy"] for r in rs], label=label)
for ax, title in zip(axes, ("q_data", "q_policy - q_data", "policy entropy")):
    ax.set_title(title)
    ax.set_xlabel("update")
    ax.grid(alpha=0.3)
axes[0].legend(fontsize=8)
fig.tight_layout()
fig.savefig(sys.argv[3], dpi=100)
