"""`spot-vapor train` with the CQL regulariser computed over the uniformly drawn rows of each batch only.

Session 13 experiment (not an option of the package): with learning.train.terminal_fraction > 0 the first
round(fraction * B) rows of every batch are oversampled terminal transitions (OfflineDataset.sample). Here
those rows still enter the TD loss, but not the CQL term, so the conservative pressure is spread over states as
in the data rather than concentrated on crash states. Usage: the arguments of `spot-vapor train`.
"""

import inspect
import sys
import textwrap

from spot_vapor import cli
from spot_vapor.config import load_config
from spot_vapor.training import cql_sac

source = textwrap.dedent(inspect.getsource(cql_sac.CQLSAC.update))
old = "cql_gap = (logsumexp - q_data).mean(dim=1)"
assert source.count(old) == 1, "CQLSAC.update changed: adapt this script"
source = source.replace(old, "cql_gap = (logsumexp - q_data)[:, self.oversampled_rows:].mean(dim=1)")
namespace = dict(vars(cql_sac))
exec(compile(source, cql_sac.__file__, "exec"), namespace)
cql_sac.CQLSAC.update = namespace["update"]

config_path = sys.argv[sys.argv.index("--config") + 1]
learning = load_config(config_path).learning
cql_sac.CQLSAC.oversampled_rows = int(round(learning.train.terminal_fraction * learning.batch_size))
print(f"CQL term over rows {cql_sac.CQLSAC.oversampled_rows}.. of each batch of {learning.batch_size}", flush=True)
sys.exit(cli.main(sys.argv[1:]))
