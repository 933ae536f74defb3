"""``MarineZooVectorEnv``: N worlds of one task stepped together as numpy arrays, a Gymnasium ``VectorEnv``
of the own ship.

    envs = marine_zoo.vector_env(task="D", num_envs=1024)
    # or: gymnasium.make_vec("marine_zoo/TaskD-v0", num_envs=1024)
    obs, infos = envs.reset(seed=0)                  # (1024, 44) float32
    obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())

Each sub-env is the own-ship env (`marine_zoo.OwnShipEnv`) of the task: the same observation and action
spaces, rewards, events and step limit. Every rule (dynamics, reflection, contacts, events, rewards,
observations) is the one function of `marine_zoo.rules`, `marine_zoo.rewards` and the observation type
that the single env calls, here over arrays; so from the same placements (``reset(options={"scenarios":
[...]})``) the batch equals N single envs step for step (tests/test_vector.py, every task).

What differs is where motion is integrated: the single env's ships are pymunk bodies; here position plus
velocity is one array addition, the same bits as pymunk's step (p + v dt with dt = 1 and no forces). pymunk
steps one space at a time and its Python calls cost about 2 us a body, so it cannot serve N worlds at
numpy's cost per element (docs/benchmarks.md, "Batched env").

- **Tasks**: ships and circle obstacles with ``constant`` traffic: A-D and their Large twins, or a
  `TaskSpec` like them. Not ``Coast`` (polygons), ``Imazu`` (scenarios) or other behaviours.
- **Observation**: ``kinematics`` (``obs_options`` as the single env's), batched: ``(num_envs, 8 + 9 K)``.
- **Action**: ``discrete`` (a ``(num_envs,)`` int array) or ``continuous`` (``(num_envs, 2)``).
- **Reward**: ``typical`` or ``enhanced`` (without its COLREG term).
- **Random starts**: sampled for all resetting worlds at once, each object rejection-sampled as the single
  env does: the same distribution, not the same numbers (one generator for the batch, seeded by
  ``reset(seed=...)``).
- **Autoreset**: Gymnasium's modes. ``"next_step"`` (default): the step after an end returns the new
  start, reward 0, not terminated. ``"same_step"``: the new start at once, the last observation in
  ``infos["final_obs"]`` and its info in ``infos["final_info"]``.
- **Info**: at an episode's end, for those worlds (with Gymnasium's ``_key`` masks): ``event``
  ("goal", "collision", "out_of_bounds", "truncated"), ``hit`` (what it hit, or None), ``steps``,
  ``min_distance``, ``efficiency``.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from marine_zoo.actions import make_actions
from marine_zoo.observations import make_observation
from marine_zoo.observations.base import own_features
from marine_zoo.observations.kinematics import OBJECT_FEATURES, center_gap
from marine_zoo.own_ship import Symmetry
from marine_zoo.rewards import make_reward
from marine_zoo.rules import (
    ARRAYS,
    COLLISION,
    EVENTS,
    GOAL,
    NO_EVENT,
    closest_point_of_approach,
    deviation,
    event_code,
    follow,
    inside,
    mirror_back,
    out_of_bounds,
    reflected_cpa,
    remaining,
    swept_gap,
)
from marine_zoo.scenario import parse_scenario
from marine_zoo.spec import ACTIONS, DYNAMICS, MAX_SPEED, Placement, TaskSpec, get_task
from marine_zoo.validation import check_choice, check_positive_int

OBS_TYPES = ("kinematics",)
AUTORESET_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
_MAX_TRIES = 10_000
_SHIP_FIELDS = ("x", "y", "px", "py", "heading", "speed", "turn", "vx", "vy", "cruise", "radius")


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
    ) -> None:
        self.num_envs = check_positive_int("num_envs", num_envs)
        self.task = t = get_task(task)
        _check_supported(t)
        check_choice("obs_type", obs_type, OBS_TYPES)
        check_choice("autoreset_mode", autoreset_mode, tuple(AUTORESET_MODES))
        self.metadata = {**self.metadata, "autoreset_mode": AUTORESET_MODES[autoreset_mode]}
        self._same_step = autoreset_mode == "same_step"
        self.obs_type = make_observation(obs_type, t.width, t.height, obs_options)
        self.reward_fn = make_reward(reward, **(reward_options or {}))
        if self.reward_fn.uses_colreg:
            raise ValueError("the batched env has no COLREG encounters: use w_colreg=0 or the single env")
        self.actions_type = make_actions(action_type)
        self._discrete = action_type == "discrete"
        self.max_cycles = t.max_cycles if max_cycles is None else check_positive_int("max_cycles", max_cycles)

        self.single_observation_space = self.obs_type.space
        self.single_action_space = self.actions_type.space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        n, s, o = self.num_envs, 1 + t.n_targets, t.n_obstacles
        for name in _SHIP_FIELDS:
            setattr(self, name, np.zeros((n, s)))
        self.alive = np.zeros((n, s), dtype=bool)
        self.ox, self.oy, self.orad = np.zeros((3, n, o))
        own_gains, target_gains = DYNAMICS[t.dynamics].gains(), DYNAMICS["small"].gains()
        self.speed_gain = np.array([own_gains[0]] + [target_gains[0]] * t.n_targets)
        self.turn_gain = np.array([own_gains[1]] + [target_gains[1]] * t.n_targets)
        self.reflects = t.target_boundary == "reflect"
        self.goal_fraction = t.goal_band / t.height
        self.steps = np.zeros(n, dtype=np.int64)
        self.min_distance = np.full(n, math.inf)
        self.straight_steps = np.ones(n, dtype=np.int64)
        self._obs = np.zeros((n, *self.single_observation_space.shape), dtype=np.float32)
        self._done = np.zeros(n, dtype=bool)  # next_step mode: these reset at the next step
        self.np_random = np.random.default_rng()
        self._commands = ACTIONS.astype(np.float64)
        #: the mirror x -> W - x of every world (as `OwnShipEnv.symmetry`), for ``DQNConfig.mirror_augment``
        self.symmetry = Symmetry(self.obs_type.mirror, self.actions_type.mirror) if self._discrete else None
        #: what a collision hit, by `_closest_approach`'s index (the single env's names)
        self._hit_names = np.array(
            [f"target_{k}" for k in range(t.n_targets)] + [f"obstacle_{k}" for k in range(o)]
        )

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        options = options or {}
        bad = sorted(set(options) - {"scenarios"})
        if bad:
            raise ValueError(f"unknown reset option(s) {bad}; known: ['scenarios']")
        every = np.arange(self.num_envs)
        if "scenarios" in options:
            scenarios = list(options["scenarios"])
            if len(scenarios) != self.num_envs:
                raise ValueError(
                    f"options['scenarios'] has {len(scenarios)} scenarios; num_envs is {self.num_envs}"
                )
            for i, scenario in enumerate(scenarios):
                self._place(
                    i, scenario if isinstance(scenario, Placement) else parse_scenario(scenario, self.task, 0)
                )
            self._started(every)
        else:
            self._sample(every)
        self._done[:] = False
        self._observe(every)
        return self._obs.copy(), {}

    def _place(self, i: int, placement) -> None:
        """World i from a parsed scenario (`marine_zoo.scenario.Placement`)."""
        ships = [placement.own, *placement.targets]
        if len(ships) != self.x.shape[1] or len(placement.obstacles) != self.ox.shape[1]:
            raise ValueError(
                f"scenario {i} has {len(ships) - 1} targets and {len(placement.obstacles)} obstacles; the "
                f"batched env of task {self.task.name!r} needs {self.x.shape[1] - 1} and {self.ox.shape[1]}"
            )
        for k, p in enumerate(ships):
            if p.dynamics != (self.task.dynamics if k == 0 else "small"):
                raise ValueError(
                    f"scenario {i}'s ship {k} has dynamics {p.dynamics!r}; the task's: {self.task.dynamics!r}"
                )
            if k and (p.behavior != "constant" or p.boundary != self.task.target_boundary):
                raise ValueError(
                    f"scenario {i}'s target {k - 1} is {p.behavior!r} with boundary {p.boundary!r}; the "
                    f"batched env runs 'constant' targets with the task's boundary "
                    f"{self.task.target_boundary!r}"
                )
            self.x[i, k], self.y[i, k] = p.position
            self.heading[i, k], self.speed[i, k], self.radius[i, k] = p.heading, p.speed, p.radius
        for k, ob in enumerate(placement.obstacles):
            if ob.kind != "circle":
                raise ValueError(
                    f"scenario {i}'s obstacle {k} is a {ob.kind}; the batched env has circles only"
                )
            self.ox[i, k], self.oy[i, k], self.orad[i, k] = ob.bounds()

    def _sample(self, idx: np.ndarray) -> None:
        """Random starts for worlds ``idx``: every object rejection-sampled, in the single env's order
        (`marine_zoo.scenario.sample_placement`), for all of them at once."""
        t, rng, n = self.task, self.np_random, len(idx)
        placed = [(np.full(n, t.own_start[0]), np.full(n, t.own_start[1]), t.own_radius)]

        def draw(lo_x, hi_x, lo_y, hi_y, r, clearance, ok):
            x, y = np.empty(n), np.empty(n)
            pending = np.arange(n)
            for _ in range(_MAX_TRIES):
                cx = rng.uniform(lo_x, hi_x, len(pending))
                cy = rng.uniform(lo_y, hi_y, len(pending))
                good = ok(cx, cy)
                for px, py, pr in placed:
                    dx, dy = cx - px[pending], cy - py[pending]
                    good &= np.sqrt(dx * dx + dy * dy) > r + pr + clearance
                x[pending[good]], y[pending[good]] = cx[good], cy[good]
                pending = pending[~good]
                if not len(pending):
                    placed.append((x, y, r))
                    return x, y
            raise ValueError(
                f"could not place an object in task {t.name!r} without overlap; enlarge its region"
            )

        x0, x1, y0, y1 = t.obstacle_region
        ro, top = t.obstacle_radius, t.height - t.goal_band
        for k in range(t.n_obstacles):
            self.ox[idx, k], self.oy[idx, k] = draw(
                x0, x1, y0, y1, ro, t.spawn_clearance, lambda cx, cy: cy + ro + t.spawn_clearance <= top
            )
        self.orad[idx] = ro
        rt, (sx, sy) = t.target_radius, t.own_start

        def far(cx, cy):
            dx, dy = cx - sx, cy - sy
            return np.sqrt(dx * dx + dy * dy) >= t.target_min_start_distance

        for k in range(1, 1 + t.n_targets):
            self.x[idx, k], self.y[idx, k] = draw(rt, t.width - rt, rt, t.height - rt, rt, 0.0, far)
            self.heading[idx, k] = rng.uniform(0.0, 2 * math.pi, n)
        self.x[idx, 0], self.y[idx, 0] = sx, sy
        self.heading[idx, 0] = t.own_heading
        self.speed[idx, 0], self.speed[idx, 1:] = t.own_speed, t.target_speed
        self.radius[idx, 0], self.radius[idx, 1:] = t.own_radius, rt
        self._started(idx)

    def _started(self, idx: np.ndarray) -> None:
        """The rest of worlds ``idx``'s start from positions, headings, speeds and radii (`World.load`)."""
        self.heading[idx] %= 2 * math.pi
        h, v = self.heading[idx], self.speed[idx]
        self.vx[idx], self.vy[idx] = v * np.cos(h), v * np.sin(h)
        self.px[idx], self.py[idx] = self.x[idx], self.y[idx]
        self.turn[idx] = 0.0
        self.cruise[idx] = self.speed[idx]  # a constant target's command (`behaviors.Behavior.reset`)
        self.alive[idx] = True
        self.steps[idx] = 0
        self.min_distance[idx] = math.inf
        t = self.task
        to_goal = (
            remaining(self.x[idx, 0], self.y[idx, 0], "top", t.width, t.height) - self.goal_fraction
        ) * t.height
        self.straight_steps[idx] = np.maximum(1, np.ceil(to_goal / MAX_SPEED))

    # ------------------------------------------------------------------ state
    _STATE = (
        *_SHIP_FIELDS,
        "alive",
        "ox",
        "oy",
        "orad",
        "steps",
        "min_distance",
        "straight_steps",
        "_obs",
        "_done",
    )

    def get_state(self) -> dict:
        """Every world's state and the generator's, as numpy arrays and plain values: `set_state` puts
        a batch back exactly where it was (a learner's checkpoint holds it: a resumed run is the same run)."""
        return {
            "arrays": {k: getattr(self, k).copy() for k in self._STATE},
            "rng": self.np_random.bit_generator.state,
        }

    def set_state(self, state: dict) -> None:
        arrays = state["arrays"]
        for k in self._STATE:
            mine, theirs = getattr(self, k), np.asarray(arrays[k])
            if theirs.shape != mine.shape:
                raise ValueError(f"state {k!r} has shape {theirs.shape}; this batched env's is {mine.shape}")
            setattr(self, k, theirs.astype(mine.dtype, copy=True))
        self.np_random = np.random.default_rng()
        self.np_random.bit_generator.state = state["rng"]

    # ------------------------------------------------------------------ step
    def step(self, actions):
        cmd_v, cmd_w = self._command(actions)
        t = self.task
        with np.errstate(all="ignore"):  # masked lanes (dead ships, empty rows) may hold inf
            self._move(cmd_v, cmd_w)
            self.steps += 1
            gap, hit = self._closest_approach()
            np.minimum(self.min_distance, gap, out=self.min_distance)
            x, y = self.x[:, 0], self.y[:, 0]
            rem = remaining(x, y, "top", t.width, t.height)
            out = out_of_bounds(x, y, t.width, t.height)
            events = event_code(gap, rem, self.goal_fraction, out, ARRAYS)
            rewards = self.reward_fn.batch(events, rem, deviation(x, y, "top", t.width, t.height, ARRAYS))
            terminations = events != NO_EVENT
            truncations = ~terminations & (self.steps >= self.max_cycles)
            waiting = np.flatnonzero(self._done)  # next_step mode: worlds that ended last step start now,
            if waiting.size:  # before the observation, which then shows their new start
                self._sample(waiting)
                rewards[waiting], terminations[waiting], truncations[waiting] = 0.0, False, False
            self._observe(None)
        ended = terminations | truncations
        obs = self._obs.copy()
        self._done = ended if not self._same_step else self._done
        if not ended.any():
            return obs, rewards, terminations, truncations, {}
        done = np.flatnonzero(ended)
        infos = self._end_infos(done, events, hit, truncations)
        if self._same_step:
            final = np.where(ended[:, None], obs, 0.0).astype(np.float32)
            infos = {"final_obs": final, "_final_obs": ended, "final_info": infos, "_final_info": ended}
            self._sample(done)
            with np.errstate(all="ignore"):
                self._observe(done)
            obs[done] = self._obs[done]
        return obs, rewards, terminations, truncations, infos

    def _command(self, actions):
        n = self.num_envs
        if self._discrete:
            a = np.asarray(actions)
            if a.shape != (n,) or a.dtype.kind not in "iu" or a.min() < 0 or a.max() >= len(ACTIONS):
                raise ValueError(
                    f"actions must be {n} ints in 0..{len(ACTIONS) - 1} (shape ({n},)), got shape {a.shape} "
                    f"dtype {a.dtype}" + (f" range {a.min()}..{a.max()}" if a.size else "")
                )
            cmd = self._commands[a]
            return cmd[:, 0], cmd[:, 1]
        a = np.asarray(actions, dtype=np.float64)
        space = self.single_action_space
        if a.shape != (n, 2) or not np.all(np.isfinite(a)) or (a < space.low).any() or (a > space.high).any():
            raise ValueError(
                f"actions must be shape ({n}, 2), v in [0, {space.high[0]:g}] and omega in "
                f"[{space.low[1]:g}, {space.high[1]:g}], got shape {a.shape}"
            )
        return a[:, 0], a[:, 1]

    def _move(self, cmd_v, cmd_w) -> None:
        """Dynamics, motion and the boundary: `World.step` over every world at once."""
        t = self.task
        cv, cw = self.cruise.copy(), np.zeros_like(self.turn)
        cv[:, 0], cw[:, 0] = cmd_v, cmd_w
        self.speed, self.turn, self.heading = follow(
            self.speed, self.turn, self.heading, cv, cw, self.speed_gain, self.turn_gain
        )
        self.speed[~self.alive] = 0.0  # a ship that left stays still (as `World.remove`)
        self.vx, self.vy = self.speed * np.cos(self.heading), self.speed * np.sin(self.heading)
        self.px, self.py = self.x, self.y
        self.x, self.y = self.x + self.vx, self.y + self.vy  # pymunk's step: p + v dt, dt = 1
        x, y, r = self.x[:, 1:], self.y[:, 1:], self.radius[:, 1:]
        if self.reflects:
            crossed = np.nonzero(~inside(x, y, r, t.width, t.height) & self.alive[:, 1:])
            if crossed[0].size:
                i, k = crossed[0], crossed[1] + 1
                nx, ny, nh = mirror_back(self.x[i, k], self.y[i, k], self.heading[i, k], self.radius[i, k],
                                         t.width, t.height, ARRAYS)  # fmt: skip
                self.x[i, k], self.y[i, k], self.heading[i, k] = nx, ny, nh
                self.vx[i, k], self.vy[i, k] = self.speed[i, k] * np.cos(nh), self.speed[i, k] * np.sin(nh)
        else:
            leaving = out_of_bounds(x, y, t.width, t.height) & self.alive[:, 1:]
            if leaving.any():
                self.alive[:, 1:] &= ~leaving
                for a in (self.speed, self.vx, self.vy):
                    a[:, 1:][leaving] = 0.0

    def _closest_approach(self):
        """The own ship's least edge-to-edge gap during the step to any live target or obstacle, and what
        (ship index 1.., then obstacles from 1 + n_targets; as `World.closest_approach`, first of equals)."""
        x0, y0, px0, py0, r0 = (
            self.x[:, :1],
            self.y[:, :1],
            self.px[:, :1],
            self.py[:, :1],
            self.radius[:, :1],
        )
        ships = swept_gap(px0 - self.px[:, 1:], py0 - self.py[:, 1:], x0 - self.x[:, 1:], y0 - self.y[:, 1:],
                          r0 + self.radius[:, 1:], ARRAYS)  # fmt: skip
        ships[~self.alive[:, 1:]] = math.inf
        rocks = swept_gap(px0 - self.ox, py0 - self.oy, x0 - self.ox, y0 - self.oy, r0 + self.orad, ARRAYS)
        gaps = np.concatenate([ships, rocks], axis=1)
        if not gaps.shape[1]:
            return np.full(self.num_envs, math.inf), np.full(self.num_envs, -1)
        what = gaps.argmin(axis=1)
        return gaps[np.arange(self.num_envs), what], what

    def _end_infos(self, done, events, hit, truncations) -> dict:
        n = self.num_envs
        event = np.full(n, None, dtype=object)
        event[done] = [EVENTS[e] for e in events[done]]
        event[truncations] = "truncated"
        what = np.full(n, None, dtype=object)
        collided = events == COLLISION
        what[collided] = self._hit_names[hit[collided]]
        efficiency = np.where(events == GOAL, self.straight_steps / np.maximum(self.steps, 1), 0.0)
        mask = np.zeros(n, dtype=bool)
        mask[done] = True
        infos = {"event": event, "hit": what, "steps": self.steps.copy(),
                 "min_distance": self.min_distance.copy(), "efficiency": efficiency}  # fmt: skip
        return {**infos, **{f"_{k}": mask for k in infos}}

    # ------------------------------------------------------------------ observe
    def _observe(self, idx) -> None:
        """Kinematics observations of the own ships of worlds ``idx`` (None: all) into ``self._obs``, as
        `KinematicsObservation.observe` builds one."""
        sel = slice(None) if idx is None else idx
        t, ob = self.task, self.obs_type
        x, y, h = self.x[sel, 0], self.y[sel, 0], self.heading[sel, 0]
        c, s = np.cos(h), np.sin(h)
        own = own_features(
            x, y, c, s, self.speed[sel, 0], self.turn[sel, 0], "top", t.width, t.height, ARRAYS
        )
        out = self._obs[sel] if idx is None else np.zeros((len(idx), self._obs.shape[1]), np.float32)
        out[:, : len(own)] = np.stack(own, axis=1)
        # every other object as (x, y, vx, vy, r, moving, reflects), targets first as `nearest` lists them
        n = len(x)
        ax = np.concatenate([self.x[sel, 1:], self.ox[sel]], axis=1)
        ay = np.concatenate([self.y[sel, 1:], self.oy[sel]], axis=1)
        m = ax.shape[1]
        if m:
            nt = self.task.n_targets
            ar = np.concatenate([self.radius[sel, 1:], self.orad[sel]], axis=1)
            avx = np.concatenate([self.vx[sel, 1:], np.zeros((n, m - nt))], axis=1)
            avy = np.concatenate([self.vy[sel, 1:], np.zeros((n, m - nt))], axis=1)
            gaps = center_gap(ax - x[:, None], ay - y[:, None], ar, np.sqrt)
            gaps[:, :nt][~self.alive[sel, 1:]] = math.inf
            k = min(ob.k, m)
            order = np.argsort(gaps, axis=1, kind="stable")[:, :k]
            rows = np.arange(n)[:, None]
            present = np.isfinite(gaps[rows, order])
            moving = (order < nt).astype(np.float64)
            ox, oy, ovx, ovy, orr = (a[rows, order] for a in (ax, ay, avx, avy, ar))
            sx, sy = x[:, None], y[:, None]
            svx, svy, sr = self.vx[sel, :1], self.vy[sel, :1], self.radius[sel, :1]
            dx, dy, dvx, dvy = ox - sx, oy - sy, ovx - svx, ovy - svy
            tcpa, dcpa = closest_point_of_approach(dx, dy, dvx, dvy, orr + sr, ARRAYS)
            folded = np.nonzero(present & (order < nt)) if self.reflects else ((), ())
            if len(folded[0]):
                i, j = folded
                tcpa[i, j], dcpa[i, j] = reflected_cpa(
                    x[i], y[i], svx[i, 0], svy[i, 0], sr[i, 0], ox[i, j], oy[i, j], ovx[i, j], ovy[i, j],
                    orr[i, j], t.width, t.height, ob.tcpa_scale, ARRAYS,
                )  # fmt: skip
            feats = ob.scaled(dx, dy, dvx, dvy, orr, moving, tcpa, dcpa, c[:, None], s[:, None], ARRAYS)
            block = np.stack([np.ones_like(dx), *feats], axis=2) * present[:, :, None]
            start = len(own)
            out[:, start : start + k * len(OBJECT_FEATURES)] = block.reshape(n, -1)
            out[:, start + k * len(OBJECT_FEATURES) :] = 0.0
        if idx is not None:
            self._obs[idx] = out


def _check_supported(t: TaskSpec) -> None:
    if t.fixed_obstacles:
        raise ValueError(
            f"task {t.name!r} has fixed obstacles (polygons, segments); the batched env has circles only"
        )
    if t.n_targets and t.target_behavior != "constant":
        raise ValueError(
            f"task {t.name!r}'s targets are {t.target_behavior!r}; the batched env runs 'constant' ones only"
        )
    if t.name == "Imazu":
        raise ValueError("task 'Imazu' starts from its encounter scenarios; use the single env")


def vector_env(task: str | TaskSpec = "D", num_envs: int = 8, **env_kwargs) -> MarineZooVectorEnv:
    """``num_envs`` worlds of ``task`` stepped together (`MarineZooVectorEnv`; ``env_kwargs`` as its)."""
    return MarineZooVectorEnv(num_envs, task=task, **env_kwargs)
