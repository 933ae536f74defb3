"""``MarineZooVectorEnv``: N worlds of one task in numpy arrays, stepped together by compiled loops: a
Gymnasium ``VectorEnv`` of the own ship.

    envs = marine_zoo.vector_env(task="D", num_envs=1024)
    # or: gymnasium.make_vec("marine_zoo/TaskD-v0", num_envs=1024)
    obs, infos = envs.reset(seed=0)                  # (1024, 44) float32
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

Each sub-env is the own-ship env (`marine_zoo.OwnShipEnv`) of the task: the same observation and action
spaces, rewards, events and step limit. Every rule (dynamics, reflection, contacts, events, rewards,
observations) is the one function of `marine_zoo.rules`, `marine_zoo.rewards` and the observation type
that the single env calls, here compiled by numba inside the loops of `marine_zoo.kernels`; so from the
same placements (``reset(options={"scenarios": [...]})``) the batch equals N single envs step for step
(tests/test_vector.py, every task).

The world procedures themselves (start, motion and boundary, contacts and events, the kinematics rows) are
those the single env's circle worlds step through (`marine_zoo.kernels`: `_start_ships`, `_move_ship`,
`_outcome`, `_observe`); what the batch adds is the loop over N worlds, their counters and autoresets.

- **Tasks**: ships and circle obstacles with ``constant`` traffic (`TaskSpec.batch_refusal`): A-D, their
  Large twins, Empty and Encounters (`marine_zoo.spec.BATCHED_TASKS`), or a `TaskSpec` like them. Not
  ``Coast`` (polygons), ``Imazu`` (scenarios) or other behaviours. An encounter task's starts (1 to
  ``n_targets`` targets in COLREG situations, `marine_zoo.encounters`) are drawn in Python by the single
  env's own procedure from world i's generator, then stepped by the compiled loops like any other world: a
  world holds ``n_targets`` target slots and a start with fewer leaves the rest empty (radius 0).
- **Observation**: ``kinematics`` (``obs_options`` as the single env's), batched: ``(num_envs, 8 + 9 K)``;
  or ``pixels`` (the ``fast`` pipeline, `marine_zoo.pixel_stacks`): ``(num_envs, frame_stack, 84, 84)``
  uint8, the frames drawn by the single env's routine and stacked as the own-ship env stacks them. A pixel
  batch made with ``kinematics_view={...}`` (kinematics ``obs_options``; ``{}`` for the defaults) observes
  every world that way too, read by ``kinematics_rows()``: what an expert that reads kinematics sees of the
  worlds a pixel learner steers (`agents.transfer`, "experts across observations").
- **Action**: ``discrete`` (a ``(num_envs,)`` int array) or ``continuous`` (``(num_envs, 2)``).
- **Reward**: ``typical`` or ``enhanced`` (without its COLREG term).
- **Random starts**: each world draws from a generator of its own: ``reset(seed=s)`` seeds world i as
  ``np.random.default_rng(s + i)``, as Gymnasium's ``SyncVectorEnv`` seeds its env i, and every autoreset
  of world i goes on in world i's stream (``reset()`` on a batch never seeded: fresh entropy per world).
  The start is the single env's own procedure (`marine_zoo.kernels`, drawing numpy's PCG64 numbers through
  `marine_zoo.pcg64`), so from a seed the batch's observations, rewards, terminations and truncations are
  those of ``gymnasium.make_vec(id, num_envs=N, vectorization_mode="sync")`` to the bit, autoresets included
  (tests/test_vector.py, every task).
- **Autoreset**: Gymnasium's modes. ``"next_step"`` (default): the step after an end returns the new
  start, reward 0, not terminated. ``"same_step"``: the new start at once, the last observation in
  ``infos["final_obs"]`` and its info in ``infos["final_info"]``.
- **Info**: at an episode's end, for those worlds (with Gymnasium's ``_key`` masks): ``event``
  ("goal", "collision", "out_of_bounds", "truncated"), ``hit`` (what it hit, or None), ``steps``,
  ``min_distance``, ``efficiency``.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping

import numba
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marine_zoo import kernels, pcg64
from marine_zoo.actions import make_actions
from marine_zoo.kernels import COUNTER_FIELDS, OBSTACLE_FIELDS, SHIP_FIELDS
from marine_zoo.observations import make_observation
from marine_zoo.own_ship import MAX_FRAME_STACK, OwnShipEnv, Symmetry
from marine_zoo.placements import parse_scenario, sample_placement
from marine_zoo.rewards import make_reward
from marine_zoo.rules import COLLISION, EVENTS, GOAL, NO_EVENT
from marine_zoo.spec import (
    ACTIONS,
    DYNAMICS,
    MAX_RADIUS,
    MAX_SHIP_SPEED,
    MAX_SPEED,
    Placement,
    TaskSpec,
    get_task,
)
from marine_zoo.validation import (
    InputTypeError,
    check_choice,
    check_non_negative_int,
    check_options,
    check_point,
    check_positive_int,
    check_real,
)
from marine_zoo.world import ObstacleState, ShipState, WorldSnapshot, object_names

OBS_TYPES = ("kinematics", "pixels")
AUTORESET_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
#: the most worlds one batched env holds (2**16: 16 times the largest batch the benchmarks run; Task D's
#: state is about 0.6 kB a world, a 50-target task's 5 kB)
MAX_NUM_ENVS = 65_536
#: what a step's infos hold at an episode's end, each with its ``_key`` mask (`MarineZooVectorEnv._end_infos`)
END_INFO_KEYS = ("event", "hit", "steps", "min_distance", "efficiency")
#: what a pixel batch's state holds beside the worlds' (`marine_zoo.pixel_stacks.PixelStacks`)
PIXEL_STATE = ("ring", "head", "background")


class MarineZooVectorEnv(VectorEnv):
    """N own-ship envs of one task in numpy arrays (module docstring: what it supports)."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        task: str | TaskSpec = "D",
        obs_type: str = "kinematics",
        obs_options: dict | None = None,
        reward: str = "typical",
        reward_options: dict | None = None,
        action_type: str = "discrete",
        max_cycles: int | None = None,
        autoreset_mode: str = "next_step",
        frame_stack: int | None = None,
        kinematics_view: dict | None = None,
        **unknown,
    ) -> None:
        if unknown:  # `gymnasium.make_vec` passes its keywords on: say which ones, not a bare TypeError
            _refuse_keywords(unknown)
        self.num_envs = check_positive_int("num_envs", num_envs)
        if self.num_envs > MAX_NUM_ENVS:  # a billion worlds would ask for hundreds of GB at once
            raise ValueError(f"num_envs must be an int in 1..{MAX_NUM_ENVS}, got {num_envs!r}")
        self.task = t = get_task(task)
        if (refusal := t.batch_refusal()) is not None:
            raise ValueError(refusal)
        # an encounter task's starts are drawn by `marine_zoo.encounters` (numpy), not the compiled sampler:
        # the generator object the draws go through, its state set from world i's row and read back
        self._drawn_starts = np.random.Generator(np.random.PCG64()) if t.encounters else None
        check_choice("obs_type", obs_type, OBS_TYPES)
        check_choice("autoreset_mode", autoreset_mode, tuple(AUTORESET_MODES))
        self.metadata = {**self.metadata, "autoreset_mode": AUTORESET_MODES[autoreset_mode]}
        self._same_step = autoreset_mode == "same_step"
        self.obs_type = make_observation(obs_type, t.width, t.height, obs_options)
        # for pixels the loops' kinematics observation is a scratch row of one object, which they skip
        kinematic = self.obs_type
        self._pixels = None
        if obs_type == "pixels":
            from marine_zoo.pixel_stacks import (
                PixelStacks,  # here: it loads OpenCV, which kinematics never do
            )

            stack = 4 if frame_stack is None else frame_stack  # the own-ship env's default
            if not (check_positive_int("frame_stack", stack) <= MAX_FRAME_STACK):
                raise ValueError(f"frame_stack must be an int in 1..{MAX_FRAME_STACK}, got {frame_stack!r}")
            self._pixels = PixelStacks(self.obs_type, self.num_envs, stack, (t.width, t.height, t.goal_band))
            # a kinematics view: the loops observe every world that way too, for an expert reading them
            view = {"k_nearest": 1} if kinematics_view is None else kinematics_view
            kinematic = make_observation("kinematics", t.width, t.height, view)
        elif frame_stack not in (None, 1):
            raise ValueError(f"frame_stack {frame_stack!r}: the batched env stacks pixel frames only")
        elif kinematics_view is not None:
            raise ValueError(
                f"kinematics_view {kinematics_view!r}: a second view is for obs_type='pixels'; with "
                f"obs_type={obs_type!r} the observation is the kinematics rows already"
            )
        self._viewed = kinematic if self._pixels is None or kinematics_view is not None else None
        self.reward_fn = make_reward(reward, **check_options("reward_options", reward_options))
        if self.reward_fn.uses_colreg:
            raise ValueError("the batched env has no COLREG encounters: use w_colreg=0 or the single env")
        self.actions_type = make_actions(action_type)
        self._discrete = action_type == "discrete"
        self.max_cycles = t.max_cycles if max_cycles is None else check_positive_int("max_cycles", max_cycles)

        self.single_observation_space = self.obs_type.space if self._pixels is None else self._pixels.space
        self.single_action_space = self.actions_type.space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n, s, o = self.num_envs, 1 + t.n_targets, t.n_obstacles
        for name in SHIP_FIELDS:
            setattr(self, name, np.zeros((n, s)))
        self.alive = np.zeros((n, s), dtype=bool)
        for name in OBSTACLE_FIELDS:
            setattr(self, name, np.zeros((n, o)))
        self.steps, self.straight_steps = np.zeros((2, n), dtype=np.int64)
        self.min_distance = np.full(n, math.inf)
        own_gains, target_gains = DYNAMICS[t.dynamics].gains(), DYNAMICS["small"].gains()
        self._gains = (
            np.array([own_gains[0]] + [target_gains[0]] * t.n_targets),
            np.array([own_gains[1]] + [target_gains[1]] * t.n_targets),
        )
        targets = kernels.REFLECT if t.target_boundary == "reflect" else kernels.LEAVE
        self._boundary = np.array([kernels.AGENT] + [targets] * t.n_targets)
        self._obs = np.zeros((n, *kinematic.space.shape), dtype=np.float32)
        self._done = np.zeros(n, dtype=bool)  # next_step mode: these reset at the next step
        # where a step writes which worlds ended: in next_step mode it becomes `_done`, and the old `_done`
        # this buffer, so the mask the step read stays whole while it writes the next (no array a step)
        self._ended = np.zeros(n, dtype=bool)
        # what a step's loop writes for every world: event, what was hit, the least gap, and the reward's
        # remaining distance and deviation
        self._events, self._hits = np.zeros((2, n), dtype=np.int64)
        self._gaps, self._remaining, self._deviation = np.zeros((3, n))
        #: every world's generator, a (num_envs, `pcg64.WORDS`) uint64 array of state rows (`_generators`)
        self._rng: np.ndarray | None = None
        self._phase = "new"  # "new" (never reset), "running", "closed": `step` needs "running"
        #: each world's commanded (v, omega) from a batch of actions, or a ValueError naming what is wrong
        self._command = ActionBatch(n, action_type).commands
        self.constants = kernels.Constants(
            t.goal_band / t.height,
            MAX_SPEED,
            self._viewed is not None,
            kinematic.k,
            kinematic.scales,
            *kernels.starts(t),
        )
        #: the mirror x -> W - x of every world (as `OwnShipEnv.symmetry`), for ``DQNConfig.mirror_augment``
        self.symmetry = Symmetry(self.obs_type.mirror, self.actions_type.mirror) if self._discrete else None
        # the infos' names by code, looked up for every world at once: an event by `EVENTS` index, and
        # "truncated" after them; what a collision hit by the loop's index (the single env's names), and
        # None (no collision) after them
        self._event_names = np.array([*EVENTS, "truncated"], dtype=object)
        self._hit_names = np.array([*object_names(s, o), None], dtype=object)
        self._bind()

    def _bind(self) -> None:
        """Gather the state arrays as the compiled loops take them (`marine_zoo.kernels`), once: they are
        changed in place, and only `set_state` puts new ones in."""
        self._arrays = (
            tuple(getattr(self, k) for k in SHIP_FIELDS),
            self.alive,
            tuple(getattr(self, k) for k in OBSTACLE_FIELDS),
            tuple(getattr(self, k) for k in COUNTER_FIELDS),
        )

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            seed = check_non_negative_int("seed", seed)
        if options is not None and not isinstance(options, Mapping):
            raise InputTypeError(f"reset options must be a dict (keys ['scenarios']), got {options!r}")
        options = options or {}
        bad = sorted(set(options) - {"scenarios"}, key=repr)
        if bad:
            raise ValueError(f"unknown reset option(s) {bad}; known: ['scenarios']")
        every = np.arange(self.num_envs)
        if "scenarios" in options:
            scenarios = options["scenarios"]
            if not isinstance(scenarios, (list, tuple)):
                raise InputTypeError(
                    f"options['scenarios'] must be a list of {self.num_envs} scenarios, got {scenarios!r}"
                )
            if len(scenarios) != self.num_envs:
                raise ValueError(
                    f"options['scenarios'] has {len(scenarios)} scenarios; num_envs is {self.num_envs}"
                )
            # every scenario checked before any world changes: a refused reset leaves the batch as it was
            placements = [
                scenario if isinstance(scenario, Placement) else _parse(i, scenario, self.task)
                for i, scenario in enumerate(scenarios)
            ]
            for i, placement in enumerate(placements):
                self._check_placement(i, placement)
            for i, placement in enumerate(placements):
                self._place(i, placement)
        if seed is not None:  # world i as Gymnasium's SyncVectorEnv seeds its env i
            self._rng = pcg64.seeded_rows(range(seed, seed + self.num_envs))
        self._start(every, sample="scenarios" not in options)
        self._done[:] = False
        self._phase = "running"
        return self._observation(), {}

    def _check_placement(self, i: int, placement) -> None:
        """Refuse a parsed scenario (a `marine_zoo.spec.Placement`) that world i cannot hold, naming why."""
        ships = [placement.own, *placement.targets]
        targets = len(ships) - 1
        fits = 1 <= targets <= self.x.shape[1] - 1 if self.task.encounters else targets == self.x.shape[1] - 1
        if not fits or len(placement.obstacles) != self.ox.shape[1]:
            wanted = f"1 to {self.x.shape[1] - 1}" if self.task.encounters else self.x.shape[1] - 1
            raise ValueError(
                f"options['scenarios'][{i}] has {targets} targets and {len(placement.obstacles)} "
                f"obstacles; the batched env of task {self.task.name!r} needs {wanted} and "
                f"{self.ox.shape[1]}"
            )
        t = self.task
        for k, p in enumerate(ships):
            # a Placement given as it is (not parsed from a scenario) gets the physical ranges checked here
            name = f"options['scenarios'][{i}]." + ("own_ship" if k == 0 else f"targets[{k - 1}]")
            check_point(f"{name}.position", p.position, t.width, t.height)
            check_real(f"{name}.heading", p.heading)
            check_real(f"{name}.speed", p.speed, 0.0, MAX_SHIP_SPEED, unit="px/step")
            check_real(f"{name}.radius", p.radius, 0.0, MAX_RADIUS, lo_open=True, unit="px")
            wanted = self.task.dynamics if k == 0 else "small"
            if p.dynamics != wanted:
                raise ValueError(
                    f"{name}.dynamics is {p.dynamics!r}; the batched env of task {self.task.name!r} takes "
                    f"{wanted!r} only"
                )
            if k and (p.behavior != "constant" or p.boundary != self.task.target_boundary):
                raise ValueError(
                    f"{name} has behavior {p.behavior!r} and boundary {p.boundary!r}; the batched env runs "
                    f"'constant' targets with the task's boundary {self.task.target_boundary!r}"
                )
        for k, ob in enumerate(placement.obstacles):
            if ob.kind != "circle":
                raise ValueError(
                    f"options['scenarios'][{i}].obstacles[{k}] is a {ob.kind}; the batched env has circles "
                    "only"
                )

    def _place(self, i: int, placement) -> None:
        """World i from a parsed scenario (`marine_zoo.placements.Placement`) that `_check_placement` took;
        the target slots it does not fill are left empty (radius 0: `kernels._start_ships` starts no ship
        there)."""
        ships = [placement.own, *placement.targets]
        for k, p in enumerate(ships):
            self.x[i, k], self.y[i, k] = p.position
            self.heading[i, k], self.speed[i, k], self.radius[i, k] = p.heading, p.speed, p.radius
        for name in ("x", "y", "heading", "speed", "radius"):
            getattr(self, name)[i, len(ships) :] = 0.0
        for k, ob in enumerate(placement.obstacles):
            self.ox[i, k], self.oy[i, k], self.orad[i, k] = ob.bounds()

    def _draw_starts(self, idx) -> None:
        """Place an encounter task's random starts in worlds ``idx``: the single env's procedure
        (`marine_zoo.placements.sample_placement`) drawing from each world's own stream, which goes on
        where the draws end, as the single env's ``np_random`` does."""
        rng, rows = self._drawn_starts, self._generators()
        for i in idx:
            rng.bit_generator.state = pcg64.to_state(rows[i])
            self._place(i, sample_placement(self.task, 0, rng))
            rows[i] = pcg64.from_state(rng.bit_generator.state)

    def _start(self, idx: np.ndarray, sample: bool = True) -> None:
        """Start worlds ``idx`` anew and observe them: from random starts (``sample``), each object
        rejection-sampled as the single env does (`marine_zoo.kernels`; an encounter task's by
        `_draw_starts`), or from what `_place` put there."""
        if sample and self._drawn_starts is not None:
            self._draw_starts(idx)
            sample = False
        ships, alive, obstacles, counters = self._arrays
        failed = kernels.reset_worlds(idx, sample, ships, alive, obstacles, self._boundary, counters,
                                      self.constants, self._generators(), self._obs)  # fmt: skip
        self._check_placed(failed)
        if self._pixels is not None:
            self._pixels.start(idx, self._drawn(), alive, obstacles)

    def _generators(self) -> np.ndarray:
        """Every world's generator state, from fresh entropy per world if the batch was never seeded."""
        if self._rng is None:
            self._rng = pcg64.fresh_rows(self.num_envs)
        return self._rng

    def _drawn(self) -> tuple:
        """What a frame shows of every ship: x, y, heading and radius (`marine_zoo.pixel_stacks`)."""
        return self.x, self.y, self.heading, self.radius

    @property
    def kinematics_space(self):
        """One world's kinematics row space: the observation's, or the pixel batch's ``kinematics_view``
        (None without one)."""
        return None if self._viewed is None else self._viewed.space

    def kinematics_rows(self) -> np.ndarray:
        """Every world's kinematics observation of where it stands now, (num_envs, 8 + 9 K) float32: the
        batch's own rows, or for pixels the ``kinematics_view``'s (an expert reading kinematics while a
        learner reads pixels). The batch's buffer, rewritten by the next step: copy it to keep it."""
        if self._viewed is None:
            raise ValueError("this pixel batch has no kinematics rows: make it with kinematics_view={...}")
        return self._obs

    def _observation(self) -> np.ndarray:
        """Every world's current observation, a new array (the loops' kinematics rows, or pixel stacks)."""
        return self._obs.copy() if self._pixels is None else self._pixels.observe()

    def _check_placed(self, failed: int) -> None:
        if failed >= 0:
            raise ValueError(
                f"could not place an object in task {self.task.name!r} without overlap (world {failed}); "
                "enlarge its region"
            )

    # ------------------------------------------------------------------ state
    _STATE = (*SHIP_FIELDS, "alive", *OBSTACLE_FIELDS, *COUNTER_FIELDS, "_obs", "_done")

    def get_state(self) -> dict:
        """Every world's state (``arrays``) and generator (``rng``: a (num_envs, `pcg64.WORDS`) uint64 array
        of state rows), as numpy arrays: `set_state` puts a batch back exactly where it was (a learner's
        checkpoint holds it: a resumed run is the same run)."""
        arrays = {k: getattr(self, k).copy() for k in self._STATE}
        if self._pixels is not None:
            arrays.update({f"pixels.{k}": getattr(self._pixels, k).copy() for k in PIXEL_STATE})
        return {"arrays": arrays, "rng": self._generators().copy()}

    def set_state(self, state: dict) -> None:
        """Put back a `get_state`. Its ``rng`` may also be one Generator's state dict for the whole batch
        (checkpoints written while the batch drew from one generator): each world's stream is then seeded
        from it, so the run goes on reproducibly, though not with the draws it would have had."""
        rng = _generator_rows(state["rng"], self.num_envs)
        arrays = state["arrays"]
        for k in self._STATE:
            mine, theirs = getattr(self, k), np.asarray(arrays[k])
            if theirs.shape != mine.shape:
                raise ValueError(f"state {k!r} has shape {theirs.shape}; this batched env's is {mine.shape}")
            setattr(self, k, theirs.astype(mine.dtype, copy=True))
        for k in PIXEL_STATE if self._pixels is not None else ():
            mine, theirs = getattr(self._pixels, k), np.asarray(arrays.get(f"pixels.{k}"))
            if theirs.shape != mine.shape:
                raise ValueError(f"state 'pixels.{k}' has shape {theirs.shape}; this env's is {mine.shape}")
            mine[:] = theirs
        self._rng = rng
        self._bind()
        self._phase = "running"  # a batch put back where it was is under way

    # ------------------------------------------------------------------ step
    def step(self, actions):
        if self._phase != "running":
            when = "after close()" if self._phase == "closed" else "before reset()"
            raise ValueError(f"step() called {when}; call reset() first")
        cmd_v, cmd_w = self._command(actions)
        ships, alive, obstacles, counters = self._arrays
        waiting = self._done  # next_step mode: worlds that ended last step start now, reward 0
        events = self._events
        if self._drawn_starts is not None and waiting.any():  # their starts drawn here, then started
            self._draw_starts(np.flatnonzero(waiting))
        failed = kernels.step_worlds(
            waiting, self._drawn_starts is None, cmd_v, cmd_w, ships, alive, obstacles, self._gains,
            self._boundary, counters,
            self.constants, self._rng, self._obs, events, self._hits, self._gaps, self._remaining,
            self._deviation,
        )  # fmt: skip
        self._check_placed(failed)
        if self._pixels is None:
            obs = self._obs.copy()
        else:  # the waiting worlds have just started anew
            obs = self._pixels.step(waiting, self._drawn(), alive, obstacles)
        rewards = self.reward_fn.batch(events, self._remaining, self._deviation)
        terminations, truncations = np.empty(self.num_envs, bool), np.empty(self.num_envs, bool)
        ended = self._ended
        n_ended = _outcomes(events, self.steps, self.max_cycles, waiting, rewards, terminations, truncations,
                            ended)  # fmt: skip
        if not self._same_step:  # the worlds that ended start at the next step; the old mask is the buffer
            self._done, self._ended = ended, waiting
        if not n_ended:
            return obs, rewards, terminations, truncations, {}
        infos = self._end_infos(ended, events, truncations)
        if not self._same_step:
            return obs, rewards, terminations, truncations, infos
        done = np.flatnonzero(ended)
        ended = ended.copy()  # the infos' mask is the caller's, the buffer this env's
        final = np.zeros_like(obs)
        final[done] = obs[done]
        infos = {"final_obs": final, "_final_obs": ended, "final_info": infos, "_final_info": ended}
        self._start(done)
        if self._pixels is None:
            obs[done] = self._obs[done]
        else:
            self._pixels.observe(obs, done)
        return obs, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ a planner's view
    def snapshot(self, i: int = 0) -> WorldSnapshot:
        """World i now as the single env's ``snapshot()`` gives it (`marine_zoo.world.WorldSnapshot`): what
        a privileged planner sees (``agents.PlannerPolicy.predict_worlds``). Changing it changes nothing."""
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.num_envs:
            raise ValueError(f"world index must be an int in 0..{self.num_envs - 1}, got {i!r}")
        t, gains = self.task, self._gains
        ships = tuple(
            ShipState(
                k, bool(self.alive[i, k]), *(float(getattr(self, f)[i, k]) for f in _SNAPSHOT_FIELDS),
                float(gains[0][k]), float(gains[1][k]),
                "top" if k == 0 else None,  # the own ship's goal edge; targets have none
                None if k == 0 else t.target_behavior,  # "constant": the only one the batch runs
                None if k == 0 else (float(self.cruise[i, k]), 0.0),  # its `Behavior.expected_command`
                k > 0 and self._boundary[k] == kernels.REFLECT,
            )
            for k in range(1 + t.n_targets)
        )  # fmt: skip
        obstacles = tuple(
            ObstacleState(j, float(self.ox[i, j]), float(self.oy[i, j]), float(self.orad[i, j]))
            for j in range(t.n_obstacles)
        )
        return WorldSnapshot(float(t.width), float(t.height), float(t.goal_band), ships, obstacles)

    def close_extras(self, **kwargs) -> None:
        self._phase = "closed"

    def _end_infos(self, ended, events, truncations) -> dict:
        """The infos of a step in which the worlds of the mask ``ended`` ended."""
        event = self._event_names[events + len(EVENTS) * truncations]  # None where no episode ended
        what = self._hit_names[np.where(events == COLLISION, self._hits, len(self._hit_names) - 1)]
        efficiency = np.where(events == GOAL, self.straight_steps / np.maximum(self.steps, 1), 0.0)
        mask = ended.copy()
        values = (event, what, self.steps.copy(), self.min_distance.copy(), efficiency)
        infos = dict(zip(END_INFO_KEYS, values, strict=True))
        return {**infos, **{f"_{k}": mask for k in infos}}


