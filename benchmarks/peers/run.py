"""The peers' side of ``make peers``: tabular Q-learning on MountainCar-v0 as the field runs it,
timed and with its learning curve, written to ``results/peers.json``.

Run in its own venv (``.venv-peers``, made by ``make peers`` from
``benchmarks/peers/requirements.txt``; benchmarks/peers/README.md), never in the project's:

- ``mushroom_qlearning``: MushroomRL 1.10.2's ``QLearning`` with ``EpsGreedy`` and constant
  ``Parameter`` learning rate, over one 20 x 20 ``Tiles`` tiling of the observation space (a
  state preprocessor: observation -> tile index), in MushroomRL's ``Core`` on its ``Gym``
  wrapper of gym 0.24.1's ``MountainCar-v0`` (horizon 200, as Gymnasium's time limit).
- ``plain_gymnasium``: the loop every tutorial hand-rolls: ``gymnasium.make("MountainCar-v0")``,
  a 20 x 20 uniform grid over the observation space (``np.digitize``), a numpy Q array,
  epsilon-greedy with ``np.argmax``.

Both learn with the same settings (``SETTINGS``: alpha 0.1, gamma 0.99, epsilon 0.1, Q values
starting at 0, no bootstrap from a terminal state, bootstrap at the time limit). For each peer:
``steps_per_s``, the median of ``--repeats`` timed runs of ``--steps`` learning steps (a fresh
agent each), and ``curve``: the return, length and termination of each of ``--episodes``
episodes of one learning run. A peer that cannot be imported here is recorded as
``{"available": false, "reason": ...}``: nothing is measured or drawn for it.

Usage: ``.venv-peers/bin/python benchmarks/peers/run.py --out results/peers.json``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import statistics
import sys
import time
import types
from pathlib import Path

SETTINGS = {"alpha": 0.1, "gamma": 0.99, "epsilon": 0.1, "q_init": 0.0, "tiles": [20, 20],
            "env": "MountainCar-v0", "horizon": 200}


# ---------------------------------------------------------------- MushroomRL
def import_mushroom() -> tuple[types.SimpleNamespace, str]:
    """MushroomRL's pieces QLearning over Tiles needs, and how torch was found.

    mushroom-rl imports torch at module level in ``mushroom_rl.core.serialization`` (to save
    torch tensors; never called here) and in its deep-RL and linear-approximator modules,
    which the package ``__init__`` files of ``mushroom_rl.algorithms`` (and ``.value``,
    ``.value.td``), ``mushroom_rl.policy`` and ``mushroom_rl.features`` import. When torch is
    not installed (the peers' venv leaves it out: benchmarks/peers/README.md), an empty module
    stands in for ``import torch`` and those ``__init__`` files are skipped (the packages are
    made with their paths only, and ``TD`` put where ``q_learning`` imports it from), so
    MushroomRL's own QLearning, EpsGreedy, Parameter, Table, Tiles, Core and Gym code runs,
    unchanged."""
    try:
        import torch  # noqa: F401

        how = f"torch {torch.__version__} installed"
    except ImportError:
        sys.modules["torch"] = types.ModuleType("torch")
        try:
            import mushroom_rl
        except ImportError:  # no mushroom here: leave no stand-in behind (scipy, pandas and
            del sys.modules["torch"]  # others test ``"torch" in sys.modules``)
            raise

        root = Path(mushroom_rl.__file__).parent
        for name in ("algorithms", "algorithms.value", "algorithms.value.td", "policy",
                     "features"):
            module = types.ModuleType(f"mushroom_rl.{name}")
            module.__path__ = [str(root.joinpath(*name.split(".")))]
            sys.modules[module.__name__] = module
        # what q_learning.py takes from its package's __init__
        sys.modules["mushroom_rl.algorithms.value.td"].TD = importlib.import_module(
            "mushroom_rl.algorithms.value.td.td").TD
        how = ("torch not installed: an empty module stands in for its import, the package "
               "__init__ files of mushroom_rl.algorithms, .algorithms.value, "
               ".algorithms.value.td, mushroom_rl.policy and mushroom_rl.features skipped")
    import mushroom_rl

    ns = types.SimpleNamespace(
        version=mushroom_rl.__version__,
        QLearning=importlib.import_module("mushroom_rl.algorithms.value.td.q_learning").QLearning,
        EpsGreedy=importlib.import_module("mushroom_rl.policy.td_policy").EpsGreedy,
        Parameter=importlib.import_module("mushroom_rl.utils.parameters").Parameter,
        Tiles=importlib.import_module("mushroom_rl.features.tiles").Tiles,
        Core=importlib.import_module("mushroom_rl.core").Core,
        MDPInfo=importlib.import_module("mushroom_rl.core").MDPInfo,
        Gym=importlib.import_module("mushroom_rl.environments.gym_env").Gym,
        Discrete=importlib.import_module("mushroom_rl.utils.spaces").Discrete,
    )
    return ns, how


class TileIndex:
    """A MushroomRL state preprocessor: observation -> [index of its tile] in one ``Tiles``
    tiling (the top edge of the box, which Tiles leaves out, goes to the last tile)."""

    def __init__(self, tiles, low, high):
        import numpy as np

        self.tiles = tiles
        self.top = np.nextafter(high, -np.inf)
        self.low = low

    def __call__(self, obs):
        import numpy as np

        return np.array([self.tiles(np.clip(obs, self.low, self.top))])


def mushroom_agent(m, seed: int):
    """MushroomRL's Core with QLearning over a 20 x 20 Tiles table on MountainCar-v0, seeded
    (gym's env through its first reset, MushroomRL's EpsGreedy through numpy's global stream)."""
    import numpy as np

    np.random.seed(seed)
    mdp = m.Gym(SETTINGS["env"], horizon=SETTINGS["horizon"], gamma=SETTINGS["gamma"])
    mdp.env.reset(seed=seed)
    low, high = mdp.info.observation_space.low, mdp.info.observation_space.high
    tiles = m.Tiles([[float(a), float(b)] for a, b in zip(low, high, strict=True)],
                    SETTINGS["tiles"])
    info = m.MDPInfo(m.Discrete(tiles.size), mdp.info.action_space, mdp.info.gamma,
                     mdp.info.horizon)
    policy = m.EpsGreedy(epsilon=m.Parameter(SETTINGS["epsilon"]))
    agent = m.QLearning(info, policy, m.Parameter(SETTINGS["alpha"]))
    agent.add_preprocessor(TileIndex(tiles, low, high))
    return agent, mdp


def mushroom_rate(m, steps: int, seed: int) -> float:
    """Learning steps per second of one fresh MushroomRL agent over ``steps`` steps."""
    agent, mdp = mushroom_agent(m, seed)
    core = m.Core(agent, mdp)
    start = time.perf_counter()
    core.learn(n_steps=steps, n_steps_per_fit=1, quiet=True)
    return steps / (time.perf_counter() - start)


def mushroom_curve(m, episodes: int, seed: int) -> dict:
    """Return, steps and termination of each episode of one MushroomRL learning run."""
    agent, mdp = mushroom_agent(m, seed)
    curve = {"returns": [], "steps": [], "terminated": []}
    acc = {"ret": 0.0, "n": 0}

    def on_step(samples):
        _, _, reward, _, absorbing, last = samples[0]
        acc["ret"] += float(reward)
        acc["n"] += 1
        if last:
            curve["returns"].append(acc["ret"])
            curve["steps"].append(acc["n"])
            curve["terminated"].append(bool(absorbing))
            acc["ret"], acc["n"] = 0.0, 0

    core = m.Core(agent, mdp, callback_step=on_step)
    start = time.perf_counter()
    core.learn(n_episodes=episodes, n_steps_per_fit=1, quiet=True)
    curve["seconds"] = time.perf_counter() - start
    return curve


# ---------------------------------------------------------------- plain gymnasium
class PlainQ:
    """The tutorial's tabular Q-learner: a uniform 20 x 20 grid over the observation space
    (``np.digitize`` on the inner edges), a numpy Q array, epsilon-greedy, one update a step."""

    def __init__(self, env, seed: int):
        import numpy as np

        self.np = np
        low, high = env.observation_space.low, env.observation_space.high
        nx, ny = SETTINGS["tiles"]
        self.edges = [np.linspace(low[0], high[0], nx + 1)[1:-1],
                      np.linspace(low[1], high[1], ny + 1)[1:-1]]
        self.q = np.full((nx, ny, env.action_space.n), SETTINGS["q_init"])
        self.rng = np.random.default_rng(seed)
        self.n_actions = env.action_space.n

    def cell(self, obs):
        np = self.np
        return (int(np.digitize(obs[0], self.edges[0])), int(np.digitize(obs[1], self.edges[1])))

    def act(self, s):
        if self.rng.random() < SETTINGS["epsilon"]:
            return int(self.rng.integers(self.n_actions))
        return int(self.np.argmax(self.q[s]))

    def update(self, s, a, r, s2, terminated):
        target = r if terminated else r + SETTINGS["gamma"] * self.np.max(self.q[s2])
        self.q[s + (a,)] += SETTINGS["alpha"] * (target - self.q[s + (a,)])


def plain_run(steps: int | None, episodes: int | None, seed: int) -> dict:
    """One plain-gymnasium learning run of ``steps`` steps or ``episodes`` episodes: its
    seconds and per-episode return, steps and termination."""
    import gymnasium as gym

    env = gym.make(SETTINGS["env"])
    agent = PlainQ(env, seed)
    obs, _ = env.reset(seed=seed)
    s = agent.cell(obs)
    curve = {"returns": [], "steps": [], "terminated": []}
    ret, n, total = 0.0, 0, 0
    start = time.perf_counter()
    while (steps is None or total < steps) and (episodes is None
                                                 or len(curve["returns"]) < episodes):
        a = agent.act(s)
        obs, r, terminated, truncated, _ = env.step(a)
        s2 = agent.cell(obs)
        agent.update(s, a, r, s2, terminated)
        s = s2
        ret += r
        n += 1
        total += 1
        if terminated or truncated:
            curve["returns"].append(ret)
            curve["steps"].append(n)
            curve["terminated"].append(bool(terminated))
            ret, n = 0.0, 0
            obs, _ = env.reset()
            s = agent.cell(obs)
    curve["seconds"] = time.perf_counter() - start
    curve["total_steps"] = total
    return curve


# ---------------------------------------------------------------- driver
def measure(name: str, rate, curve, args) -> dict:
    """A peer's entry: the median of ``args.repeats`` rates, the runs, and its curve."""
    runs = [rate(args.steps, args.seed + k) for k in range(args.repeats)]
    print(f"{name:20s} {statistics.median(runs):10.0f} steps/s (median of {len(runs)})",
          flush=True)
    out = {"available": True, "steps_per_s": statistics.median(runs), "runs": runs}
    if args.episodes > 0:
        out["curve"] = curve(args.episodes, args.seed)
        print(f"{name:20s} curve: {args.episodes} episodes in {out['curve']['seconds']:.1f} s, "
              f"{sum(out['curve']['terminated'])} reached the goal", flush=True)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/peers.json")
    ap.add_argument("--steps", type=int, default=20_000, help="learning steps a timed run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=1000, help="episodes of the curve (0: none)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    peers = {}
    try:
        m, how = import_mushroom()
    except Exception as err:  # noqa: BLE001 - any failure to import is reported, not measured
        print(f"mushroom_qlearning: cannot be imported here ({type(err).__name__}: {err}); "
              "left out", flush=True)
        peers["mushroom_qlearning"] = {"available": False,
                                       "reason": f"{type(err).__name__}: {err}"}
    else:
        peers["mushroom_qlearning"] = {
            **measure("mushroom_qlearning", lambda s, seed: mushroom_rate(m, s, seed),
                      lambda e, seed: mushroom_curve(m, e, seed), args),
            "version": m.version, "torch": how}
    try:
        import gymnasium
        import numpy
    except ImportError as err:
        print(f"plain_gymnasium: cannot be imported here ({err}); left out", flush=True)
        peers["plain_gymnasium"] = {"available": False, "reason": str(err)}
    else:
        peers["plain_gymnasium"] = {
            **measure("plain_gymnasium", _plain_rate, lambda e, seed: plain_run(None, e, seed),
                      args),
            "version": gymnasium.__version__, "numpy": numpy.__version__}
    result = {"date": time.strftime("%Y-%m-%d %H:%M"), "settings": SETTINGS,
              "steps": args.steps, "repeats": args.repeats, "episodes": args.episodes,
              "seed": args.seed, "python": sys.version.split()[0],
              "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "load_average": os.getloadavg()},
              "peers": peers}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1) + "\n")
    tmp.replace(out)
    print(f"wrote {out}")
    return 0


def _plain_rate(steps: int, seed: int) -> float:
    """Learning steps per second of one plain-gymnasium run of ``steps`` steps."""
    run = plain_run(steps, None, seed)
    return run["total_steps"] / run["seconds"]


if __name__ == "__main__":
    raise SystemExit(main())
