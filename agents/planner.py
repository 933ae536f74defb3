"""`PlannerPolicy`: a privileged receding-horizon planner, the ceiling of every evaluation table.

It reads the true state of the world through the env's read-only ``snapshot()`` (never the
observation), predicts every other ship over a horizon, and scores a fixed family of macro-plans for
the ship it steers: "hold action a for k steps (k = 1 .. max_hold), then steer towards the goal
edge", plus "steer towards the goal edge now". Each plan is simulated with the world's own rules
(`marine_zoo.rules`, on arrays through their ufuncs in `marine_zoo.kernels`): `follow` for the dynamics,
lag included, `inside` and `reflect` for scripted ships at the boundary, the swept closest approach for
contacts (`swept_gaps` for ships and circle obstacles; `marine_zoo.world.capsule_gaps`, the twin of the
world's pymunk queries, for segments and the edges of polygons), and the end of a step as the env judges
it (`step_events`: `event_code` of `remaining` and `out_of_bounds`, a collision before the goal before
leaving the area); the first action of the cheapest plan is taken, and the planner plans again next step.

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

**The COLREG planner**, ``PlannerPolicy(env, colreg=True)`` (the reference `planner-colreg`), keeps the
Rules as `marine_zoo.rule_scores` scores them (after Woerner et al. 2018). Each plan is charged, besides
its time, `RULE_PRICE` steps per unit of the rule scores it would lose with each other ship, by that
ship's situation (`_rule_loss`): its safety (full beyond ``RuleParameters.r_min`` = 30 px, 1.5 ship
lengths edge to edge: the passing distance it keeps wherever the start allows); where it must keep out
of the way (head-on, crossing give-way, overtaking), acting at once, by a readily apparent course change
(30 deg, to starboard head-on and crossing; a halving of speed alone does not count here), passing astern
of a crossing ship, port to port head-on, not ahead of a ship it overtakes; where it stands on (crossing
stand-on, being overtaken), keeping course and speed (a4) until Rule 17(b) applies
(``RuleParameters.r_must_act``), and then no turn to port. The family gains "a4 one step, then hold a
turning action for k steps": what standing on one more step costs. A situation is judged at the first
risk of collision and holds until the other ship has passed, as `colreg.ComplianceLog` judges it, so the
planner remembers each episode's encounters (`_duties`, one memory per env world). The prices never reach
``FAIL_COST``: no rule is kept at the price of a collision. With ``colreg=False`` (the default) nothing
of this runs: the plain planner's costs and actions are unchanged, to the bit.
"""

from __future__ import annotations

import functools
import math
import weakref

import numpy as np
from gymnasium import spaces

from marine_zoo.colreg import SITUATIONS, ComplianceLog, encounter
from marine_zoo.kernels import edge_distances, insides, step_events, swept_gaps
from marine_zoo.rule_scores import RULE_PARAMETERS
from marine_zoo.rules import GOAL, GOAL_AXES, NO_EVENT, TAU, follow, reflect
from marine_zoo.spec import ACTIONS, MAX_SPEED, STRAIGHT_ACTION
from marine_zoo.validation import check_bool, check_finite, check_positive_int
from marine_zoo.world import OWN, capsule_gaps

#: the cost of a plan that fails (a collision or leaving the area), less its time
FAIL_COST = 1e6
#: heading of each goal edge's direction of travel
_GOAL_HEADING = {"top": math.pi / 2, "bottom": -math.pi / 2, "right": 0.0, "left": math.pi}
#: steer straight ahead (a4) once the heading error is below this (rad); the smallest turn is 0.1 rad
_ALIGNED = 0.05
#: the COLREG planner's price of the rule scores, in steps of time per unit of score a plan would lose: a
#: breach the scores mark down by 0.1 is worth a 10-step detour (the Imazu detours to pass 1.5 ship lengths
#: clear astern take 5-15), and every price stays far below FAIL_COST, so no rule is kept at the price of a
#: collision (Rule 2(b): departing from the Rules to avoid immediate danger)
RULE_PRICE = 100.0
#: beyond Rule 17(a)(ii)'s range (`RuleParameters.r_may_act`), where R17 charges any early action alike, the
#: COLREG planner's price of acting early still rises with the range, at this fraction of its slope below:
#: enough to outweigh the steps an early evasion saves, so a stand-on ship waits (Rule 17(a)(i)), and little
#: enough that waiting never outweighs the safety of a ship closer in
STAND_ON_SLOPE = 0.25
#: the situation index of "no risk of collision"
_NONE = SITUATIONS.index("none")
#: up to this many other ships to predict, Python floats (a ship at a time) beat numpy's per-call overhead
_FEW_SHIPS = 4
#: `PlannerPolicy._costs` drops the plans that ended from its arrays once this fraction of them has (with at
#: least this many rows: below, numpy's per-call overhead outweighs the work saved)
_COMPACT_FRACTION, _COMPACT_ROWS = 0.3, 256


