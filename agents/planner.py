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
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from marine_zoo.spec import ACTIONS, MAX_SPEED, STRAIGHT_ACTION
from marine_zoo.validation import check_finite, check_positive_int
from marine_zoo.world import GOAL_AXES, TAU, capsule_gaps, follow, reflect, swept_gaps

#: the cost of a plan that fails (a collision or leaving the area), less its time
FAIL_COST = 1e6
#: heading of each goal edge's direction of travel
_GOAL_HEADING = {"top": math.pi / 2, "bottom": -math.pi / 2, "right": 0.0, "left": math.pi}
#: steer straight ahead (a4) once the heading error is below this (rad); the smallest turn is 0.1 rad
_ALIGNED = 0.05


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

    def __call__(self, obs=None) -> int:
        return self.predict(obs)

    # ------------------------------------------------------------------------------------- planning
    def act(self, snap) -> int:
        me = snap.ships[self.index]
        first = self.plans[self._best(snap, me), 0]
        if first >= 0:
            return int(first)
        return int(self._steer(np.array([me.heading]), _GOAL_HEADING[me.goal])[0])

    def _steer(self, heading: np.ndarray, desired: float) -> np.ndarray:
        """The Table 1 action whose turn best closes the heading error; a4 once aligned."""
        error = (desired - heading + math.pi) % TAU - math.pi
        pick = np.abs(self._turns[None, :] - error[:, None]).argmin(axis=1)
        return np.where(np.abs(error) < _ALIGNED, STRAIGHT_ACTION, pick)

    def _tracks(self, snap, me):
        """Predicted centres of the other live ships, (horizon + 1, n) each, and their radii."""
        others = [s for s in snap.ships if s.alive and s.index != me.index]
        tx = np.empty((self.horizon + 1, len(others)))
        ty = np.empty_like(tx)
        for j, o in enumerate(others):
            cmd_v, cmd_w = o.expected_command if o.expected_command is not None else (o.speed, o.turn)
            x, y, heading, speed, turn = o.x, o.y, o.heading, o.speed, o.turn
            tx[0, j], ty[0, j] = x, y
            for t in range(1, self.horizon + 1):
                speed, turn, heading = follow(speed, turn, heading, cmd_v, cmd_w, o.speed_gain, o.turn_gain)
                x, y = x + speed * math.cos(heading), y + speed * math.sin(heading)
                if o.reflects:
                    x, y, turned = reflect(x, y, heading, o.radius, snap.width, snap.height)
                    heading = heading if turned is None else turned
                tx[t, j], ty[t, j] = x, y
        return tx, ty, np.array([o.radius for o in others])

    def _best(self, snap, me) -> int:
        return int(self.costs(snap, me).argmin())

    def costs(self, snap, me) -> np.ndarray:
        """The cost of every plan from this state (see the module's table)."""
        tx, ty, t_radius = self._tracks(snap, me)
        circles = [o for o in snap.obstacles if o.kind == "circle"]
        obs_x = np.array([o.x for o in circles])
        obs_y = np.array([o.y for o in circles])
        obs_reach = np.array([o.radius for o in circles]) + me.radius
        edges = _Edges(snap.obstacles, me.radius, self.margin)
        axis, sign = GOAL_AXES[me.goal]
        size = (snap.width, snap.height)[axis]
        goal_fraction = snap.goal_band / size
        desired = _GOAL_HEADING[me.goal]

        n = len(self.plans)
        x, y = np.full(n, me.x), np.full(n, me.y)
        heading, speed, turn = np.full(n, me.heading), np.full(n, me.speed), np.full(n, me.turn)
        cost = np.zeros(n)
        min_gap = np.full(n, np.inf)
        done = np.zeros(n, np.bool_)
        for t in range(self.horizon):
            action = self.plans[:, t]
            action = np.where(action < 0, self._steer(heading, desired), action)
            speed, turn, heading = follow(
                speed, turn, heading, ACTIONS[action, 0], ACTIONS[action, 1], me.speed_gain, me.turn_gain
            )
            nx, ny = x + speed * np.cos(heading), y + speed * np.sin(heading)
            gap = np.full(n, np.inf)
            if len(t_radius):
                gap = _closest(x, y, nx, ny, tx[t], ty[t], tx[t + 1], ty[t + 1], t_radius + me.radius)
            if len(obs_x):
                gap = np.minimum(gap, _closest(x, y, nx, ny, obs_x, obs_y, obs_x, obs_y, obs_reach))
            if edges.count:
                gap = np.minimum(gap, edges.gaps(x, y, nx, ny))
            x, y = nx, ny
            live = ~done
            min_gap = np.where(live, np.minimum(min_gap, gap), min_gap)
            pos = x if axis == 0 else y
            remaining = (size - pos) / size if sign > 0 else pos / size
            hit = live & (gap <= 0.0)
            reached = live & ~hit & (remaining <= goal_fraction)
            failed = hit | (live & ~reached & ((x < 0) | (x > snap.width) | (y < 0) | (y > snap.height)))
            cost[failed] = FAIL_COST - t
            cost[reached] = t + 1
            done |= failed | reached
            if done.all():
                break
        open_ = ~done
        if open_.any():
            pos = x if axis == 0 else y
            left = ((size - pos) if sign > 0 else pos) - snap.goal_band
            cost[open_] = self.horizon + np.maximum(left[open_], 0.0) / MAX_SPEED
        safe = cost < FAIL_COST / 2
        cost[safe] += np.maximum(self.margin - min_gap[safe], 0.0)
        return cost


