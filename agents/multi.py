"""Parameter-shared learning through the PettingZoo ParallelEnv: several ships, one network (or two).

``learn_parallel(par_env, agent, total_steps)`` trains every learning ship of a ParallelEnv at once
(``marine_zoo.parallel_env(learning_targets=k)``: ``own_ship`` and ``target_0`` .. ``target_{k-1}``) with
`DQNAgent` learners, reusing their action selection, replay, n-step targets, gradient update and
checkpoints. ``share`` says which ships share a network:

=====================  ======================================================================
``share``              learners
=====================  ======================================================================
``"all"``              one network acts and learns for every ship
``"own_vs_targets"``   the own ship has one; the learning targets share another
=====================  ======================================================================

Acting: each step, every network takes the observations of its live ships as one batch and does one
forward pass; each ship draws its own exploration coin and random action from the network's generator
(in agent order), so two ships never get a copy of one decision.

Storing: every ship's transitions go into its network's one replay. The replay reads an n-step return
forward along consecutive transitions, so a ship's transitions are held until its episode ends and then
stored as one contiguous run, its last one marked terminated or truncated: each n-step return then
spans that ship's own stream and stops at its end, as `DQNAgent` does per episode. Until then updates
sample what is stored already (at most one episode per ship is held back).

Leaving cleanly: a ship that terminates (goal, collision, out of bounds) or is truncated leaves
``env.agents``; it gets no more actions, no transition is stored for it after that one, and its earlier
returns never read past it. Its metrics row is written when it ends; the others sail on.

Counting: ``total_steps`` and ``checkpoint_every`` count env steps (one joint decision of every live
ship), the run's clock; each network counts the transitions of its own ships in its ``step``, and its
exploration schedule, ``learning_starts``, ``train_freq`` and target updates run on that count, exactly
as in a single-ship run (so with three ships sharing, epsilon falls three times as fast in env steps).
The learning rate anneals by the run's env step over ``total_steps``.

Run directory: ``checkpoint.pt`` (every network with its replay, the counters, the RNG states and the
episode in progress: exact resume, as `DQNAgent.learn`), ``<agent>/metrics.csv`` (one row per episode of
that ship, `agents.metrics_log.COLUMNS`; ``step`` is the run's env step at the ship's end).
`ParallelLearner.save_policies` writes ``final.pt`` (the own ship's network, an ordinary DQN checkpoint:
`marine-zoo evaluate`, an expert, a ``target_policy``) and ``final_targets.pt`` under ``own_vs_targets``.

Mirror augmentation (``DQNConfig.mirror_augment``) uses the env's mirror: it maps each ship's own-frame
observation to that of the mirrored ship, whose goal edge is mirrored too (left and right swap). The
other learning ships are then assumed to act mirror-symmetrically, which the shared policy learns to.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path

import numpy as np
import torch

from agents import checkpoint
from agents.dqn import DQNAgent, EpisodeInProgress, episode_seed
from agents.dqn_config import DQNConfig
from agents.metrics_log import MetricsLog
from agents.run_shell import RunShell
from agents.transfer import PlannerExpert, TransferConfig
from marine_zoo.fileio import atomic_write
from marine_zoo.validation import check_choice, check_non_negative_int, check_positive_int

SHARE_MODES = ("all", "own_vs_targets")
MULTI_FORMAT = "marine-zoo-multi/1"
OWN = "own_ship"
#: the policy file of each network that is not the own ship's (``final.pt``): final_<group>.pt
FINAL_GROUP_NAME = "final_{}.pt"


@dataclass
class _Ship:
    """One ship's part of the episode in progress."""

    #: its actions, return, source counts, losses
    stats: EpisodeInProgress = field(default_factory=EpisodeInProgress)
    pending: list = field(default_factory=list)  # its transitions, stored when it ends
    info: dict | None = None  # its last info, once it has ended
    truncated: bool = False
    row: dict | None = None  # its metrics row, once it has ended


