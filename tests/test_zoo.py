"""The model zoo (agents.zoo, docs/zoo.md): every shipped policy holds its documented scores, ``zoo:NAME``
is resolved by every command that loads a policy, and the files stay small and packaged."""

import fnmatch
import json
from pathlib import Path

import pytest
import tomllib
import torch

from agents import DQNAgent, DQNConfig, evaluate, pretrained, zoo
from agents.stats import Estimate
from curriculum import seas
from curriculum.cli import main
from curriculum.run_spec import make_env

ROOT = Path(__file__).resolve().parent.parent
NAMES = zoo.names()
MAX_BYTES = 500_000
ALLOWED = "A, B, C, D, generalist, multi"  # what a bad name's error lists: every shipped name, in order


def overlaps(a: Estimate, b: dict) -> bool:
    return a.lo <= b["hi"] and b["lo"] <= a.hi


def test_the_zoo_ships_one_policy_per_task():
    assert set(NAMES) >= {"A", "B", "C", "D"}
    for name in "ABCD":
        e = zoo.entry(name)
        assert (e["task"], e["obs"], e["preset"]) == (name, "kinematics", "pqn")
        assert f"--task {name} --preset pqn" in e["train_command"] and e["steps"] > 0


@pytest.mark.parametrize("name", NAMES)
def test_a_shipped_policy_holds_its_documented_scores(name):
    """Re-evaluated, batched, on the seeds of its documented check (0..39), a policy scores inside that
    check's 95% intervals (Wilson for success, t for efficiency), and the check overlaps the documented
    500 episodes. A policy that lost its skill, or weights that do not match the index, fail this; the
    intervals leave room for another CPU's last bits flipping an action."""
    e = zoo.entry(name)
    check = e["check"]
    assert (check["episodes"], check["seed"]) == (zoo.CHECK_EPISODES, 0)
    env = make_env(e["task"], obs_type=e["obs"], reward=e["reward"])
    result = evaluate(pretrained(name, env=env), env, episodes=zoo.CHECK_EPISODES, seed=0)
    for score in ("success_rate", "efficiency"):
        now = getattr(result, score)
        assert check[score]["lo"] <= now.value <= check[score]["hi"] + 1e-12, (score, now, check[score])
        assert overlaps(Estimate(**check[score]), e["scores"]["policy"][score]), (score, e)


def test_the_documented_scores_sit_beside_the_references_on_the_same_seeds():
    evaluation = zoo.index()["evaluation"]
    assert (evaluation["episodes"], evaluation["seed"]) == (500, 0)
    for name in NAMES:
        scores = zoo.entry(name)["scores"]
        assert set(scores) == {"policy", "planner", "straight"}
        for who in scores.values():
            for s in ("success_rate", "efficiency", "goal_time"):
                # + 1e-12: Wilson's upper bound at 500 of 500 is 1 - 1e-16 in floats
                assert who[s]["lo"] <= who[s]["value"] <= who[s]["hi"] + 1e-12


def test_an_unknown_name_is_refused_with_the_allowed_ones():
    allowed = rf"unknown pretrained policy 'nope'; allowed: {ALLOWED}$"
    with pytest.raises(ValueError, match=allowed):
        pretrained("nope")


def test_the_files_are_small_complete_and_packaged():
    shipped = {p.name for p in zoo.ZOO_DIR.iterdir()}
    listed = {zoo.entry(n)["file"] for n in NAMES}
    assert shipped == listed | {zoo.INDEX_NAME}  # no weights the index does not document, none missing
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    for file in shipped:
        assert any(fnmatch.fnmatch(f"zoo/{file}", p) for p in patterns["agents"]), file
        assert (zoo.ZOO_DIR / file).stat().st_size < MAX_BYTES, file
    for name in NAMES:  # weights only: a replay buffer would be megabytes
        assert pretrained(name).replay is None


