"""Typed configuration schemas (Hydra structured configs).

Every value the thesis states, and every value docs/model.md pins, is a field here with that
value as its default. YAML files under ``conf/`` select and override them; the schemas are
registered in Hydra's ConfigStore so that an unknown key or a wrong type fails at composition.
Ranges (epsilon in [0, 1], ...) and everything else the schemas cannot express are checked by
:func:`vqe.validation.validate`, which raises :class:`ConfigError` with a one-line message
naming the key and what is allowed. The allowed-value lists of every group live here, so that
any module can import them cheaply.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from dataclasses import dataclass, field
from typing import Any

WORLDS = ("model1", "model2", "baitworld")
# Episodic tasks (vqe.tasks, vqe.episodes, docs/gym.md): Gymnasium's classic control by name
# (the compiled twins vqe/MountainCar-v0, ...), or any registered id with env=gym env.id=<id>.
CLASSIC_TASKS = ("mountaincar", "cartpole", "acrobot", "pendulum")
TASKS = (*CLASSIC_TASKS, "gym")
ENVS = (*WORLDS, *TASKS)
STORES = ("lattice", "qblock", "vqe", "radius", "addition", "integration")
TASK_ONLY_STORES = ("tiles",)  # tile coding (vqe.stores.tiles): on the episodic tasks only
ALL_STORES = (*STORES, *TASK_ONLY_STORES)
TASK_STORES = ("lattice", "qblock", "vqe", "radius", "tiles")  # the fixed stores a task runs
ADAPTIVE_STORES = ("addition", "integration")  # the stores vqe.adapt grows and merges (tasks
# run them too: vqe.adapt.episodic)
POLICIES = ("egreedy", "softmax", "roulette")
ARRANGEMENTS = ("lattice", "random")
# store.adapt: STVs kept (vqe.adapt.stv), an STV's representative point (vqe.adapt.blocks),
# the next stages' filter (vqe.adapt.controller); docs/interpretations.md (adaptive methods)
STV_SCOPES = ("final", "path")
STV_POINTS = ("mid", "start", "end")
NEXT_FILTERS = ("reference", "none")
# store.adapt on the episodic tasks (vqe.adapt.episodic): the addition method's grouping (auto:
# the thesis's per world, LBG on a task) and which episodes' STVs count
ADAPT_GROUPINGS = ("auto", "blocks", "lbg")
ADAPT_VOTES = ("mean", "terminated", "all")
BACKENDS = ("loky", "dask", "serial")  # launcher.backend (vqe.sweep.backends)


class ConfigError(ValueError):
    """A user-fixable configuration mistake; ``str(err)`` is one line naming the key."""


@dataclass
class EnvConfig:
    """The world (docs/model.md §3). Lengths in arena units, angles in degrees (CCW, 0 = +x).
    The episodic tasks (``TASKS``) read ``id``, ``obs_low``, ``obs_high``, ``max_steps`` and
    (Pendulum) ``n_actions`` only (vqe.tasks, docs/gym.md)."""

    name: str = "model2"  # model1 | model2 | baitworld | mountaincar | cartpole | acrobot |
    # pendulum | gym
    arena: float = 100.0  # half-width of the square arena [-arena, arena]^2
    step: float = 5.0  # move length per turn (thesis "velocity 5")
    random_step: bool = False  # chapter 7: step length drawn from U[step_min, step_max) per turn
    step_min: float = 2.0
    step_max: float = 5.0
    n_actions: int = 4  # Model II: N directions; Model I and the bait world: 3 (fixed)
    action_angle: float = 0.0  # Model II: direction of action 0, degrees
    turn_angle: float = 30.0  # Model I: rotation of actions 1 (right) and 2 (left), degrees
    reward_radius: float = 5.0  # Model II: radius of the reward disc at the origin
    bait_half: float = 5.0  # Model I / bait world: half-width of each square reward area
    n_baits: int = 1  # bait world: k bait areas -> 2k dimensions (k = 1..20)
    moving: bool = False  # Model I (chapter 6, Exp-2): reward area moves on a circle
    moving_radius: float = 50.0  # radius of that circle
    moving_period: int = 10000  # turns per revolution
    goal_reward: float = 1.0
    wall_reward: float = -1.0
    terminal: bool = False  # treat entry into a reward area as terminal (no bootstrap)
    # Episodic tasks (vqe.tasks): the Gymnasium id of env=gym; the observation box a store
    # partitions, in observation units (empty: the space's bounds, or a named task's box);
    # steps before an episode is truncated (0: the task's time limit, Gymnasium's default).
    id: str = ""
    obs_low: list[float] = field(default_factory=list)
    obs_high: list[float] = field(default_factory=list)
    max_steps: int = 0


@dataclass
class AdaptConfig:
    """Addition (chapter 6) and integration (chapter 7) parameters (docs/model.md §6)."""

    temp_n: int = 10  # temporary lattice n x n on which learning starts (pinned)
    stv_batch: int = 1000  # STVs collected before each grouping
    blocks: int = 30  # Model II block counting: blocks per side
    ratio: float = 0.8  # minimum-distance ratio (thesis Table 6.2: 0.5 / 0.5 / 1.0 / 0.5-1.2)
    ratio_by_actions: dict[str, float] = field(default_factory=dict)  # {"N": ratio}, wins
    target: int = 196  # addition stops at this many VQEs (14x14; Model I: 169)
    lbg_threshold: float = 0.1  # LBG: stop when relative QV movement is below this
    lbg_max_iter: int = 100
    magnification: float = 3.0  # thesis Table 6.2 "magnification rate of new points"
    merge_target: int = 169  # integration merges down to this many VQEs
    merge_min_added: int = 300  # integration starts once this many VQEs were added
    merge_stable_turns: int = 10000  # greedy action unchanged for this many turns
    merge_every: int = 10000  # turns between integration rounds (pinned)
    # Readings of what the thesis leaves open (docs/interpretations.md (adaptive methods)):
    first_scope: str = "final"  # STVs of the first stage: final (the run that entered the
    next_scope: str = "path"  # reward area) | path (every run of the path); of the next stages
    stv_point: str = "mid"  # point of an STV voted and averaged: mid | start | end
    next_filter: str = "reference"  # next stages: reference (from the temporary lattice) | none
    lbg_step: float = 1.0  # LBG: fraction of the way to the centroid per iteration, (0, 1]
    lbg_spread: float = 0.04  # LBG: split while the worst group's RMS radius exceeds this
    chunk: int = 1000  # turns per kernel chunk between controller calls
    probe: int = 4096  # sampled points of the over-integration measure (fixed seed)
    # The episodic tasks only (vqe.adapt.episodic, docs/interpretations.md "Episodic tasks"):
    grouping: str = "auto"  # auto (Model II: blocks, Model I / bait world: lbg; tasks: lbg) |
    # blocks | lbg (tasks only)
    vote: str = "mean"  # an episode's STVs count: mean (its return >= the mean return of the
    # last vote_window episodes, itself included) | terminated | all
    vote_window: int = 10  # episodes of the vote's mean, >= 1
    temp_max: int = 1000  # a task's temporary lattice: temp_n per dimension, lowered to at
    # most temp_max points in all (>= 1)


@dataclass
class StoreConfig:
    """The value store (docs/model.md §5): how an observation becomes a Q row."""

    name: str = "lattice"  # lattice | qblock | vqe | radius | addition | integration | tiles
    n: int = 10  # lattice divisions per dimension (n^D cells); VQE lattice n x n; tiles: tiles
    # per dimension of one tiling
    arrangement: str = "lattice"  # vqe: lattice | random (uniform random sites, n^D of them)
    angle: float = 0.0  # vqe: lattice rotation about the space's centre, degrees
    noise: float = 0.0  # vqe: jitter U(-noise, noise) per coordinate, in observation units
    radius: float = 0.045  # radius store: create a site when the nearest is farther than this
    memory_budget: int = 4 * 1024**3  # bytes a Q-Table may allocate (curse of dimensionality)
    tilings: int = 8  # tiles: offset tilings (Sutton & Barto 2018, 10.1: 8 on MountainCar)
    table_size: int = 4096  # tiles: rows of the hashed table (tiles3's IHT size), then collisions
    adapt: AdaptConfig = field(default_factory=AdaptConfig)


@dataclass
class LearnerConfig:
    """Q-learning and action selection (docs/model.md §4, thesis 2.4-2.5)."""

    alpha: float = 0.1  # learning rate, (0, 1]
    gamma: float = 0.9  # discount rate, [0, 1)
    epsilon: float = 0.3  # epsilon-greedy: probability of a random action, [0, 1]
    policy: str = "egreedy"  # egreedy | softmax | roulette
    temperature: float = 0.1  # softmax temperature T > 0
    q_init: float = 0.01  # initial Q values uniform in [0, q_init)


@dataclass
class BudgetConfig:
    """How long a trial runs: ``episodes`` reporting windows of ``turns`` turns each."""

    episodes: int = 20
    turns: int = 100_000
    name: str = "thesis"  # thesis | quick


@dataclass
class LauncherConfig:
    """Where trials run (the sweep driver)."""

    backend: str = "loky"  # loky (joblib, local cores) | dask | serial
    n_jobs: int = -1  # joblib workers; -1 = all cores
    address: str = ""  # dask scheduler, tcp://HOST:PORT
    progress: bool = True  # tqdm bar on stderr: points done / total, turns/s, time left
    tracking: bool = True  # log to MLflow (mlflow_uri); false: Parquet and snapshots only


@dataclass
class NNConfig:
    """One point of the ch3_nn sweep: which method, on which site set, with how many queries."""

    method: str = "brute"  # brute | kdtree | grid | lsh | ann
    arrangement: str = "uniform"  # lattice | rotated | jittered | radius | uniform (vqe.nn.sites)
    n_sites: int = 1000  # sites in the set (thesis range 10^2..10^5)
    dims: int = 2  # dimensions of the space (thesis range 2..40)
    queries: int = 1000  # query points timed per repeat
    query_kind: str = "uniform"  # uniform (in the cube) | near (about half a spacing from a site)
    repeats: int = 5  # timing repeats (at most); the median (or under min the minimum) is reported
    time_budget: float = 0.0  # seconds: repeats stop once their total reaches it (0 = off)
    angle: float = 30.0  # rotated: rotation of each coordinate plane, degrees
    jitter: float = 0.25  # jittered: half-width of the per-coordinate noise, in cell widths
    radius_scale: float = 0.5  # radius: r = radius_scale * n_sites^(-1/dims)
    step_ratio: float = 0.5  # radius: walk step = step_ratio * r (thesis: 0.025 / 0.045)
    leafsize: int = 16  # kdtree, ann: sites per leaf
    ann_eps: float = 1.0  # ann: answers at most (1 + ann_eps) x the nearest distance
    grid_cell: float = 0.0  # grid: bucket width; 0 = the grid's default (mean site spacing)
    lsh_tables: int = 16  # lsh: L hash tables
    lsh_hashes: int = 8  # lsh: K projections per table
    lsh_width: float = 4.0  # lsh: bucket width in units of the median nearest-site spacing
    lsh_fallback: str = "brute"  # lsh, no candidate collides: brute (exact scan) | none (-1)
    rss_trials: int = 0  # trials (the first ones) that also measure a build's resident memory
    # timing protocol (docs/nn.md): median (wall-clock median of the runs, resident memory in a
    # fresh child process) | min (minimum CPU time of the runs, resident memory in a child
    # forked from a warm per-worker server)
    protocol: str = "median"
    # the precision rule (docs/nn.md, "Timing protocol"): a series of builds or query batches
    # also stops once its two fastest runs agree within this relative gap (0 = off: up to
    # `repeats` runs, or `time_budget`)
    precision: float = 0.0


NN_METHODS = ("brute", "kdtree", "grid", "lsh", "ann")
NN_ARRANGEMENTS = ("lattice", "rotated", "jittered", "radius", "uniform")
NN_QUERY_KINDS = ("uniform", "near")
NN_FALLBACKS = ("brute", "none")
NN_PROTOCOLS = ("median", "min")


@dataclass
class RunConfig:
    """One sweep point: everything a trial needs, plus where records go."""

    experiment: str = "adhoc"
    budgets: dict[str, Any] = field(default_factory=dict)  # per-budget sizes (conf/config.yaml)
    env: EnvConfig = field(default_factory=EnvConfig)
    store: StoreConfig = field(default_factory=StoreConfig)
    learner: LearnerConfig = field(default_factory=LearnerConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    trials: int = 10
    seed: int = 0
    results_dir: str = "results"
    mlflow_uri: str = ""  # empty: sqlite:///<results_dir>/mlflow.db
    launcher: LauncherConfig = field(default_factory=LauncherConfig)
    nn: NNConfig = field(default_factory=NNConfig)  # chapter 3 benchmark points only


# Keys that say where or how a run executes, not what it computes: excluded from run_key.
EXECUTION_KEYS = ("results_dir", "mlflow_uri", "launcher", "budgets")


@functools.cache
def field_types() -> dict[str, Any]:
    """``{dotted key: type hint}`` of every field of the schema that is not a group
    (``store.n``: int, ``store.adapt.ratio_by_actions``: dict[str, float], ...), in order."""
    out: dict[str, Any] = {}

    def walk(cls: type, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if dataclasses.is_dataclass(hints[f.name]):
                walk(hints[f.name], f"{prefix}{f.name}.")
            else:
                out[f"{prefix}{f.name}"] = hints[f.name]

    walk(RunConfig, "")
    return out


def from_dict(data: dict) -> RunConfig:
    """Build a RunConfig from a plain (resolved) mapping, rejecting unknown keys by name."""

    def build(cls, values: dict, prefix: str):
        fields = {f.name: f for f in dataclasses.fields(cls)}
        kwargs = {}
        for key, value in values.items():
            if key not in fields:
                allowed = ", ".join(fields)
                raise ConfigError(f"unknown key {prefix}{key}: allowed keys are {allowed}")
            ftype = fields[key].type
            sub = _DATACLASSES.get(ftype if isinstance(ftype, str) else ftype.__name__)
            if sub is not None:
                if not isinstance(value, dict):
                    raise ConfigError(f"{prefix}{key} must be a mapping, got {value!r}")
                kwargs[key] = build(sub, value, f"{prefix}{key}.")
            else:
                kwargs[key] = value
        return cls(**kwargs)

    return build(RunConfig, dict(data), "")


def to_dict(cfg: RunConfig) -> dict:
    """The plain nested mapping of a RunConfig (JSON-serialisable)."""
    return dataclasses.asdict(cfg)


_DATACLASSES = {
    c.__name__: c
    for c in (EnvConfig, AdaptConfig, StoreConfig, LearnerConfig, BudgetConfig, LauncherConfig,
              NNConfig)
}
