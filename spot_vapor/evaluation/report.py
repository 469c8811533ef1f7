"""Turn trial records into the paper's tables and figures.

Table I layout: one row per (metric, method), one column per scenario — success rate with its 95% Wilson interval
and trial count, average battery current (A), normalised trajectory length (path length over the straight-line
start-goal distance, over all trials, successful or not, as the paper reports it). Table II: per-tick scorer
inference time on this machine's CPU.

The critic's contribution: VAPOR minus ``goal`` (the same planner without the critic) per world, in success rate
(Newcombe's hybrid score interval for a difference of two proportions, from the two Wilson intervals) and in mean
current and normalised path length over the trials both ran (paired by trial: a 95 % t interval of the mean
difference).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections import defaultdict
from pathlib import Path

import numpy as np

from spot_vapor.core.atomic import save_figure_atomic, write_text_atomic
from spot_vapor.evaluation.trials import METHOD_TITLES, PAPER_METHODS

METRICS = ("success_rate", "mean_current_a", "normalized_path_length", "freezing_fraction")
METRIC_TITLES = {"success_rate": "Success rate (%)", "mean_current_a": "Average current (A)",
                 "normalized_path_length": "Normalised trajectory length",
                 "freezing_fraction": "Freezing (% of ticks the method chose to stand still)"}


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval for a binomial proportion (well-behaved at 0% and 100%, unlike the normal one)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _finite_mean(values) -> float:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else math.nan


def summarize(records: list[dict]) -> dict:
    """{(method, world): {n, successes, success_rate, ci_low, ci_high, mean_current_a, normalized_path_length,
    errors, outcomes, scorer_ms_median}} over the given trial records."""
    groups = defaultdict(list)
    for r in records:
        groups[(r["method"], r["world"])].append(r)
    table = {}
    for key, rs in groups.items():
        n = len(rs)
        successes = sum(r["outcome"] == "reached" for r in rs)
        lo, hi = wilson_interval(successes, n)
        outcomes = defaultdict(int)
        for r in rs:
            outcomes[r["outcome"]] += 1
        table[key] = {
            "n": n, "successes": successes, "success_rate": successes / n if n else math.nan,
            "ci_low": lo, "ci_high": hi,
            "mean_current_a": _finite_mean(r.get("mean_current_a") for r in rs),
            "normalized_path_length": _finite_mean(r.get("normalized_path_length") for r in rs),
            "freezing_fraction": _finite_mean(r.get("freezing_fraction") for r in rs),
            "scorer_ms_median": _finite_mean(r.get("scorer_ms_median") for r in rs),
            "errors": outcomes.get("error", 0), "outcomes": dict(outcomes),
        }
    return table


def _ordered(names, preferred):
    names = list(dict.fromkeys(names))
    return [m for m in preferred if m in names] + [m for m in names if m not in preferred]


def _cell(stats: dict | None, metric: str) -> str:
    if stats is None:
        return "—"
    if metric == "success_rate":
        return (f"{100 * stats['success_rate']:.0f} [{100 * stats['ci_low']:.0f}-{100 * stats['ci_high']:.0f}] "
                f"(n={stats['n']})")
    value = stats.get(metric, math.nan)
    if not math.isfinite(value):
        return "—"
    return f"{100 * value:.0f}" if metric == "freezing_fraction" else f"{value:.2f}"


def table_markdown(summary: dict, setting: str | None = None) -> str:
    methods = _ordered([k[0] for k in summary], PAPER_METHODS)
    worlds = sorted({k[1] for k in summary})
    lines = []
    if setting is not None:
        lines.append(f"Setting: **{setting}** ({SETTING_TITLES.get(setting, setting)}).\n")
    for metric in METRICS:
        lines.append(f"### {METRIC_TITLES[metric]}\n")
        lines.append("| method | " + " | ".join(worlds) + " |")
        lines.append("| --- | " + " | ".join("---" for _ in worlds) + " |")
        for m in methods:
            lines.append(f"| {METHOD_TITLES.get(m, m)} | " +
                         " | ".join(_cell(summary.get((m, w)), metric) for w in worlds) + " |")
        lines.append("")
    lines.append("Success rate: % reached, [95% Wilson interval], n trials. Current: mean battery current over the "
                 "trial. Normalised trajectory length: path length / straight start-goal distance, all trials. "
                 "Freezing: mean share of a trial's ticks on which the method chose zero velocity (recovery and "
                 "safety stops excluded).")
    return "\n".join(lines) + "\n"


SETTING_TITLES = {"system": "every method follows the route planner's sub-goals",
                  "local": "no route layer: every method heads for the goal itself, as in the paper"}


def difference_interval(k1: int, n1: int, k2: int, n2: int) -> tuple[float, float, float]:
    """(p1 - p2, low, high): Newcombe's hybrid score 95 % interval for a difference of two proportions."""
    if n1 == 0 or n2 == 0:
        return (math.nan, math.nan, math.nan)
    p1, p2 = k1 / n1, k2 / n2
    (l1, u1), (l2, u2) = wilson_interval(k1, n1), wilson_interval(k2, n2)
    d = p1 - p2
    return (d, d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2), d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2))


def paired_mean_difference(a, b) -> tuple[float, float, float, int]:
    """(mean of a - b, low, high, n) over the pairs where both are finite: a 95 % t interval."""
    from scipy.stats import t

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = (x - y)[np.isfinite(x) & np.isfinite(y)]
    if d.size == 0:
        return (math.nan, math.nan, math.nan, 0)
    if d.size == 1:
        return (float(d[0]), math.nan, math.nan, 1)
    half = float(t.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size))
    return (float(d.mean()), float(d.mean()) - half, float(d.mean()) + half, int(d.size))


