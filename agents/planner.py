"""`PlannerPolicy`: a privileged receding-horizon planner, the ceiling of every evaluation table.

It reads the true state of the world through the env's read-only ``snapshot()`` (never the
observation), predicts every other ship over a horizon, and scores a fixed family of macro-plans for
the ship it steers: "hold action a for k steps (k = 1 .. max_hold), then steer towards the goal
edge", plus "steer towards the goal edge now". Each plan is simulated with the world's own rules
(`marine_zoo.world.follow` for the dynamics, lag included, `reflect` for scripted ships at the
boundary, the swept closest-approach test for contacts: `swept_gaps` for ships and circle obstacles,
`capsule_gaps` for segments and the edges of polygons); the first action of the cheapest plan is
taken, and the planner plans again next step.

| plan outcome | cost |
|---|---|
| reaches the goal band at step t | t + closeness |
| none within ``horizon`` steps | horizon + the remaining distance at top speed + closeness |
| collision or out of bounds at step t | 10^6 - t (a later failure is less bad) |

closeness = max(0, ``margin`` - the plan's smallest gap in px): a plan that grazes another ship is worse.

Prediction: a scripted ship follows its behaviour's own model (``ShipState.expected_command``: a
``constant`` ship exactly, a ``random_walk`` one by its mean, straight on); a learning agent is
assumed to keep its current speed and turn rate. The plan family is closed under shifting (plan (a, k)
one step later is plan (a, k - 1)), so a plan found safe stays available while the prediction holds.

`PlannerPolicy.act_batch` (``predict_batch`` for envs) searches several snapshots at once, the plans of all
of them as rows of the same arrays (an evaluation's episodes in flight): each gets, to the bit, the costs
and the action it gets alone.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from gymnasium import spaces

from marine_zoo.kernels import swept_gaps
from marine_zoo.spec import ACTIONS, MAX_SPEED, STRAIGHT_ACTION
from marine_zoo.validation import check_finite, check_positive_int
from marine_zoo.world import GOAL_AXES, TAU, capsule_gaps, follow, reflect

#: the cost of a plan that fails (a collision or leaving the area), less its time
FAIL_COST = 1e6
#: heading of each goal edge's direction of travel
_GOAL_HEADING = {"top": math.pi / 2, "bottom": -math.pi / 2, "right": 0.0, "left": math.pi}
#: steer straight ahead (a4) once the heading error is below this (rad); the smallest turn is 0.1 rad
_ALIGNED = 0.05
#: up to this many other ships to predict, Python floats (a ship at a time) beat numpy's per-call overhead
_FEW_SHIPS = 4
#: `PlannerPolicy._costs` drops the plans that ended from its arrays once this fraction of them has (with at
#: least this many rows: below, numpy's per-call overhead outweighs the work saved)
_COMPACT_FRACTION, _COMPACT_ROWS = 0.3, 256


class PlannerPolicy:
    """A callable ``obs -> action`` (and ``predict(obs, deterministic=True)``) bound to one env.

    ``env`` is the ParallelEnv or the own-ship Gymnasium env (wrappers are looked through), on any
    task or scenario; ``agent`` names the ship it steers. It needs the discrete Table 1 actions.
    """

    name = "planner"

    def __init__(
        self, env, agent: str = "own_ship", horizon: int = 60, max_hold: int = 12, margin: float = 2.0
    ):
        base = getattr(env, "unwrapped", env)
        if not callable(getattr(base, "snapshot", None)):
            raise ValueError(f"PlannerPolicy needs a marine_zoo env with snapshot(), got {env!r}")
        par = getattr(base, "par", base)  # the own-ship env wraps a ParallelEnv
        if agent not in par.possible_agents:
            raise ValueError(f"unknown agent {agent!r}; allowed: {par.possible_agents}")
        space = par.action_space(agent)
        if not (isinstance(space, spaces.Discrete) and space.n == len(ACTIONS)):
            raise ValueError(
                f"PlannerPolicy needs the Discrete({len(ACTIONS)}) Table 1 actions, got {space!r}"
            )
        check_positive_int("horizon", horizon)
        check_positive_int("max_hold", max_hold)
        check_finite("margin (px)", margin, 0.0)
        self.env, self.index = base, par.agent_index[agent]
        self.horizon, self.margin = horizon, float(margin)
        # plans[p, t]: the action of plan p at step t, -1 where it steers towards the goal edge
        holds = [(a, k) for a in range(len(ACTIONS)) for k in range(1, max_hold + 1)]
        self.plans = np.full((len(holds) + 1, horizon), -1, np.int64)
        for p, (a, k) in enumerate(holds, start=1):
            self.plans[p, : min(k, horizon)] = a
        self._turns = ACTIONS[:, 1]

    def predict(self, obs=None, deterministic: bool = True) -> int:
        """The first action of the best plan from the env's current state (``obs`` is not used)."""
        return self.act(self.env.snapshot())

    def predict_batch(self, observations, envs) -> list[int]:
        """`predict` on each of ``envs`` (envs like the bound one: the same ship steered), all their plans
        searched at once; ``observations`` are not used. What `agents.evaluate` calls for its episodes in
        flight."""
        return self.act_batch([getattr(env, "unwrapped", env).snapshot() for env in envs])

    def __call__(self, obs=None) -> int:
        return self.predict(obs)

    # ------------------------------------------------------------------------------------- planning
    def act(self, snap) -> int:
        return self.act_batch([snap])[0]

    def act_batch(self, snaps) -> list[int]:
        """`act` on each snapshot: one search, vectorised over every snapshot's plans. Each snapshot's
        action is the one it gets alone, to the bit: every operation is elementwise (or a min / argmin
        along a snapshot's own axis), and a snapshot's empty slots (fewer ships or obstacles than
        another's) read as infinitely far."""
        mes = [snap.ships[self.index] for snap in snaps]
        actions = []
        for me, best in zip(mes, self._costs(snaps, mes).argmin(axis=1)):
            first = self.plans[best, 0]
            steer = first < 0  # steer towards the goal edge now
            actions.append(
                int(self._steer(np.array([me.heading]), _GOAL_HEADING[me.goal])[0] if steer else first)
            )
        return actions

    def _steer(self, heading: np.ndarray, desired) -> np.ndarray:
        """The Table 1 action whose turn best closes the heading error; a4 once aligned (``desired``
        broadcasts against ``heading``)."""
        error = (desired - heading + math.pi) % TAU - math.pi
        pick = np.abs(self._turns - error[..., None]).argmin(axis=-1)
        return np.where(np.abs(error) < _ALIGNED, STRAIGHT_ACTION, pick)

    def _tracks(self, snaps, mes):
        """Predicted centres of each snapshot's other live ships, (horizon + 1, B, S) each for B snapshots
        and S the most other ships any has, and their reaches (B, S): radius plus the own ship's. A
        snapshot's empty slots lie at 0 with reach -inf, so that every gap to them is inf."""
        others = [[s for s in snap.ships if s.alive and s.index != me.index] for snap, me in zip(snaps, mes)]
        ships = [(b, j, o) for b, row in enumerate(others) for j, o in enumerate(row)]
        tx = np.zeros((self.horizon + 1, len(snaps), max(map(len, others), default=0)))
        ty = np.zeros_like(tx)
        reach = np.full(tx.shape[1:], -np.inf)
        for b, j, o in ships:
            reach[b, j] = o.radius + mes[b].radius
        if len(ships) <= _FEW_SHIPS:  # Python floats, one ship at a time: faster than numpy for a few
            for b, j, o in ships:
                tx[:, b, j], ty[:, b, j] = self._track(o, snaps[b])
            return tx, ty, reach
        # Many ships (many snapshots): every ship's step at once, the same operations on numpy arrays
        # (numpy's cos and sin are math's, to the bit; a ship past the boundary mirrors back through
        # `reflect` itself, on floats, as rarely as it happens)
        b, j = (np.array(v, np.int64) for v in zip(*[(b, j) for b, j, _ in ships]))
        commands = [
            o.expected_command if o.expected_command is not None else (o.speed, o.turn) for *_, o in ships
        ]
        cmd_v, cmd_w = (np.array(c, np.float64) for c in zip(*commands))
        x, y, heading, speed, turn, speed_gain, turn_gain, radius = (
            np.array([getattr(o, f) for *_, o in ships], np.float64)
            for f in ("x", "y", "heading", "speed", "turn", "speed_gain", "turn_gain", "radius")
        )
        width = np.array([snaps[k].width for k in b], np.float64)
        height = np.array([snaps[k].height for k in b], np.float64)
        reflects = np.array([o.reflects for *_, o in ships], np.bool_)
        tx[0, b, j], ty[0, b, j] = x, y
        for t in range(1, self.horizon + 1):
            speed, turn, heading = follow(speed, turn, heading, cmd_v, cmd_w, speed_gain, turn_gain)
            x, y = x + speed * np.cos(heading), y + speed * np.sin(heading)
            inside = (radius <= x) & (x <= width - radius) & (radius <= y) & (y <= height - radius)
            out = np.flatnonzero(reflects & ~inside)
            crossed = zip(out, *(a[out].tolist() for a in (x, y, heading, radius, width, height)))
            for k, *ship in crossed:
                x[k], y[k], turned = reflect(*ship)
                if turned is not None:
                    heading[k] = turned
            tx[t, b, j], ty[t, b, j] = x, y
        return tx, ty, reach

    def _track(self, o, snap) -> tuple[list[float], list[float]]:
        """One other ship's predicted centres over the horizon (see the module)."""
        cmd_v, cmd_w = o.expected_command if o.expected_command is not None else (o.speed, o.turn)
        x, y, heading, speed, turn = o.x, o.y, o.heading, o.speed, o.turn
        xs, ys = [x], [y]
        for _ in range(self.horizon):
            speed, turn, heading = follow(speed, turn, heading, cmd_v, cmd_w, o.speed_gain, o.turn_gain)
            x, y = x + speed * math.cos(heading), y + speed * math.sin(heading)
            if o.reflects:
                x, y, turned = reflect(x, y, heading, o.radius, snap.width, snap.height)
                heading = heading if turned is None else turned
            xs.append(x)
            ys.append(y)
        return xs, ys

    def costs(self, snap, me) -> np.ndarray:
        """The cost of every plan from this state (see the module's table)."""
        return self._costs([snap], [me])[0]

    def _costs(self, snaps, mes) -> np.ndarray:
        """`costs` of every plan from each of B snapshots, (B, plans), all simulated at once: one row per
        (snapshot, plan), every operation elementwise, so a row's cost is the one its snapshot gets alone.
        Once enough rows have ended (reached the goal band, failed), they leave the arrays."""
        n = len(self.plans)
        tx, ty, t_reach = self._tracks(snaps, mes)
        circles = [[o for o in snap.obstacles if o.kind == "circle"] for snap in snaps]
        n_circles = max(map(len, circles), default=0)
        obs_x = np.zeros((len(snaps), n_circles))
        obs_y = np.zeros_like(obs_x)
        obs_reach = np.full_like(obs_x, -np.inf)  # an empty slot: never near
        for b, (row, me) in enumerate(zip(circles, mes)):
            obs_x[b, : len(row)] = [o.x for o in row]
            obs_y[b, : len(row)] = [o.y for o in row]
            obs_reach[b, : len(row)] = np.array([o.radius for o in row]) + me.radius
        edges = _Edges([snap.obstacles for snap in snaps], [me.radius for me in mes], self.margin)
        axes = [GOAL_AXES[me.goal] for me in mes]
        sizes = [(snap.width, snap.height)[axis] for snap, (axis, _) in zip(snaps, axes)]

        # the rows: which snapshot and plan, where its cost goes, its state and its snapshot's constants
        snap = np.repeat(np.arange(len(snaps)), n)
        plan = np.tile(np.arange(n), len(snaps))
        out = np.arange(len(snap))

        def rows(values, dtype=np.float64) -> np.ndarray:  # one value per snapshot, on each of its rows
            return np.array(list(values), dtype)[snap]

        on_x, positive = (
            rows((axis == 0 for axis, _ in axes), np.bool_),
            rows((s > 0 for _, s in axes), np.bool_),
        )
        size = rows(sizes)
        goal_fraction = rows(snap.goal_band / s for snap, s in zip(snaps, sizes))
        goal_band = rows(snap.goal_band for snap in snaps)
        width, height = rows(snap.width for snap in snaps), rows(snap.height for snap in snaps)
        desired = rows(_GOAL_HEADING[me.goal] for me in mes)
        speed_gain, turn_gain = rows(me.speed_gain for me in mes), rows(me.turn_gain for me in mes)
        x, y = rows(me.x for me in mes), rows(me.y for me in mes)
        heading, speed, turn = (
            rows(me.heading for me in mes),
            rows(me.speed for me in mes),
            rows(me.turn for me in mes),
        )
        steps = self.plans[plan]  # each row's action at each step (-1: steer towards the goal edge)
        per_row = len(snaps) > 1  # else the one snapshot's ships and obstacles broadcast against every row

        def objects(a: np.ndarray) -> np.ndarray:  # (B, k): each row's (rows, k), or the snapshot's (k,)
            return a[snap] if per_row else a[0]

        ships, ox, oy = objects(t_reach), objects(tx[0]), objects(ty[0])
        cx, cy, c_reach = objects(obs_x), objects(obs_y), objects(obs_reach)
        cost = np.zeros(len(snap))
        min_gap = np.full(len(snap), np.inf)
        done = np.zeros(len(snap), np.bool_)
        costs, gaps = np.zeros(len(snap)), np.full(len(snap), np.inf)  # by `out`: every row's, at its end
        # each row's coordinate along its goal axis, and the sign of its way there: one Python branch when
        # every snapshot's goal lies the same way (as on one task), else a where per step
        one_axis = None if on_x.any() != on_x.all() else bool(on_x[0])
        one_sign = None if positive.any() != positive.all() else bool(positive[0])

        def along(x, y):
            return np.where(on_x, x, y) if one_axis is None else (x if one_axis else y)

        def towards(plus, minus):
            return np.where(positive, plus, minus) if one_sign is None else (plus if one_sign else minus)

        for t in range(self.horizon):
            action = steps[:, t]
            steer = action < 0
            if steer.all():
                action = self._steer(heading, desired)
            elif len(steer) < _COMPACT_ROWS:
                action = np.where(steer, self._steer(heading, desired), action)
            elif steer.any():  # only the rows that steer (the others hold their action)
                action = action.copy()
                action[steer] = self._steer(heading[steer], desired[steer])
            speed, turn, heading = follow(
                speed, turn, heading, ACTIONS[action, 0], ACTIONS[action, 1], speed_gain, turn_gain
            )
            nx, ny = x + speed * np.cos(heading), y + speed * np.sin(heading)
            gap = np.full(len(x), np.inf)
            if ships.shape[-1]:
                onx, ony = objects(tx[t + 1]), objects(ty[t + 1])
                gap = _closest(x, y, nx, ny, ox, oy, onx, ony, ships)
                ox, oy = onx, ony
            if n_circles:
                gap = np.minimum(gap, _closest(x, y, nx, ny, cx, cy, cx, cy, c_reach))
            if edges.count:
                gap = np.minimum(gap, edges.gaps(x, y, nx, ny, snap))
            x, y = nx, ny
            live = ~done
            min_gap = np.where(live, np.minimum(min_gap, gap), min_gap)
            pos = along(x, y)
            remaining = towards((size - pos) / size, pos / size)
            hit = live & (gap <= 0.0)
            reached = live & ~hit & (remaining <= goal_fraction)
            failed = hit | (live & ~reached & ((x < 0) | (x > width) | (y < 0) | (y > height)))
            cost[failed] = FAIL_COST - t
            cost[reached] = t + 1
            done |= failed | reached
            ended = np.count_nonzero(done)
            if ended == len(done):
                break
            if len(done) >= _COMPACT_ROWS and ended >= _COMPACT_FRACTION * len(done):  # the ended rows leave
                costs[out[done]], gaps[out[done]] = cost[done], min_gap[done]
                keep = ~done
                (snap, steps, out, on_x, positive, size, goal_fraction, goal_band, width, height, desired,
                 speed_gain, turn_gain, x, y, heading, speed, turn, cost, min_gap, done) = (
                    a[keep]
                    for a in (snap, steps, out, on_x, positive, size, goal_fraction, goal_band, width,
                              height, desired, speed_gain, turn_gain, x, y, heading, speed, turn, cost,
                              min_gap, done)
                )  # fmt: skip
                if per_row:
                    ships, ox, oy, cx, cy, c_reach = (a[keep] for a in (ships, ox, oy, cx, cy, c_reach))
        open_ = ~done
        if open_.any():
            pos = along(x, y)
            left = towards(size - pos, pos) - goal_band
            cost[open_] = self.horizon + np.maximum(left[open_], 0.0) / MAX_SPEED
        costs[out], gaps[out] = cost, min_gap
        safe = costs < FAIL_COST / 2
        costs[safe] += np.maximum(self.margin - gaps[safe], 0.0)
        return costs.reshape(len(snaps), n)


