"""`marine-zoo benchmark imazu [POLICY]` and `benchmark encounters FILE_OR_DIR [POLICY]`: a policy on the 22
Imazu encounter situations, or on traffic situation files, judged by COLREG; `benchmark seas POLICY`: a policy
on every sea it can observe (`curriculum.seas`).

::

    marine-zoo benchmark imazu planner --out imazu              # table; imazu/imazu.png and imazu.json
    marine-zoo benchmark imazu runs/d --cases 1-5,12 --rerun    # a checkpoint; imazu/imazu.rrd as well
    marine-zoo benchmark imazu straight --traffic colreg        # targets that give way by the Rules
    marine-zoo benchmark imazu planner-colreg --mirror          # every case's mirror image
    marine-zoo benchmark encounters tests/data/trafficgen planner-colreg   # trafficgen's situations

POLICY is a checkpoint file, a run directory or ``zoo:NAME`` (a shipped policy), or a reference policy
(``random``, ``straight``, ``planner``, ``planner-colreg``). Each case is one greedy episode from
`marine_zoo.scenarios.imazu` (the same every time, but for ``random``, whose generator is seeded with
``--seed``); ``--mirror`` plays each case's mirror image about the own ship's track instead
(`marine_zoo.scenarios.mirror`: starboard and port exchanged). The table gives per case the own ship's
situation with each target at first risk (codes of `marine_zoo.colreg.CODES`), the episode's end, its
closest approach, how many of the judged encounters followed the Rules (`ComplianceLog`) and the mean of
its COLREG rule scores; a second table gives each rule's score (`marine_zoo.rule_scores`, after Woerner
et al. 2018) per case and over every encounter. DIR/imazu.png draws every case's tracks, the standard
Imazu figure; DIR/imazu.json holds it all (every ship's track as [x, y, heading, speed] rows while it is
in the water).

``benchmark encounters`` does the same for traffic situations read from a file or every ``*.json`` of a
folder (DNV's trafficgen output, maritime-schema JSON; converted by `marine_zoo.traffic_import`), one row
per file, into DIR/encounters.png, encounters.json (with each file's scale and conversion warnings) and,
with ``--rerun``, encounters.rrd.
"""

from __future__ import annotations

import argparse
import math
from contextlib import contextmanager
from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from agents import DQNAgent
from agents.policies import NAMED_REFERENCES
from curriculum import seas
from curriculum.commands import add_obs, checkpoint_argument, non_negative_int, positive_int
from curriculum.judged_episode import play
from curriculum.seas import SEAS
from marine_zoo import OwnShipEnv
from marine_zoo.behaviors import BEHAVIORS
from marine_zoo.colreg import CODES
from marine_zoo.fileio import write_json
from marine_zoo.recording.layout import blueprint, observation_kind
from marine_zoo.recording.writer import Recording
from marine_zoo.rule_scores import RULES, mean_scores
from marine_zoo.scenarios import IMAZU_CASES, IMAZU_TASK, imazu
from marine_zoo.traffic_import import load_situations

#: target colours in the figure, in the order of the case's table entry
_TARGET_COLOURS = ("tab:red", "tab:orange", "tab:purple")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "benchmark", help="standard benchmarks: the 22 Imazu encounter situations, traffic situation files"
    )
    benchmarks = parser.add_subparsers(dest="benchmark", required=True, metavar="BENCHMARK")
    p = benchmarks.add_parser("imazu", help="a policy on the 22 Imazu situations: table, figure, COLREG")
    _add_policy(p)
    p.add_argument("--cases", default="1-22", help="cases and ranges, e.g. 1-5,8 (default: 1-22)")
    _add_options(p, "imazu", "case")
    p.add_argument(
        "--mirror", action="store_true", help="play every case's mirror image about the own ship's track"
    )
    p.set_defaults(func=run)
    p = benchmarks.add_parser(
        "encounters", help="a policy on traffic situation files (trafficgen, maritime-schema): table, COLREG"
    )
    p.add_argument(
        "situations",
        type=Path,
        metavar="FILE_OR_DIR",
        help="a traffic situation file (trafficgen or maritime-schema JSON) or a folder of them (*.json)",
    )
    _add_policy(p)
    _add_options(p, "encounters", "situation")
    p.set_defaults(func=run_encounters)
    p = benchmarks.add_parser("seas", help="a policy on every sea it can observe: A-D, Large, Coast, ...")
    p.add_argument("policy", metavar="POLICY", help="a checkpoint file, run directory or zoo:NAME")
    p.add_argument("--seas", default=",".join(SEAS), help=f"comma-separated, of {', '.join(SEAS)} (all)")
    p.add_argument("--episodes", type=positive_int, default=200,
                   help="episodes per sea, seeds 0.. (Imazu: its 22 cases; default: 200)")  # fmt: skip
    p.add_argument("--out", type=Path, default=Path("seas"), help="output directory (default: seas)")
    add_obs(p, help="the checkpoint's observation type (default: a run directory's, else kinematics)")
    p.set_defaults(func=seas.run)