class PlannerPolicy:
    """A callable ``obs -> action`` (and ``predict(obs, deterministic=True)``) bound to one env.

    ``env`` is the ParallelEnv or the own-ship Gymnasium env (wrappers are looked through), on any
    task or scenario; ``agent`` names the ship it steers. It needs the discrete Table 1 actions.
    ``colreg``: keep the COLREGs as well (see the module); its ``name`` is then ``planner-colreg``.
    """

    def __init__(
        self,
        env,
        agent: str = "own_ship",
        horizon: int = 60,
        max_hold: int = 12,
        margin: float = 2.0,
        colreg: bool = False,
    ):
        base = getattr(env, "unwrapped", env)
        if not callable(getattr(base, "snapshot", None)):
            raise ValueError(f"PlannerPolicy needs a marine_zoo env with snapshot(), got {env!r}")
        if hasattr(base, "single_action_space"):  # a batched env: it steers every world's own ship
            if agent != OWN or colreg:
                raise ValueError(
                    f"on a batched env the planner steers the own ship without COLREG memory (agent "
                    f"{OWN!r}, colreg=False), got agent={agent!r}, colreg={colreg!r}: use the single env"
                )
            space, index = base.single_action_space, 0
        else:
            par = getattr(base, "par", base)  # the own-ship env wraps a ParallelEnv
            if agent not in par.possible_agents:
                raise ValueError(f"unknown agent {agent!r}; allowed: {par.possible_agents}")
            space, index = par.action_space(agent), par.agent_index[agent]
        if not (isinstance(space, spaces.Discrete) and space.n == len(ACTIONS)):
            raise ValueError(
                f"PlannerPolicy needs the Discrete({len(ACTIONS)}) Table 1 actions, got {space!r}"
            )
        check_positive_int("horizon", horizon)
        check_positive_int("max_hold", max_hold)
        check_finite("margin (px)", margin, 0.0)
        self.colreg = check_bool("colreg", colreg)
        self.name = "planner-colreg" if colreg else "planner"
        self.env, self.index = base, index
        self.horizon, self.margin = horizon, float(margin)
        self.plans = _plans(horizon, max_hold, stand_on=colreg)
        self._memories = weakref.WeakKeyDictionary()  # world -> `_duties`' memory of its episode
        self._turns = ACTIONS[:, 1]

    def predict(self, obs=None, deterministic: bool = True) -> int:
        """The first action of the best plan from the env's current state (``obs`` is not used)."""
        return self.act_batch([self.env.snapshot()], [self._memory(self.env)])[0]

    def predict_batch(self, observations, envs) -> list[int]:
        """`predict` on each of ``envs`` (envs like the bound one: the same ship steered), all their plans
        searched at once; ``observations`` are not used. What `agents.evaluate` calls for its episodes in
        flight."""
        bases = [getattr(env, "unwrapped", env) for env in envs]
        return self.act_batch([base.snapshot() for base in bases], [self._memory(base) for base in bases])

    def predict_worlds(self, idx) -> np.ndarray:
        """`predict` for worlds ``idx`` of the bound batched env (`MarineZooVectorEnv.snapshot`), all their
        plans searched at once: each world's action is the one the single env in its state gets."""
        return np.array(self.act_batch([self.env.snapshot(int(i)) for i in idx]), dtype=np.int64)

    def _memory(self, base) -> _Memory | None:
        """The COLREG planner's memory of the episode ``base`` (an unwrapped env) is in (`_duties`), kept per
        world: an env makes a new one at every reset. None for the plain planner, which has none."""
        if not self.colreg:
            return None
        return self._memories.setdefault(getattr(base, "par", base).world, _Memory())

    def __call__(self, obs=None) -> int:
        return self.predict(obs)

    # ------------------------------------------------------------------------------------- planning
    def act(self, snap, memory: _Memory | None = None) -> int:
        return self.act_batch([snap], [memory])[0]

    def act_batch(self, snaps, memories=None) -> list[int]:
        """`act` on each snapshot: one search, vectorised over every snapshot's plans. Each snapshot's
        action is the one it gets alone, to the bit: every operation is elementwise (or a min / argmin
        along a snapshot's own axis), and a snapshot's empty slots (fewer ships or obstacles than
        another's) read as infinitely far. ``memories``: the COLREG planner's memory of each snapshot's
        episode (`_duties`; None: judge every encounter by the moment alone)."""
        mes = [snap.ships[self.index] for snap in snaps]
        actions = []
        for me, best in zip(mes, self._costs(snaps, mes, memories).argmin(axis=1)):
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
        """Predicted centres of each snapshot's other live ships (`_others`), (horizon + 1, B, S) each for B
        snapshots and S the most other ships any has, and their reaches (B, S): radius plus the own ship's.
        A snapshot's empty slots lie at 0 with reach -inf, so that every gap to them is inf."""
        others = _others(snaps, mes)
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
        # `reflect` itself, on floats, as rarely as it happens). A ship that does not reflect is predicted
        # on past the edge, where the env takes it out of the water: the planner keeps clear of it there.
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
            out = np.flatnonzero(reflects & ~insides(x, y, radius, width, height))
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

    def _costs(self, snaps, mes, memories=None) -> np.ndarray:
        """`costs` of every plan from each of B snapshots, (B, plans), all simulated at once: one row per
        (snapshot, plan), every operation elementwise, so a row's cost is the one its snapshot gets alone.
        Once enough rows have ended (reached the goal band, failed), they leave the arrays."""
        if self.colreg:
            rollout = _ColregRollout(self, snaps, mes, memories or [None] * len(snaps))
        else:
            rollout = _Rollout(self, snaps, mes)
        for t in range(self.horizon):
            if rollout.step(t):
                break
        return rollout.costs()