#: the `ShipState` fields after ``index`` and ``alive``, as the batch's arrays hold them
_SNAPSHOT_FIELDS = ("x", "y", "heading", "speed", "turn", "vx", "vy", "radius")


class ActionBatch:
    """A batch of ``num_envs`` actions of an action type checked, and each world's commanded (v, omega):
    one set of rules and messages for every batch of own ships (`MarineZooVectorEnv`, the single envs of
    `marine_zoo.vector_singles`)."""

    def __init__(self, num_envs: int, action_type: str) -> None:
        self.num_envs = num_envs
        self.space = make_actions(action_type).space
        self.discrete = action_type == "discrete"
        self._table = ACTIONS.astype(np.float64)
        # every world's commanded (v, omega) of a discrete step, looked up into one buffer; the loops take
        # its columns, views made once
        self._rows = np.zeros((num_envs, 2))
        self._columns = self._rows[:, 0], self._rows[:, 1]

    def commands(self, actions):
        """Each world's commanded (v, omega) from the batch of actions, or a ValueError naming what is
        wrong and what is allowed (`InputTypeError`, a TypeError that is a ValueError too, for a wrong
        type: strings, None, bools, objects)."""
        n = self.num_envs
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged nesting
            a = np.asarray(None)
        if self.discrete:
            wanted = f"actions must be {n} ints in 0..{len(ACTIONS) - 1} (shape ({n},))"
            if a.dtype.kind not in "iu":
                raise InputTypeError(f"{wanted}, got {_describe(actions, a)}")
            if a.shape != (n,) or not _look_up(a, self._table, self._rows):
                raise ValueError(
                    f"{wanted}, got shape {a.shape} dtype {a.dtype}"
                    + (f" range {a.min()}..{a.max()}" if a.size else "")
                )
            return self._columns
        space = self.space
        wanted = (
            f"actions must be shape ({n}, 2), v in [0, {space.high[0]:g}] and omega in "
            f"[{space.low[1]:g}, {space.high[1]:g}]"
        )
        if a.dtype.kind not in "iuf":
            raise InputTypeError(f"{wanted}, got {_describe(actions, a)}")
        a = a.astype(np.float64)
        if a.shape != (n, 2) or not np.all(np.isfinite(a)):
            what = "NaN or inf" if a.shape == (n, 2) else f"shape {a.shape}"
            raise ValueError(f"{wanted}, got {what}")
        with np.errstate(over="ignore"):
            box = a.astype(np.float32)  # the box is float32: 0.35 is in it, as the single env judges
        if (box < space.low).any() or (box > space.high).any():
            raise ValueError(f"{wanted}, got v in [{a[:, 0].min():g}, {a[:, 0].max():g}] and omega in "
                             f"[{a[:, 1].min():g}, {a[:, 1].max():g}]")  # fmt: skip
        return a[:, 0], a[:, 1]