class _Edges:
    """The segment obstacles and the polygons' edges, as seen by one ship in each of B snapshots: ``gaps``
    gives each plan's smallest swept gap to its snapshot's edges over one step.

    A plan's gap only counts once it is below the margin (a touch, or the closeness cost), so a pair
    whose boxes, grown by the ship's radius, the edge's half-width and the margin, do not overlap cannot
    matter: the exact `capsule_gaps` runs on the few pairs that pass that cheap test, and the others
    read as inf. A snapshot with fewer edges than another has empty slots whose box is empty.
    """

    def __init__(self, obstacles_of, radii, margin: float) -> None:
        per_snapshot = []
        for obstacles in obstacles_of:
            edges = []
            for o in obstacles:
                if o.kind == "segment":
                    edges.append((*o.vertices[0], *o.vertices[1], o.edge_radius))
                elif o.kind == "polygon":
                    corners = o.vertices
                    edges += [(*corners[i - 1], *corners[i], o.edge_radius) for i in range(len(corners))]
            per_snapshot.append(edges)
        self.count = max(map(len, per_snapshot), default=0)
        shape = (len(per_snapshot), self.count)
        self.ax, self.ay, self.bx, self.by, self.reach = (np.zeros(shape) for _ in range(5))
        self.x_lo, self.y_lo = np.full(shape, np.inf), np.full(shape, np.inf)  # empty slots: empty boxes
        self.x_hi, self.y_hi = np.full(shape, -np.inf), np.full(shape, -np.inf)
        for b, (edges, radius) in enumerate(zip(per_snapshot, radii)):
            ax, ay, bx, by, half_width = np.array(edges, np.float64).reshape(-1, 5).T
            k = len(edges)
            reach = half_width + radius
            grow = reach + margin
            self.ax[b, :k], self.ay[b, :k], self.bx[b, :k], self.by[b, :k] = ax, ay, bx, by
            self.reach[b, :k] = reach
            self.x_lo[b, :k], self.x_hi[b, :k] = np.minimum(ax, bx) - grow, np.maximum(ax, bx) + grow
            self.y_lo[b, :k], self.y_hi[b, :k] = np.minimum(ay, by) - grow, np.maximum(ay, by) + grow

    def gaps(self, x, y, nx, ny, snap) -> np.ndarray:
        """Each plan's smallest gap moving from (x, y) to (nx, ny) (inf where none is near): plan i of
        snapshot ``snap[i]``."""
        near = (
            (np.minimum(x, nx)[:, None] <= self.x_hi[snap])
            & (np.maximum(x, nx)[:, None] >= self.x_lo[snap])
            & (np.minimum(y, ny)[:, None] <= self.y_hi[snap])
            & (np.maximum(y, ny)[:, None] >= self.y_lo[snap])
        )
        plan, edge = np.nonzero(near)
        gap = np.full(len(x), np.inf)
        if len(plan):
            b = snap[plan]
            pair_gaps = capsule_gaps(
                x[plan], y[plan], nx[plan], ny[plan],
                self.ax[b, edge], self.ay[b, edge], self.bx[b, edge], self.by[b, edge], self.reach[b, edge],
            )  # fmt: skip
            np.minimum.at(gap, plan, pair_gaps)
        return gap


def _closest(x, y, nx, ny, ox, oy, onx, ony, reach) -> np.ndarray:
    """Each plan's smallest swept gap over one step to objects moving from (ox, oy) to (onx, ony): plans
    (rows,), objects (rows, objects) or (objects,), the same for every row."""
    gaps = swept_gaps(x[:, None] - ox, y[:, None] - oy, nx[:, None] - onx, ny[:, None] - ony, reach)
    if gaps.shape[1] > 8:
        return gaps.min(axis=1)
    return functools.reduce(np.minimum, gaps.T)  # the same minimum, column by column: faster for a few
