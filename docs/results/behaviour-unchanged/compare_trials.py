"""Trial for trial: two evals' trials.jsonl of the same methods, worlds, trials and seed. Prints each trial's
outcome, time, path length and ticks from both and exits 1 if any differs.

    python docs/results/behaviour-unchanged/compare_trials.py BEFORE/trials.jsonl AFTER/trials.jsonl
"""
import json
import sys

FIELDS = ("outcome", "time_s", "path_length_m", "ticks", "freezing_fraction", "recoveries", "mode_switches")


def load(path):
    rows = {}
    for line in open(path):
        r = json.loads(line)
        if "method" in r and "world" in r:
            rows[(r["method"], r["world"].rsplit("/", 1)[-1], r["trial"])] = r
    return rows


before, after = load(sys.argv[1]), load(sys.argv[2])
differ = 0
for key in sorted(set(before) | set(after)):
    b, a = before.get(key), after.get(key)
    same = b is not None and a is not None and all(b.get(f) == a.get(f) for f in FIELDS)
    differ += not same
    show = lambda r: "missing" if r is None else " ".join(f"{r.get(f)}" for f in FIELDS[:4])   # noqa: E731
    print(f"{'same' if same else 'DIFFERS'}  {key[0]} {key[1]} #{key[2]}: {show(b)}  |  {show(a)}")
print(f"{len(set(before) | set(after)) - differ} of {len(set(before) | set(after))} trials identical in {', '.join(FIELDS)}")
sys.exit(1 if differ else 0)