@dataclass
class _Voyage:
    """The env episode in progress: enough to report it, and to replay it after a load."""

    seed: int | None = None
    actions: list[list[int]] = field(default_factory=list)  # per env step, per possible agent (-1: none)
    ships: dict[str, _Ship] = field(default_factory=dict)
    obs: dict | None = None  # the live ships' observations, to check a replay against


class ParallelLearner:
    """`DQNAgent` learners acting for the learning ships of a ParallelEnv (module docstring).

    ``learners`` maps every agent of the env to its learner; ships that share a network map to the same
    `DQNAgent`. `create` builds them for a ``share`` mode; ``seed`` (default: the own ship's learner's)
    seeds the episodes.
    """

    def __init__(self, learners: Mapping[str, DQNAgent], seed: int | None = None):
        if not learners or not all(isinstance(a, DQNAgent) for a in learners.values()):
            raise ValueError(f"learners must map agent names to DQNAgents, got {learners!r}")
        self.learners = dict(learners)
        self.agents = list(self.learners)
        self.groups = _groups(self.learners)  # group name -> its agents, in agent order
        self.networks = {name: self.learners[agents[0]] for name, agents in self.groups.items()}
        for name, learner in self.networks.items():
            if learner.config.learns_batched:
                raise ValueError(
                    f"learner {name!r} has algo={learner.config.algo!r}, batched="
                    f"{learner.config.batched}; ships that learn together use algo='dqn' on one env "
                    "(the batched env runs the own ship among scripted traffic)"
                )
            if isinstance(learner.expert, PlannerExpert):
                raise ValueError(
                    f"learner {name!r} consults the planner, which plays the own-ship env alone; a "
                    "multi-ship run takes network experts only (a run directory or checkpoint)"
                )
        first = self.learners.get(OWN, next(iter(self.learners.values())))
        self.seed = check_non_negative_int("seed", first.seed if seed is None else seed)
        self.step = 0  # env steps taken in learn
        self.episode = 0  # env episodes finished
        self.train_seconds = 0.0  # wall seconds of learn, over every resume (`agents.run_shell.RunShell`)
        self._episode = _Voyage()

    @property
    def share(self) -> str:
        """``"all"``, ``"own_vs_targets"``, or ``"custom"`` for any other grouping."""
        if len(self.groups) == 1:
            return "all"
        return "own_vs_targets" if set(self.groups) == {OWN, "targets"} else "custom"

    @classmethod
    def create(
        cls,
        env,
        share: str = "all",
        config: DQNConfig | None = None,
        seed: int = 0,
        device: str | torch.device = "auto",
        transfer: TransferConfig | None = None,
    ) -> ParallelLearner:
        """New learners for ``env``'s agents, sharing as ``share`` says (each with ``config`` and
        ``transfer``; the targets' network of ``own_vs_targets`` gets a seed derived from ``seed``)."""
        own = DQNAgent(
            env.observation_space(env.possible_agents[0]), env.action_space(env.possible_agents[0]),
            config, seed, device, transfer,
        )  # fmt: skip
        return cls.from_agent(env, own, share)

    @classmethod
    def from_agent(cls, env, agent: DQNAgent, share: str = "all") -> ParallelLearner:
        """``agent`` for every ship (``all``), or for the own ship with a twin (same spaces, config,
        transfer and device, a derived seed) for the targets (``own_vs_targets``)."""
        check_choice("share", share, SHARE_MODES)
        agents = list(env.possible_agents)
        learners = dict.fromkeys(agents, agent)
        targets = [a for a in agents if a != OWN]
        if share == "own_vs_targets":
            if OWN not in agents or not targets:
                raise ValueError(
                    f"share='own_vs_targets' needs an own ship and at least one learning target; the env's "
                    f"agents are {agents} (give learning_targets >= 1, or share='all')"
                )
            twin = DQNAgent(
                agent.observation_space, agent.action_space, agent.config, _derived_seed(agent.seed),
                agent.device, agent.transfer,
            )  # fmt: skip
            learners.update(dict.fromkeys(targets, twin))
        return cls(learners)

    # ----------------------------------------------------------------------------------------- acting
    def _act(self, live: list[str], obs: dict, ep: _Voyage) -> dict:
        """One action per live ship: each network's ships as one batch (`DQNAgent.select_actions`)."""
        actions = {}
        for agents in self.groups.values():
            mine = [a for a in agents if a in obs]
            if not mine:
                continue
            learner = self.learners[mine[0]]
            p1, p2, _ = learner.schedule.probabilities(learner.step)
            counts = [ep.ships[a].stats.counts for a in mine]
            chosen = learner.select_actions(_batch(learner, obs, mine), len(mine), p1, p2, counts)
            actions.update(zip(mine, chosen, strict=True))
        return {a: actions[a] for a in live}

    def predict(self, observations: Mapping[str, np.ndarray], deterministic: bool = True) -> dict:
        """The action of each ship in ``observations`` from its own network (greedy by default)."""
        return {a: self.learners[a].predict(o, deterministic) for a, o in observations.items()}

    # --------------------------------------------------------------------------------------- learning
    def learn(
        self,
        env,
        total_steps: int,
        run_dir: str | Path | None = None,
        callback=None,
        progress: bool = True,
        checkpoint_every: int = 10_000,
    ) -> ParallelLearner:
        """Train until the run's env step counter reaches ``total_steps`` (a target, as `DQNAgent.learn`).

        With ``run_dir``: each ship's finished episodes go to ``run_dir/<agent>/metrics.csv`` (rows past the
        current step, left by a killed run, dropped first), and ``checkpoint.pt`` is written every
        ``checkpoint_every`` env steps and at the end. ``callback(learner, row)`` runs after each env
        episode with ``row``: ``episode``, ``step``, ``success`` (1 if every ship reached its goal),
        ``ship_success`` (the fraction that did) and ``ships`` (each ship's metrics row); returning False
        stops training there.
        """
        check_non_negative_int("total_steps", total_steps)
        check_positive_int("checkpoint_every", checkpoint_every)
        self.check_env(env)
        symmetry = _symmetry(env)
        for learner in self.networks.values():
            learner.prepare_learning(symmetry)
        logs = {} if run_dir is None else {a: MetricsLog(Path(run_dir) / a, self.step) for a in self.agents}
        obs = self._resume_episode(env)
        ep = self._episode
        ep.obs = obs
        with RunShell(self, total_steps, run_dir, callback, progress, logs.values()) as shell:
            while shell.going():
                actions = self._act(env.agents, obs, ep)
                next_obs, rewards, terminations, truncations, infos = env.step(actions)
                self.step += 1
                ep.actions.append([actions.get(a, -1) for a in self.agents])
                ended = self._book(ep, obs, actions, next_obs, rewards, terminations, truncations, infos)
                for agent in actions:  # one learner step per transition, in agent order
                    ship = ep.ships[agent]
                    ship.stats.add_loss(self.learners[agent].learn_step(total_steps, clock=self.step))
                for agent in ended:
                    learner, ship = self.learners[agent], ep.ships[agent]
                    row = learner.finished_row(ship.stats, ship.info, ship.truncated, self.episode, self.step)
                    learner.episode += 1
                    ship.row = row
                    if agent in logs:
                        logs[agent].write(row)
                obs = {a: next_obs[a] for a in env.agents}
                if not env.agents:
                    row = self._finish_episode(ep)
                    obs = self._start_episode(env)
                    ep = self._episode
                    shell.ended(row)  # all-ships success of the env episode
                ep.obs = obs  # what a checkpoint's replay of the episode is checked against
                if self.step % checkpoint_every == 0:
                    shell.save()
                shell.tick()
        return self

    def _book(self, ep, obs, actions, next_obs, rewards, terminations, truncations, infos, store=True):
        """Book one env step into the episode: each acting ship's action, return and transition; a ship
        that ended keeps its last info, and its transitions go into its network's replay as one run
        (``store``; a replay after a load drops them instead: the saved replay holds them). Returns the
        ships that ended, in agent order."""
        ended = []
        for agent, action in actions.items():
            ship, learner = ep.ships[agent], self.learners[agent]
            terminated, truncated = bool(terminations[agent]), bool(truncations[agent])
            ship.stats.actions.append(action)
            ship.stats.ret += float(rewards[agent])
            ship.pending.append(
                (obs[agent], action, rewards[agent] * learner.config.reward_scale, next_obs[agent],
                 terminated, truncated)
            )  # fmt: skip
            if terminated or truncated:
                ship.info, ship.truncated = infos[agent], truncated
                if store:
                    for transition in ship.pending:
                        learner.replay.add(*transition)
                ship.pending = []
                ended.append(agent)
        return ended

    def _finish_episode(self, ep: _Voyage) -> dict:
        events = {a: (s.info or {}).get("event") for a, s in ep.ships.items()}
        goals = [e == "goal" for e in events.values()]
        row = {
            "episode": self.episode,
            "step": self.step,
            "success": int(all(goals)),
            "ship_success": sum(goals) / len(goals),
            "events": events,
            "ships": {a: getattr(s, "row", None) for a, s in ep.ships.items()},
        }
        self.episode += 1
        return row

    def _new_voyage(self, seed: int | None) -> _Voyage:
        return _Voyage(seed=seed, ships={a: _Ship() for a in self.agents})

    def _start_episode(self, env) -> dict:
        self._episode = self._new_voyage(episode_seed(self.seed, self.episode))
        obs, _ = env.reset(seed=self._episode.seed)
        return obs

    def _resume_episode(self, env) -> dict:
        """Put ``env`` back in the episode in progress by replaying its joint actions from its reset
        seed; the live ships' held transitions are rebuilt on the way."""
        saved = self._episode
        if saved.seed is None:
            return self._start_episode(env)
        ep = self._new_voyage(saved.seed)
        for agent, ship in ep.ships.items():  # what the env does not replay: source counts, losses, rows
            old = saved.ships[agent]
            ship.stats.counts, ship.stats.loss_n = old.stats.counts, old.stats.loss_n
            ship.stats.loss_sum, ship.row = old.stats.loss_sum, old.row
        obs, _ = env.reset(seed=ep.seed)
        ok = True
        for joint in saved.actions:
            actions = {a: int(x) for a, x in zip(self.agents, joint, strict=True) if x >= 0}
            if not env.agents or set(actions) != set(env.agents):
                ok = False
                break
            next_obs, rewards, terminations, truncations, infos = env.step(actions)
            ep.actions.append(list(joint))
            self._book(ep, obs, actions, next_obs, rewards, terminations, truncations, infos, store=False)
            obs = {a: next_obs[a] for a in env.agents}
        if ok and saved.obs is not None:
            ok = obs.keys() == saved.obs.keys() and all(np.array_equal(obs[a], saved.obs[a]) for a in obs)
        if not ok or not env.agents:
            warnings.warn(
                f"could not replay episode {self.episode} ({len(saved.actions)} steps) in this env: it is "
                "not the same, deterministic env; that episode is dropped and a new one starts",
                RuntimeWarning,
                stacklevel=3,
            )
            self.episode += 1
            return self._start_episode(env)
        self._episode = ep
        return obs

    def check_env(self, env) -> None:
        agents = list(getattr(env, "possible_agents", []))
        if agents != self.agents:
            raise ValueError(
                f"this learner acts for agents {self.agents} but the env's possible_agents are {agents}; "
                "build it for this env (the same learning_targets)"
            )
        for agent in agents:
            learner = self.learners[agent]
            for what, mine, theirs in (
                ("observation space", learner.observation_space, env.observation_space(agent)),
                ("action space", learner.action_space, env.action_space(agent)),
            ):
                problem = checkpoint.space_mismatch(what, checkpoint.describe_space(mine), theirs)
                if problem:
                    raise ValueError(f"the learner of {agent!r} does not fit the env: {problem}")

    # ------------------------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path, include_replay: bool = True) -> None:
        """Write every network (`DQNAgent` records) and the run's state to one file, atomically."""
        ep = self._episode
        payload = {
            "format": MULTI_FORMAT,
            "groups": {name: list(agents) for name, agents in self.groups.items()},
            "learners": {
                name: _payload(learner.record(include_replay)) for name, learner in self.networks.items()
            },
            "agents": list(self.agents),
            "run": {
                "seed": self.seed,
                "step": self.step,
                "episode": self.episode,
                "train_seconds": self.train_seconds,
                "episode_seed": ep.seed,
                "actions": torch.tensor(ep.actions, dtype=torch.int64).reshape(-1, len(self.agents)),
                "obs": None if ep.obs is None else {a: torch.from_numpy(o.copy()) for a, o in ep.obs.items()},
                "ships": {
                    a: {
                        "counts": list(s.stats.counts),
                        "loss_sum": s.stats.loss_sum,
                        "loss_n": s.stats.loss_n,
                        "row": s.row,
                    }
                    for a, s in ep.ships.items()
                },  # fmt: skip
            },
        }
        atomic_write(path, lambda f: torch.save(payload, f))

    @classmethod
    def load(cls, path: str | Path, env=None, device: str | torch.device = "auto") -> ParallelLearner:
        """A learner from a multi-ship checkpoint file or run directory (its checkpoint.pt); with ``env``,
        its agents and spaces must match."""
        path = Path(path)
        if path.is_dir():
            path = path / checkpoint.RESUME_NAME
        if not path.is_file():
            raise FileNotFoundError(f"no multi-ship checkpoint at {str(path)!r}")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # a damaged file fails in torch with any of several exception types
            raise ValueError(
                f"{str(path)!r} is not a readable checkpoint: the file is truncated or damaged "
                f"({type(e).__name__})"
            ) from None
        fmt = payload.get("format") if isinstance(payload, dict) else None
        if fmt != MULTI_FORMAT:
            single = fmt == checkpoint.FORMAT
            hint = "; it holds one ship's learner: load it with DQNAgent.load" if single else ""
            raise ValueError(f"{str(path)!r} is not a multi-ship checkpoint (format {MULTI_FORMAT!r}){hint}")
        try:
            networks = {
                name: DQNAgent.from_record(_record(data), f"{path} [{name}]", device=device)
                for name, data in payload["learners"].items()
            }
            group_of = {a: name for name, agents in payload["groups"].items() for a in agents}
            run = payload["run"]
            learner = cls({a: networks[group_of[a]] for a in payload["agents"]}, run["seed"])
            learner.step, learner.episode = int(run["step"]), int(run["episode"])
            learner.train_seconds = float(run.get("train_seconds", 0.0))  # none in files from before it
            ep = learner._new_voyage(run["episode_seed"])
            ep.actions = run["actions"].tolist()
            ep.obs = None if run["obs"] is None else {a: o.numpy() for a, o in run["obs"].items()}
            for a, s in run["ships"].items():
                ship = ep.ships[a]
                ship.stats.counts, ship.stats.loss_n, ship.row = list(s["counts"]), int(s["loss_n"]), s["row"]
                if s["loss_sum"] is not None:
                    ship.stats.loss_sum = s["loss_sum"].to(learner.learners[a].device)
        except (KeyError, TypeError, AttributeError) as e:
            raise ValueError(f"{str(path)!r} is not a multi-ship checkpoint of this version ({e!r})") from e
        learner._episode = ep
        if env is not None:
            learner.check_env(env)
        return learner

    def save_policies(self, out: str | Path) -> dict[str, Path]:
        """Each network as an ordinary DQN checkpoint without replay: the own ship's as ``final.pt``, every
        other as ``final_<group>.pt`` (``final_targets.pt``). Returns {group: path}."""
        out = Path(out)
        own = next((n for n, agents in self.groups.items() if OWN in agents), None)
        paths = {}
        for name, learner in self.networks.items():
            paths[name] = out / (checkpoint.FINAL_NAME if name == own else FINAL_GROUP_NAME.format(name))
            learner.save(paths[name], include_replay=False)
        return paths


