"""Learner throughput: steps/s of `learn` (cpu preset, kinematics) and the cost of one update.

Each cost is printed next to its floor measured in the same run: `learn` beside bare env steps, and
`DQNAgent._update` (replay sample + double-DQN loss + Adam step) beside a bare torch update of the same
net on tensors already in memory.

    .venv/bin/python benchmarks/train_throughput.py [--quick]
    .venv/bin/python benchmarks/train_throughput.py --batched    # DQN on the batched env, and PQN, on Task D
    .venv/bin/python benchmarks/train_throughput.py --compile    # PQN's update: eager, fused, torch.compile
    .venv/bin/python benchmarks/train_throughput.py --coast      # PQN on D with Coast's single envs mixed in

Learning itself (success over seeds) is measured by ``benchmarks/learning.py``.
"""

from __future__ import annotations

import argparse
import math
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F

import marine_zoo  # (registers the envs)
from agents import DQNAgent, DQNConfig
from agents.replay import make_replay


def per_call(fn, n: int) -> float:
    fn()  # warm-up
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def env_steps_per_s(env, steps: int) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(7)))
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t0)


def learn_steps_per_s(steps: int) -> float:
    env = gym.make("marine_zoo/TaskA-v0", obs_type="kinematics")
    config = DQNConfig.cpu().replace(learning_starts=500)
    agent = DQNAgent(env.observation_space, env.action_space, config, device="cpu")
    agent.learn(env, 1_000, progress=False)  # past learning_starts: every later step pays its updates
    t0 = time.perf_counter()
    agent.learn(env, 1_000 + steps, progress=False)
    return steps / (time.perf_counter() - t0)


def batched_steps_per_s(config: DQNConfig, n: int, steps: int, coast: int = 0) -> float:
    """`learn` steps/s (CPU time) on `marine_zoo.vector_env` of Task D with ``n`` worlds, after a warm-up;
    with ``coast``, that many of them run Coast as single envs (`marine_zoo.vector_singles`) in a mix."""
    if coast:
        envs = marine_zoo.mixed_vector_env({"D": n - coast, "Coast": coast}, autoreset_mode="same_step")
    else:
        envs = marine_zoo.vector_env("D", n, autoreset_mode="same_step")
    agent = DQNAgent(envs.single_observation_space, envs.single_action_space, config, device="cpu")
    agent.learn(envs, 3_000, progress=False)
    t0 = time.process_time()
    agent.learn(envs, agent.step + steps, progress=False)
    return steps / (time.process_time() - t0)


def batched(steps: int) -> None:
    cpu, pqn = DQNConfig.cpu(), DQNConfig.pqn()
    for label, config, n in (
        ("DQN cpu, 1 world (train_freq 2)", cpu, 1),
        ("DQN cpu, 16 worlds (train_freq 2)", cpu, 16),
        ("DQN cpu, 16 worlds, train_freq 16", cpu.replace(train_freq=16), 16),
        (f"PQN, {pqn.num_envs} worlds", pqn, pqn.num_envs),
    ):
        print(f"learn, Task D, {label}: {batched_steps_per_s(config, n, steps):,.0f} steps/s", flush=True)


def coast_rehearsal(steps: int) -> None:
    """What rehearsing Coast costs a PQN run (the generalist's 1-4 of 32 worlds): learn steps/s with 0, 1, 4
    of Task D's 32 worlds running Coast's single envs, in one run, each beside the first."""
    pqn = DQNConfig.pqn()
    rates = {c: batched_steps_per_s(pqn, pqn.num_envs, steps, coast=c) for c in (0, 1, 4)}
    for c, rate in rates.items():
        print(f"PQN, {pqn.num_envs} worlds, {c} of them Coast: {rate:,.0f} steps/s "
              f"({rates[0] / rate:.2f} x the time of D alone)", flush=True)  # fmt: skip


def pqn_update_costs(reps: int) -> None:
    """One PQN minibatch update (`agents.pqn._update`'s inner step: forward, gather, loss, backward, clip,
    Adam) and one rollout forward pass, eager (the foreach Adam the agent uses), with fused Adam, and with
    the network under ``torch.compile`` (its compile time apart)."""
    cfg = DQNConfig.pqn()
    envs = marine_zoo.vector_env("D", cfg.num_envs)
    space = envs.single_observation_space
    size = cfg.num_envs * cfg.rollout_steps // cfg.num_minibatches
    gen = torch.Generator().manual_seed(0)
    obs, rollout_obs = (
        torch.rand((size, *space.shape), generator=gen),
        torch.rand((cfg.num_envs, *space.shape)),
    )
    actions, returns = torch.randint(0, 7, (size, 1), generator=gen), torch.randn(size, generator=gen)

    def agent_with(fused: bool) -> DQNAgent:
        agent = DQNAgent(space, envs.single_action_space, cfg, device="cpu", seed=0)
        if fused:
            agent.optimizer = torch.optim.Adam(agent.params, lr=cfg.learning_rate, fused=True)
        return agent

    def update(agent, net):
        def step():
            q = net(obs).gather(1, actions).squeeze(1)
            loss = 0.5 * ((q - returns) ** 2).mean()
            agent.optimizer.zero_grad(set_to_none=False)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(agent.params, cfg.max_grad_norm)
            agent.optimizer.step()

        return step

    def forward(net):
        def step():
            with torch.inference_mode():
                net(rollout_obs)

        return step

    variants = []  # (label, update, forward, compile s)
    for label, fused, compiled in (("eager", False, False), ("fused Adam", True, False),
                                   ("torch.compile", False, True)):  # fmt: skip
        agent = agent_with(fused)
        net, compile_s = agent.q_net, 0.0
        if compiled:
            net = torch.compile(agent.q_net)
            t0 = time.perf_counter()
            update(agent, net)()
            forward(net)()
            compile_s = time.perf_counter() - t0
        variants.append((label, update(agent, net), forward(net), compile_s))
    # rounds in rotating order, the fastest of each: the machine's speed drifts from minute to minute
    best = {label: [math.inf, math.inf] for label, *_ in variants}
    for r in range(5 * reps):
        for label, u, f, _ in variants[r % 3 :] + variants[: r % 3]:
            best[label][0] = min(best[label][0], per_call(u, 20))
            best[label][1] = min(best[label][1], per_call(f, 50))
    rows = [(label, *best[label], compile_s) for label, _, _, compile_s in variants]
    for label, u, f, compile_s in rows:
        extra = f", compile {compile_s:.1f} s" if compile_s else ""
        print(f"PQN, {label}: update (batch {size}) {1e3 * u:.3f} ms, rollout forward (batch "
              f"{cfg.num_envs}) {1e3 * f:.3f} ms{extra}", flush=True)  # fmt: skip
    base = rows[0]
    per_round = cfg.update_epochs * cfg.num_minibatches, cfg.rollout_steps + 1
    for label, u, f, _ in rows[1:]:
        saved = per_round[0] * (base[1] - u) + per_round[1] * (base[2] - f)
        steps = cfg.num_envs * cfg.rollout_steps
        print(f"{label}: {1e3 * saved:.2f} ms saved per PQN round of {steps} env steps "
              f"({1e6 * saved / steps:.2f} us per env step)")  # fmt: skip