class _Edges:
    """The segment obstacles and the polygons' edges, as seen by one ship: ``gaps`` gives each plan's
    smallest swept gap to them over one step.

    A plan's gap only counts once it is below the margin (a touch, or the closeness cost), so a pair
    whose boxes, grown by the ship's radius, the edge's half-width and the margin, do not overlap cannot
    matter: the exact `capsule_gaps` runs on the few pairs that pass that cheap test, and the others
    read as inf.
    """

    def __init__(self, obstacles, radius: float, margin: float) -> None:
        edges = []
        for o in obstacles:
            if o.kind == "segment":
                edges.append((*o.vertices[0], *o.vertices[1], o.edge_radius))
            elif o.kind == "polygon":
                corners = o.vertices
                edges += [(*corners[i - 1], *corners[i], o.edge_radius) for i in range(len(corners))]
        self.ax, self.ay, self.bx, self.by, half_width = np.array(edges, np.float64).reshape(-1, 5).T
        self.count = len(edges)
        self.reach = half_width + radius
        grow = self.reach + margin
        self.x_lo, self.x_hi = np.minimum(self.ax, self.bx) - grow, np.maximum(self.ax, self.bx) + grow
        self.y_lo, self.y_hi = np.minimum(self.ay, self.by) - grow, np.maximum(self.ay, self.by) + grow

    def gaps(self, x, y, nx, ny) -> np.ndarray:
        """Each plan's smallest gap moving from (x, y) to (nx, ny) (inf where none is near)."""
        near = (
            (np.minimum(x, nx)[:, None] <= self.x_hi)
            & (np.maximum(x, nx)[:, None] >= self.x_lo)
            & (np.minimum(y, ny)[:, None] <= self.y_hi)
            & (np.maximum(y, ny)[:, None] >= self.y_lo)
        )
        plan, edge = np.nonzero(near)
        gap = np.full(len(x), np.inf)
        if len(plan):
            pair_gaps = capsule_gaps(
                x[plan], y[plan], nx[plan], ny[plan],
                self.ax[edge], self.ay[edge], self.bx[edge], self.by[edge], self.reach[edge],
            )  # fmt: skip
            np.minimum.at(gap, plan, pair_gaps)
        return gap


def _closest(x, y, nx, ny, ox, oy, onx, ony, reach) -> np.ndarray:
    """Each plan's smallest swept gap over one step to objects moving from (ox, oy) to (onx, ony)."""
    return swept_gaps(x[:, None] - ox, y[:, None] - oy, nx[:, None] - onx, ny[:, None] - ony, reach).min(
        axis=1
    )