def multi_ship_env(task: str = "D", learning_targets: int = 1, **env_kwargs):
    """The ParallelEnv a multi-ship run trains and is evaluated in: ``marine_zoo.parallel_env`` with
    ``end_on_own_done=False``, so every ship sails to its own end (the default ends the episode for all
    when the own ship ends, which would truncate targets that are still on their way)."""
    import marine_zoo

    return marine_zoo.parallel_env(
        task=task, learning_targets=learning_targets, end_on_own_done=False, **env_kwargs
    )


def learn_parallel(
    env,
    agent_or_agents,
    total_steps: int,
    share: str | None = None,
    run_dir: str | Path | None = None,
    callback=None,
    progress: bool = True,
    checkpoint_every: int = 10_000,
) -> ParallelLearner:
    """Train the learning ships of ParallelEnv ``env`` together; returns the `ParallelLearner`.

    ``agent_or_agents``: a `DQNAgent` (shared as ``share`` says, default ``"all"``), a mapping of every
    agent to its `DQNAgent`, or a `ParallelLearner` (e.g. one loaded from a checkpoint, to resume). The
    other arguments are `ParallelLearner.learn`'s.
    """
    if isinstance(agent_or_agents, DQNAgent):
        learner = ParallelLearner.from_agent(env, agent_or_agents, share or "all")
    elif share is not None:
        raise ValueError(
            f"share={share!r} applies to a single DQNAgent; a mapping or ParallelLearner already says "
            "which ships share a network"
        )
    elif isinstance(agent_or_agents, ParallelLearner):
        learner = agent_or_agents
    elif isinstance(agent_or_agents, Mapping):
        learner = ParallelLearner(agent_or_agents)
    else:
        raise ValueError(
            "agent_or_agents must be a DQNAgent, a mapping of agent names to DQNAgents or a ParallelLearner, "
            f"got {type(agent_or_agents).__name__}"
        )
    return learner.learn(env, total_steps, run_dir, callback, progress, checkpoint_every)