def test_a_policy_file_holds_the_network_alone_and_acts_as_the_agent(tmp_path):
    env = make_env("D")
    config = DQNConfig.cpu().replace(learning_starts=64, batch_size=32, hidden_sizes=(32, 32))
    agent = DQNAgent(env.observation_space, env.action_space, config, seed=3, device="cpu")
    agent.learn(env, 256, progress=False)
    agent.save(tmp_path / "full.pt", include_replay=False)
    agent.save_policy(tmp_path / "policy.pt")
    saved = torch.load(tmp_path / "policy.pt", weights_only=True)
    assert saved["target_net"] is None and saved["optimizer"] is None and saved["rollout"] is None
    assert (tmp_path / "policy.pt").stat().st_size < (tmp_path / "full.pt").stat().st_size / 2
    policy = DQNAgent.load(tmp_path / "policy.pt", env=env, device="cpu")
    obs = [env.reset(seed=s)[0] for s in range(8)]
    assert [policy.predict(o) for o in obs] == [agent.predict(o) for o in obs]
    assert policy.step == agent.step and policy.config == agent.config
    for a, b in zip(policy.target_net.parameters(), policy.q_net.parameters()):
        assert torch.equal(a, b)  # the target starts as the network it has
    policy.learn(env, agent.step + 64, progress=False)  # trains on, with a fresh optimizer
    assert policy.step == agent.step + 64


def test_evaluate_takes_a_zoo_name(capsys):
    assert main(["evaluate", "zoo:A", "--episodes", "20"]) == 0
    out = capsys.readouterr().out
    assert "zoo:A on Task A (kinematics)" in out
    env = make_env("A")
    expected = evaluate(pretrained("A", env=env), env, episodes=20, seed=0).success_rate.value
    assert f"| agent | {expected:.3f}" in out
    assert not list(zoo.ZOO_DIR.glob("evaluation*.json"))  # a shipped file is not a run directory


def test_benchmark_and_record_take_a_zoo_name(capsys, tmp_path):
    assert main(["benchmark", "imazu", "zoo:D", "--cases", "1", "--out", str(tmp_path)]) == 0
    assert "zoo:D" in capsys.readouterr().out
    assert json.loads((tmp_path / "imazu.json").read_text())["policy"] == "zoo:D"
    out = tmp_path / "d.rrd"
    assert main(["record", "zoo:D", "--task", "D", "--episodes", "1", "--out", str(out)]) == 0
    assert "recorded 1 episode(s) of zoo:D on task D" in capsys.readouterr().out
    assert out.stat().st_size > 0


def test_train_takes_a_zoo_name_as_its_expert(tmp_path, capsys):
    """A student copies the shipped policy (path 3 copies every layer, then consults it) and config.json
    records the name it was given, so a re-run of the same command resumes."""
    out = tmp_path / "d"
    def args(expert, out):
        return ["train", "--task", "D", "--preset", "pqn", "--set", "num_envs=4", "--expert", expert,
                "--steps", "64", "--out", str(out), "--no-progress"]  # fmt: skip

    assert main(args("zoo:C", out)) == 0
    assert json.loads((out / "config.json").read_text())["transfer"]["expert"] == "zoo:C"
    student = DQNAgent.load(out / "checkpoint.pt")
    assert student.expert.source == str(zoo.weights("C"))
    shipped = torch.load(zoo.weights("C"), weights_only=True)["q_net"]
    held = student.expert.nets[0].state_dict()
    assert all(torch.equal(held[k], v) for k, v in shipped.items())
    assert main(args("zoo:C", out)) == 0  # the same command again: the run is done, nothing is retrained
    assert main(args("zoo:nope", tmp_path / "e")) == 2
    assert f"unknown pretrained policy 'nope'; allowed: {ALLOWED}" in capsys.readouterr().err


@pytest.mark.parametrize("command", [["evaluate"], ["benchmark", "imazu"], ["record"]])
def test_a_bad_checkpoint_argument_is_named(command, capsys, tmp_path):
    assert main([*command, "zoo:nope"]) == 2
    assert f"unknown pretrained policy 'nope'; allowed: {ALLOWED}" in capsys.readouterr().err
    assert main([*command, str(tmp_path / "missing.pt")]) == 2
    err = capsys.readouterr().err
    assert "is neither" in err and f"a shipped policy zoo:NAME ({ALLOWED})" in err


