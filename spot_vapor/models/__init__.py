"""The networks (paper Fig. 4) and their files: critic / policy / encoder modules, model files, checkpoints, ONNX
export; fast/ holds the speed kernels the networks switch to, each beside its plain reference."""
