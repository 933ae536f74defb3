"""Re-train the model zoo from scratch and write its index with the documented scores (docs/zoo.md).

::

    .venv/bin/python benchmarks/train_zoo.py --runs runs/zoo --out agents/zoo   # what the shipped zoo is
    .venv/bin/python benchmarks/train_zoo.py --names C --out /tmp/zoo            # one policy elsewhere

Each per-task policy is one ``marine-zoo train`` run (PQN from scratch, kinematics observations, one torch
thread) in RUNS/NAME; the ``generalist`` is one ``marine-zoo curriculum run`` of
curriculum/configs/generalist-coast.toml (the eight circle tasks, then Coast; the enhanced reward), its last
stage's policy shipped and also scored on every sea (`marine-zoo benchmark seas`, the entry's ``seas``);
``multi`` is one ``marine-zoo train --learning-targets 2 --share all`` run (docs/multi-agent.md's setting: the
replay DQN's ``cpu`` preset, one network every ship of Task D shares), its network also scored with every ship
sailed by it (the entry's ``ships`` and ``ships_check``). They run one after another: the cores are shared.
A run that is already complete trains no further (both commands resume), so an interrupted re-training picks
up where it stopped. The final network alone is saved into OUT/NAME.pt (`DQNAgent.save_policy`), then
evaluated by the protocol on seeds 0..EPISODES-1 beside the planner and the straight policy on the same
seeds (what ``marine-zoo evaluate zoo:NAME --episodes 500`` prints) and on the first CHECK_EPISODES of those
seeds alone (the entry's ``check``, what tests/test_zoo.py re-evaluates), and OUT/zoo.json gets the entry.
``--checks-only`` re-derives the checks of the shipped weights without training. The budgets and the discount
are those of docs/results/efficiency, where PQN from scratch comes closest to the planner on each task.
"""

from __future__ import annotations

import argparse
import shlex
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.zoo import (  # noqa: E402  (after the path)
    CHECK_EPISODES,
    FORMAT,
    INDEX_NAME,
    SCORED,
    SCORES,
    ZOO_DIR,
)

#: name -> (task, steps): the budgets of docs/results/efficiency's longest rows, at which PQN at a discount
#: of 0.97 comes closest to the planner (A and B 1.5M steps, C 3M, D 15M); the generalist's budget is its
#: config's stages', its scores and check measured on D; multi's is docs/results/multi_agent's
ZOO = {"A": ("A", 1_500_000), "B": ("B", 1_500_000), "C": ("C", 3_000_000), "D": ("D", 15_000_000),
       "generalist": ("D", None), "multi": ("D", 300_000)}  # fmt: skip
#: the multi-ship entries: name -> the learning targets every ship of which the shared network sails
SHIPS = {"multi": 2}
GENERALIST_CONFIG = "curriculum/configs/generalist-coast.toml"
#: episodes of each sea of the generalist's ``seas`` (the planner beside it on 12 seas is the slow part)
SEAS_EPISODES = 200
PRESET, OBS, REWARD = "pqn", "kinematics", "typical"
#: DQNConfig overrides of the preset: a discount of 0.97 takes shorter ways round than the preset's 0.99
#: (docs/results/efficiency); the generalist's config sets the same
OVERRIDES = ("gamma=0.97",)
#: and per entry: D's network is 256 x 256, with which 15M steps meet the planner's success less 0.01 on
#: every seed (docs/results/efficiency, "gamma 0.97, 10x the steps, 256 x 256")
NAME_OVERRIDES = {"D": ("hidden_sizes=[256,256]",)}
#: the multi-ship learner's preset, as docs/results/multi_agent trained it (the batched env has no
#: learning targets, so PQN cannot train them), with the preset's own discount
SHIPS_PRESET = "cpu"


def preset(name: str) -> str:
    return SHIPS_PRESET if name in SHIPS else PRESET


def reward(name: str) -> str:
    """The reward the entry trained with: its config's for the generalist."""
    if name == "generalist":
        from curriculum.config import CurriculumConfig

        return CurriculumConfig.load(ROOT / GENERALIST_CONFIG).reward
    return REWARD


def train_command(name: str, seed: int, run: Path) -> list[str]:
    if name == "generalist":
        return ["marine-zoo", "curriculum", "run", GENERALIST_CONFIG, "--seed", str(seed), "--out", str(run),
                "--no-progress"]  # fmt: skip
    task, steps = ZOO[name]
    if name in SHIPS:
        settings = ["--learning-targets", str(SHIPS[name]), "--share", "all"]
    else:
        overrides = (*OVERRIDES, *NAME_OVERRIDES.get(name, ()))
        settings = [arg for setting in overrides for arg in ("--set", setting)]
    return ["marine-zoo", "train", "--task", task, "--preset", preset(name), *settings, "--obs", OBS,
            "--reward", REWARD, "--steps", str(steps), "--seed", str(seed), "--out", str(run), "--threads",
            "1", "--device", "cpu", "--no-progress"]  # fmt: skip


def trained_policy(name: str, run: Path, env):
    """The run's policy and the steps it took: a train run's final.pt (its whole budget, checked), a
    curriculum's last stage's final.pt (the steps of every stage), a multi-ship run's shared network (its
    env steps)."""
    from agents import DQNAgent
    from marine_zoo.fileio import read_json

    task, steps = ZOO[name]
    if name in SHIPS:  # the shared network counts every ship's transitions: take the run's env steps
        from agents import ParallelLearner

        done = ParallelLearner.load(run, device="cpu").step
        if done < steps:
            raise RuntimeError(f"{run} holds {done} steps, fewer than its budget {steps}")
        return DQNAgent.load(run / "final.pt", env=env, device="cpu"), done
    if steps is None:
        stages = read_json(run / "summary.json", "curriculum summary")["stages"]
        agent = DQNAgent.load(run / "stages" / stages[-1]["task"] / "final.pt", env=env, device="cpu")
        return agent, sum(int(stage["steps"]) for stage in stages)
    agent = DQNAgent.load(run, env=env, device="cpu")
    if agent.step < steps:
        raise RuntimeError(f"{run} holds {agent.step} steps, fewer than its budget {steps}")
    return agent, agent.step