def _groups(learners: Mapping[str, DQNAgent]) -> dict[str, list[str]]:
    """The agents of each distinct learner, named ``shared`` (one for all), ``own_ship`` and ``targets``
    (the two of own_vs_targets), else after their first agent."""
    by_learner: dict[int, list[str]] = {}
    for agent, learner in learners.items():
        by_learner.setdefault(id(learner), []).append(agent)
    groups = list(by_learner.values())
    if len(groups) == 1:
        return {"shared": groups[0]}
    targets = [a for a in learners if a != OWN]
    if len(groups) == 2 and [OWN] in groups and targets in groups:
        return {OWN: [OWN], "targets": targets}
    return {agents[0]: agents for agents in groups}


def _batch(learner: DQNAgent, obs: dict, agents: list[str]):
    """A function giving ``agents``' observations as one input tensor of ``learner`` (built on demand)."""
    return lambda: learner.inputs([obs[a] for a in agents])


def _derived_seed(seed: int) -> int:
    """The seed of a second network of the same run: fixed by ``seed``, apart from other runs' seeds."""
    return int(np.random.SeedSequence([seed, 1]).generate_state(1)[0])


def _symmetry(env):
    """The env's mirror (`marine_zoo.own_ship.Symmetry`) for each ship's own-frame observation, if any."""
    from marine_zoo.own_ship import Symmetry

    base = getattr(env, "unwrapped", env)
    obs_type = getattr(base, "obs_type", None)
    actions = getattr(getattr(base, "actions_type", None), "mirror", None)
    if obs_type is None or actions is None:
        return None
    return Symmetry(obs_type.mirror, actions)


def _payload(record: checkpoint.Checkpoint) -> dict:
    """A checkpoint record as the plain dict `agents.checkpoint.save` writes (tensors shared, not copied)."""
    payload = {f.name: getattr(record, f.name) for f in fields(record)}
    payload.update({k: asdict(v) for k, v in payload.items() if is_dataclass(v)})
    return payload


def _record(payload: dict) -> checkpoint.Checkpoint:
    """The record of `_payload`'s dict (a wrong field raises TypeError)."""
    record = checkpoint.Checkpoint(**payload)
    record.counters = checkpoint.Counters(**record.counters)
    record.episode_in_progress = checkpoint.EpisodeRecord(**record.episode_in_progress)
    return record
