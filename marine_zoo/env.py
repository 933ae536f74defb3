"""The PettingZoo ParallelEnv: an own ship crossing a water area past obstacles and target ships.

## Description

The own ship starts at the bottom centre heading north and must reach the goal band at the upper edge
without touching a static obstacle or a target ship, and without leaving the area through the left,
right or bottom edge. Target ships are scripted traffic or, with ``learning_targets=k``, the first k of
them are agents with their own goal edge.

``task="Imazu"`` runs one of the 22 Imazu encounter situations (``imazu_case``, 1..22, default 1;
`marine_zoo.scenarios.imazu`, docs/imazu.md): the own ship starts under way at (200, 50), and every
target meets it at (200, 200) after 15 steps unless somebody manoeuvres.

## Agents

``own_ship``, then ``target_0`` ... ``target_{k-1}`` for k learning targets (``possible_agents``).
A learning target that finishes leaves ``agents``; when the own ship finishes, the episode ends for all
(``end_on_own_done=True``; the others are truncated).

## Action space

| action_type | space | meaning |
|---|---|---|
| ``discrete`` (default) | ``Discrete(7)`` | Table 1: index i is a(i+1) = (v, omega); 3 is a4, (10, 0) |
| ``continuous`` | ``Box([0, -0.35], [10, 0.35])`` | commanded (v px/step, omega rad/step) |

``dynamics="small"`` ships follow the command at once; ``"large"`` ones through a first-order lag.

## Observation space

Chosen by ``obs_type`` from :data:`marine_zoo.observations.OBSERVATIONS` (``kinematics`` by default);
the same space for every task with the same ``obs_options``.

## Rewards

| reward | goal | collision / out of bounds | otherwise |
|---|---|---|---|
| ``typical`` (Eq. 8) | +200 | -200 | -1 |
| ``enhanced`` (Eqs. 9-10) | +200 | -200 | -(w_g r_g + w_dev r_dev) [- w_colreg port_turn] |

Truncation gives no terminal reward. ``enhanced``'s optional ``colreg`` term (``reward_options=
{"w_colreg": w}``, 0 by default) penalises turning to port in head-on and crossing give-way situations.

## Starting state

Sampled from the task (:data:`marine_zoo.TASKS`) with the env's seed (the Imazu task places its case), or
placed exactly by
``reset(options={"scenario": {...}})``; ``reset(options={"task": name})`` switches task for this and
later episodes.

## Episode end

| event | when | terminated / truncated |
|---|---|---|
| ``goal`` | the ship's centre enters the goal band | terminated |
| ``collision`` | it touches an obstacle or ship at any moment of the step | terminated |
| ``out_of_bounds`` | its centre leaves the area by a non-goal edge | terminated |
| ``truncated`` | ``max_cycles`` steps | truncated |

## Global state

``state()``: every ship and obstacle in fixed slots, in ``state_space``. The slots are sized by the task the
env is made with (``TaskSpec.state_slots``: the own ship and its targets, its obstacles, at least 8 of each),
and stay so for the env's life: a scenario or a ``reset(options={"task": ...})`` holding more is refused,
naming its counts and the env's. Observation spaces do not depend on the task.

## Info (per agent, every step)

``reward_components`` (dict), ``event``, ``hit`` (``"obstacle_j"``, ``"own_ship"``, ``"target_j"`` or
None), ``steps``, ``min_distance`` (closest approach so far, edge to edge, px) and, at the end,
``efficiency`` (straight-line steps at top speed over steps taken; 0 unless the goal was reached).

With ``colreg=True`` (the default on the Imazu task and with a ``colreg`` reward term; off elsewhere, so
the other tasks' steps cost nothing more), also ``encounters`` (every step and at reset: per other
ship, ``{"bearing", "tcpa", "dcpa", "range", "situation"}``, `marine_zoo.colreg.encounter`) and, at the
end, ``compliance`` (`marine_zoo.colreg.ComplianceLog.result`: per ship the situation at first risk,
closest approach, the manoeuvre's side and time, whether it followed the Rules, and a summary score).
"""

from __future__ import annotations

