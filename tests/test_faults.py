"""Fault injection for run directories (issue 22): kill a run at chosen points, damage or remove each file
it holds, fill its disk. After each fault, the re-run of the same command either resumes exactly (the files
of an uninterrupted run: the project's bit-exact resume on CPU) or stops with one line naming the damaged
file (exit status 2) and leaves every other file as it was: a run is never silently replaced.

Kills are real SIGKILLs (or SIGTERMs) of another process: a forked copy of this one running the command
(no second start-up of torch). A kill that must land inside a phase (a checkpoint write, the evaluation, an
export) is made where `install` has that process pause (half the file written); the others land at a
random point of training. The runs learn with PQN (fast on the batched env).
The disk is a small tmpfs where this process may mount one (root on Linux), else the write call fails as a
full disk's does. The random choices are seeded by ``FAULT_SEED`` (default 0); ``pytest -m slow
tests/test_faults.py`` runs the long profile: every file with every damage, and more kills.
"""

import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from curriculum.cli import main
from marine_zoo.fileio import TEMP_NAME

SEED = int(os.environ.get("FAULT_SEED", "0"))
TRAIN = ["train", "--task", "A", "--preset", "pqn", "--steps", "8192", "--checkpoint-every", "2048",
         "--eval-episodes", "3", "--threads", "1", "--no-progress"]  # fmt: skip
CURRICULUM = """
tasks = ["A", "C"]
preset = "pqn"
steps = 4096
checkpoint_every = 1024
eval_episodes = 3
stop_at = 0.0
probe_episodes = 5
"""
SWEEP = """
name = "faults"
seeds = [0, 1]
eval_episodes = 3
[base]
task = "A"
preset = "pqn"
steps = 4096
checkpoint_every = 1024
"""


