"""One-file checkpoints: the record, space descriptions, and finding the checkpoint of a run dir.

A checkpoint is a :class:`Checkpoint` record: ``state_dict()``s, tensors, numbers, strings and lists,
saved as a dict with ``torch.save`` and read back with ``weights_only=True`` (no pickled code). The record's
fields are the file's schema, written once. Spaces are stored as plain descriptions so that loading never
needs the env and a mismatch can be named field by field.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, is_dataclass
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

from agents import zoo
from marine_zoo.fileio import atomic_write

FORMAT = "marine-zoo-dqn/1"
RESUME_NAME = "checkpoint.pt"  # the latest state of a run, replay included, for resuming
FINAL_NAME = "final.pt"  # the trained agent at the end of a run, without replay


@dataclass
class Counters:
    """The learner's counters: env steps, finished episodes, updates, and its action-source totals."""

    step: int
    episode: int
    updates: int
    transfer: int
    explore: int
    exploit: int
    disagree: int


@dataclass
class EpisodeRecord:
    """The episode in progress, enough to replay it after a load (see ``DQNAgent._resume_episode``)."""

    seed: int | None
    actions: torch.Tensor  # int64, one per step so far
    ret: float
    counts: list[int]  # per action source, then disagreements (``agents.dqn.COUNTERS``)
    loss_sum: torch.Tensor | None
    loss_n: int
    obs: torch.Tensor | None  # the env's observation at the save, to check the replay against


@dataclass
class Checkpoint:
    """Everything a checkpoint file holds. ``expert`` is None without one; ``replay`` is None when the
    file was saved without it (``include_replay=False``)."""

    config: dict  # DQNConfig.to_dict()
    seed: int
    transfer: dict  # TransferConfig.to_dict()
    schedule: dict  # BeliefSchedule.to_dict()
    observation_space: dict  # describe_space()
    action_space: dict
    q_net: dict  # state_dict()s from here on
    target_net: dict | None  # None in a policy file (`DQNAgent.save_policy`), as is optimizer
    optimizer: dict | None
    expert: dict | None
    counters: Counters
    rng: dict  # the numpy Generator's bit_generator.state
    episode_in_progress: EpisodeRecord
    replay: dict | None
    #: pqn: the batched env's worlds and episodes at the last round boundary (`agents.pqn`); None for dqn
    rollout: dict | None = None
    #: the wall seconds its learning loops have run up to this save, over every resume (`RunShell`)
    train_seconds: float = 0.0


#: the fields of Checkpoint that are records themselves
_RECORDS = {"counters": Counters, "episode_in_progress": EpisodeRecord}


def save(path: str | Path, record: Checkpoint) -> None:
    # asdict() on the whole record would deep-copy every tensor (the replay: tens of MB), so only the
    # small nested records go through it
    payload = {f.name: getattr(record, f.name) for f in fields(record)}
    payload.update({k: asdict(v) for k, v in payload.items() if is_dataclass(v)})
    atomic_write(path, lambda f: torch.save({"format": FORMAT, **payload}, f))


def load(path: str | Path) -> Checkpoint:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {str(path)!r}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a damaged file fails in torch with any of EOFError, RuntimeError, KeyError, ...
        detail = (str(e).strip().splitlines() or [""])[0][:120]
        raise ValueError(
            f"{str(path)!r} is not a readable checkpoint: the file is truncated or damaged "
            f"({type(e).__name__}{': ' + detail if detail else ''})"
        ) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} is not a marine-zoo DQN checkpoint (format {FORMAT!r})")
    payload = {k: v for k, v in payload.items() if k != "format"}
    payload.setdefault("rollout", None)  # files written before PQN have no such field
    payload.setdefault("train_seconds", 0.0)  # nor files written before the wall time was kept
    _check_fields(path, "checkpoint", Checkpoint, payload)
    for name, cls in _RECORDS.items():
        _check_fields(path, name, cls, payload[name])
        payload[name] = cls(**payload[name])
    return Checkpoint(**payload)


def _check_fields(path: Path, what: str, cls, data) -> None:
    names = {f.name for f in fields(cls)}
    if not isinstance(data, dict) or set(data) != names:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ValueError(
            f"{str(path)!r} is not a checkpoint of this version: its {what} holds {got}, "
            f"expected {sorted(names)}"
        )


def resolve(path: str | Path) -> Path:
    """A checkpoint file, a run directory (its final.pt, else its checkpoint.pt), or ``zoo:NAME``, a policy
    shipped with the package (`agents.zoo`)."""
    if isinstance(path, str) and path.startswith(zoo.PREFIX):
        return zoo.weights(path.removeprefix(zoo.PREFIX))
    path = Path(path)
    if path.is_dir():
        for name in (FINAL_NAME, RESUME_NAME):
            if (path / name).is_file():
                return path / name
        raise FileNotFoundError(f"run directory {str(path)!r} holds neither {FINAL_NAME} nor {RESUME_NAME}")
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint or run directory at {str(path)!r}")
    return path


def describe_space(space: spaces.Space) -> dict:
    """A plain description of a Box or Discrete space, comparable with ``==``."""
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "shape": list(space.shape),
            "dtype": str(space.dtype),
            "low": torch.from_numpy(np.array(space.low, dtype=np.float64)),
            "high": torch.from_numpy(np.array(space.high, dtype=np.float64)),
        }
    raise ValueError(f"only Box and Discrete spaces can be stored, got {space!r}")


def space_from_description(d: dict) -> spaces.Space:
    if d["type"] == "Discrete":
        return spaces.Discrete(d["n"], start=d["start"])
    dtype = np.dtype(d["dtype"])
    return spaces.Box(
        d["low"].numpy().astype(dtype), d["high"].numpy().astype(dtype), tuple(d["shape"]), dtype
    )


def space_mismatch(what: str, stored: dict, actual: spaces.Space) -> str | None:
    """None when the spaces agree, else a sentence saying which field differs."""
    other = describe_space(actual)
    for key in ("type", "n", "start", "shape", "dtype"):
        if stored.get(key) != other.get(key):
            return f"{what} {key} differs: checkpoint has {stored.get(key)!r}, env has {other.get(key)!r}"
    if stored["type"] == "Box":
        for key in ("low", "high"):
            if not torch.equal(stored[key], other[key]):
                return f"{what} bounds ({key}) differ between the checkpoint and the env"
    return None