def _plans(horizon: int, max_hold: int, stand_on: bool) -> np.ndarray:
    """The plan family, ``plans[p, t]``: plan p's action at step t, -1 where it steers towards the goal edge.
    Plan 0 steers at once; then "hold action a for k steps, then steer" for every a and k = 1 .. max_hold;
    with ``stand_on``, also "a4 for one step, then hold a turning action a for k steps, then steer": the
    cost of standing on one more step, which a stand-on ship weighs against acting now (Rule 17). Each
    family is closed under shifting: one step on, a plan is still one of the family."""
    holds = [(a, k) for a in range(len(ACTIONS)) for k in range(1, max_hold + 1)]
    waits = [(a, k) for a, k in holds if a != STRAIGHT_ACTION] if stand_on else []
    plans = np.full((1 + len(holds) + len(waits), horizon), -1, np.int64)
    for p, (a, k) in enumerate(holds, start=1):
        plans[p, : min(k, horizon)] = a
    for p, (a, k) in enumerate(waits, start=1 + len(holds)):
        plans[p, 0] = STRAIGHT_ACTION
        plans[p, 1 : min(1 + k, horizon)] = a
    return plans


def _others(snaps, mes) -> list[list]:
    """Each snapshot's other live ships, in snapshot order: the slots of `PlannerPolicy._tracks`."""
    return [[s for s in snap.ships if s.alive and s.index != me.index] for snap, me in zip(snaps, mes)]


