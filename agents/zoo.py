"""The model zoo: small trained policies shipped with the package, and their index (docs/zoo.md).

>>> from agents import pretrained
>>> policy = pretrained("D")                  # a DQNAgent, weights only (no replay)
>>> policy.predict(obs, deterministic=True)

`agents.pretrained` (in `agents.dqn`, which this index-only module does not import) loads a policy;
every checkpoint loader resolves ``zoo:NAME`` through `weights`. The weights are ``agents/zoo/NAME.pt``
(package data); ``agents/zoo/zoo.json`` is the index: per name its task, observation type, reward, preset,
seed, steps, the command that trained it, its documented scores beside the planner's and the straight
policy's on the same evaluation seeds, and its 40-episode check. The index is read without torch, so that
the command line can resolve ``zoo:NAME`` and list the zoo quickly; `benchmarks/train_zoo.py` re-trains the
whole zoo and writes it.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from marine_zoo.fileio import read_json

#: where the shipped weights and their index live (a data folder beside this module, not a package)
ZOO_DIR = Path(__file__).with_name("zoo")
INDEX_NAME = "zoo.json"
FORMAT = "marine-zoo-zoo/1"
#: what a command-line checkpoint argument starts with to name a zoo policy: ``zoo:D``
PREFIX = "zoo:"
#: the scores every entry documents, each an estimate {value, lo, hi} per policy
SCORES = ("success_rate", "efficiency", "goal_time")
#: the policies every entry's scores are given for: the zoo's own, then the references on the same seeds
SCORED = ("policy", "planner", "straight")
#: episodes of an entry's ``check``: the policy's scores on seeds 0..CHECK_EPISODES-1, what a quick
#: re-evaluation (tests/test_zoo.py) is held to, like against like
CHECK_EPISODES = 40


@cache
def index(folder: Path = ZOO_DIR) -> dict:
    """The zoo's index, ``folder``/zoo.json: {"format", "evaluation": {...}, "policies": {name: entry}}."""
    data = read_json(folder / INDEX_NAME, "zoo index")
    if data.get("format") != FORMAT:
        raise ValueError(f"{str(folder / INDEX_NAME)!r} is not a zoo index of format {FORMAT!r}")
    return data


def names() -> tuple[str, ...]:
    """The names of the shipped policies, in the index's order."""
    return tuple(index()["policies"])


def entry(name: str) -> dict:
    """The index entry of ``name``; an unknown name raises a ValueError listing the shipped ones."""
    policies = index()["policies"]
    if name not in policies:
        raise ValueError(f"unknown pretrained policy {name!r}; allowed: {', '.join(policies)}")
    return policies[name]


def weights(name: str) -> Path:
    """The checkpoint file of ``name``."""
    return ZOO_DIR / entry(name)["file"]


def trained_on(name: str) -> dict:
    """``task``, ``obs`` and ``reward`` of ``name``, as `curriculum.rundir.trained_on` gives them for a
    run directory, so that commands set up the env the policy was trained in."""
    e = entry(name)
    return {key: e[key] for key in ("task", "obs", "reward")}
