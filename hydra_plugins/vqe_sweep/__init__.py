"""Hydra plugins of the vqe package (namespace package ``hydra_plugins``)."""