class _Rollout:
    """The rows of one `PlannerPolicy._costs` search, one per (snapshot, plan), simulated together: the own
    ship's state, what it is near, and each row's cost so far. ``step(t)`` advances every row one step
    (its action, the dynamics, the swept gaps to everything near, whether it ended there); ``costs()``
    gives every plan's cost once the horizon is over."""

    #: the per-row arrays, which `_compact` cuts down to the rows still open
    ROW_FIELDS = ("snap", "steps", "out", "axis", "sign", "goal_fraction", "goal_band", "width", "height",
                  "desired", "speed_gain", "turn_gain", "x", "y", "heading", "speed", "turn", "cost",
                  "min_gap", "done")  # fmt: skip
    #: the per-row views of the snapshots' ships and obstacles (with several snapshots; else shared)
    OBJECT_FIELDS = ("ships", "ox", "oy", "cx", "cy", "c_reach")

    def __init__(self, planner: PlannerPolicy, snaps, mes) -> None:
        self.planner, self.horizon, self.margin = planner, planner.horizon, planner.margin
        n = len(planner.plans)
        self.tx, self.ty, reach = planner._tracks(snaps, mes)
        obs_x, obs_y, obs_reach = _circles(snaps, mes)
        self.n_circles = obs_x.shape[1]
        self.edges = _Edges([snap.obstacles for snap in snaps], [me.radius for me in mes], self.margin)
        axes = [GOAL_AXES[me.goal] for me in mes]
        sizes = [(snap.width, snap.height)[axis] for snap, (axis, _) in zip(snaps, axes)]

        # the rows: which snapshot and plan, where its cost goes, its state and its snapshot's constants
        self.snap = np.repeat(np.arange(len(snaps)), n)
        self.out = np.arange(len(self.snap))
        self.n_snaps, self.n_plans = len(snaps), n
        # each row's goal edge (`rules.goal_axis`) and goal band, as the world gives them its ships
        self.axis = self.rows((axis for axis, _ in axes), np.int64)
        self.sign = self.rows((sign for _, sign in axes), np.int64)
        self.goal_fraction = self.rows(snap.goal_band / s for snap, s in zip(snaps, sizes))
        self.goal_band = self.rows(snap.goal_band for snap in snaps)
        self.width, self.height = (self.rows(getattr(snap, f) for snap in snaps) for f in ("width", "height"))
        self.desired = self.rows(_GOAL_HEADING[me.goal] for me in mes)
        self.speed_gain, self.turn_gain, self.x, self.y, self.heading, self.speed, self.turn = (
            self.rows(getattr(me, f) for me in mes)
            for f in ("speed_gain", "turn_gain", "x", "y", "heading", "speed", "turn")
        )
        # each row's action at each step (-1: steer towards the goal edge)
        self.steps = planner.plans[np.tile(np.arange(n), len(snaps))]
        # several snapshots: each row has its snapshot's ships and obstacles; one: they broadcast against all
        self.per_row = len(snaps) > 1
        self.ships, self.ox, self.oy = self.objects(reach), self.objects(self.tx[0]), self.objects(self.ty[0])
        self.cx, self.cy, self.c_reach = self.objects(obs_x), self.objects(obs_y), self.objects(obs_reach)
        rows = len(self.snap)
        self.cost, self.min_gap, self.done = np.zeros(rows), np.full(rows, np.inf), np.zeros(rows, np.bool_)
        # by `out`: every row's cost and gap as it ended
        self.final_cost, self.final_gap = np.zeros(rows), np.full(rows, np.inf)

    def rows(self, values, dtype=np.float64) -> np.ndarray:
        """One value per snapshot, on each of its rows."""
        return np.array(list(values), dtype)[self.snap]

    def objects(self, a: np.ndarray) -> np.ndarray:
        """(B, k) per snapshot as each row's (rows, k), or the one snapshot's (k,)."""
        return a[self.snap] if self.per_row else a[0]

    def step(self, t: int) -> bool:
        """Every row one step on; True once every row has ended."""
        action = self.actions(t)
        self.speed, self.turn, self.heading = follow(
            self.speed, self.turn, self.heading, ACTIONS[action, 0], ACTIONS[action, 1], self.speed_gain,
            self.turn_gain,
        )  # fmt: skip
        nx, ny = self.x + self.speed * np.cos(self.heading), self.y + self.speed * np.sin(self.heading)
        gap = self.gaps(t, action, nx, ny)
        self.x, self.y = nx, ny
        if self.settle(t, gap):
            return True
        rows = len(self.done)
        if rows >= _COMPACT_ROWS and np.count_nonzero(self.done) >= _COMPACT_FRACTION * rows:
            self._compact()
        return False

    def actions(self, t: int) -> np.ndarray:
        """Each row's action at step t: its plan's, or the steer towards the goal edge."""
        action = self.steps[:, t]
        steer = action < 0
        if steer.all():
            return self.planner._steer(self.heading, self.desired)
        if len(steer) < _COMPACT_ROWS:
            return np.where(steer, self.planner._steer(self.heading, self.desired), action)
        if steer.any():  # only the rows that steer (the others hold their action)
            action = action.copy()
            action[steer] = self.planner._steer(self.heading[steer], self.desired[steer])
        return action

    def gaps(self, t: int, action: np.ndarray, nx: np.ndarray, ny: np.ndarray) -> np.ndarray:
        """Each row's smallest swept gap over the step from (x, y) to (nx, ny): to the other ships, the
        circle obstacles and the edges of the others."""
        gap = np.full(len(self.x), np.inf)
        if self.ships.shape[-1]:
            onx, ony = self.objects(self.tx[t + 1]), self.objects(self.ty[t + 1])
            gap = self.ship_gaps(t, action, nx, ny, onx, ony)
            self.ox, self.oy = onx, ony
        if self.n_circles:
            circles = _closest(self.x, self.y, nx, ny, self.cx, self.cy, self.cx, self.cy, self.c_reach)
            gap = np.minimum(gap, circles)
        if self.edges.count:
            gap = np.minimum(gap, self.edges.gaps(self.x, self.y, nx, ny, self.snap))
        return gap

    def ship_gaps(self, t, action, nx, ny, onx, ony) -> np.ndarray:
        """Each row's smallest swept gap to the other ships over the step (they move from (ox, oy) to
        (onx, ony))."""
        return _closest(self.x, self.y, nx, ny, self.ox, self.oy, onx, ony, self.ships)

    def settle(self, t: int, gap: np.ndarray) -> bool:
        """The rows whose step t ended their episode, as the env would end it (`step_events`: the goal
        band reached, or a failure: a collision, leaving the area), take their cost; True once all ended."""
        live = ~self.done
        self.min_gap = np.where(live, np.minimum(self.min_gap, gap), self.min_gap)
        event = step_events(gap, self.x, self.y, self.axis, self.sign, self.width, self.height,
                            self.goal_fraction)  # fmt: skip
        ended = live & (event != NO_EVENT)
        reached = ended & (event == GOAL)
        failed = ended & ~reached
        self.cost[failed] = FAIL_COST - t
        self.cost[reached] = t + 1
        self.done |= failed | reached
        return np.count_nonzero(self.done) == len(self.done)

    def _compact(self) -> None:
        """The ended rows leave the arrays, their costs and gaps kept by `out`."""
        done = self.done
        self.keep_final(done)
        keep = ~done
        for name in self.ROW_FIELDS:
            setattr(self, name, getattr(self, name)[keep])
        if self.per_row:
            for name in self.OBJECT_FIELDS:
                setattr(self, name, getattr(self, name)[keep])

    def keep_final(self, rows) -> None:
        """Keep what ``rows`` (a mask or a slice) ended with, by `out`."""
        self.final_cost[self.out[rows]], self.final_gap[self.out[rows]] = self.cost[rows], self.min_gap[rows]

    def costs(self) -> np.ndarray:
        """Every plan's cost, (B, plans): a row still open at the horizon is charged the rest of its way at
        top speed; every row that did not fail, the closeness to what it passed."""
        open_ = ~self.done
        if open_.any():
            edge = edge_distances(self.x, self.y, self.axis, self.sign, self.width, self.height)
            left = edge - self.goal_band
            self.cost[open_] = self.horizon + np.maximum(left[open_], 0.0) / MAX_SPEED
        self.keep_final(slice(None))
        costs, gaps = self.final_cost, self.final_gap
        safe = costs < FAIL_COST / 2
        costs[safe] += np.maximum(self.margin - gaps[safe], 0.0)
        return costs.reshape(self.n_snaps, self.n_plans)