def bare_update(agent: DQNAgent):
    """The same net and optimiser maths with no replay, no bookkeeping: the floor of ``_update``."""
    b = agent.replay.sample(agent.config.batch_size, np.random.default_rng(0))
    obs, next_obs = torch.from_numpy(b.obs.copy()), torch.from_numpy(b.next_obs.copy())
    actions = torch.from_numpy(b.actions.copy()).unsqueeze(1)
    rewards, done = torch.from_numpy(b.rewards.copy()), torch.from_numpy(b.terminated.copy()).float()
    net, target, opt, gamma = agent.q_net, agent.target_net, agent.optimizer, agent.config.gamma

    def step():
        with torch.no_grad():
            best = net(next_obs).argmax(1, keepdim=True)
            y = rewards + gamma * (1 - done) * target(next_obs).gather(1, best).squeeze(1)
        loss = F.smooth_l1_loss(net(obs).gather(1, actions).squeeze(1), y)
        opt.zero_grad()
        loss.backward()
        opt.step()

    return step


def filled_agent(space, config: DQNConfig) -> DQNAgent:
    agent = DQNAgent(space, gym.spaces.Discrete(7), config, device="cpu")
    agent.replay = make_replay(space, config.buffer_size, config.batch_size)
    rng = np.random.default_rng(0)
    obs = (
        rng.integers(0, 255, space.shape, dtype=np.uint8)
        if space.dtype == np.uint8
        else rng.random(space.shape)
    )
    for i in range(2_000):
        if space.dtype == np.uint8:  # a frame stack: shift by one new frame
            nxt = np.concatenate([obs[1:], rng.integers(0, 255, (1, *space.shape[1:]), dtype=np.uint8)])
        else:
            nxt = rng.random(space.shape).astype(np.float32)
        agent.replay.add(obs, int(rng.integers(7)), -1.0, nxt, i % 100 == 99, False)
        obs = nxt
    return agent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    parser.add_argument("--batched", action="store_true", help="learn steps/s on the batched env instead")
    parser.add_argument(
        "--compile", action="store_true", help="PQN's update: eager, fused Adam, torch.compile"
    )
    parser.add_argument("--coast", action="store_true", help="PQN on D with 0, 1, 4 worlds of Coast mixed in")
    args = parser.parse_args()
    torch.set_num_threads(1)
    n = 1 if args.quick else 5
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread, CPU")
    if args.batched:
        batched(4_000 * n)
        return
    if args.compile:
        pqn_update_costs(n)
        return
    if args.coast:
        coast_rehearsal(8_000 * n)
        return

    env = gym.make("marine_zoo/TaskA-v0", obs_type="kinematics")
    bare = env_steps_per_s(env, 2_000 * n)
    learn = learn_steps_per_s(1_000 * n)
    cpu = DQNConfig.cpu()
    print(
        f"learn, cpu preset, Task A kinematics: {learn:,.0f} steps/s (bare env {bare:,.0f} steps/s; "
        f"one update per {cpu.train_freq} steps, batch {cpu.batch_size})"
    )

    paper = DQNConfig.paper().replace(buffer_size=2_000)
    pixels = gym.spaces.Box(0, 255, (4, 84, 84), np.uint8)
    cases = [
        (f"MLP {cpu.hidden_sizes}, batch {cpu.batch_size}, cpu preset", env.observation_space, cpu, 200 * n),
        (f"Mnih 2013 CNN 4x84x84, batch {paper.batch_size}, paper preset", pixels, paper, 4 * n),
        (f"Nature CNN 4x84x84, batch {paper.batch_size}, paper preset + network='nature'", pixels,
         paper.replace(network="nature"), 4 * n),
    ]
    for name, space, config, reps in cases:
        agent = filled_agent(space, config)
        ours = per_call(agent._update, reps)
        floor = per_call(bare_update(agent), reps)
        print(
            f"update, {name}: {1e3 * ours:.2f} ms (bare torch {1e3 * floor:.2f} ms, ratio {ours / floor:.2f})"
        )


if __name__ == "__main__":
    main()
