"""How a critic ranks standing still on the data's own states: over 512 driven dataset states (seed 0), the share
whose best action on the 9 x 9 x 11 grid over [-1, 1]^3 is near zero velocity (every component under 0.15), and
the mean of Q(s, 0) minus the grid's best Q and minus Q at the data's action.

    python docs/results/vapor-standing/zero_action_q.py DATASET.npz MODEL.pt [MODEL.pt ...]
"""
import sys

import numpy as np
import torch

from spot_vapor.datasets.dataset import OfflineDataset
from spot_vapor.models.model_file import load_model_file

dataset = OfflineDataset.load(sys.argv[1])
a = dataset.arrays
driven = np.flatnonzero(a["tick"] != a["next_tick"])
idx = np.random.default_rng(0).choice(driven, 512, replace=False)
batch = dataset.batch(idx)
grid = np.stack(np.meshgrid(np.linspace(-1, 1, 9), np.linspace(-1, 1, 9), np.linspace(-1, 1, 11),
                            indexing="ij"), -1).reshape(-1, 3).astype(np.float32)
zero = int(np.argmin(np.abs(grid).sum(1)))
near_zero = np.all(np.abs(grid) < 0.15, axis=1)
torch.set_num_threads(2)
for path in sys.argv[2:]:
    model = load_model_file(path)
    best_zero, gap_best, gap_data = [], [], []
    with torch.inference_mode():
        for lo in range(0, len(idx), 64):
            maps, prop = batch.maps[lo:lo + 64], batch.prop[lo:lo + 64]
            features = model.encode(maps, prop)
            q = model.q(features, torch.from_numpy(grid)[None].expand(len(maps), -1, -1), maps).numpy()
            q_data = model.q(features, batch.action[lo:lo + 64, None, :], maps).numpy()[:, 0]
            best_zero += list(near_zero[q.argmax(1)])
            gap_best += list(q[:, zero] - q.max(1))
            gap_data += list(q[:, zero] - q_data)
    print(f"{path}: best action near zero in {np.mean(best_zero):.0%} of states; Q(s,0) - max Q "
          f"{np.mean(gap_best):+.2f}; Q(s,0) - Q(s,a_data) {np.mean(gap_data):+.2f} (mean over {len(idx)})")
