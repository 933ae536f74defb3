"""`marine-zoo record`: roll a policy out into a rerun recording.

``marine-zoo record CHECKPOINT --task D --episodes 3 --out d.rrd`` loads a trained agent (a checkpoint
file or a run directory) and records its greedy episodes; ``--policy random|straight`` records a
reference policy instead, with no checkpoint. Episode i is reset with seed ``--seed + i``, as in the
evaluation protocol, so a recording shows exactly the episodes an evaluation counts.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents import DQNAgent
from agents.policies import REFERENCES, reference_policies
from curriculum.commands import non_negative_int, positive_int
from curriculum.rundir import trained_on
from marine_zoo import TASKS, OwnShipEnv
from marine_zoo.observations import observation_names
from marine_zoo.recording import RecordEpisodes, Recording, blueprint, observation_kind, record_episodes
from marine_zoo.rewards import REWARDS

POLICIES = REFERENCES


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "record", help="roll a policy out into a rerun recording (.rrd) to watch with `marine-zoo replay`"
    )
    parser.add_argument(
        "checkpoint", nargs="?", metavar="CHECKPOINT", help="a checkpoint file or a run directory"
    )
    parser.add_argument(
        "--policy", choices=POLICIES, help="record a reference policy instead of a checkpoint"
    )
    parser.add_argument("--task", default="D", choices=tuple(TASKS), help="the task (default: D)")
    parser.add_argument("--episodes", type=positive_int, default=3, help="episodes to record (default: 3)")
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="episode i is reset with seed + i (default: 0)"
    )
    parser.add_argument(
        "--obs-type",
        choices=observation_names(),
        help="the observation the checkpoint was trained on (default: a run directory's, else kinematics)",
    )
    parser.add_argument("--reward", choices=tuple(REWARDS), help="default: a run directory's, else typical")
    parser.add_argument(
        "--out", default="recording.rrd", help="the .rrd file to write (default: recording.rrd)"
    )
    parser.set_defaults(func=run)


def _trained_on(checkpoint: str | None) -> dict:
    """What a ``marine-zoo train`` run directory was trained on (task, obs, reward), else {}."""
    return trained_on(checkpoint) if checkpoint else {}


def run(args: argparse.Namespace) -> int:
    if (args.checkpoint is None) == (args.policy is None):
        raise ValueError(
            "give either a CHECKPOINT or --policy random|straight|planner, not both and not neither"
        )
    out = Path(args.out)
    if out.is_dir():
        raise ValueError(f"--out {str(out)!r} is a directory; give the .rrd file to write")
    run = _trained_on(args.checkpoint)
    env = OwnShipEnv(
        task=args.task,
        obs_type=args.obs_type or run.get("obs", "kinematics"),
        reward=args.reward or run.get("reward", "typical"),
    )
    if args.policy is not None:
        policy = reference_policies(env, seed=args.seed)[args.policy]
        name = args.policy
    else:
        policy = DQNAgent.load(args.checkpoint, env=env, device="cpu")
        name = str(args.checkpoint)
    recording = _writing(out, lambda: Recording(out, blueprint(observation_kind(env.par.obs_type))))
    try:
        events = record_episodes(
            policy, RecordEpisodes(env, recording, label=f"task {args.task}"), args.episodes, args.seed
        )
    except BaseException:
        try:
            recording.close()
        except RuntimeError:
            pass  # the error being raised says more
        raise
    _writing(out, recording.close)
    print(f"recorded {len(events)} episode(s) of {name} on task {args.task}: {', '.join(events)}")
    print(f"wrote {out}; open it with: marine-zoo replay {out}")
    return 0


def _writing(out: Path, action):
    """``action()``, with rerun's RuntimeError for a file it cannot write (a full disk, ``/dev/full``) as
    one line naming ``--out``."""
    try:
        return action()
    except RuntimeError as e:
        detail = (str(e).strip().splitlines() or ["unknown error"])[0]
        raise ValueError(f"--out {str(out)!r} could not be written: {detail}") from None