import inspect
import math
import sys
import warnings
from collections.abc import Mapping

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from marine_zoo.actions import make_actions
from marine_zoo.colreg import ComplianceLog, encounter, port_turn
from marine_zoo.observations import make_observation
from marine_zoo.observations.base import pose
from marine_zoo.placements import check_capacity, parse_scenario, sample_placement
from marine_zoo.rewards import make_reward
from marine_zoo.rules import EVENTS, straight_run, swept_gap
from marine_zoo.scenarios import IMAZU_CASES, IMAZU_TASK, imazu
from marine_zoo.spec import MAX_SPEED, TaskSpec, get_task
from marine_zoo.validation import (
    InputTypeError,
    check_bool,
    check_non_negative_int,
    check_options,
    check_positive_int,
)
from marine_zoo.world import OWN, World

RESET_OPTIONS = ("scenario", "task")
# Global state slots: per ship present, x, y, cos, sin, speed, turn, radius; per obstacle present, x, y, r.
_SHIP_STATE, _OBSTACLE_STATE = 8, 4
_STATE_SPEED_SCALE, _STATE_RADIUS_SCALE = 40.0, 50.0


class MarineZooEnv(ParallelEnv):
    metadata = {
        "name": "marine_zoo_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        task: str | TaskSpec = "D",
        obs_type: str = "kinematics",
        obs_options: dict | None = None,
        reward: str = "typical",
        reward_options: dict | None = None,
        action_type: str = "discrete",
        learning_targets: int = 0,
        render_mode: str | None = None,
        max_cycles: int | None = None,
        end_on_own_done: bool = True,
        imazu_case: int | None = None,
        colreg: bool | None = None,
    ) -> None:
        self.task = get_task(task)
        self.learning_targets = check_non_negative_int("learning_targets", learning_targets)
        #: (ship, obstacle) slots of state(), fixed for the env's life: sized by the task it is made with
        self.state_slots = self.task.state_slots
        self._check_task(self.task)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; allowed: None, 'rgb_array'")
        if max_cycles is not None:
            check_positive_int("max_cycles", max_cycles)
        self.render_mode = render_mode
        self.max_cycles_override = max_cycles
        self.end_on_own_done = check_bool("end_on_own_done", end_on_own_done)
        self.reward_fn = make_reward(reward, **check_options("reward_options", reward_options))
        if imazu_case is not None:
            if self.task.name != IMAZU_TASK.name:
                raise ValueError(f"imazu_case={imazu_case!r} needs task='Imazu', got task {self.task.name!r}")
            if type(imazu_case) is not int or imazu_case not in IMAZU_CASES:  # not a bool, not a float
                raise ValueError(f"unknown imazu_case {imazu_case!r}; allowed: 1..{len(IMAZU_CASES)}")
        self.imazu_case = imazu_case or 1
        if colreg not in (None, True, False):
            raise ValueError(f"colreg must be None, True or False, got {colreg!r}")
        if colreg is False and self.reward_fn.uses_colreg:
            raise ValueError(
                "colreg=False but the reward has a colreg term (w_colreg != 0); allowed: None, True"
            )
        self.colreg = colreg
        self.obs_type = make_observation(obs_type, self.task.width, self.task.height, obs_options)
        self.actions_type = make_actions(action_type)

        self.possible_agents = [OWN] + [f"target_{j}" for j in range(self.learning_targets)]
        self.agent_index = {a: i for i, a in enumerate(self.possible_agents)}  # ship index in the world
        self.observation_spaces = {a: self.obs_type.space for a in self.possible_agents}
        self.action_spaces = {a: self.actions_type.space for a in self.possible_agents}
        n_state = self.state_slots[0] * _SHIP_STATE + self.state_slots[1] * _OBSTACLE_STATE
        self.state_space = spaces.Box(-1.0, 1.0, shape=(n_state,), dtype=np.float32)
        self.np_random, _ = seeding.np_random(None)
        self.world: World | None = None
        self.placement = None
        self._window = None  # the render() window, made at the first render()
        self.agents: list[str] = []
        self._phase = "new"  # "new" (never reset), "running" (reset: an episode, live or ended), "closed"

    # PettingZoo looks spaces up through these; they return the cached objects.
    def observation_space(self, agent: str) -> spaces.Space:
        try:
            return self.observation_spaces[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; allowed: {self.possible_agents}") from None

    def action_space(self, agent: str) -> spaces.Space:
        try:
            return self.action_spaces[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; allowed: {self.possible_agents}") from None

    @property
    def max_cycles(self) -> int:
        """The step limit: the one given to the constructor, else the current task's."""
        return self.max_cycles_override or self.task.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:  # PettingZoo's test harness sets it
        self.max_cycles_override = int(value)

    def _check_task(self, task: TaskSpec) -> None:
        n_obstacles = task.n_obstacles + len(task.fixed_obstacles)
        check_capacity(f"task {task.name!r}", task.n_targets, n_obstacles, self.state_slots)
        if self.learning_targets > task.n_targets:
            raise ValueError(
                f"learning_targets={self.learning_targets} but task {task.name!r} has {task.n_targets} "
                f"target ships; allowed: 0..{task.n_targets}"
            )

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.np_random, _ = seeding.np_random(check_non_negative_int("seed", seed))
        if options is not None and not isinstance(options, Mapping):
            raise InputTypeError(
                f"reset options must be a dict (keys {list(RESET_OPTIONS)}), got {options!r}"
            )
        options = options or {}
        bad = sorted(set(options) - set(RESET_OPTIONS))
        if bad:  # a warning, not an error: PettingZoo's API test passes options no env knows
            warnings.warn(
                f"ignoring unknown reset option(s) {bad}; known: {list(RESET_OPTIONS)}", stacklevel=2
            )
        if "task" in options:
            task = get_task(options["task"])
            self._check_task(task)
            self.task = task
        if "scenario" in options or self.task.name == IMAZU_TASK.name:
            scenario = options["scenario"] if "scenario" in options else imazu(self.imazu_case)
            placement = parse_scenario(scenario, self.task, self.learning_targets, self.state_slots)
        else:
            placement = sample_placement(self.task, self.learning_targets, self.np_random)
        #: where this episode started (a `marine_zoo.placements.Placement`: a scenario the batched env takes)
        self.placement = placement
        self._phase = "running"

        t = self.task
        self.world = World(t.width, t.height, t.goal_band)
        self.world.load(placement, self.np_random)
        self.agents = list(self.possible_agents)
        self._live = set(self.agents)
        self.steps = 0
        n = len(self.possible_agents)
        self.min_distance = [math.inf] * n
        w = self.world
        self.straight_steps = [
            straight_run(s.x, s.y, s.goal, s.goal_fraction, w.width, w.height, MAX_SPEED) for s in w.ships[:n]
        ]
        self.obs_type.reset(self.world)
        self._ships = {a: self.world.ships[i] for a, i in self.agent_index.items()}
        observations = {a: self.obs_type.observe(self.world, self._ships[a]) for a in self.agents}
        infos = {a: {} for a in self.agents}
        wanted = self.task.name == IMAZU_TASK.name or self.reward_fn.uses_colreg
        self._colreg = wanted if self.colreg is None else self.colreg
        if self._colreg:
            self._logs = {a: ComplianceLog(self._ships[a]) for a in self.agents}
            self._encounters = {}
            for a in self.agents:
                self._track_encounters(a, infos[a])
        return observations, infos

    def step(self, actions: dict):
        if not self.agents:
            raise ValueError(self._not_live())
        if type(actions) is not dict and not isinstance(actions, Mapping):
            raise InputTypeError(
                f"step() takes a dict of actions {{agent: action}} for the live agents {self.agents}, "
                f"got {actions!r}"
            )
        w = self.world
        if actions.keys() != self._live:
            self._check_actions(actions)
        for agent in self.agents:
            ship = self._ships[agent]
            ship.cmd_v, ship.cmd_w = self.actions_type.command(actions[agent], agent)

        w.step()
        self.steps += 1
        truncate_all = self.steps >= self.max_cycles
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for agent in self.agents:
            ship = self._ships[agent]
            i = ship.index
            gap, hit, remaining, deviation, code = w.outcome(ship)
            if gap < self.min_distance[i]:
                self.min_distance[i] = gap
            event = EVENTS[code]
            port = 0.0
            if self._colreg:  # judged by the situations the action was chosen in, not those it led to
                port = port_turn(ship.turn, (e for e, _ in self._encounters[agent].values()))
            reward, components = self.reward_fn(event, remaining, deviation, port)
            rewards[agent] = reward
            terminations[agent] = event is not None
            truncations[agent] = event is None and truncate_all
            infos[agent] = {
                "reward_components": components,
                "event": "truncated" if truncations[agent] else event,
                "hit": hit.name if event == "collision" else None,
                "steps": self.steps,
                "min_distance": self.min_distance[i],
            }
            if self._colreg:
                self._track_encounters(agent, infos[agent])
        if self.end_on_own_done and OWN in terminations and (terminations[OWN] or truncations[OWN]):
            for agent in self.agents:
                if not (terminations[agent] or truncations[agent]):
                    truncations[agent] = True
                    infos[agent]["event"] = "truncated"
        for agent in self.agents:
            observations[agent] = self.obs_type.observe(w, self._ships[agent])
        for agent in self.agents:  # after observing, so every agent sees the same world
            if terminations[agent] or truncations[agent]:
                ship = self._ships[agent]
                goal = infos[agent]["event"] == "goal"
                infos[agent]["efficiency"] = self.straight_steps[ship.index] / self.steps if goal else 0.0
                if self._colreg:
                    infos[agent]["compliance"] = self._logs[agent].result()
                w.remove(ship)
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        self._live = set(self.agents)
        return observations, rewards, terminations, truncations, infos

    def _check_actions(self, actions: Mapping) -> None:
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}; actions are needed for {self.agents}")
        extra = sorted(set(actions) - self._live, key=repr)
        raise ValueError(f"actions for agent(s) {extra} that are not live; live: {self.agents}")

    def check_action(self, agent: str, action) -> None:
        """Raise what `step` would for ``agent``'s ``action`` (ValueError, or a TypeError that is a
        ValueError too for a wrong type, naming both), without stepping (the AEC form checks each action
        as it is given)."""
        self.actions_type.command(action, agent)

    def _not_live(self) -> str:
        """Why `step` cannot run now: never reset, closed, or its episode over (with what to do)."""
        if self._phase == "new":
            return "step() called before reset(); call reset() first"
        if self._phase == "closed":
            return "step() called after close(); call reset() to start a new episode"
        ended = (
            "step() called with no live agents: the episode ended at the last step (every agent "
            "terminated or truncated); call reset() first."
        )
        if _called_from("supersuit"):
            return (
                f"{ended} SuperSuit stepped it on: its black_death_v3 (3.11) waits for every agent to be "
                "terminated *and* truncated at once, and each agent here ends one way or the other, so it "
                "never sees the end (SuperSuit's bug, fixed upstream in PR #265 but not released). Wrap the "
                "env in marine_zoo.wrappers.BlackDeath instead of supersuit.black_death_v3 (docs/clients.md)."
            )
        return (
            f"{ended} A wrapper that keeps finished agents in every dict until all are done: "
            "marine_zoo.wrappers.BlackDeath (docs/clients.md)."
        )

    def _track_encounters(self, agent: str, info: dict) -> None:
        """The agent's encounter with every other live ship now (and its closest approach during the last
        step) into its compliance log and ``info["encounters"]``."""
        ship = self._ships[agent]
        encounters = {
            o.name: (
                encounter(ship, o),
                swept_gap(ship.prev_x - o.prev_x, ship.prev_y - o.prev_y, ship.x - o.x, ship.y - o.y,
                           ship.radius + o.radius),
            )
            for o in self.world.live
            if o is not ship
        }  # fmt: skip
        self._encounters[agent] = encounters
        self._logs[agent].update(self.steps, ship, encounters)
        info["encounters"] = {name: e._asdict() for name, (e, _) in encounters.items()}

    # ------------------------------------------------------------------ views
    def state(self) -> np.ndarray:
        """Every object in the water, in fixed slots: ships then obstacles, each scaled into [-1, 1].

        ``state_slots`` ship slots (the own ship, then target j in slot j + 1), then the obstacle slots, in
        placement order; the slots an episode does not fill are zeros."""
        w = self._world("state")
        n_ships, n_obstacles = self.state_slots
        out = np.zeros(self.state_space.shape, dtype=np.float32)
        ships = out[: n_ships * _SHIP_STATE].reshape(n_ships, _SHIP_STATE)
        for row, s in zip(ships, w.ships):
            row[:] = [s.alive, *pose(w, s, _STATE_SPEED_SCALE), min(s.radius / _STATE_RADIUS_SCALE, 1.0)]
        obstacles = out[n_ships * _SHIP_STATE :].reshape(n_obstacles, _OBSTACLE_STATE)
        for row, o in zip(obstacles, w.obstacles):
            row[:] = (1.0, o.x / w.width, o.y / w.height, min(o.radius / _STATE_RADIUS_SCALE, 1.0))
        return out

    def snapshot(self):
        """A read-only :class:`~marine_zoo.world.WorldSnapshot` of every ship and obstacle now: what a
        privileged planner (``agents.PlannerPolicy``) sees. Changing it changes nothing in the env."""
        return self._world("snapshot").snapshot()

    def render(self):
        if self.render_mode is None:
            return None
        self._world("render")
        if self._window is None:
            from marine_zoo.rendering import Window  # OpenCV loads only for envs that draw

            self._window = Window()
        return self._window.render(self.world)

    def close(self) -> None:
        self.world = None
        self.agents = []
        self._live = set()
        self._phase = "closed"

    def _world(self, call: str) -> World:
        """The world, for ``call``; a ValueError before the first reset or after `close`."""
        if self.world is None:
            when = "after close()" if self._phase == "closed" else "before reset()"
            raise ValueError(f"{call}() called {when}; call reset() first")
        return self.world


def _called_from(package: str) -> bool:
    """Whether a function of ``package`` is on the call stack (an error's message names the caller)."""
    frame = sys._getframe(1)
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if name == package or name.startswith(package + "."):
            return True
        frame = frame.f_back
    return False


_ENV_KWARGS = tuple(inspect.signature(MarineZooEnv.__init__).parameters)[1:]


def _check_kwargs(kwargs: dict) -> None:
    bad = sorted(set(kwargs) - set(_ENV_KWARGS))
    if bad:
        raise ValueError(f"unknown keyword(s) {bad}; allowed: {list(_ENV_KWARGS)}")


def parallel_env(**kwargs) -> MarineZooEnv:
    """The ParallelEnv. Keywords: see :class:`MarineZooEnv`; unknown ones raise ValueError."""
    _check_kwargs(kwargs)
    return MarineZooEnv(**kwargs)


class MarineZooAECEnv(OrderEnforcingWrapper):
    """The AEC form of the ParallelEnv: PettingZoo's ``parallel_to_aec`` (an `OrderEnforcingWrapper` over
    its ``parallel_to_aec_wrapper``), whose errors say what is wrong in this project's words: ``step``
    before ``reset`` or after ``close`` raises ValueError (PettingZoo's own wrapper: an AssertionError), and
    each agent's action is checked when it is given (the ParallelEnv would see it only once the last agent
    has acted, and a bad one would be reported then), naming the agent. A done agent takes None."""

    def step(self, action) -> None:
        par = self.unwrapped
        if not self._has_reset or par._phase == "closed":
            when = "after close()" if par._phase == "closed" else "before reset()"
            raise ValueError(f"step() called {when}; call reset() first")
        if self.agents:
            agent = self.agent_selection
            if not (self.terminations[agent] or self.truncations[agent]):
                par.check_action(agent, action)
            elif action is not None:
                raise ValueError(
                    f"agent {agent!r} is done (terminated or truncated): step(None) for it, got {action!r}"
                )
        super().step(action)

    def observe(self, agent):
        if not self._has_reset:
            raise ValueError("observe() called before reset(); call reset() first")
        return super().observe(agent)

    def state(self):
        if not self._has_reset:
            raise ValueError("state() called before reset(); call reset() first")
        return super().state()


def env(**kwargs) -> MarineZooAECEnv:
    """The AEC form of :func:`parallel_env` (PettingZoo's ``parallel_to_aec``, with clearer errors:
    `MarineZooAECEnv`)."""
    return MarineZooAECEnv(parallel_to_aec_wrapper(parallel_env(**kwargs)))


raw_env = MarineZooEnv
