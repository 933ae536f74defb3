"""`marine-zoo zoo`: the policies shipped with the package (`agents.zoo`), with their documented scores.

Each policy's row is followed by the planner's and the straight policy's on the same evaluation seeds;
every score carries its 95% interval. A policy scored on every sea (the generalist) gets that table too.
A listed name is what ``zoo:NAME`` means to the commands that load a policy (``marine-zoo evaluate
zoo:D``) and what ``agents.pretrained(NAME)`` loads.
"""

from __future__ import annotations

import argparse

from agents import zoo
from curriculum.seas import format_table as format_seas

from ..manager import markdown_table

HEADER = ("name", "task", "obs", "steps", "policy", "success", "efficiency", "goal time")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "zoo", help="list the pretrained policies shipped with the package and their documented scores"
    )
    parser.set_defaults(func=run)


def _estimate(e: dict, digits: int) -> str:
    return f"{e['value']:.{digits}f} [{e['lo']:.{digits}f}, {e['hi']:.{digits}f}]"


def rows(index: dict) -> list[list[str]]:
    """The table's rows: per policy its own scores, then the references'."""
    out = []
    for name, e in index["policies"].items():
        for who in zoo.SCORED:
            s = e["scores"][who]
            time = "-" if s["goal_time"]["value"] is None else _estimate(s["goal_time"], 1)  # no goal reached
            first = [name, e["task"], e["obs"], f"{e['steps']:,}"] if who == "policy" else [""] * 4
            out.append(first + [who, _estimate(s["success_rate"], 3), _estimate(s["efficiency"], 3), time])
    return out


def run(args: argparse.Namespace) -> int:
    index = zoo.index()
    evaluation = index["evaluation"]
    print(f"Shipped policies (agents/zoo/): {evaluation['episodes']} evaluation episodes on seeds "
          f"{evaluation['seed']}..{evaluation['seed'] + evaluation['episodes'] - 1}, 95% intervals "
          f"(`{evaluation['command']}`)\n")  # fmt: skip
    print(markdown_table(HEADER, rows(index)))
    for name, e in index["policies"].items():
        if "seas" in e:  # the generalist: every sea it can observe (`marine-zoo benchmark seas`)
            episodes = e["seas_episodes"]
            print(f"\n{name} on every sea it can observe ({episodes} episodes a sea; Imazu: its 22 cases):\n")
            print(format_seas(e["seas"]))
    print("\nTrained with:")
    for name, e in index["policies"].items():
        print(f"  {name}: {e['train_command']}")
    print("\nUse one as zoo:NAME (marine-zoo evaluate zoo:D) or in Python: agents.pretrained('D')")
    return 0
