"""`marine-zoo zoo`: the policies shipped with the package (`agents.zoo`), with their documented scores.

Each policy's row is followed by the planner's and the straight policy's on the same evaluation seeds;
every score carries its 95% interval. A policy scored on every sea (the generalist) gets that table too, and
a multi-ship policy its scores with every ship of its task sailed by it.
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


SHIPS_HEADER = ("ships sailed by", "per-ship success", "all ships succeed")


def ships_rows(ships: dict) -> list[list[str]]:
    """Per policy (the shipped one, then every ship straight): the per-ship success with its interval and
    the share of episodes in which every ship succeeds."""
    return [[who, _estimate({"value": s["success"], "lo": s["lo"], "hi": s["hi"]}, 3),
             f"{s['all_ships']:.3f}"] for who, s in ships.items()]  # fmt: skip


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
        if "ships" in e:  # a multi-ship policy: it sails every ship, beside every ship sailing straight
            print(f"\n{name} sailing every ship of Task {e['task']} with {e['learning_targets']} learning "
                  f"targets ({evaluation['episodes']} episodes):\n")  # fmt: skip
            print(markdown_table(SHIPS_HEADER, ships_rows(e["ships"])))
    print("\nTrained with:")
    for name, e in index["policies"].items():
        print(f"  {name}: {e['train_command']}")
    print("\nUse one as zoo:NAME (marine-zoo evaluate zoo:D) or in Python: agents.pretrained('D')")
    return 0
