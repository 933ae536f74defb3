"""`DQNAgent`: the paper's double + dueling DQN, with belief-based action selection.

Every action goes through one path: draw u ~ U(0, 1) and take the expert's greedy action if
u < p1, a random action if u < p1 + p2, else the agent's greedy action, with (p1, p2, p3) from the
agent's `BeliefSchedule` at the global step. Without an expert p1 is 0 and this is plain
epsilon-greedy.

Determinism and resuming: all randomness of ``learn`` comes from one numpy Generator seeded with
``seed`` (actions, replay sampling, the two-network coin); the initial weights come from ``seed``
through torch; episode i is reset with a seed derived from (seed, i). A checkpoint stores the
Generator's state, the counters, the optimiser, the replay and the episode in progress (its reset
seed and actions so far). Loading replays that episode's actions in the env to put it back where it
was, so N steps + save + load + M steps is the same run as N + M steps.

``learn(env, total_steps)`` trains until the global step counter reaches ``total_steps`` (a target, not
an increment), so re-running the same command after a crash or a load continues the same run.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces

from agents import checkpoint, zoo
from agents.dqn_batched import learn_dqn_batched
from agents.dqn_config import DQNConfig
from agents.metrics_log import MetricsLog
from agents.networks import acting_q, double_dqn_target, q_network_for
from agents.pqn import learn_pqn
from agents.replay import make_replay
from agents.run_shell import RunShell
from agents.schedule import (
    COUNTERS,
    DISAGREE,
    EXPLOIT,
    EXPLORE,
    SOURCES,
    TRANSFER,
    BeliefSchedule,
    action_source,
)
from agents.transfer import Expert, PlannerExpert, TransferConfig, expert_from_state_dict, load_expert
from marine_zoo.validation import check_non_negative_int, check_positive_int

#: `DQNAgent.predict_batch` leaves an observation to `predict` when its two best Q-values are this close
#: (relative to its largest |Q|): far above the last-bit differences of a batched forward pass
TIE_TOLERANCE = 1e-3


def episode_seed(seed: int, episode: int) -> int:
    """The reset seed of training episode ``episode``: fixed by (seed, episode), far from 0..N eval seeds."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])


def chain_callbacks(*callbacks):
    """One ``learn`` callback calling each given one (None ones skipped); False from any stops training."""
    live = [c for c in callbacks if c is not None]
    if not live:
        return None
    return lambda agent, row: all([c(agent, row) is not False for c in live])  # a list: every one runs


