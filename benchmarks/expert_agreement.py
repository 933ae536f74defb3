"""How closely a pixel student of a kinematics expert (docs/transfer.md, "Experts across observations") has
learned it: on the expert's own episodes (the expert steers 32 batched Task D worlds for 200 steps from seed
123, each state seen as the student's frames and as the expert's kinematics rows), the share of states where
the student's greedy action is the expert's, the mean squared error of its Q-values and of their advantages
(Q less its mean over the actions), and the median spread (max - min) of each one's Q-values.

    .venv/bin/python benchmarks/expert_agreement.py runs/margin-D-s0/checkpoint.pt [more checkpoints]
    .venv/bin/python benchmarks/expert_agreement.py RUN/final.pt --expert zoo:D --task D

It measures imitation only; `benchmarks/failure_modes.py --obs pixels` says how the student steers on its own.
A student with an auxiliary kinematics head (`DQNConfig.aux_kinematics`) also gets its estimate's R^2 on the
same states, pooled over groups of the row's numbers (own state; the objects' offsets, relative velocities,
and TCPA / DCPA), and the share of states where the expert, reading the estimate, picks the action it picks
reading the true rows.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def expert_states(expert, task: str, worlds: int, steps: int, seed: int):
    """(frames, rows) of every state of the expert's own episodes in ``worlds`` batched worlds."""
    import torch

    import marine_zoo

    envs = marine_zoo.vector_env(task, worlds, obs_type="pixels", autoreset_mode="same_step",
                                 kinematics_view={})  # fmt: skip
    obs, _ = envs.reset(seed=seed)
    frames, rows = [], []
    for _ in range(steps):
        view = torch.from_numpy(envs.kinematics_rows().copy())
        frames.append(torch.from_numpy(obs.copy()))
        rows.append(view)
        obs, *_ = envs.step(expert.q_values(view).argmax(dim=1).numpy())
    return torch.cat(frames), torch.cat(rows)


def agreement(student, expert_q, frames) -> dict:
    import torch

    q = torch.cat([student.q_values(frames[i : i + 512]) for i in range(0, len(frames), 512)])

    def advantage(v):
        return v - v.mean(dim=1, keepdim=True)

    return {
        "step": student.step,
        "agreement": float((q.argmax(dim=1) == expert_q.argmax(dim=1)).float().mean()),
        "q_mse": float(((q - expert_q) ** 2).mean()),
        "advantage_mse": float(((advantage(q) - advantage(expert_q)) ** 2).mean()),
        "student_spread": float((q.max(dim=1).values - q.min(dim=1).values).median()),
    }


def estimate_fit(student, expert, frames, rows) -> dict:
    """R^2 of the auxiliary head's estimate of ``rows`` by group (in the head's ``aux_frame``), and the
    expert's agreement with itself when it reads the estimate (turned back into the ship's frame)."""
    import torch

    from marine_zoo.observations.base import OWN_FEATURES
    from marine_zoo.observations.kinematics import OBJECT_FEATURES, turn_rows

    with torch.no_grad():
        estimate = torch.cat([student.q_net.forward_with_aux(frames[i : i + 512])[1]
                              for i in range(0, len(frames), 512)])  # fmt: skip
    frame = student.config.aux_frame
    truth = turn_rows(rows, "ship", frame)
    own, width = len(OWN_FEATURES), len(OBJECT_FEATURES)
    column = {name: i for i, name in enumerate(OBJECT_FEATURES)}
    objects = range((rows.shape[1] - own) // width)
    groups = {"own": list(range(own))}
    for group, names in (("offsets", "dx dy"), ("velocities", "dvx dvy"), ("cpa", "tcpa dcpa")):
        groups[group] = [own + k * width + column[n] for k in objects for n in names.split()]
    error, spread = ((estimate - truth) ** 2).sum(dim=0), ((truth - truth.mean(dim=0)) ** 2).sum(dim=0)
    fit = {f"r2_{g}": float(1 - error[c].sum() / spread[c].sum()) for g, c in groups.items()}
    as_read = turn_rows(estimate, frame, "ship")
    same = expert.q_values(as_read).argmax(dim=1) == expert.q_values(rows).argmax(dim=1)
    return {**fit, "expert_on_estimate": float(same.float().mean())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("students", nargs="+", type=Path, help="pixel checkpoints (or run directories)")
    p.add_argument("--expert", default="zoo:D", help="the kinematics expert (default: zoo:D)")
    p.add_argument("--task", default="D")
    p.add_argument("--worlds", type=int, default=32)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--seed", type=int, default=123)
    args = p.parse_args()
    import torch

    from agents import DQNAgent
    from curriculum.commands import checkpoint_argument

    torch.set_num_threads(1)
    expert = DQNAgent.load(checkpoint_argument(args.expert, "--expert").path, device="cpu")
    frames, rows = expert_states(expert, args.task, args.worlds, args.steps, args.seed)
    expert_q = expert.q_values(rows)
    spread = float((expert_q.max(dim=1).values - expert_q.min(dim=1).values).median())
    print(f"{len(frames)} states of {args.expert}'s own episodes; its Q spread (median max - min) "
          f"{spread:.3f}")
    for path in args.students:
        student = DQNAgent.load(path, device="cpu")
        r = agreement(student, expert_q, frames)
        print(f"{path}: step {r['step']:,}  agreement {r['agreement']:.3f}  Q mse {r['q_mse']:.4f}  "
              f"advantage mse {r['advantage_mse']:.5f}  Q spread {r['student_spread']:.3f}")  # fmt: skip
        if student.q_net.aux is not None:
            fit = estimate_fit(student, expert, frames, rows)
            print("  its kinematics estimate: " + "  ".join(f"{k} {v:.3f}" for k, v in fit.items()))


if __name__ == "__main__":
    main()
