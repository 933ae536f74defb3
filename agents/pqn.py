"""PQN (Gallici et al. 2024, "Simplifying deep temporal difference learning"): Q-learning from many worlds
at once, with no replay buffer and no target network, on `marine_zoo.vector_env`.

A `DQNAgent` whose config has ``algo="pqn"`` learns here (``DQNAgent.learn`` hands over): the same network
(dueling, with LayerNorm after each hidden layer: ``layer_norm``), the same action selection (Eq. 11's
belief schedule at the global step: the expert's greedy action with probability p1, a random one with p2,
else the greedy one; so copy expert, consult expert and learn by self are the paths they are for DQN), the
same run directory (metrics.csv, checkpoint.pt) and the same evaluation (`predict`). One round:

1. Roll out ``rollout_steps`` steps of all ``num_envs`` worlds with the current network (one forward pass
   per step for all worlds), keeping each step's observation, action, reward, ending and the greedy value
   max_a Q(s') of what follows it (for a truncated world, of its last observation, ``final_obs``).
2. Q(lambda) returns backwards over the rollout: G_t = r_t + gamma (1 - terminated_t) c_t, where c_t is
   max_a Q(s_{t+1}) at an episode's end and at the rollout's last step, else
   lambda G_{t+1} + (1 - lambda) max_a Q(s_{t+1}).
3. ``update_epochs`` epochs over the rollout's transitions in ``num_minibatches`` shuffled minibatches:
   Adam (fused) on 0.5 (Q(s_t, a_t) - G_t)^2, the gradient norm clipped, the learning rate annealed by the
   global step as DQN's. With ``TransferConfig.distill`` (until T_trans) the loss is (1 - w) times that
   plus w times the distillation onto the expert's Q-values, recorded as the rollout ran (`_distillation`;
   `agents.transfer`, "experts across observations"), w the config's share at the round's first step.
   With ``DQNConfig.aux_kinematics`` c > 0 (pixels) each minibatch adds c * 0.5 * mean (k - k_true)^2:
   the network's auxiliary head estimates each state's kinematics rows k_true, which the batch's
   ``kinematics_view`` wrote as the rollout ran, from the CNN's features (with ``aux_frame="goal"``, their
   offsets and relative velocities turned into the goal frame, `turn_rows`).

The batched env autoresets in its ``"same_step"`` mode, so every step is a real transition. Everything
random comes from the agent's Generator (actions, shuffles) and the env's, seeded once from the agent's
seed; a checkpoint (at the first round boundary past each ``checkpoint_every`` steps) holds both, the
worlds' state and the episodes in progress, so a resumed run is the same run.
"""

from __future__ import annotations

import numpy as np
import torch

from agents.batched_run import BatchedRun, check_batched_env, check_kinematics_view, choose
from agents.checkpoint import describe_space
from agents.networks import kinematics_view_space
from marine_zoo.observations.kinematics import turn_rows


def lambda_returns(rewards, terminated, ended, boot, gamma: float, lam: float) -> torch.Tensor:
    """Q(lambda) returns of a (T, N) rollout: ``boot[t]`` is max_a Q of the state after step t (its last
    observation where it ended truncated); a terminated step does not bootstrap, an ended one does not
    carry the next episode's return."""
    returns = torch.empty_like(rewards)
    carry = boot[-1]
    for t in range(rewards.shape[0] - 1, -1, -1):
        mixed = (
            boot[t]
            if t == rewards.shape[0] - 1
            else torch.where(ended[t], boot[t], lam * carry + (1 - lam) * boot[t])
        )
        carry = rewards[t] + gamma * (~terminated[t]) * mixed
        returns[t] = carry
    return returns


class _Rollout:
    """The rollout buffers, reused round after round."""

    def __init__(self, n: int, t: int, space, device, n_actions: int = 0, view: int = 0) -> None:
        # pixels stay bytes (the network scales them): a (32, 32, 4, 84, 84) rollout is 29 MB, not 116
        dtype = torch.uint8 if space.dtype == np.uint8 else torch.float32
        self.obs = torch.zeros((t, n, *space.shape), dtype=dtype, device=device)
        self.actions = torch.zeros((t, n), dtype=torch.int64, device=device)
        self.rewards = torch.zeros((t, n), device=device)
        self.terminated = torch.zeros((t, n), dtype=torch.bool, device=device)
        self.ended = torch.zeros((t, n), dtype=torch.bool, device=device)
        self.boot = torch.zeros((t, n), device=device)
        #: the expert's Q-values of each step's states, for the distillation term (n_actions 0: none)
        self.expert_q = torch.zeros((t, n, n_actions), device=device)
        #: the kinematics rows of each step's states, the auxiliary head's targets (view 0: none)
        self.rows = torch.zeros((t, n, view), device=device)


