"""``MixedVectorEnv``: the batched envs of several tasks side by side as one Gymnasium ``VectorEnv``, so that
one learner trains on worlds of different tasks at once (the curriculum's rehearsal, docs/curriculum.md,
"Retention").

    envs = marine_zoo.mixed_vector_env({"A": 8, "D": 24}, autoreset_mode="same_step")
    obs, infos = envs.reset(seed=0)                  # worlds 0..7 run Task A, worlds 8..31 Task D
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

Each part is its task's own `marine_zoo.vector.MarineZooVectorEnv`, built with the same keywords, so its
worlds are exactly that env's: after ``reset(seed=s)`` the part at worlds ``o .. o + n - 1`` is the task's
batched env of ``n`` worlds reset with seed ``s + o`` (the batched env seeds its world i with ``s + i``, so
world i of the mix starts from seed ``s + i`` too), step for step (tests/test_vector_mix.py). The parts
must have the same observation and action spaces; with the same settings every task has them (the spaces
depend on the observation and action types only), so do their mirror symmetries.

A task the batched env refuses (``Coast``: polygons) runs its worlds as single own-ship envs
(`marine_zoo.vector_singles.SinglesVectorEnv`: the same seeding, autoreset and end infos), at a single
env's cost a world-step (a few hundred us on Coast): give it few worlds.

- **Reset**: random starts only; start scenarios in a task's own batched env (``envs.parts[task]``).
- **Info**: the parts' infos joined along the worlds; where one part's step has a key that another's lacks,
  that part's worlds are filled with zeros, None and False masks (Gymnasium's layout).
- **State**: `get_state` / `set_state` hold every part's (a learner's checkpoint resumes a mixed batch as a
  single one).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marine_zoo.spec import TaskSpec, get_task
from marine_zoo.validation import InputTypeError, check_non_negative_int
from marine_zoo.vector import MAX_NUM_ENVS, MarineZooVectorEnv
from marine_zoo.vector_singles import SinglesVectorEnv


class MixedVectorEnv(VectorEnv):
    """The batched envs of several tasks as one batch (module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, worlds: Mapping[str | TaskSpec, int], **env_kwargs) -> None:
        if not isinstance(worlds, Mapping) or not worlds:
            raise InputTypeError(f"worlds must be a dict of task -> number of worlds, got {worlds!r}")
        clash = sorted({"task", "num_envs"} & set(env_kwargs))
        if clash:
            raise ValueError(f"{clash}: the mix's worlds give each part's task and number of worlds")
        #: each task's batched env, and the worlds of the mix it holds, in the order given
        self.parts: dict[str, MarineZooVectorEnv | SinglesVectorEnv] = {}
        self.slices: dict[str, slice] = {}
        start = 0
        for task, n in worlds.items():
            try:
                env = _part(n, task, env_kwargs)
            except ValueError as e:  # InputTypeError too
                raise type(e)(f"worlds[{task!r}]: {e}") from None
            name = env.task.name
            if name in self.parts:
                raise ValueError(f"worlds names task {name!r} twice")
            self.parts[name], self.slices[name] = env, slice(start, start + env.num_envs)
            start += env.num_envs
        self.num_envs = start
        if self.num_envs > MAX_NUM_ENVS:
            raise ValueError(f"the mix holds {self.num_envs} worlds; at most {MAX_NUM_ENVS}")
        first_name, first = next(iter(self.parts.items()))
        for name, env in self.parts.items():
            for what in ("single_observation_space", "single_action_space"):
                if getattr(env, what) != getattr(first, what):
                    raise ValueError(
                        f"task {name!r}'s {what} {getattr(env, what)} differs from task {first_name!r}'s "
                        f"{getattr(first, what)}: one learner cannot act in both"
                    )
        self.single_observation_space = first.single_observation_space
        self.single_action_space = first.single_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": first.metadata["autoreset_mode"]}
        #: the parts' mirror (the same observation and action types: the same mirror), for mirror_augment
        self.symmetry = first.symmetry

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options is not None and not isinstance(options, Mapping):
            raise InputTypeError(f"reset options must be a dict, got {options!r}")
        if options:  # a part's scenarios would be a slice of the list, and a refused one half a reset
            raise ValueError(
                f"a mixed batch starts from random starts only, got reset options {sorted(options)}; start "
                "scenarios in a task's own batched env (envs.parts[task])"
            )
        if seed is not None:
            seed = check_non_negative_int("seed", seed)
        observations = [
            env.reset(seed=None if seed is None else seed + self.slices[name].start)[0]
            for name, env in self.parts.items()
        ]
        return np.concatenate(observations), {}

    def step(self, actions):
        actions = self._actions(actions)
        results = [env.step(actions[self.slices[name]]) for name, env in self.parts.items()]
        obs, rewards, terminations, truncations = (np.concatenate(r) for r in list(zip(*results))[:4])
        sizes = [env.num_envs for env in self.parts.values()]
        return obs, rewards, terminations, truncations, _join([r[4] for r in results], sizes)

    def _actions(self, actions) -> np.ndarray:
        """The batch of actions as an array, every part's share checked by that part's own rules before
        any world moves (a refused step leaves every world as it was), or a ValueError naming the worlds."""
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged nesting
            a = np.asarray(None)
        if a.shape[:1] != (self.num_envs,):
            raise ValueError(f"actions must hold one action per world ({self.num_envs} rows), got shape "
                             f"{a.shape}")  # fmt: skip
        for name, env in self.parts.items():
            part = self.slices[name]
            try:
                env._command(a[part])
            except ValueError as e:  # InputTypeError too
                raise type(e)(f"actions[{part.start}:{part.stop}] (task {name!r}): {e}") from None
        return a

    def get_state(self) -> dict:
        """Every part's state (`MarineZooVectorEnv.get_state`): its arrays under ``"<task>.<name>"`` and the
        worlds' generator rows in the mix's order, so that `set_state` puts the mix back where it was."""
        states = {name: env.get_state() for name, env in self.parts.items()}
        arrays = {f"{name}.{k}": v for name, state in states.items() for k, v in state["arrays"].items()}
        return {"arrays": arrays, "rng": np.concatenate([state["rng"] for state in states.values()])}

    def set_state(self, state: dict) -> None:
        """Put back a `get_state` of a mix of the same tasks and worlds; a ValueError names what differs."""
        arrays, rng = state["arrays"], np.asarray(state["rng"])
        if len(rng) != self.num_envs:
            raise ValueError(f"state 'rng' has {len(rng)} worlds' generators; this mix has {self.num_envs}")
        for name, env in self.parts.items():
            prefix = f"{name}."
            mine = {k[len(prefix) :]: v for k, v in arrays.items() if k.startswith(prefix)}
            if not mine:
                raise ValueError(
                    f"state holds no worlds of task {name!r}; this mix's tasks are {list(self.parts)}"
                )
            env.set_state({"arrays": mine, "rng": rng[self.slices[name]]})

    def close_extras(self, **kwargs) -> None:
        for env in self.parts.values():
            env.close()