@numba.njit(cache=True)
def _look_up(actions, table, rows) -> bool:
    """Each world's row of ``table`` (v, omega) by its action, into ``rows``; False at the first action
    outside the table. One compiled pass: the range check and the lookup cost a few numpy calls each."""
    for i in range(len(actions)):
        a = actions[i]
        if a < 0 or a >= len(table):
            return False
        rows[i, 0], rows[i, 1] = table[a, 0], table[a, 1]
    return True


@numba.njit(cache=True)
def _outcomes(events, steps, max_cycles, waiting, rewards, terminations, truncations, ended) -> int:
    """A step's terminations (an event), truncations (none, and the step limit reached) and their union
    ``ended`` of every world, the ``waiting`` worlds' rewards set to 0 (they started anew); how many ended.
    One compiled pass in place of half a dozen numpy calls, each of which costs more than the pass."""
    count = 0
    for i in range(len(events)):
        if waiting[i]:
            rewards[i] = 0.0
        terminated = events[i] != NO_EVENT
        truncated = not terminated and steps[i] >= max_cycles
        terminations[i], truncations[i], ended[i] = terminated, truncated, terminated or truncated
        count += terminated or truncated
    return count


def _describe(actions, a: np.ndarray) -> str:
    """A short account of actions of the wrong type: their repr (cut short) and numpy's reading of them."""
    text = repr(actions)
    if len(text) > 80:
        text = text[:77] + "..."
    return f"{text} (shape {a.shape} dtype {a.dtype})"


