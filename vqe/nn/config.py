"""The ``nn`` group (chapter 3 benchmark): its schema lives in ``vqe.config`` (``NNConfig``),
its checks in ``vqe.validation`` (``validate_nn``); this module turns a point into a method's
arguments.
Sizes are counts; lengths are in observation units (the unit cube); angles in degrees.
"""

from __future__ import annotations

from vqe.config import (  # noqa: F401  (re-exported for vqe.nn users)
    NN_ARRANGEMENTS,
    NN_FALLBACKS,
    NN_METHODS,
    NN_PROTOCOLS,
    NN_QUERY_KINDS,
    NNConfig,
)
from vqe.validation import validate_nn  # noqa: F401  (re-exported for vqe.nn users)


def method_params(nn: NNConfig, seed: int) -> dict:
    """Constructor arguments of ``nn.method`` (``seed``: the LSH projections' seed)."""
    if nn.method == "kdtree":
        return {"leafsize": nn.leafsize}
    if nn.method == "ann":
        return {"leafsize": nn.leafsize, "eps": nn.ann_eps}
    if nn.method == "grid":
        return {"cell": nn.grid_cell or None}
    if nn.method == "lsh":
        return {"tables": nn.lsh_tables, "hashes": nn.lsh_hashes, "width": nn.lsh_width,
                "seed": int(seed), "fallback": nn.lsh_fallback}
    return {}


def site_params(nn: NNConfig) -> dict:
    """Keyword arguments of :func:`vqe.nn.sites.make_sites` for this point."""
    return {"angle": nn.angle, "jitter": nn.jitter, "radius_scale": nn.radius_scale,
            "step_ratio": nn.step_ratio}
