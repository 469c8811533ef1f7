"""At the dataset's own collision transitions: Q at the driven action vs alternatives, per model.
Usage (from the repository root, runs/dataset-imnm.npz built as docs/data.md says): crash_q.py MODEL [MODEL ...]"""
import sys, numpy as np, torch
from spot_vapor.datasets.dataset import OfflineDataset
from spot_vapor.models.model_file import load_model_file
torch.set_num_threads(1)
ds = OfflineDataset.load("runs/dataset-imnm.npz")
a = ds.arrays
crash = np.flatnonzero(a["done"] & (a["reward"] < -50))
_, first = np.unique(a["tick"][crash], return_index=True)
crash = crash[first]
rng = np.random.default_rng(0)
pick = np.sort(rng.choice(crash, size=min(400, len(crash)), replace=False))
print("collision transitions", len(crash), "distinct ticks; probing", len(pick))
b = ds.batch(pick)
print("S_p at crash states: mean", b.prop.mean(0).numpy().round(3), "std", b.prop.std(0).numpy().round(3))
print("crash actions (normalised) mean", b.action.mean(0).numpy().round(2))
ALT = torch.tensor([[0.3/0.7, 0.5/0.5, 0], [0.3/0.7, -1, 0], [0, 0, 0], [-0.3/0.7, 0, 0], [0, 0, 1], [0, 0, -1]], dtype=torch.float32)
for path in sys.argv[1:]:
    m = load_model_file(path)
    with torch.inference_mode():
        f = m.encode(b.maps, b.prop)
        acts = torch.cat([b.action[:, None], ALT[None].expand(len(pick), -1, -1)], 1)
        q = m.q(f, acts, b.maps).numpy()
    d = q[:, 0]
    best_alt = q[:, 1:].max(1)
    print(f"{path}: Q(crash action) {d.mean():.1f}; alternatives {np.round(q[:, 1:].mean(0), 1)} "
          f"(strafe L, strafe R, stand, back, turn L, turn R); crash below best alt in {np.mean(d < best_alt):.0%}, "
          f"below stand in {np.mean(d < q[:, 3]):.0%}, below both strafes in {np.mean(d < q[:, 1:3].min(1)):.0%}")