def _generator_rows(saved, n: int) -> np.ndarray:
    """The worlds' generator rows from a saved ``rng`` (`MarineZooVectorEnv.set_state`), or a ValueError
    naming what is wrong."""
    if isinstance(saved, Mapping):  # one Generator's state for the batch: seed each world's stream from it
        batch = np.random.Generator(np.random.PCG64())
        batch.bit_generator.state = saved
        return pcg64.seeded_rows(np.random.SeedSequence(batch.integers(2**63, size=4).tolist()).spawn(n))
    rows = np.asarray(saved)
    if rows.shape != (n, pcg64.WORDS) or rows.dtype != np.uint64:
        raise ValueError(
            f"state 'rng' is {rows.dtype} of shape {rows.shape}; this batched env's is uint64 of shape "
            f"({n}, {pcg64.WORDS}) (every world's PCG64 state row, marine_zoo.pcg64)"
        )
    return rows.copy()


def _parse(i: int, scenario, task: TaskSpec) -> Placement:
    """Scenario i of a batch, parsed (`marine_zoo.placements.parse_scenario`): an error names its index."""
    try:
        return parse_scenario(scenario, task, 0)
    except ValueError as e:
        raise type(e)(f"options['scenarios'][{i}]: {e}") from None


#: every keyword the batched env takes
VECTOR_KWARGS = tuple(inspect.signature(MarineZooVectorEnv.__init__).parameters)[1:-1]