class _ColregRollout(_Rollout):
    """The rollout of ``PlannerPolicy(colreg=True)``: the same rows, plus per row and other ship what the rule
    scores judge (`marine_zoo.rule_scores`): the closest approach, the own ship's largest course changes to
    each side of its course to the goal until then, where it lay from the other ship's bow there, and the
    range when it first left a4 (keep course and speed). ``costs()`` prices the scores each plan would
    lose, by the other ship's situation now (`_duties`), at `RULE_PRICE` steps per unit of score."""

    ROW_FIELDS = (*_Rollout.ROW_FIELDS, "starboard", "port", "manoeuvred", "man_range", "t_gap",
                  "t_starboard", "t_port", "t_seen")  # fmt: skip
    #: what `costs` reads of each row once it has ended, kept by `out`
    TARGET_FIELDS = ("man_range", "t_gap", "t_starboard", "t_port", "t_seen")

    def __init__(self, planner: PlannerPolicy, snaps, mes, memories) -> None:
        super().__init__(planner, snaps, mes)
        self.situation, self.acted_at, reach = _duties(snaps, mes, self.ships.shape[-1], memories)
        # each other ship's range now, edge to edge, (B, S): a give-way manoeuvre's delay runs from it
        own_x, own_y = (np.array([getattr(me, f) for me in mes])[:, None] for f in ("x", "y"))
        self.range_now = np.hypot(self.tx[0] - own_x, self.ty[0] - own_y) - reach
        rows, slots = len(self.snap), self.situation.shape[1]
        deviation = np.degrees((self.heading - self.desired + math.pi) % TAU - math.pi)  # port positive
        self.starboard, self.port = np.maximum(-deviation, 0.0), np.maximum(deviation, 0.0)
        self.manoeuvred = np.zeros(rows, np.bool_)
        self.man_range = np.full((rows, slots), np.nan)
        self.t_gap = np.full((rows, slots), np.inf)
        self.t_starboard, self.t_port, self.t_seen = (np.zeros((rows, slots)) for _ in range(3))
        self.final = {name: getattr(self, name).copy() for name in self.TARGET_FIELDS}

    def ship_gaps(self, t, action, nx, ny, onx, ony) -> np.ndarray:
        gaps = swept_gaps(self.x[:, None] - self.ox, self.y[:, None] - self.oy, nx[:, None] - onx,
                          ny[:, None] - ony, self.ships)  # fmt: skip
        live = ~self.done
        # the range when the manoeuvre was chosen, as the scores take it: at the start of its step
        first = live & ~self.manoeuvred & (action != STRAIGHT_ACTION)
        if first.any():
            ranges = np.hypot(self.x[:, None] - self.ox, self.y[:, None] - self.oy) - self.ships
            self.man_range = np.where(first[:, None], ranges, self.man_range)
            self.manoeuvred |= first
        deviation = np.degrees((self.heading - self.desired + math.pi) % TAU - math.pi)
        self.starboard, self.port = np.maximum(self.starboard, -deviation), np.maximum(self.port, deviation)
        closer = live[:, None] & (gaps < self.t_gap)
        self.t_gap = np.where(closer, gaps, self.t_gap)
        self.t_starboard = np.where(closer, self.starboard[:, None], self.t_starboard)
        self.t_port = np.where(closer, self.port[:, None], self.t_port)
        # the own ship's bearing from the other's bow (its way over the step), clockwise, in (-180, 180]
        bow = np.arctan2(ony - self.oy, onx - self.ox)
        seen = np.degrees((bow - np.arctan2(ny[:, None] - ony, nx[:, None] - onx) + math.pi) % TAU - math.pi)
        self.t_seen = np.where(closer, seen, self.t_seen)
        return gaps.min(axis=1)

    def keep_final(self, rows) -> None:
        super().keep_final(rows)
        for name, final in self.final.items():
            final[self.out[rows]] = getattr(self, name)[rows]

    def costs(self) -> np.ndarray:
        costs = super().costs()
        snap = np.repeat(np.arange(self.n_snaps), self.n_plans)
        loss = _rule_loss(self.situation[snap], self.acted_at[snap], self.range_now[snap], **self.final)
        loss = loss.sum(axis=1)
        flat = costs.reshape(-1)
        safe = flat < FAIL_COST / 2
        flat[safe] += RULE_PRICE * loss[safe]
        return costs


