"""Paired outcomes and freezing per world: a new eval's trials.jsonl against ../eval-settings-probe/<setting>/trials.jsonl."""
import json, sys
def load(p):
    out = {}
    for l in open(p):
        r = json.loads(l)
        if 'method' in r and 'world' in r: out[(r['method'], r['world'], r['trial'])] = r
    return out
new, old = load(sys.argv[1]), load(sys.argv[2])
tot = {'new': 0, 'shipped': 0, 'goal': 0}
for w in sorted({k[1] for k in new}):
    row = []
    for name, src, m in (('new', new, 'vapor'), ('shipped', old, 'vapor'), ('goal', old, 'goal')):
        rs = [src.get((m, w, i)) for i in (0, 1)]
        tot[name] += sum(r['outcome'] == 'reached' for r in rs if r)
        row.append(' '.join(f"{r['outcome'][:5]}/{r.get('freezing_fraction', 0):.0%}" if r else '-' for r in rs))
    print(f"| {w} | {row[0]} | {row[1]} | {row[2]} |")
print(tot)
