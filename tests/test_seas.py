"""`marine-zoo benchmark seas` (curriculum.seas): one policy scored on every sea it can observe, the
generalist's yardstick."""

import json
from pathlib import Path

from agents.policies import StraightPolicy
from curriculum import seas
from curriculum.cli import main
from curriculum.judged_episode import play
from marine_zoo.scenarios import IMAZU_CASES, imazu

ROOT = Path(__file__).resolve().parent.parent


def test_every_sea_scores_a_policy_beside_the_references_on_the_same_episodes():
    kwargs = {"obs_type": "kinematics", "reward": "typical"}
    results = seas.every_sea(StraightPolicy(), kwargs, ("Empty", "A", "Imazu", "Multi"), 6,
                                  progress=lambda line: None)  # fmt: skip
    # sailing straight on open water reaches the goal every time, as the straight reference does
    assert results["Empty"]["policy"]["success"] == results["Empty"]["straight"]["success"] == 1.0
    assert results["A"]["policy"] == results["A"]["straight"]  # the same policy on the same starts
    assert results["A"]["planner"]["success"] == 1.0
    # Imazu: every case once, as `marine-zoo benchmark imazu straight` plays it
    straight = results["Imazu"]["policy"]
    ends = {c: play(imazu(c), "straight", {**kwargs, "task": "Imazu"})["event"] for c in IMAZU_CASES}
    assert straight["cases"] == 22 and straight["solved"] == sum(e == "goal" for e in ends.values())
    assert straight["failed"] == {c: e for c, e in ends.items() if e != "goal"}
    assert results["Imazu"]["planner"]["solved"] == 22
    # Multi: every ship sailed by the policy; sailing straight, that is the straight reference
    assert results["Multi"]["policy"]["success"] == results["Multi"]["straight"]["success"]
    table = seas.format_table(results)
    assert "| Empty | 1.000 [" in table and f"| Imazu | {straight['solved']}/22 | 22/22 |" in table
    assert table.count("**no**") == sum(r["policy"]["success"] < 0.95 for r in results.values())
    assert seas.meets_target("Imazu", {"solved": 22, "cases": 22, "success": 1.0})
    assert not seas.meets_target("Imazu", {"solved": 21, "cases": 22, "success": 21 / 22})  # 0.955


def test_the_command_writes_the_table_and_seas_json_and_refuses_an_unknown_sea(tmp_path, capsys):
    command = ["benchmark", "seas", "zoo:D", "--seas", "Empty,C", "--episodes", "4"]
    assert main([*command, "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "zoo:D on every sea (4 episodes a sea" in out and "| Empty | " in out and "| C | " in out
    saved = json.loads((tmp_path / "seas.json").read_text())
    assert (saved["policy"], saved["episodes"], set(saved["seas"])) == ("zoo:D", 4, {"Empty", "C"})
    assert main(["benchmark", "seas", "zoo:D", "--seas", "A,E", "--out", str(tmp_path / "no")]) == 2
    assert "unknown --seas sea 'E'; allowed: 'A', 'B'" in capsys.readouterr().err
    assert not (tmp_path / "no").exists()



def test_the_seeds_report_gives_the_documented_means_and_pairs_by_seed():
    """benchmarks/seas_seeds.py over the committed seas files: the means and t intervals that
    docs/results/generalist/README.md documents, clipped to what a score can be; a setting against itself
    differs by zero on every sea."""
    from benchmarks.seas_seeds import table

    files = [ROOT / "docs" / "results" / "generalist" / f"seas-s{s}.json" for s in range(3)]
    rows = {line.split(" | ")[0].lstrip("| "): line for line in table(files).splitlines()[2:]}
    assert "| 0.957 [0.949, 0.964] |" in rows["D"] and "| 0.998 [0.991, 1.000] |" in rows["B"]
    assert "| 20 / 19 / 16 | 18.3 [13.2, 22.0] | 22 / 0 |" in rows["Imazu"]
    paired = table(files, against=files).splitlines()[2:]
    assert len(paired) == len(rows) and all(line.endswith(("| 0.000 [0.000, 0.000] |", "| 0.0 [0.0, 0.0] |"))
                                            for line in paired)  # fmt: skip
