"""The exported critic's graph contract: what models/onnx_export.py writes and control/scorers/vapor_onnx.py reads.
A module of its own so the ONNX scorer needs no torch."""

ONNX_CRITIC_FORMAT = "spot-vapor-critic-onnx/1"
INPUTS = ("maps", "stability", "candidates")     # (1, 3, n, n) maps, (1, 2) S_p, (K, 3) physical candidates
OUTPUT = "q"                                     # (K,) Q_min of each candidate