def _add_policy(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "policy",
        nargs="?",
        default="planner",
        metavar="POLICY",
        help="a checkpoint file, run directory or zoo:NAME, or a reference policy: random, straight, "
        "planner, planner-colreg (default: planner)",
    )


def _add_options(p: argparse.ArgumentParser, out: str, episode: str) -> None:
    """The options both benchmarks take: ``out`` the default output directory and the files' name."""
    p.add_argument("--out", type=Path, default=Path(out), help=f"output directory (default: {out})")
    p.add_argument("--rerun", action="store_true", help=f"also record every {episode} into DIR/{out}.rrd")
    p.add_argument(
        "--traffic",
        choices=tuple(BEHAVIORS),
        default="constant",
        help="the targets' behaviour: constant keeps course and speed (the standard), colreg obeys the Rules",
    )
    add_obs(p, help="the checkpoint's observation type (default: a run directory's, else kinematics)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="the random policy's seed (default: 0)")


def parse_cases(text: str) -> list[int]:
    """``"1-5,8"`` -> [1, 2, 3, 4, 5, 8]; every case must be in the Imazu table."""
    cases = []
    for part in text.split(","):
        first, sep, last = part.strip().partition("-")
        try:
            span = range(int(first), int(last if sep else first) + 1)
        except ValueError:
            span = range(0)
        bad = [c for c in span if c not in IMAZU_CASES]
        if not span or bad:
            raise ValueError(
                f"--cases {text!r}: {part.strip()!r} is not a case or a range of cases; allowed: "
                f"numbers and ranges in 1..{len(IMAZU_CASES)}, e.g. 1-5,8"
            )
        cases.extend(c for c in span if c not in cases)
    return cases


@contextmanager
def _episodes(args: argparse.Namespace, name: str):
    """(the checkpoint's agent, None for a reference policy; the env's kwargs; with ``--rerun`` the
    recording into DIR/``name``.rrd, else None) for a benchmark's episodes; the recording closed after."""
    checkpoint = None
    if args.policy not in NAMED_REFERENCES:
        checkpoint = checkpoint_argument(
            args.policy, "POLICY", others=(f"a reference policy ({', '.join(NAMED_REFERENCES)})",)
        )
    trained = {} if checkpoint is None else checkpoint.trained
    env_kwargs = {"task": "Imazu", "obs_type": args.obs or trained.get("obs", "kinematics"),
                  "reward": trained.get("reward", "typical")}  # fmt: skip
    probe = OwnShipEnv(**env_kwargs)  # the spaces a checkpoint must fit, the recording's layout
    agent = None if checkpoint is None else DQNAgent.load(checkpoint.path, env=probe, device="cpu")
    args.out.mkdir(parents=True, exist_ok=True)
    recording = None
    if args.rerun:
        recording = Recording(args.out / f"{name}.rrd", blueprint(observation_kind(probe.par.obs_type)))
    try:
        yield agent, env_kwargs, recording
    finally:
        if recording is not None:
            recording.close()


def run(args: argparse.Namespace) -> int:
    cases = parse_cases(args.cases)
    with _episodes(args, "imazu") as (agent, env_kwargs, recording):
        results = [run_case(case, agent, args, env_kwargs, recording) for case in cases]

    name = args.policy
    title = f"Imazu situations{', mirrored' * args.mirror}: {name} ({args.traffic} traffic)"
    print(f"{title}\n")
    print(format_table(results))
    print("\nCOLREG rule scores (Woerner et al. 2018; marine_zoo.rule_scores), mean per case\n")
    print(format_rule_table(results))
    summary = {"policy": name, "traffic": args.traffic, "mirrored": args.mirror,
               "rule_scores": overall_scores(results)}  # fmt: skip
    write_json(args.out / "imazu.json", {**summary, "cases": results})
    plot(results, args.out / "imazu.png", title)
    wrote = ["imazu.png", "imazu.json"] + ["imazu.rrd"] * args.rerun
    print("\nwrote " + ", ".join(str(args.out / f) for f in wrote))
    return 0


def run_encounters(args: argparse.Namespace) -> int:
    situations = load_situations(args.situations, behavior=args.traffic)  # refused before a policy loads
    results = []
    with _episodes(args, "encounters") as (agent, env_kwargs, recording):
        for k, s in enumerate(situations, start=1):
            outcome = play(s.scenario, agent or args.policy, env_kwargs, args.seed, recording, k,
                           f"traffic situation {s.name}")
            scale = {"metres_per_px": s.metres_per_px, "seconds_per_step": s.seconds_per_step,
                     "meeting_steps": s.meeting_steps}  # fmt: skip
            results.append({"file": s.name, "title": s.title, **outcome, "scale": scale, "ships": s.ships,
                            "warnings": s.warnings})  # fmt: skip
    title = f"Traffic situations of {args.situations}: {args.policy} ({args.traffic} traffic)"
    print(f"{title}\n")
    print(format_table(results, key=("file", "title")))
    print("\nCOLREG rule scores (Woerner et al. 2018; marine_zoo.rule_scores), mean per situation\n")
    print(format_rule_table(results, key="file"))
    summary = {"policy": args.policy, "traffic": args.traffic, "situations": str(args.situations),
               "rule_scores": overall_scores(results)}  # fmt: skip
    write_json(args.out / "encounters.json", {**summary, "episodes": results})
    plot(results, args.out / "encounters.png", title, key="file")
    wrote = ["encounters.png", "encounters.json"] + ["encounters.rrd"] * args.rerun
    print("\nwrote " + ", ".join(str(args.out / f) for f in wrote))
    return 0


def run_case(case: int, agent, args: argparse.Namespace, env_kwargs: dict, recording) -> dict:
    """One greedy episode of ``case``: its end, compliance and every ship's trajectory."""
    scenario = imazu(case, behavior=args.traffic, mirrored=args.mirror)
    label = f"Imazu case {case}"
    outcome = play(scenario, agent or args.policy, env_kwargs, args.seed, recording, case, label)
    return {"case": case, "targets": target_headings(case, args.mirror), **outcome}


def target_headings(case: int, mirrored: bool) -> list:
    """The case's target headings as `IMAZU_CASES` writes them (compass degrees, ``"<deg>s"`` the slow
    ship), those of its mirror image if ``mirrored``: a compass heading c becomes -c, in (-180, 180]."""
    if not mirrored:
        return list(IMAZU_CASES[case])
    flipped = []
    for entry in IMAZU_CASES[case]:
        slow = isinstance(entry, str)
        turned = -(float(entry[:-1]) if slow else entry) % 360
        turned = turned - 360 if turned > 180 else turned
        flipped.append(f"{turned:g}s" if slow else turned)
    return flipped


def overall_scores(results: list[dict]) -> dict:
    """Each rule's mean over every judged encounter of every case, and the mean of all their scores."""
    return mean_scores(e for r in results for e in r["rule_scores"]["encounters"].values())


def _score(value) -> str:
    return "-" if value is None else f"{value:.2f}"


def _cell(value) -> str:
    return ", ".join(map(str, value)) if isinstance(value, list) else str(value)


def format_table(results: list[dict], key: tuple[str, str] = ("case", "targets")) -> str:
    """A Markdown table, one row per episode (named by its two fields ``key``), and a total row."""
    rows = [f"| {key[0]} | {key[1]} | situations | event | steps | min distance | compliant | "
            "first manoeuvre | rule score |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in results:
        situations = ", ".join(CODES[s] for s in r["situations"])
        compliant = f"{r['compliant']}/{r['judged']}" if r["judged"] else "-"
        first = "-" if r["first_manoeuvre"] is None else r["first_manoeuvre"]
        score = _score(r["rule_scores"]["mean"])
        name, label = _cell(r[key[0]]), _cell(r[key[1]])
        rows.append(f"| {name} | {label} | {situations} | {r['event']} | {r['steps']} | "
                    f"{r['min_distance']:.1f} | {compliant} | {first} | {score} |")  # fmt: skip
    goals = sum(r["event"] == "goal" for r in results)
    compliant, judged = sum(r["compliant"] for r in results), sum(r["judged"] for r in results)
    share = f"{compliant}/{judged}" + (f" ({compliant / judged:.0%})" if judged else "")
    closest = min(r["min_distance"] for r in results)
    rows.append(f"| all | | | goal {goals}/{len(results)} | | {closest:.1f} | {share} | | "
                f"{_score(overall_scores(results)['mean'])} |")  # fmt: skip
    return "\n".join(rows)


def format_rule_table(results: list[dict], key: str = "case") -> str:
    """A Markdown table of the rule scores: per episode (named by its field ``key``) each rule's mean over
    the encounters it judges (``-``: no encounter it applies to) and the episode's mean, then the same over
    every episode's encounters."""
    rows = [f"| {key} | situations | " + " | ".join(RULES) + " | mean |", "|---" * (len(RULES) + 3) + "|"]
    for r in results:
        encounters = r["rule_scores"]["encounters"].values()
        situations = ", ".join(CODES[e["situation"]] for e in encounters) or "-"
        rows.append(_rule_row(str(r[key]), situations, r["rule_scores"]))
    judged = sum(len(r["rule_scores"]["encounters"]) for r in results)
    rows.append(_rule_row("all", f"{judged} encounters", overall_scores(results)))
    return "\n".join(rows)


def _rule_row(case: str, situations: str, means: dict) -> str:
    cells = [_score(means["rules"][rule]) for rule in RULES] + [_score(means["mean"])]
    return f"| {case} | {situations} | " + " | ".join(cells) + " |"


def plot(results: list[dict], path: Path, title: str, key: str = "case") -> None:
    """The standard Imazu figure: one small plot of every ship's track per episode, titled by its field
    ``key`` (dots every 5 steps, a circle of the ship's size where it ended, a cross where the own ship
    collided)."""
    task = IMAZU_TASK
    cols = min(6, len(results))
    rows = math.ceil(len(results) / cols)
    fig = Figure(figsize=(2.1 * cols, 2.3 * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax, r in zip(axes, results):
        ax.add_patch(
            Rectangle((0, task.height - task.goal_band), task.width, task.goal_band, color="#fdd9a0")
        )
        for i, track in enumerate(r["tracks"]):
            xs, ys = list(zip(*track))[:2]
            colour = "tab:green" if i == 0 else _TARGET_COLOURS[(i - 1) % len(_TARGET_COLOURS)]
            ax.plot(xs, ys, color=colour, lw=1)
            ax.plot(xs[::5], ys[::5], ".", color=colour, ms=2.5)
            ax.add_patch(Circle((xs[-1], ys[-1]), task.own_radius if i == 0 else task.target_radius,
                                fill=False, color=colour, lw=0.8))  # fmt: skip
        if r["event"] == "collision":
            ax.plot(*r["tracks"][0][-1][:2], "x", color="black", ms=7, mew=1.5)
        ax.set_title(f"{r[key]}: {r['event']}", fontsize=8)
        ax.set(xlim=(0, task.width), ylim=(0, task.height), aspect="equal", xticks=[], yticks=[])
    for ax in axes[len(results) :]:
        ax.set_axis_off()
    fig.suptitle(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