def learn_pqn(
    agent, envs, total_steps: int, run_dir=None, callback=None, progress=True, checkpoint_every=10_000
):
    """`DQNAgent.learn` for ``algo="pqn"``: rounds of rollout, returns and updates until the global step
    (env steps of all worlds) reaches ``total_steps``. Returns the agent."""
    cfg, net, device = agent.config, agent.q_net, agent.device
    check_batched_env(agent, envs, "algo='pqn'")
    if envs.num_envs != cfg.num_envs:
        raise ValueError(f"the env has {envs.num_envs} worlds; DQNConfig.num_envs is {cfg.num_envs}")
    n, t_len = envs.num_envs, cfg.rollout_steps
    distills = agent.transfer.distill > 0
    view = 0 if net.aux is None else net.aux.out_features  # the auxiliary head's targets, each step's rows
    if view:
        check_kinematics_view(envs, describe_space(kinematics_view_space()), "DQNConfig.aux_kinematics")
    roll = _Rollout(n, t_len, agent.observation_space, device, agent.n_actions if distills else 0, view)
    with BatchedRun(agent, envs, total_steps, run_dir, callback, progress, checkpoint_every) as run:
        while run.going():
            weight = agent.transfer.distill_weight(agent.step)
            x = torch.from_numpy(run.obs).to(device)
            with torch.inference_mode():
                q = net(x)
            for t in range(t_len):
                expert_q = None
                if weight:  # read before the step: the rows are the worlds where x shows them
                    expert_q = roll.expert_q[t] = agent.expert.q(agent.expert.view(x))
                if view:
                    roll.rows[t] = torch.from_numpy(envs.kinematics_rows())
                actions = choose(agent, q, x, run.episodes, expert_q)
                run.obs, rewards, terminated, truncated, infos = envs.step(actions)
                ended = terminated | truncated
                roll.obs[t] = x
                roll.actions[t] = torch.from_numpy(actions)
                roll.rewards[t] = torch.from_numpy(rewards * cfg.reward_scale)
                roll.terminated[t] = torch.from_numpy(terminated)
                roll.ended[t] = torch.from_numpy(ended)
                x = torch.from_numpy(run.obs).to(device)
                with torch.inference_mode():
                    q = net(x)
                    boot = q.max(dim=1).values
                    if truncated.any():  # a truncated world bootstraps from its last observation
                        last = torch.from_numpy(infos["final_obs"][truncated]).to(device)
                        boot[torch.from_numpy(truncated)] = net(last).max(dim=1).values
                roll.boot[t] = boot
                run.episodes.step(rewards)
                agent.step += n
                run.report(ended, infos)
            run.episodes.add_loss(_update(agent, roll, total_steps, weight))
            run.checkpoint()
    return agent


def _update(agent, roll: _Rollout, total_steps: int, weight: float = 0.0) -> float:
    """The round's update: Q(lambda) returns, then epochs of shuffled minibatches (with the distillation
    term at ``weight``); the mean loss."""
    cfg = agent.config
    returns = lambda_returns(roll.rewards, roll.terminated, roll.ended, roll.boot, cfg.gamma, cfg.q_lambda)
    obs, actions, returns = roll.obs.flatten(0, 1), roll.actions.flatten(), returns.flatten()
    expert_q, margin = roll.expert_q.flatten(0, 1), agent.transfer.distill_margin
    rows, aux = roll.rows.flatten(0, 1), cfg.aux_kinematics
    if aux and cfg.aux_frame != "ship":  # the rows are the ship's frame as recorded
        rows = turn_rows(rows, "ship", cfg.aux_frame)
    size = len(actions) // cfg.num_minibatches
    if cfg.lr_final_fraction != 1.0:
        done = min(agent.step / max(total_steps, 1), 1.0)
        for group in agent.optimizer.param_groups:
            group["lr"] = cfg.learning_rate * (1.0 - (1.0 - cfg.lr_final_fraction) * done)
    losses = []
    for _ in range(cfg.update_epochs):
        order = torch.from_numpy(agent.rng.permutation(len(actions)))
        for k in range(cfg.num_minibatches):
            mb = order[k * size : (k + 1) * size]
            if aux:
                q_all, estimate = agent.q_net.forward_with_aux(obs[mb])
            else:
                q_all = agent.q_net(obs[mb])
            q = q_all.gather(1, actions[mb].unsqueeze(1)).squeeze(1)
            loss = 0.5 * ((q - returns[mb]) ** 2).mean()
            if aux:  # an estimate of what the frames show, shaping the features the Q-values read
                loss = loss + aux * 0.5 * ((estimate - rows[mb]) ** 2).mean()
            if weight:  # the belief hands the update over from the expert's values to the TD returns
                loss = (1 - weight) * loss + weight * _distillation(q_all, expert_q[mb], margin)
            losses.append(agent.descend(loss))
    return float(torch.stack(losses).mean())


def _distillation(q: torch.Tensor, expert_q: torch.Tensor, margin: float) -> torch.Tensor:
    """0.5 mean_a (Q - Q_expert)^2, and with ``margin`` DQfD's large-margin term: the expert's greedy action
    a_E must lead every other by ``margin``, max_a [Q(s, a) + margin (a != a_E)] - Q(s, a_E)."""
    loss = 0.5 * ((q - expert_q) ** 2).mean()
    if margin:
        best = expert_q.argmax(dim=1, keepdim=True)
        lead = torch.full_like(q, margin).scatter_(1, best, 0.0)
        loss = loss + ((q + lead).max(dim=1).values - q.gather(1, best).squeeze(1)).mean()
    return loss