# --------------------------------------------------------------------------------------------- launching
def install(fault: str, mark: Path) -> None:
    """Install ``fault`` in this process (a forked child about to run a command). At the fault it writes its
    pid to ``mark`` and waits to be killed. "checkpoint:N": inside the N-th write of a checkpoint.pt, half
    of it on disk; "evaluate:N": at the N-th evaluation (an agent's or a reference's); "export:N": inside
    the N-th file an export copies; "slow:S": S seconds per metrics row (a wider window for a kill, the
    same results)."""
    kind, _, arg = fault.partition(":")

    def pause():
        mark.write_text(str(os.getpid()))
        while True:
            time.sleep(1)

    def stall_in(module, n: int, wanted) -> None:
        original, count = module.atomic_write, [0]

        def atomic_write(path, write):
            if wanted(Path(path)):
                count[0] += 1
                if count[0] == n:

                    def half(f):
                        buf = io.BytesIO()
                        write(buf)
                        f.write(buf.getvalue()[: len(buf.getvalue()) // 2])
                        f.flush()
                        pause()

                    return original(path, half)
            return original(path, write)

        module.atomic_write = atomic_write

    if kind == "checkpoint":
        from agents import checkpoint

        stall_in(checkpoint, int(arg), lambda p: p.name == "checkpoint.pt")
    elif kind == "export":
        from curriculum.sweep import archive

        stall_in(archive, int(arg), lambda p: True)
    elif kind == "evaluate":
        from agents import evaluation

        summarize, count = evaluation.summarize, [0]

        def paused(*args, **kwargs):
            count[0] += 1
            if count[0] == int(arg):
                pause()
            return summarize(*args, **kwargs)

        evaluation.summarize = paused
    elif kind == "slow":
        from agents import metrics_log

        write = metrics_log.MetricsLog.write

        def slow(self, row):
            time.sleep(float(arg))
            return write(self, row)

        metrics_log.MetricsLog.write = slow


class Child:
    """A command running in a forked copy of this process (torch already imported: no second start-up),
    in a session of its own; `kill` SIGKILLs it and whatever it started."""

    def __init__(self, argv, tmp_path: Path, fault: str = "") -> None:
        self.mark, self.log = tmp_path / "mark", tmp_path / "child.log"
        self.mark.unlink(missing_ok=True)
        self.returncode = None
        self.pid = os.fork()
        if self.pid == 0:  # the child: never returns into pytest
            status = 70
            try:
                os.setsid()
                log = os.open(self.log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
                os.dup2(log, 1)
                os.dup2(log, 2)
                install(fault, self.mark)
                status = main([str(a) for a in argv])
            except BaseException:
                import traceback

                traceback.print_exc()
            finally:
                os._exit(status)

    def poll(self):
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self):
        if self.returncode is None:
            self.returncode = os.waitstatus_to_exitcode(os.waitpid(self.pid, 0)[1])
        return self.returncode

    def output(self) -> str:
        return self.log.read_text()[-2000:] if self.log.exists() else ""


def launch(argv, tmp_path: Path, fault: str = "") -> Child:
    return Child(argv, tmp_path, fault)


def wait_for(proc: Child, ready, what: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout  # a wait on the run's files, not a guess at its speed
    while not ready():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (status {proc.returncode}) before {what}: {proc.output()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {timeout:.0f} s")
        time.sleep(0.005)


def kill(proc: Child) -> None:
    """SIGKILL the run and whatever it started (its session)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def rows(path: Path) -> int:
    try:
        return max(path.read_bytes().count(b"\n") - 1, 0)
    except OSError:
        return 0


def load(path: Path):
    return torch.load(path, map_location="cpu", weights_only=True)


def same(a, b) -> bool:
    """Checkpoint contents equal (torch.save's bytes are not the same for the same state)."""
    if isinstance(a, torch.Tensor):
        return isinstance(b, torch.Tensor) and a.dtype == b.dtype and torch.equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(map(same, a, b))
    return a == b


def without(data, *keys):
    """``data`` (JSON, or a loaded checkpoint) without ``keys`` at any depth: the wall-clock figures differ
    between runs."""
    if isinstance(data, dict):
        return {k: without(v, *keys) for k, v in data.items() if k not in keys}
    if isinstance(data, list):
        return [without(v, *keys) for v in data]
    return data


def contents(run: Path) -> dict:
    """What a run directory holds, comparable across runs: JSON without wall times, checkpoints loaded,
    other files as bytes; no lock and no figures (PNG bytes carry no result)."""
    out = {}
    for p in sorted(run.rglob("*")):
        if not p.is_file() or p.name == ".lock" or p.suffix == ".png":
            continue
        key = str(p.relative_to(run))
        try:
            if p.suffix == ".json":
                out[key] = without(json.loads(p.read_text()), "wall_s")
            elif p.suffix == ".pt":  # its learning's wall time, too, differs between runs
                out[key] = without(load(p), "train_seconds")
            elif p.name == "results.csv":  # its wall_s column
                out[key] = [line.rsplit(",", 1)[0] for line in p.read_text().splitlines()]
            else:
                out[key] = p.read_bytes()
        except Exception:  # a damaged file: its bytes
            out[key] = p.read_bytes()
    return out


def assert_same_run(run: Path, reference: Path) -> None:
    mine, theirs = contents(run), contents(reference)
    assert sorted(mine) == sorted(theirs)
    for key in theirs:
        assert same(mine[key], theirs[key]), f"{key} differs from the uninterrupted run's"


def one_line_naming(capsys, name: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("marine-zoo ")]
    assert len(lines) == 1 and name in lines[0], err
    return lines[0]


def files_of(run: Path) -> dict:
    """A run's files and their bytes, but the lock and a killed writer's temp files (the next run that
    holds the directory removes them, refused or not)."""
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*"))
            if p.is_file() and p.name != ".lock" and not TEMP_NAME.match(p.name)}  # fmt: skip


# ------------------------------------------------------------------------------------ uninterrupted runs
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The uninterrupted train, curriculum and sweep runs every fault is compared with (made lazily)."""
    root = tmp_path_factory.mktemp("faults")
    (root / "c.toml").write_text(CURRICULUM)
    (root / "s.toml").write_text(SWEEP)
    commands = {
        "train": lambda out: [*TRAIN, "--out", out],
        "curriculum": lambda out: ["curriculum", "run", root / "c.toml", "--out", out, "--no-progress"],
        "sweep": lambda out: ["sweep", root / "s.toml", "--out", out, "--workers", "2"],
    }
    made = {}

    def get(kind: str):
        if kind not in made:
            out = root / f"reference-{kind}"
            assert main([str(a) for a in commands[kind](out)]) == 0
            made[kind] = out
        return made[kind], commands[kind]

    return get


# ------------------------------------------------------------------------------------------------ kills
@pytest.mark.parametrize("phase", ["training", "checkpoint", "evaluation"])
def test_train_killed_anywhere_resumes_exactly(runs, tmp_path, phase):
    reference, command = runs("train")
    rng = random.Random(f"{SEED}-train-{phase}")
    out = tmp_path / "run"
    argv = command(out)
    if phase == "training":  # at a random episode of a random round
        k = rng.randrange(5, 120)
        proc = launch(argv, tmp_path, "slow:0.005")
        wait_for(proc, lambda: rows(out / "metrics.csv") >= k, f"{k} episodes")
    else:
        fault = f"checkpoint:{rng.randrange(2, 4)}" if phase == "checkpoint" else "evaluate:1"
        proc = launch(argv, tmp_path, fault)
        wait_for(proc, (tmp_path / "mark").exists, fault)
    kill(proc)
    if phase == "checkpoint":
        assert list(out.glob(".checkpoint.pt.*.tmp")), "the kill left no temp file: it missed the write"
    assert main([str(a) for a in argv]) == 0
    assert not list(out.rglob("*.tmp"))  # the killed writer's temp file is gone
    assert_same_run(out, reference)


def test_a_resumed_run_counts_the_learning_time_of_every_process_that_it_kept(runs, tmp_path, capsys):
    _, command = runs("train")
    out = tmp_path / "run"
    proc = launch(command(out), tmp_path, "checkpoint:4")  # killed writing its 4th: the 3rd is on disk
    wait_for(proc, (tmp_path / "mark").exists, "the 4th checkpoint write")
    kill(proc)
    saved = load(out / "checkpoint.pt")
    before = float(saved["train_seconds"])
    assert saved["counters"]["step"] == 6144 and before > 0
    capsys.readouterr()
    assert main([str(a) for a in command(out)]) == 0
    after = float(load(out / "checkpoint.pt")["train_seconds"])
    # the resumed process learns the last 2,048 of 8,192 steps, less than the 6,144 (and the compilation)
    # before its start took: only the sum of both exceeds what the first process had
    assert after > before
    assert f", {after:.0f} s; evaluate with" in capsys.readouterr().out  # what `train` prints is that sum


def test_a_run_killed_before_its_first_checkpoint_is_not_replaced_by_other_settings(runs, tmp_path, capsys):
    reference, command = runs("train")
    out = tmp_path / "run"
    proc = launch(command(out), tmp_path, "checkpoint:1")
    wait_for(proc, (tmp_path / "mark").exists, "the first checkpoint write")
    kill(proc)
    assert not (out / "checkpoint.pt").exists() and rows(out / "metrics.csv") > 0
    before = files_of(out)
    other = [*TRAIN[:2], "B", *TRAIN[3:], "--seed", "7", "--out", str(out)]
    assert main(other) == 2
    one_line_naming(capsys, "holds a run with other settings (seed, task)")
    assert files_of(out) == before
    assert main([str(a) for a in command(out)]) == 0  # the same command starts it again from step 0
    assert_same_run(out, reference)


def test_a_curriculum_killed_anywhere_resumes_exactly(runs, tmp_path):
    reference, command = runs("curriculum")
    rng = random.Random(f"{SEED}-curriculum")
    fault = rng.choice(["checkpoint:2", "checkpoint:6", "evaluate:1", "evaluate:5", "slow:0.005"])
    out = tmp_path / "run"
    argv = command(out)
    proc = launch(argv, tmp_path, fault)
    if fault.startswith("slow"):  # in stage C's training
        wait_for(proc, lambda: rows(out / "stages" / "C" / "metrics.csv") >= rng.randrange(2, 60), "stage C")
    else:  # 4 checkpoints a stage (then a last one); 4 evaluations a stage (the agent, 3 references)
        wait_for(proc, (tmp_path / "mark").exists, fault)
    kill(proc)
    assert main([str(a) for a in argv]) == 0
    assert not list(out.rglob("*.tmp"))
    assert_same_run(out, reference)


def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return True
    return state == "Z"


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM], ids=["SIGKILL", "SIGTERM"])
def test_a_killed_sweep_takes_its_workers_with_it_and_resumes_exactly(runs, tmp_path, how):
    reference, command = runs("sweep")
    out = tmp_path / "run"
    argv = command(out)
    proc = launch(argv, tmp_path, "slow:0.02")
    trials = [out / "trials" / f"000-s{s}" / "metrics.csv" for s in (0, 1)]
    wait_for(proc, lambda: all(rows(t) >= 1 for t in trials), "both trials training")
    workers = _children(proc.pid)
    assert len(workers) >= 2
    os.kill(proc.pid, how)  # the sweep alone, as a user's kill or a scheduler's does
    proc.wait()
    deadline = time.monotonic() + 10
    while not all(map(_gone, workers)) and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        assert all(map(_gone, workers)), "a pool worker outlived its sweep"
        assert main([str(a) for a in argv]) == 0  # not refused as "in use by another run"
    finally:
        kill(proc)  # anything left of its session
    assert not list(out.rglob("*.tmp"))
    assert_same_run(out, reference)


def test_an_export_killed_midway_completes_on_a_rerun(runs, tmp_path):
    reference, _ = runs("sweep")
    clean, dest = tmp_path / "clean", tmp_path / "dest"
    assert main(["sweep", "export", str(reference), "--out", str(clean)]) == 0
    n = random.Random(f"{SEED}-export").randrange(1, len(files_of(clean)) + 1)
    proc = launch(["sweep", "export", reference, "--out", dest], tmp_path, f"export:{n}")
    wait_for(proc, (tmp_path / "mark").exists, f"the export's file {n}")
    kill(proc)
    assert list(dest.rglob(".*.tmp"))
    assert main(["sweep", "export", str(reference), "--out", str(dest)]) == 0
    assert files_of(dest) == files_of(clean) and not list(dest.rglob("*.tmp"))


# --------------------------------------------------------------------------------------------- full disk
@pytest.fixture
def small_disk(tmp_path):
    """(mount point, resize(bytes) or None): a tmpfs where one can be mounted, else (tmp_path, None)."""
    point = tmp_path / "disk"
    point.mkdir()
    argv = ["mount", "-t", "tmpfs", "-o", "size=64m", "tmpfs", str(point)]
    mounted = sys.platform.startswith("linux") and subprocess.run(argv, capture_output=True).returncode == 0

    def resize(size: int) -> None:
        subprocess.run(["mount", "-o", f"remount,size={size}", str(point)], check=True)

    yield point, (resize if mounted else None)
    if mounted:
        subprocess.run(["umount", "-l", str(point)], check=False)


def test_a_full_disk_stops_the_run_naming_the_file_then_it_resumes(runs, small_disk, capsys, monkeypatch):
    reference, command = runs("train")
    point, resize = small_disk
    out = point / "run"
    checkpoint_size = (reference / "checkpoint.pt").stat().st_size
    if resize is not None:  # room for one checkpoint and the metrics, not for a second checkpoint beside it
        resize((int(1.5 * checkpoint_size) + 64 * 1024) // 4096 * 4096)
    else:  # no tmpfs here: the write call of the second checkpoint fails as a full disk's does
        from marine_zoo import fileio

        calls = {"n": 0}

        class FullDisk(fileio._Sink):
            def write(self, data):
                self.total = getattr(self, "total", 0) + len(data)
                if self.total >= checkpoint_size // 2:
                    calls["n"] += 1
                    if calls["n"] >= 2:
                        self.error = OSError(28, "No space left on device")
                        raise self.error
                return super().write(data)

        monkeypatch.setattr(fileio, "_Sink", FullDisk)
    argv = [str(a) for a in command(out)]
    assert main(argv) == 2
    line = one_line_naming(capsys, "[Errno 28] No space left on device: ")
    assert str(out) in line
    assert not list(out.rglob(".*.tmp")) and (out / "checkpoint.pt").is_file()
    if resize is not None:
        resize(64 * 1024 * 1024)
    else:
        monkeypatch.undo()
    assert main(argv) == 0
    assert_same_run(out, reference)


# ---------------------------------------------------------------------------------------- damaged files
DAMAGES = {
    "removed": lambda p: p.unlink(),
    "truncated": lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),
    "garbage": lambda p: p.write_bytes(random.Random(str(p)).randbytes(max(p.stat().st_size, 16))),
    "a directory": lambda p: (p.unlink(), p.mkdir()),
}
#: the files each kind of run holds that a re-run reads or writes (a finished stage's or trial's
#: checkpoint.pt is not read again: the stage or trial is done)
STAGE_FILES = ["stages/A/final.pt", "stages/A/metrics.csv", "stages/A/evaluation.json", "stages/C/final.pt",
               "stages/C/evaluation.json"]  # fmt: skip
TRIAL_FILES = ["trials/000-s0/trial.json", "trials/000-s1/evaluation.json"]
FILES = {
    "train": ["config.json", "metrics.csv", "checkpoint.pt", "final.pt", "evaluation.json", ".lock"],
    "curriculum": ["config.json", "plan.json", "state.json", "summary.json", "summary.md", *STAGE_FILES],
    "sweep": ["sweep.json", "references.json", "results.json", "results.csv", *TRIAL_FILES],
}
CASES = [(kind, name, damage) for kind, names in FILES.items() for name in names for damage in DAMAGES]
#: the default profile: each file once, with a damage drawn by FAULT_SEED
QUICK = [(k, n, random.Random(f"{SEED}-{k}-{n}").choice(list(DAMAGES))) for k, names in FILES.items()
         for n in names]  # fmt: skip


def _damaged_run(runs, tmp_path, capsys, kind, name, damage):
    reference, command = runs(kind)
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    DAMAGES[damage](out / name)
    before = contents(out)
    status = main([str(a) for a in command(out)])
    if status == 0:  # resumed: the uninterrupted run's files, the damaged one made again
        capsys.readouterr()
        assert_same_run(out, reference)
    else:  # refused: one line naming the file, and the run as it was (a checkpoint saved again the same)
        assert status == 2
        one_line_naming(capsys, Path(name).name)
        after = contents(out)
        assert sorted(after) == sorted(before) and all(same(after[k], before[k]) for k in before)


@pytest.mark.parametrize(("kind", "name", "damage"), QUICK)
def test_a_damaged_file_resumes_exactly_or_is_named(runs, tmp_path, capsys, kind, name, damage):
    _damaged_run(runs, tmp_path, capsys, kind, name, damage)


@pytest.mark.slow
@pytest.mark.parametrize(("kind", "name", "damage"), CASES)
def test_every_damage_of_every_file_resumes_exactly_or_is_named(runs, tmp_path, capsys, kind, name, damage):
    _damaged_run(runs, tmp_path, capsys, kind, name, damage)


@pytest.mark.slow
@pytest.mark.parametrize("round_", range(8))
def test_random_kills_of_train_resume_exactly(runs, tmp_path, round_):
    reference, command = runs("train")
    rng = random.Random(f"{SEED}-round-{round_}")
    out = tmp_path / "run"
    argv = command(out)
    for _ in range(rng.randrange(1, 4)):  # one to three kills before the run is let finish
        fault = rng.choice(["slow:0.005", "checkpoint:1", "checkpoint:2", "evaluate:1", "evaluate:3"])
        proc = launch(argv, tmp_path, fault)
        if fault.startswith("slow"):
            k = rows(out / "metrics.csv") + rng.randrange(1, 40)
            ready = lambda k=k: rows(out / "metrics.csv") >= k or (out / "evaluation.json").exists()  # noqa: E731
        else:
            ready = (tmp_path / "mark").exists
        try:
            wait_for(proc, ready, fault)
        except AssertionError:
            if proc.poll() != 0:  # a fault past where a resumed run still goes (it finished): fine
                raise
        kill(proc)
    assert main([str(a) for a in argv]) == 0
    assert_same_run(out, reference)
