"""Offline RL: CQL-SAC, IQL and BC, each update in one file, and the trainer that runs them with checkpoints."""