class _Memory:
    """The COLREG planner's memory of one episode (`_duties`): the own ship's `colreg.ComplianceLog`, kept as
    the env keeps it (from the first state planned from), and the range to each ship at which the own ship
    first manoeuvred in their encounter."""

    __slots__ = ("log", "acted_range", "updates")

    def __init__(self) -> None:
        self.log, self.acted_range, self.updates = None, {}, 0


def _duties(snaps, mes, slots: int, memories) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each other ship's situation (an index into `colreg.SITUATIONS`), the range at which the own ship
    first manoeuvred in that encounter (NaN: not yet), and its reach (radius plus the own ship's; -inf for
    an empty slot), (B, slots) each, in `_others`' slots.

    As `colreg.ComplianceLog` judges them (the planner keeps one per episode): an encounter opens at the
    first risk of collision, its situation then holds until the other ship has passed its closest point of
    approach (TCPA <= 0), and the own ship has manoeuvred once its course or speed leaves those at first
    risk. ``memories[b]`` (a `_Memory`, one per episode, that this fills in; planning from the same state
    again changes nothing) carries that from step to step; where it is None every encounter is judged by
    the moment alone."""
    situation = np.full((len(snaps), slots), _NONE, np.int64)
    acted_at = np.full((len(snaps), slots), np.nan)
    reach = np.full((len(snaps), slots), -np.inf)
    for b, (me, row, memory) in enumerate(zip(mes, _others(snaps, mes), memories)):
        now = {other.index: encounter(me, other) for other in row}
        if memory is not None:
            memory.log = memory.log or ComplianceLog(me)
            memory.updates += 1  # the log's step: the order of its updates is all it reads of it
            memory.log.update(memory.updates, me, {i: (e, e.range) for i, e in now.items()})
        for j, other in enumerate(row):
            reach[b, j] = other.radius + me.radius
            if memory is None:
                situation[b, j] = SITUATIONS.index(now[other.index].situation)
                continue
            log = memory.log.targets[other.index]
            if not log.open:
                continue
            situation[b, j] = SITUATIONS.index(log.situation)
            if log.manoeuvre_step is not None:
                acted_at[b, j] = memory.acted_range.setdefault(other.index, now[other.index].range)
    return situation, acted_at, reach


def _safety(gap: np.ndarray) -> np.ndarray:
    """`rule_scores.safety_score` of each closest approach (its piecewise-linear bands, on arrays)."""
    p = RULE_PARAMETERS
    bands = [p.r_collision, p.r_near_miss, p.r_min]
    scores = [1.0 - p.gamma_near_miss - p.gamma_collision, 1.0 - p.gamma_near_miss, 1.0]
    return np.clip(np.interp(gap, bands, scores, left=0.0, right=1.0), 0.0, 1.0)


def _rule_loss(situation, acted_at, range_now, man_range, t_gap, t_starboard, t_port, t_seen) -> np.ndarray:
    """The rule scores each plan would lose with each other ship, (rows, slots): the sum over the scores
    its situation now is judged by (`marine_zoo.rule_scores.APPLICABLE`), each by the formula and
    parameters of `marine_zoo.rule_scores`, from the plan's closest approach, its course changes until
    then, where it passes, and the range when it first leaves a4. Two departures, both stricter: a
    give-way ship's action is apparent by its course alone (the scores also take a halving of the speed,
    which every Table 1 turn is: the Rules' "substantial course change", not a sequence of small ones,
    is what this planner keeps), and a stand-on ship's early action is charged the scores' largest course
    and speed penalties (any turn halves the speed; an evasion is a substantial turn)."""
    p = RULE_PARAMETERS
    is_ = {name: situation == SITUATIONS.index(name) for name in SITUATIONS}
    safety = _safety(t_gap)
    acted = ~np.isnan(man_range)
    closed = range_now - t_gap
    closing = np.divide(
        range_now - np.nan_to_num(man_range), closed, out=np.zeros_like(closed), where=closed > 0.0
    )
    delay = np.where(acted, np.clip(closing, 0.0, 1.0), 1.0)
    starboard_rule = is_["head-on"] | is_["crossing give-way"]
    turned = np.where(starboard_rule, t_starboard, np.maximum(t_starboard, t_port))  # overtaking: either side
    non_apparent = p.na_max * np.maximum(1.0 - (turned / p.course_apparent) ** 2, 0.0)
    r16 = 1.0 - safety * (1.0 - delay) * (1.0 - non_apparent)
    lo, hi = p.ahead_15
    crossed_ahead = p.gamma_ahead_15 * ((lo < t_seen) & (t_seen < hi))
    passed_ahead = p.gamma_ahead_13 * (np.abs(t_seen) < p.ahead_13)
    not_starboard = np.clip(1.0 - t_starboard / p.starboard_14, 0.0, 1.0)
    starboard_to_starboard = (0.0 < t_seen) & (t_seen < 180.0)
    r14 = 1.0 - (1.0 - p.gamma_nsb_14 * not_starboard - p.gamma_delay_14 * delay
                 - p.gamma_sts_14 * starboard_to_starboard) * (1.0 - non_apparent)  # fmt: skip
    # R17's "when", and beyond r_may_act, where the score's is flat at 1, rising on at `STAND_ON_SLOPE` of
    # its slope: so that at every range one more step of standing on is worth something, and a ship far off
    # stands on rather than act at a range the score does not tell from a nearer one
    man_range = np.nan_to_num(man_range, nan=p.r_must_act)
    span = p.r_may_act - p.r_must_act
    when = np.clip((man_range - p.r_must_act) / span, 0.0, 1.0)
    when += STAND_ON_SLOPE * np.maximum(man_range - p.r_may_act, 0.0) / span
    # once the own ship has manoeuvred in the encounter, when it acted is past: no plan changes it
    before = np.isnan(acted_at)
    early_turn = np.where(before, when > 0.0, acted_at > p.r_must_act)
    when = np.where(before, when, 0.0)
    port_turn = is_["crossing stand-on"] & early_turn & (t_port > p.encounter.course_change)
    r17 = p.gamma_safety_17 * (1.0 - safety) + when * 2.0 * p.stand_on_max + p.gamma_port_17 * port_turn
    loss = 1.0 - safety
    loss += is_["head-on"] * r14
    loss += is_["crossing give-way"] * (2.0 * r16 + crossed_ahead)  # R16, and R15 = R16 less crossing ahead
    loss += is_["overtaking"] * (2.0 * r16 + passed_ahead)  # R16, and R13 = R16 less passing ahead
    loss += (is_["crossing stand-on"] | is_["being overtaken"]) * r17
    return loss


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


def _circles(snaps, mes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The circle obstacles of each of B snapshots: centres and reaches (radius plus the own ship's), (B, k)
    each for k the most any has; an empty slot is never near (reach -inf)."""
    circles = [[o for o in snap.obstacles if o.kind == "circle"] for snap in snaps]
    obs_x = np.zeros((len(snaps), max(map(len, circles), default=0)))
    obs_y = np.zeros_like(obs_x)
    obs_reach = np.full_like(obs_x, -np.inf)
    for b, (row, me) in enumerate(zip(circles, mes)):
        obs_x[b, : len(row)] = [o.x for o in row]
        obs_y[b, : len(row)] = [o.y for o in row]
        obs_reach[b, : len(row)] = np.array([o.radius for o in row]) + me.radius
    return obs_x, obs_y, obs_reach


def _closest(x, y, nx, ny, ox, oy, onx, ony, reach) -> np.ndarray:
    """Each plan's smallest swept gap over one step to objects moving from (ox, oy) to (onx, ony): plans
    (rows,), objects (rows, objects) or (objects,), the same for every row."""
    gaps = swept_gaps(x[:, None] - ox, y[:, None] - oy, nx[:, None] - onx, ny[:, None] - ony, reach)
    if gaps.shape[1] > 8:
        return gaps.min(axis=1)
    return functools.reduce(np.minimum, gaps.T)  # the same minimum, column by column: faster for a few