def _refuse_keywords(unknown: dict) -> None:
    from marine_zoo.env import _ENV_KWARGS

    bad = sorted(unknown, key=repr)
    single = [k for k in bad if k in _ENV_KWARGS]
    hint = (
        f" ({single} {'is a keyword' if len(single) == 1 else 'are keywords'} of the single env: for them "
        "use gymnasium.make_vec(..., vectorization_mode='sync') or marine_zoo.OwnShipEnv)"
        if single
        else ""
    )
    raise ValueError(f"unknown keyword(s) {bad} for the batched env; allowed: {list(VECTOR_KWARGS)}{hint}")


#: the own-ship env's settings a batched twin takes over (`batched_twin`), and those it need not: the task
#: and step limit it reads from the env itself, the rest change nothing in an own-ship episode or are refused
_TWIN_SETTINGS = ("obs_type", "obs_options", "reward", "reward_options", "action_type")
_TWIN_IGNORED = ("task", "max_cycles", "render_mode", "colreg", "end_on_own_done", "learning_targets",
                 "imazu_case")  # fmt: skip


def batched_twin(env, num_envs: int) -> MarineZooVectorEnv:
    """``num_envs`` worlds like the own-ship env ``env`` (``gymnasium.make("marine_zoo/...")``, wrapped or
    not): its current task, observation, reward, actions and step limit. Started from ``env``'s placements
    (``env.unwrapped.par.placement`` after each reset) they play its episodes step for step (agents'
    batched evaluation). Raises ValueError, naming why, where the batched env cannot: learning targets, a
    frame stack, other settings, or what `MarineZooVectorEnv` refuses."""
    own = getattr(env, "unwrapped", env)
    if not isinstance(own, OwnShipEnv):
        raise ValueError(f"a batched twin needs an own-ship env (OwnShipEnv), got {type(own).__name__}")
    pixels = own.env_kwargs.get("obs_type") == "pixels"
    if own.targets or (own.frame_stack != 1 and not pixels):
        raise ValueError("the batched env has no learning targets, and stacks pixel frames only")
    other = sorted(set(own.env_kwargs) - set(_TWIN_SETTINGS) - set(_TWIN_IGNORED) - {"frame_stack"})
    if other:
        raise ValueError(f"the batched env does not take {other}")
    settings = {k: own.env_kwargs[k] for k in _TWIN_SETTINGS if k in own.env_kwargs}
    if pixels:
        settings["frame_stack"] = own.frame_stack
    return MarineZooVectorEnv(num_envs, task=own.par.task, max_cycles=own.par.max_cycles, **settings)


def vector_env(task: str | TaskSpec = "D", num_envs: int = 8, **env_kwargs) -> MarineZooVectorEnv:
    """``num_envs`` worlds of ``task`` stepped together (`MarineZooVectorEnv`; ``env_kwargs`` as its)."""
    return MarineZooVectorEnv(num_envs, task=task, **env_kwargs)
