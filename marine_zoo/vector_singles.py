"""``SinglesVectorEnv``: N single own-ship envs of a task the batched env cannot run (``Coast``'s polygons),
behind the batched env's interface, so that a mixed batch (`marine_zoo.vector_mix`) can rehearse it.

    envs = SinglesVectorEnv(4, task="Coast", autoreset_mode="same_step")
    obs, infos = envs.reset(seed=0)          # world i: OwnShipEnv(task="Coast").reset(seed=0 + i)
    obs, rewards, terminations, truncations, infos = envs.step(np.array([3, 3, 3, 3]))

It is what ``gymnasium.make_vec(..., vectorization_mode="sync")`` of the own-ship env would be, with what
`marine_zoo.vector.MarineZooVectorEnv` adds on top, so that the two stand side by side in one mix:

- **Seeding and autoreset**: ``reset(seed=s)`` seeds world i with ``s + i``; an ended world starts again from
  its own generator, at the next step (``"next_step"``, reward 0) or at once (``"same_step"``, with
  ``final_obs`` and ``final_info``), as Gymnasium's sync env does.
- **Info**: at an episode's end only, the batched env's keys (`marine_zoo.vector.END_INFO_KEYS`: ``event``,
  ``hit``, ``steps``, ``min_distance``, ``efficiency``) with ``_key`` masks, from each single env's own info.
- **Actions**: checked by the batched env's rules (`marine_zoo.vector.ActionBatch`), same messages.
- **State**: `get_state` pickles the envs (pymunk spaces pickle), so a learner's checkpoint resumes the mix
  exactly; its ``rng`` rows are the worlds' generators, as the batched env's.

Cost: a world's step is a single env's (about 250-400 us on Coast, against a few us a world in the batch),
so a mix gives such a task few worlds.
"""

from __future__ import annotations

import pickle

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marine_zoo import pcg64
from marine_zoo.own_ship import OwnShipEnv
from marine_zoo.spec import TaskSpec, get_task
from marine_zoo.validation import InputTypeError, check_non_negative_int, check_positive_int
from marine_zoo.vector import AUTORESET_MODES, END_INFO_KEYS, MAX_NUM_ENVS, VECTOR_KWARGS, ActionBatch


