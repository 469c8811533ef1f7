"""Speed kernels of the networks: phase-split convolutions and fused CBAM (numba). Each agrees with the plain
PyTorch reference in models/networks.py, and a test checks it."""