def contribution(records: list[dict], method: str = "vapor", baseline: str = "goal") -> dict:
    """{world: {success: (d, lo, hi), n: (n_method, n_baseline), current_a: (d, lo, hi, pairs),
    normalized_path_length: (d, lo, hi, pairs)}}: ``method`` minus ``baseline`` on every world both ran."""
    by_key = {(r["method"], r["world"], r["trial"]): r for r in records}
    out = {}
    for world in sorted({r["world"] for r in records}):
        mine = [r for r in records if r["method"] == method and r["world"] == world]
        theirs = [r for r in records if r["method"] == baseline and r["world"] == world]
        if not mine or not theirs:
            continue
        wins = lambda rs: sum(r["outcome"] == "reached" for r in rs)  # noqa: E731
        pairs = [(r, by_key[(baseline, world, r["trial"])]) for r in mine if (baseline, world, r["trial"]) in by_key]
        out[world] = {
            "success": difference_interval(wins(mine), len(mine), wins(theirs), len(theirs)),
            "n": (len(mine), len(theirs)),
            **{key: paired_mean_difference([p[0].get(key, math.nan) for p in pairs],
                                           [p[1].get(key, math.nan) for p in pairs])
               for key in ("mean_current_a", "normalized_path_length")},
        }
    return out


def contribution_markdown(records: list[dict], method: str = "vapor", baseline: str = "goal") -> str:
    """The critic's measured contribution as a Markdown table ("" when either method is missing)."""
    diff = contribution(records, method, baseline)
    if not diff:
        return ""

    def interval(v, scale=1.0, fmt=".2f"):
        d, lo, hi = (x * scale for x in v[:3])
        if not math.isfinite(d):
            return "—"
        return f"{d:+{fmt}}" + (f" [{lo:+{fmt}}, {hi:+{fmt}}]" if math.isfinite(lo) else "")

    lines = [f"### {method} minus {METHOD_TITLES.get(baseline, baseline)}\n",
             "| world | success (points) | current (A) | normalised path length | trials |",
             "| --- | --- | --- | --- | --- |"]
    for world, d in diff.items():
        lines.append(f"| {world} | {interval(d['success'], 100, '.0f')} | {interval(d['mean_current_a'])} | "
                     f"{interval(d['normalized_path_length'])} | {d['n'][0]} / {d['n'][1]} |")
    lines.append(f"\nPositive success and negative current or length favour {method}. Success: difference of the two "
                 "rates, 95 % Newcombe interval. Current and length: mean paired difference over the trials both "
                 "ran, 95 % t interval.")
    return "\n".join(lines) + "\n"


def table_csv(summary: dict) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["method", "world", "n", "successes", "success_rate", "ci_low", "ci_high", "mean_current_a",
                     "normalized_path_length", "scorer_ms_median", "errors"])
    methods = _ordered([k[0] for k in summary], PAPER_METHODS)
    for m in methods:
        for w in sorted({k[1] for k in summary}):
            s = summary.get((m, w))
            if s:
                writer.writerow([m, w, s["n"], s["successes"], f"{s['success_rate']:.4f}", f"{s['ci_low']:.4f}",
                                 f"{s['ci_high']:.4f}", f"{s['mean_current_a']:.4f}",
                                 f"{s['normalized_path_length']:.4f}", f"{s['scorer_ms_median']:.4f}", s["errors"]])
    return out.getvalue()


def inference_markdown(records: list[dict]) -> str:
    """Table II: per-tick scorer time (median over trials of each trial's median), this machine's CPU."""
    per_method = defaultdict(list)
    for r in records:
        if r.get("scorer_ms_median") is not None and math.isfinite(r["scorer_ms_median"]):
            per_method[r["method"]].append(r["scorer_ms_median"])
    lines = ["| method | scorer time per tick (ms, median) | trials |", "| --- | --- | --- |"]
    for m in _ordered(per_method, PAPER_METHODS):
        lines.append(f"| {m} | {np.median(per_method[m]):.2f} | {len(per_method[m])} |")
    return "\n".join(lines) + f"\n\nCPU: {os.cpu_count()} cores, no GPU; one trial per core, torch with 1 thread.\n"


def trajectory_figures(records: list[dict], world_paths: dict, out_dir: Path) -> list[Path]:
    """One PNG per world: every method's paths over the vegetation map (the paper's Fig. 3)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from spot_vapor.sim.world import expand_world, load_world
    from spot_vapor.sim.worldplot import draw_world

    written = []
    methods = _ordered({r["method"] for r in records}, PAPER_METHODS)
    colours = {m: plt.cm.tab10(i % 10) for i, m in enumerate(methods)}
    for world_name, path in sorted(world_paths.items()):
        world = load_world(path)
        fig, ax = plt.subplots(figsize=(10, 7))
        draw_world(ax, world, expand_world(world))
        for m in methods:
            labelled = False
            for r in records:
                if r["world"] != world_name or r["method"] != m or len(r.get("trajectory") or []) < 2:
                    continue
                xy = np.asarray(r["trajectory"])
                ax.plot(xy[:, 0], xy[:, 1], color=colours[m], lw=1.2, alpha=0.8,
                        ls="-" if r["outcome"] == "reached" else "--", label=None if labelled else m)
                labelled = True
        ax.set_title(f"{world_name}: trajectories (solid: reached, dashed: failed)")
        ax.legend(loc="upper left", fontsize=8)
        written.append(save_figure_atomic(fig, out_dir / f"trajectories-{world_name}.png", dpi=110,
                                          bbox_inches="tight"))
        plt.close(fig)
    return written


write_atomic = write_text_atomic