def _part(n: int, task: str | TaskSpec, env_kwargs: dict) -> MarineZooVectorEnv | SinglesVectorEnv:
    """The ``n`` worlds of ``task``: its batched env, or single envs where the batched env cannot run it."""
    batched = get_task(task).batch_refusal() is None
    return (MarineZooVectorEnv if batched else SinglesVectorEnv)(n, task=task, **env_kwargs)


def _join(infos: list[dict], sizes: list[int]) -> dict:
    """The parts' infos as one batch's: each key's arrays joined along the worlds (nested dicts too,
    ``final_info``); a part without the key gets zeros, None or False for its worlds."""
    joined = {}
    for key in dict.fromkeys(k for info in infos for k in info):
        values = [info.get(key) for info in infos]
        like = next(v for v in values if v is not None)
        if isinstance(like, Mapping):
            joined[key] = _join([v or {} for v in values], sizes)
            continue
        blank = None if like.dtype == object else 0
        joined[key] = np.concatenate([
            np.full((n, *like.shape[1:]), blank, dtype=like.dtype) if v is None else v
            for v, n in zip(values, sizes, strict=True)
        ])  # fmt: skip
    return joined


def mixed_vector_env(worlds: Mapping[str | TaskSpec, int], **env_kwargs) -> MixedVectorEnv:
    """Worlds of several tasks in one batch: ``worlds`` maps each task to its number of worlds
    (`MixedVectorEnv`; ``env_kwargs`` as `marine_zoo.vector_env`'s, for every part)."""
    return MixedVectorEnv(worlds, **env_kwargs)