def build(name: str, seed: int, runs: Path, out: Path, episodes: int) -> dict:
    """Train ``name`` into runs/NAME, ship its weights as out/NAME.pt and return its index entry."""
    import torch

    from agents import TransferConfig, evaluate_with_references
    from curriculum.run_spec import make_env

    task = ZOO[name][0]
    command = train_command(name, seed, runs / name)
    start = time.perf_counter()
    # the console script of this interpreter's environment, so that the run uses this checkout
    subprocess.run([str(Path(sys.executable).with_name(command[0])), *command[1:]], check=True)
    print(f"{name}: trained in {time.perf_counter() - start:.0f} s", flush=True)
    env = make_env(task, obs_type=OBS, reward=reward(name))
    torch.set_num_threads(1)
    agent, steps = trained_policy(name, runs / name, env)
    # the policy alone, evaluated as it is shipped: a curriculum stage's student carries its expert's network
    # and transfer settings, which acting never uses, and `save_policy` leaves them and the optimizer out
    agent.expert, agent.transfer = None, TransferConfig()
    agent.save_policy(out / f"{name}.pt")
    results = evaluate_with_references(agent, env, episodes, seed=0, name="policy")
    scores = {who: {s: results[who].to_dict()[s] for s in SCORES} for who in SCORED}
    entry = {"file": f"{name}.pt", "task": task, "obs": OBS, "reward": reward(name), "preset": preset(name),
             "seed": seed, "steps": steps, "train_command": shlex.join(command),
             "scores": scores, "check": check(agent, env)}  # fmt: skip
    if name in SHIPS:  # the network sailing every ship, beside every ship sailing straight
        from curriculum.seas import multi

        kwargs = {"obs_type": OBS, "reward": REWARD}
        entry["learning_targets"] = SHIPS[name]
        entry["ships"] = multi(agent, kwargs, episodes, SHIPS[name])
        entry["ships_check"] = multi(agent, kwargs, CHECK_EPISODES, SHIPS[name])["policy"]
    if name == "generalist":
        from curriculum.seas import every_sea

        seas = every_sea(agent, {"obs_type": OBS, "reward": reward(name)}, episodes=SEAS_EPISODES)
        entry["seas"], entry["seas_episodes"] = seas, SEAS_EPISODES
    return entry


def check(agent, env) -> dict:
    """The policy's scores on seeds 0..CHECK_EPISODES-1, as the zoo's test re-evaluates it."""
    from agents import evaluate

    result = evaluate(agent, env, episodes=CHECK_EPISODES, seed=0).to_dict()
    return {"episodes": CHECK_EPISODES, "seed": 0, **{s: result[s] for s in SCORES}}


def write_index(path: Path, policies: dict, episodes: int) -> None:
    from marine_zoo.fileio import write_json

    index = {"format": FORMAT,
             "evaluation": {"episodes": episodes, "seed": 0,
                            "command": f"marine-zoo evaluate zoo:NAME --episodes {episodes}"},
             "policies": {n: policies[n] for n in ZOO if n in policies}}  # fmt: skip
    write_json(path, index)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--names", nargs="+", choices=tuple(ZOO), default=list(ZOO))
    parser.add_argument("--seed", type=int, default=0, help="the learners' seed (default: 0)")
    parser.add_argument(
        "--runs", type=Path, default=Path("runs/zoo"), help="run directories (default: runs/zoo)"
    )
    parser.add_argument(
        "--out", type=Path, default=ZOO_DIR, help=f"weights and {INDEX_NAME} (default: {ZOO_DIR})"
    )
    parser.add_argument("--episodes", type=int, default=500, help="evaluation episodes (default: 500)")
    parser.add_argument(
        "--checks-only", action="store_true", help="re-derive the checks of OUT's weights, train nothing"
    )
    args = parser.parse_args()

    from marine_zoo.fileio import read_json

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / INDEX_NAME
    # the entries of names not re-trained now are kept, so that one policy can be re-trained alone
    policies = read_json(path, "zoo index")["policies"] if path.is_file() else {}
    if args.checks_only:
        import torch

        from agents import DQNAgent
        from curriculum.run_spec import make_env

        torch.set_num_threads(1)
        for name in args.names:
            e = policies[name]
            env = make_env(e["task"], obs_type=e["obs"], reward=e["reward"])
            e["check"] = check(DQNAgent.load(args.out / e["file"], env=env, device="cpu"), env)
            print(f"{name}: check success {e['check']['success_rate']['value']:.3f} efficiency "
                  f"{e['check']['efficiency']['value']:.4f}", flush=True)  # fmt: skip
        write_index(path, policies, read_json(path, "zoo index")["evaluation"]["episodes"])
        return
    for name in args.names:
        policies[name] = build(name, args.seed, args.runs, args.out, args.episodes)
        write_index(path, policies, args.episodes)  # after every policy: an interrupted run keeps the rest
        s = policies[name]["scores"]
        print(" ".join(f"{name}: {who} success {s[who]['success_rate']['value']:.3f} efficiency "
                       f"{s[who]['efficiency']['value']:.3f};" for who in SCORED), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