def test_the_zoo_command_lists_every_entry(capsys):
    assert main(["zoo"]) == 0
    out = capsys.readouterr().out
    for name in NAMES:
        e = zoo.entry(name)
        assert f"| {name} " in out and e["train_command"] in out
        success = e["scores"]["policy"]["success_rate"]
        assert f"{success['value']:.3f} [{success['lo']:.3f}, {success['hi']:.3f}]" in out
    table = out.split(" on every sea ")[0]  # the generalist's seas table follows the zoo's
    assert table.count("| planner ") == table.count("| straight ") == len(NAMES)


def test_the_generalist_is_its_curriculums_last_stage_scored_on_every_sea(capsys):
    """One policy for every sea (docs/zoo.md, "The generalist"): the last stage of the generalist curriculum,
    its documented scores on every sea of `marine-zoo benchmark seas`; re-measured on the seas that only its
    rehearsal and its last stage teach (open water and Coast, 40 episodes each) and on the 22 Imazu cases it
    holds what it documents."""
    e = zoo.entry("generalist")
    command = "marine-zoo curriculum run curriculum/configs/generalist-coast.toml --seed 0 --out runs/zoo/"
    assert e["train_command"].startswith(command)
    assert (e["task"], e["obs"], e["preset"], e["reward"]) == ("D", "kinematics", "pqn", "enhanced")
    assert set(e["seas"]) == set(seas.SEAS) and e["seas_episodes"] == 200
    kwargs = {"obs_type": "kinematics", "reward": e["reward"]}
    again = seas.every_sea(pretrained("generalist"), kwargs, ("Empty", "Coast", "Imazu"), zoo.CHECK_EPISODES,
                           progress=lambda line: None)  # fmt: skip
    for sea in ("Empty", "Coast"):
        assert again[sea]["policy"]["success"] >= e["seas"][sea]["policy"]["lo"], sea
    # one greedy episode a case: another CPU's last bits may flip one case, not more
    assert abs(again["Imazu"]["policy"]["solved"] - e["seas"]["Imazu"]["policy"]["solved"]) <= 1
    assert main(["zoo"]) == 0
    out = capsys.readouterr().out
    assert "generalist on every sea it can observe (200 episodes a sea; Imazu: its 22 cases)" in out
    assert "| Empty | " in out and "| Multi | " in out


def test_the_multi_ship_policy_sails_every_ship_as_documented(capsys):
    """The multi-ship shared policy (docs/multi-agent.md's learner): one network that every ship of Task D
    with 2 learning targets shares. Re-measured with every ship sailed by it on the check's 40 episodes,
    its per-ship success lies inside the documented check's interval, and the documented 500 episodes beat
    every ship sailing straight by the multi-ship target's 20 points."""
    e = zoo.entry("multi")
    assert (e["task"], e["obs"], e["preset"], e["learning_targets"]) == ("D", "kinematics", "cpu", 2)
    assert "--learning-targets 2 --share all" in e["train_command"]
    check = e["ships_check"]
    kwargs = {"obs_type": "kinematics", "reward": "typical"}
    again = seas.multi(pretrained("multi"), kwargs, zoo.CHECK_EPISODES)
    assert check["lo"] <= again["policy"]["success"] <= check["hi"] + 1e-12, (again, check)
    documented = e["ships"]
    assert documented["policy"]["success"] >= documented["straight"]["success"] + 0.20
    assert main(["zoo"]) == 0
    out = capsys.readouterr().out
    assert "multi sailing every ship of Task D with 2 learning targets (500 episodes)" in out
    policy = documented["policy"]
    assert f"| policy          | {policy['success']:.3f} [{policy['lo']:.3f}, {policy['hi']:.3f}]" in out