def resolve_device(device: str | torch.device) -> torch.device:
    """``"auto"`` (cuda if torch sees a GPU, else cpu) or a torch device that exists here."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    allowed = "'auto', 'cpu', 'cuda', 'cuda:N'"
    try:
        resolved = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"unknown device {device!r}; allowed: {allowed}") from None
    if resolved.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: torch sees no CUDA GPU here; use 'cpu' or 'auto'")
    if resolved.type == "cuda" and (resolved.index or 0) >= torch.cuda.device_count():
        raise ValueError(f"device {device!r}: torch sees {torch.cuda.device_count()} CUDA GPU(s) here")
    if resolved.type not in ("cpu", "cuda"):
        raise ValueError(f"device {device!r} is not supported; allowed: {allowed}")
    return resolved


@dataclass
class EpisodeInProgress:
    """The episode in progress: enough to report it, and to replay it after a load."""

    seed: int | None = None
    actions: list[int] = field(default_factory=list)
    ret: float = 0.0
    counts: list[int] = field(default_factory=lambda: [0] * len(COUNTERS))  # indexed as COUNTERS
    loss_sum: torch.Tensor | None = None  # summed on the device: no sync per update
    loss_n: int = 0
    obs: np.ndarray | None = None  # the env's current observation, to check a replay against

    def add_loss(self, loss: torch.Tensor | None) -> None:
        if loss is not None:
            self.loss_sum = loss if self.loss_sum is None else self.loss_sum + loss
            self.loss_n += 1


class DQNAgent:
    """Double + dueling DQN for a Box observation and a Discrete action space.

    ``transfer`` picks the learning path (default: L-Path1, from scratch); see `agents.transfer`.
    """

    #: its greedy actions need only observations: evaluation may play it on the batched env
    #: (`agents.episodes.run_episodes`)
    observes_only = True

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        config: DQNConfig | None = None,
        seed: int = 0,
        device: str | torch.device = "auto",
        transfer: TransferConfig | None = None,
    ):
        if not isinstance(action_space, spaces.Discrete) or int(action_space.start) != 0:
            raise ValueError(
                f"action space must be a gymnasium Discrete(n) starting at 0, got {action_space!r}"
            )
        check_non_negative_int("seed", seed)
        self.observation_space = observation_space
        self.action_space = action_space
        self.config = cfg = config or DQNConfig()
        self.seed = seed
        self.device = resolve_device(device)
        self.n_actions = int(action_space.n)
        with torch.random.fork_rng(devices=[]):  # seed the init without touching the caller's torch RNG
            torch.manual_seed(seed)
            self.q_net, self.target_net = (
                q_network_for(cfg, observation_space, self.n_actions).to(self.device) for _ in range(2)
            )
        self.two_networks = cfg.double == "two_networks"
        self.transfer = transfer or TransferConfig()
        self.schedule: BeliefSchedule = self.transfer.schedule(cfg)
        self.expert: Expert | PlannerExpert | None = None
        if self.transfer.path > 1:
            self.expert = load_expert(self.transfer, self.device)
        if self.transfer.expert_obs is not None and not cfg.learns_batched:
            raise ValueError(
                f"expert_obs={self.transfer.expert_obs!r}: the expert reads a batched env's kinematics_view, "
                f"so the student learns batched (algo='pqn' or batched=True), got algo={cfg.algo!r}"
            )
        if self.transfer.distill and cfg.algo != "pqn":
            raise ValueError(
                f"TransferConfig.distill {self.transfer.distill!r} is a term of PQN's update: algo='pqn', "
                f"got {cfg.algo!r}"
            )
        if isinstance(self.expert, Expert):
            self.expert.check_student(observation_space, action_space, cfg)
            if not self.expert.across:  # a kinematics MLP has no layer a pixel CNN could take
                self.expert.copy_into(
                    self.q_net, self.target_net if self.two_networks else None, self.transfer.copy_layers
                )
        if not self.two_networks:
            self.target_net.load_state_dict(self.q_net.state_dict())
            self.target_net.requires_grad_(False)
        self.params = list(self.q_net.parameters()) + (
            list(self.target_net.parameters()) if self.two_networks else []
        )
        # a fresh optimiser, also for a student that copied its expert. PQN's is fused (one kernel for all
        # parameters: 13% off its update on this CPU, docs/benchmarks.md); DQN's stays foreach, the one every
        # DQN result in the docs was learned with (fused sums in another order)
        fused = {"fused": True} if cfg.algo == "pqn" else {"foreach": True}
        self.optimizer = torch.optim.Adam(self.params, lr=cfg.learning_rate, **fused)
        self.rng = np.random.default_rng(seed)
        self._predict_rng = np.random.default_rng([seed, 1])  # predict() must not shift learn()'s draws
        self.replay = None  # allocated by the first learn(): predicting needs no 400 MB buffer
        self.symmetry = None  # the training env's mirror, bound by learn()
        self.step = 0  # global env steps taken in learn
        self.episode = 0  # episodes finished
        self.updates = 0
        self.totals = dict.fromkeys(COUNTERS, 0)
        #: where learn()'s last action came from: one of SOURCES, or "replayed" while a loaded checkpoint's
        #: episode in progress is being replayed (no action is chosen then); None before the first
        self.last_source: str | None = None
        self._episode = EpisodeInProgress()
        #: pqn: the batched env's worlds and episodes at the last round boundary (`agents.pqn`), for resuming
        self.rollout: dict | None = None
        #: wall seconds of learning so far, carried through checkpoints (`agents.run_shell.RunShell`)
        self.train_seconds = 0.0
        self._x = torch.zeros(
            (1, *observation_space.shape), dtype=_torch_dtype(observation_space), device=self.device
        )

    # ----------------------------------------------------------------------------------------- acting
    def _input(self, obs: np.ndarray) -> torch.Tensor:
        self._x[0].copy_(torch.from_numpy(np.asarray(obs)))
        return self._x

    @torch.inference_mode()
    def q_values(self, x: torch.Tensor) -> torch.Tensor:
        """The Q-values the agent acts on for an input batch (`agents.networks.acting_q`)."""
        return acting_q((self.q_net, self.target_net) if self.two_networks else (self.q_net,), x)

    def _greedy(self, x: torch.Tensor) -> torch.Tensor:
        return self.q_values(x).argmax(dim=1)

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> int:
        """The greedy action for one observation (``deterministic=False``: eps_end-greedy)."""
        if not deterministic and self._predict_rng.random() < self.config.eps_end:
            return int(self._predict_rng.integers(self.n_actions))
        return int(self._greedy(self._input(obs))[0])

    def predict_batch(self, observations, envs=None) -> list[int]:
        """``predict(obs)`` for each observation, from one forward pass over all of them (batched
        evaluation; ``envs`` is unused).

        A batched pass sums in another order than a one-observation pass, so its Q-values may differ in
        the last bits (measured: up to about 2e-6 of the largest |Q|): where an observation's two best
        Q-values lie within `TIE_TOLERANCE` of its largest |Q|, far more than that, its action is `predict`
        itself, so every action is the one-observation pass's.
        """
        x = self.inputs(observations)
        with torch.inference_mode():
            q = self.q_values(x)
            actions = q.argmax(dim=1).tolist()
            if q.shape[1] > 1:
                best = q.topk(2, dim=1).values
                close = best[:, 0] - best[:, 1] <= TIE_TOLERANCE * q.abs().amax(dim=1)
                for i in torch.nonzero(close).flatten().tolist():
                    actions[i] = self.predict(observations[i])
        return actions

    def inputs(self, observations) -> torch.Tensor:
        """The (n, ...) network input of ``n`` observations, on the agent's device."""
        x = torch.from_numpy(np.stack([np.asarray(o) for o in observations]))
        return x.to(self.device, self._x.dtype)

    def _select(self, obs: np.ndarray, p1: float, p2: float, counts: list[int]) -> int:
        return self.select_actions(lambda: self._input(obs), 1, p1, p2, [counts])[0]

    def select_actions(self, inputs, n: int, p1: float, p2: float, counts: list[list[int]]) -> list[int]:
        """Actions for ``n`` observations at once (several ships sharing this network, or one).

        ``inputs()`` gives the (n, ...) input tensor; it is built only when a greedy action is needed.
        Each observation draws its own u (and its random action when it explores) in order, so one
        observation draws exactly what `_select` always drew; the greedy actions of all n then come from
        one forward pass. ``counts[i]`` is observation i's per-source tally (indexed as COUNTERS).
        """
        drawn = [self._draw(p1, p2) for _ in range(n)]
        # a costly expert (the planner) is asked only when it acts
        asked = [self.expert is not None and (s == TRANSFER or not self.expert.costly) for s, _ in drawn]
        own = expert = None
        if self.expert is not None or any(source == EXPLOIT for source, _ in drawn):
            x = inputs()
            own = self._greedy(x).tolist()
            if any(asked):
                expert = self.expert.greedy(x).tolist()
        actions = []
        for i, (source, random_action) in enumerate(drawn):
            counts[i][source] += 1
            if asked[i]:
                counts[i][DISAGREE] += own[i] != expert[i]
            actions.append(
                expert[i] if source == TRANSFER else random_action if source == EXPLORE else own[i]
            )
        self.last_source = SOURCES[drawn[-1][0]]
        return actions

    def _draw(self, p1: float, p2: float) -> tuple[int, int | None]:
        """One action's source from u ~ U(0, 1), and its random action if it explores."""
        source = action_source(self.rng.random(), p1 if self.expert is not None else 0.0, p2)
        return source, int(self.rng.integers(self.n_actions)) if source == EXPLORE else None

    # --------------------------------------------------------------------------------------- learning
    def learn(
        self,
        env,
        total_steps: int,
        run_dir: str | Path | None = None,
        callback=None,
        progress: bool = True,
        checkpoint_every: int = 10_000,
    ) -> DQNAgent:
        """Train until the global step counter reaches ``total_steps``.

        With ``run_dir``: one row per finished episode is appended to ``metrics.csv`` (rows past the
        current step, left by a killed run, are dropped first) and ``checkpoint.pt`` is written every
        ``checkpoint_every`` steps and at the end. ``callback(agent, row)`` runs after each episode;
        returning False stops training there.
        """
        check_non_negative_int("total_steps", total_steps)
        check_positive_int("checkpoint_every", checkpoint_every)
        if self.config.algo == "pqn":
            return learn_pqn(self, env, total_steps, run_dir, callback, progress, checkpoint_every)
        if hasattr(env, "single_observation_space"):  # a batched env: N worlds, one shared replay
            return learn_dqn_batched(self, env, total_steps, run_dir, callback, progress, checkpoint_every)
        self.check_env(env)
        if isinstance(self.expert, PlannerExpert):
            self.expert.bind(env)
        cfg = self.config
        self.prepare_learning(_symmetry(env))
        log = MetricsLog(Path(run_dir), self.step) if run_dir is not None else None
        obs = self._resume_episode(env)
        ep = self._episode
        ep.obs = obs
        with RunShell(self, total_steps, run_dir, callback, progress, [log] if log else []) as shell:
            while shell.going():
                p1, p2, _ = self.schedule.probabilities(self.step)
                action = self._select(obs, p1, p2, ep.counts)
                next_obs, reward, terminated, truncated, info = env.step(action)
                self.replay.add(obs, action, reward * cfg.reward_scale, next_obs, terminated, truncated)
                ep.actions.append(action)
                ep.ret += float(reward)
                ep.add_loss(self.learn_step(total_steps))
                if terminated or truncated:
                    row = self._finish_episode(info, truncated)
                    if log is not None:
                        log.write(row)
                    obs = self._start_episode(env)
                    ep = self._episode
                    shell.ended(row)
                else:
                    obs = next_obs
                ep.obs = obs  # what a checkpoint's replay of the episode is checked against
                if self.step % checkpoint_every == 0:
                    shell.save()
                shell.tick()
        return self

    def learn_step(self, total_steps: int, clock: int | None = None) -> torch.Tensor | None:
        """Count one stored transition and do what the schedule asks at it: a gradient update every
        ``train_freq`` steps past ``learning_starts`` (its loss is returned, else None), a target update
        every ``target_update_interval``. The learning rate anneals by ``clock / total_steps`` (``clock``:
        this learner's step; a multi-ship run passes its env step, the counter its budget is in)."""
        cfg = self.config
        self.step += 1
        loss = None
        # len(replay) is never 0 here in a single-ship run; a multi-ship run stores a ship's transitions
        # when its episode ends (agents.multi), so its first steps may find the replay still empty
        if self.step > cfg.learning_starts and self.step % cfg.train_freq == 0 and len(self.replay):
            if cfg.lr_final_fraction != 1.0:  # linear, by the global step: exact on resume
                done = min((self.step if clock is None else clock) / max(total_steps, 1), 1.0)
                lr = cfg.learning_rate * (1.0 - (1.0 - cfg.lr_final_fraction) * done)
                for group in self.optimizer.param_groups:
                    group["lr"] = lr
            loss = self._update()
        if not self.two_networks and self.step % cfg.target_update_interval == 0:
            self._update_target()
        return loss

    def prepare_learning(self, symmetry) -> None:
        """Before learning: bind the training env's mirror (``symmetry``; used with ``mirror_augment``) and
        allocate the replay, once (predicting needs none)."""
        self.symmetry = symmetry if self.config.mirror_augment else None
        if self.replay is None:
            self.replay = self._make_replay()

    def _make_replay(self):
        cfg = self.config
        return make_replay(
            self.observation_space, cfg.buffer_size, cfg.batch_size,
            n_step=cfg.n_step, gamma=cfg.gamma,
        )  # fmt: skip

    @torch.no_grad()
    def _update_target(self) -> None:
        if self.config.tau == 1.0:
            self.target_net.load_state_dict(self.q_net.state_dict())
        else:
            for target, online in zip(self.target_net.parameters(), self.q_net.parameters()):
                target.lerp_(online, self.config.tau)

    def _update(self) -> torch.Tensor:
        cfg = self.config
        b = self.replay.sample(cfg.batch_size, self.rng)
        if self.symmetry is not None:  # the batch arrays are the replay's scratch copies: edit in place
            flip = self.rng.random(cfg.batch_size) < 0.5
            for part in (b.obs, b.next_obs):
                mirrored = part[flip]
                self.symmetry.observations(mirrored)
                part[flip] = mirrored
            b.actions[flip] = self.symmetry.actions[b.actions[flip]]
        obs = torch.from_numpy(b.obs).to(self.device)
        next_obs = torch.from_numpy(b.next_obs).to(self.device)
        actions = torch.from_numpy(b.actions).to(self.device).unsqueeze(1)
        rewards = torch.from_numpy(b.rewards).to(self.device)
        terminated = torch.from_numpy(b.terminated).to(self.device)
        discounts = torch.from_numpy(b.discounts).to(self.device)  # gamma^k of each n-step return
        with torch.no_grad():
            next_online, next_other = self.q_net(next_obs), self.target_net(next_obs)
        q = self.q_net(obs).gather(1, actions).squeeze(1)
        y = double_dqn_target(rewards, terminated, discounts, next_online, next_other)
        if self.two_networks:
            # Each experience updates one of the two nets at random, valued by the other one.
            q_twin = self.target_net(obs).gather(1, actions).squeeze(1)
            y_twin = double_dqn_target(rewards, terminated, discounts, next_other, next_online)
            pick = torch.from_numpy(self.rng.random(cfg.batch_size) < 0.5).to(self.device)
            loss = torch.where(
                pick,
                F.smooth_l1_loss(q, y, reduction="none"),
                F.smooth_l1_loss(q_twin, y_twin, reduction="none"),
            ).mean()
        else:
            loss = F.smooth_l1_loss(q, y)
        return self.descend(loss)

    def descend(self, loss: torch.Tensor) -> torch.Tensor:
        """One optimiser step on ``loss`` (the gradient norm clipped at ``max_grad_norm``), counted in
        ``updates``: DQN's and PQN's updates both end here. Returns the loss, detached."""
        self.optimizer.zero_grad(set_to_none=False)
        loss.backward()
        if self.config.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(self.params, self.config.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        return loss.detach()

    # --------------------------------------------------------------------------------------- episodes
    def _start_episode(self, env) -> np.ndarray:
        self._episode = EpisodeInProgress(seed=episode_seed(self.seed, self.episode))
        obs, _ = env.reset(seed=self._episode.seed)
        return obs

    def _resume_episode(self, env) -> np.ndarray:
        """Put ``env`` back in the episode in progress by replaying its actions from its reset seed."""
        ep = self._episode
        if ep.seed is None:
            return self._start_episode(env)
        obs, _ = env.reset(seed=ep.seed)
        ended = False
        self.last_source = "replayed"
        for action in ep.actions:
            obs, _, terminated, truncated, _ = env.step(action)
            ended = ended or terminated or truncated
        if ended or (ep.obs is not None and not np.array_equal(obs, ep.obs)):
            warnings.warn(
                f"could not replay episode {self.episode} ({len(ep.actions)} steps) in this env: it is not "
                "the same, deterministic env; that episode is dropped and a new one starts",
                RuntimeWarning,
                stacklevel=3,
            )
            self.episode += 1
            return self._start_episode(env)
        self.replay.relink(obs)
        return obs

    def _finish_episode(self, info: dict, truncated: bool) -> dict:
        row = self.finished_row(self._episode, info, truncated, self.episode, self.step)
        self.episode += 1
        return row

    def finished_row(
        self, ep: EpisodeInProgress, info: dict, truncated: bool, episode: int, step: int
    ) -> dict:
        """The metrics row of finished episode ``ep``; its action-source counts join the totals."""
        event = info.get("event") or ("truncated" if truncated else "terminated")
        loss = float(ep.loss_sum) / ep.loss_n if ep.loss_n else None
        return self.episode_row(ep.ret, len(ep.actions), ep.counts, event, info.get("efficiency", ""), loss,
                                episode, step)  # fmt: skip

    def episode_row(self, ret, length, counts, event, efficiency, loss, episode=None, step=None) -> dict:
        """A metrics row (agents.metrics_log.COLUMNS) of a finished episode (by default the next one, at the
        current step); its action-source ``counts`` (indexed as COUNTERS) join the totals."""
        for name, n in zip(COUNTERS, counts, strict=True):
            self.totals[name] += n
        step = self.step if step is None else step
        return {
            "episode": self.episode if episode is None else episode,
            "step": step,
            "return": round(float(ret), 6),
            "length": length,
            "event": event,
            "success": int(event == "goal"),
            "efficiency": efficiency,
            "epsilon": round(self.schedule.epsilon(self.step), 6),
            "p1": round(self.schedule.transfer_probability(self.step), 6),
            "n_transfer": counts[TRANSFER],
            "n_explore": counts[EXPLORE],
            "n_exploit": counts[EXPLOIT],
            "n_disagree": counts[DISAGREE],
            "loss": round(loss, 6) if loss is not None else "",
        }

    def check_env(self, env) -> None:
        for what, mine, theirs in (
            ("observation space", self.observation_space, env.observation_space),
            ("action space", self.action_space, env.action_space),
        ):
            problem = checkpoint.space_mismatch(what, checkpoint.describe_space(mine), theirs)
            if problem:
                raise ValueError(f"this agent does not fit the env: {problem}")

    # ------------------------------------------------------------------------------------ checkpoints
    def save(self, path: str | Path, include_replay: bool = True) -> None:
        """Write everything needed to resume to one file, atomically.

        ``include_replay=False`` leaves out the replay buffer: a smaller file for using the agent (or
        as an expert); training on from it is then not the same run as an uninterrupted one.
        """
        checkpoint.save(path, self.record(include_replay))

    def save_policy(self, path: str | Path) -> None:
        """Write the acting network alone (no replay, target net, optimizer state or expert; its config,
        spaces and counters kept), atomically: what the zoo ships, a quarter of `save`'s file without its
        replay. Loaded, it acts as this agent; training on from it starts with a fresh optimizer and a target
        net copied from the network."""
        record = self.record(include_replay=False)
        policy = dict(target_net=None, optimizer=None, expert=None, transfer=TransferConfig().to_dict())
        checkpoint.save(path, replace(record, **policy))

    def record(self, include_replay: bool = True) -> checkpoint.Checkpoint:
        """This learner as a checkpoint record (what `save` writes; a multi-ship run holds several)."""
        ep = self._episode
        return checkpoint.Checkpoint(
            config=self.config.to_dict(),
            seed=self.seed,
            transfer=self.transfer.to_dict(),
            schedule=self.schedule.to_dict(),
            observation_space=checkpoint.describe_space(self.observation_space),
            action_space=checkpoint.describe_space(self.action_space),
            q_net=self.q_net.state_dict(),
            target_net=self.target_net.state_dict(),
            optimizer=self.optimizer.state_dict(),
            expert=self.expert.state_dict() if self.expert is not None else None,
            counters=checkpoint.Counters(
                step=self.step, episode=self.episode, updates=self.updates, **self.totals
            ),
            rng=self.rng.bit_generator.state,
            episode_in_progress=checkpoint.EpisodeRecord(
                seed=ep.seed,
                actions=torch.tensor(ep.actions, dtype=torch.int64),
                ret=ep.ret,
                counts=list(ep.counts),
                loss_sum=ep.loss_sum,
                loss_n=ep.loss_n,
                obs=torch.from_numpy(np.array(ep.obs)) if ep.obs is not None else None,
            ),
            replay=self.replay.state_dict() if include_replay and self.replay is not None else None,
            rollout=self.rollout if include_replay else None,
            train_seconds=self.train_seconds,
        )

    @classmethod
    def load(cls, path: str | Path, env=None, device: str | torch.device = "auto") -> DQNAgent:
        """An agent from a checkpoint file or run directory; with ``env``, its spaces must match."""
        return cls.from_record(checkpoint.load(checkpoint.resolve(path)), str(path), env, device)

    @classmethod
    def from_record(
        cls, saved: checkpoint.Checkpoint, source: str, env=None, device: str | torch.device = "auto"
    ) -> DQNAgent:
        """The agent a checkpoint record holds (``source`` names where it came from, for messages)."""
        if env is not None:  # a batched env's worlds have the agent's spaces
            for what, stored, actual in (
                ("observation space", saved.observation_space,
                 getattr(env, "single_observation_space", env.observation_space)),
                ("action space", saved.action_space, getattr(env, "single_action_space", env.action_space)),
            ):  # fmt: skip
                problem = checkpoint.space_mismatch(what, stored, actual)
                if problem:
                    raise ValueError(f"checkpoint {source!r} does not fit the env: {problem}")
        agent = cls(
            checkpoint.space_from_description(saved.observation_space),
            checkpoint.space_from_description(saved.action_space),
            DQNConfig.from_dict(saved.config),
            seed=saved.seed,
            device=device,
        )
        agent.transfer = TransferConfig.from_dict(saved.transfer)
        agent.schedule = BeliefSchedule.from_dict(saved.schedule)
        if saved.expert is not None:
            agent.expert = expert_from_state_dict(saved.expert, agent.transfer, agent.device)
        agent.q_net.load_state_dict(saved.q_net)
        # a policy file (`save_policy`) holds the network alone
        agent.target_net.load_state_dict(saved.q_net if saved.target_net is None else saved.target_net)
        if saved.optimizer is not None:
            agent.optimizer.load_state_dict(saved.optimizer)
        c = saved.counters
        agent.step, agent.episode, agent.updates = c.step, c.episode, c.updates
        agent.totals = {name: getattr(c, name) for name in COUNTERS}
        agent.rng.bit_generator.state = saved.rng
        e = saved.episode_in_progress
        agent._episode = EpisodeInProgress(
            seed=e.seed,
            actions=e.actions.tolist(),
            ret=e.ret,
            counts=list(e.counts),
            loss_sum=e.loss_sum.to(agent.device) if e.loss_sum is not None else None,
            loss_n=e.loss_n,
            obs=e.obs.numpy() if e.obs is not None else None,
        )
        if saved.replay is not None:
            agent.replay = agent._make_replay()
            agent.replay.load_state_dict(saved.replay)
        agent.rollout = saved.rollout
        agent.train_seconds = float(saved.train_seconds)
        return agent


def pretrained(name: str, env=None, device: str = "cpu") -> DQNAgent:
    """The shipped policy ``name`` (`agents.zoo`): a `DQNAgent` with ``predict(obs, deterministic=True)``,
    weights only; with ``env``, its spaces are checked against the policy's."""
    return DQNAgent.load(zoo.weights(name), env=env, device=device)


def _symmetry(env):
    """The env's declared mirror symmetry, if its observations are the unwrapped env's own."""
    base = getattr(env, "unwrapped", env)
    symmetry = getattr(base, "symmetry", None)
    if symmetry is None or base.observation_space != env.observation_space:
        return None
    return symmetry


def _torch_dtype(space: spaces.Box) -> torch.dtype:
    return torch.uint8 if space.dtype == np.uint8 else torch.float32
