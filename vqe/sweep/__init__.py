"""The sweep driver: expand points x trials, skip what is recorded, fan out, record."""

from vqe.sweep.driver import SweepFailed, SweepSummary, run_sweep
from vqe.sweep.points import Point

__all__ = ["Point", "SweepFailed", "SweepSummary", "run_sweep"]