class SinglesVectorEnv(VectorEnv):
    """N own-ship envs of one task behind the batched env's interface (module docstring)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        task: str | TaskSpec = "Coast",
        action_type: str = "discrete",
        autoreset_mode: str = "next_step",
        **env_kwargs,
    ) -> None:
        # the batched env's settings only: a mix gives every part the same ones
        unknown = sorted(set(env_kwargs) - set(VECTOR_KWARGS), key=repr)
        if unknown:
            raise ValueError(f"unknown keyword(s) {unknown} for a batch's single envs; allowed: the batched "
                             f"env's {list(VECTOR_KWARGS)}")  # fmt: skip
        self.num_envs = check_positive_int("num_envs", num_envs)
        if self.num_envs > MAX_NUM_ENVS:
            raise ValueError(f"num_envs must be an int in 1..{MAX_NUM_ENVS}, got {num_envs!r}")
        if autoreset_mode not in AUTORESET_MODES:
            raise ValueError(f"autoreset_mode must be one of {list(AUTORESET_MODES)}, got {autoreset_mode!r}")
        self.task = get_task(task)
        self.envs = [
            OwnShipEnv(task=self.task, action_type=action_type, **env_kwargs) for _ in range(self.num_envs)
        ]
        first = self.envs[0]
        self.metadata = {**self.metadata, "autoreset_mode": AUTORESET_MODES[autoreset_mode]}
        self._same_step = autoreset_mode == "same_step"
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.symmetry = first.symmetry
        #: the batched env's checks of a batch of actions (only checked here: each single env steps its own)
        self._actions = ActionBatch(self.num_envs, action_type)
        self._command = self._actions.commands
        self._obs = np.zeros(self.observation_space.shape, self.single_observation_space.dtype)
        self._done = np.zeros(self.num_envs, dtype=bool)  # next_step mode: these start at the next step
        self._phase = "new"

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            raise ValueError(f"{type(self).__name__} starts from random starts only, got options {options!r}")
        if seed is not None:
            seed = check_non_negative_int("seed", seed)
        for i, env in enumerate(self.envs):
            self._obs[i] = env.reset(seed=None if seed is None else seed + i)[0]
        self._done[:] = False
        self._phase = "running"
        return self._obs.copy(), {}

    def step(self, actions):
        if self._phase != "running":
            raise ValueError("step() called before reset(); call reset() first")
        self._command(actions)  # every world's action checked before any world moves
        actions = np.asarray(actions)
        n = self.num_envs
        rewards, terminations, truncations = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
        ended, ends = np.zeros(n, bool), {}
        for i, env in enumerate(self.envs):
            if self._done[i]:  # next_step mode: the start that follows an end, reward 0
                self._obs[i] = env.reset()[0]
                continue
            action = int(actions[i]) if self._actions.discrete else actions[i].astype(np.float32)
            self._obs[i], rewards[i], terminations[i], truncations[i], info = env.step(action)
            if terminations[i] or truncations[i]:
                ended[i], ends[i] = True, info
        if not self._same_step:
            self._done = ended
        obs = self._obs.copy()
        if not ends:
            return obs, rewards, terminations, truncations, {}
        infos = self._end_infos(ended, ends)
        if not self._same_step:
            return obs, rewards, terminations, truncations, infos
        final = np.zeros_like(obs)
        final[ended] = obs[ended]
        for i in ends:
            self._obs[i] = obs[i] = self.envs[i].reset()[0]
        infos = {"final_obs": final, "_final_obs": ended, "final_info": infos, "_final_info": ended.copy()}
        return obs, rewards, terminations, truncations, infos

    def _end_infos(self, ended: np.ndarray, ends: dict) -> dict:
        """The batched env's end infos (`END_INFO_KEYS`) of the worlds in ``ends`` (index -> single info)."""
        n = self.num_envs
        infos = {
            "event": np.full(n, None, dtype=object),
            "hit": np.full(n, None, dtype=object),
            "steps": np.zeros(n, dtype=np.int64),
            "min_distance": np.full(n, np.inf),
            "efficiency": np.zeros(n),
        }
        for i, info in ends.items():
            for key, values in infos.items():
                values[i] = info[key]
        return {**infos, **{f"_{k}": ended.copy() for k in END_INFO_KEYS}}

    def get_state(self) -> dict:
        """The envs, pickled into a uint8 array (``arrays["envs"]``), with the next-step mask and the worlds'
        generator rows (``rng``, `marine_zoo.pcg64` rows as the batched env's)."""
        blob = pickle.dumps(self.envs, protocol=pickle.HIGHEST_PROTOCOL)
        return {
            "arrays": {"envs": np.frombuffer(blob, dtype=np.uint8).copy(), "done": self._done.copy()},
            "rng": np.stack([pcg64.from_state(e.par.np_random.bit_generator.state) for e in self.envs]),
        }

    def set_state(self, state: dict) -> None:
        """Put back a `get_state` of envs of the same task and number; a ValueError names what differs.
        A state is trusted data, as a torch checkpoint is: it is unpickled."""
        arrays, rng = state["arrays"], np.asarray(state["rng"])
        if "envs" not in arrays:
            raise ValueError(f"state holds no single envs (arrays {sorted(arrays)}); get_state of a "
                             f"{type(self).__name__} has 'envs'")  # fmt: skip
        if len(rng) != self.num_envs:
            raise ValueError(f"state holds {len(rng)} worlds' generators; these singles are {self.num_envs}")
        envs = pickle.loads(np.asarray(arrays["envs"], dtype=np.uint8).tobytes())
        if not isinstance(envs, list) or not all(isinstance(e, OwnShipEnv) for e in envs):
            raise InputTypeError("state 'envs' does not hold a list of OwnShipEnv")
        names = sorted({e.par.task.name for e in envs})
        if len(envs) != self.num_envs or names != [self.task.name]:
            raise ValueError(f"state holds {len(envs)} envs of task {names}; these are {self.num_envs} of "
                             f"{self.task.name!r}")  # fmt: skip
        for env, row in zip(envs, rng, strict=True):
            env.par.np_random.bit_generator.state = pcg64.to_state(row)
        self.envs = envs
        self._done = np.asarray(arrays["done"], dtype=bool).copy()
        self._phase = "running"  # the next step writes every world's observation anew

    def close_extras(self, **kwargs) -> None:
        for env in self.envs:
            env.close()
        self._phase = "closed"
