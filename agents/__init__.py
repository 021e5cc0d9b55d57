"""Learning: the exploration strategies, SAC, the environments and one training run.

Kept import-light on purpose: `agents.schema` (the run-file contract) must be importable
without torch, so nothing heavy is imported here.
"""
