"""One-file checkpoints: atomic writes, space descriptions, and finding the checkpoint of a run dir.

A checkpoint is a dict of tensors, numbers, strings and lists saved with ``torch.save`` and read back
with ``weights_only=True`` (no pickled code). Spaces are stored as plain descriptions so that loading
never needs the env and a mismatch can be named field by field.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

FORMAT = "marine-zoo-dqn/1"
RESUME_NAME = "checkpoint.pt"  # the latest state of a run, replay included, for resuming
FINAL_NAME = "final.pt"  # the trained agent at the end of a run, without replay


def atomic_write(path: str | Path, write) -> None:
    """Call ``write(file_object)`` on a temp file in ``path``'s directory, then rename it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes files private; a run's files are ordinary ones
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def save(path: str | Path, payload: dict) -> None:
    atomic_write(path, lambda f: torch.save({"format": FORMAT, **payload}, f))


def load(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {str(path)!r}")
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} is not a marine-zoo DQN checkpoint (format {FORMAT!r})")
    return payload


def write_json(path: str | Path, data) -> None:
    atomic_write(path, lambda f: f.write((json.dumps(data, indent=2, sort_keys=True) + "\n").encode()))


def resolve(path: str | Path) -> Path:
    """A checkpoint file, or a run directory (its final.pt, else its checkpoint.pt)."""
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
