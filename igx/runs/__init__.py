"""The run registry and everything around a run's life: where data lives, the database, workers.

Kept import-light on purpose: `igx ls` imports this package and must not pull in torch.
"""
