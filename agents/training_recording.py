"""Rerun recordings of training: the curves (in batches), curriculum events, and sampled episodes.

The learner knows nothing of rerun: :class:`TrainingRecorder` is a ``DQNAgent.learn`` callback, and
:class:`RunRecorder` bundles what ``--rerun`` writes into a run directory's ``recording.rrd``.

Curves go under ``train/`` on the ``global_step`` timeline (and ``episode``, which restarts with each
stage's learner), one row per finished episode: ``return``, ``length``, ``success``, ``success_rate``
(over the last 100 episodes), ``epsilon``, ``p1``, ``loss`` (episodes with at least one update) and
``steps_per_s`` (wall clock, between two episode ends). Rows are buffered and sent with
``send_columns`` every ``flush_every`` episodes: a few milliseconds per batch instead of a log call per
value. Curriculum events are text under ``curriculum/stage``, ``curriculum/evaluation`` and
``curriculum/promotion``.
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path

import rerun as rr

from marine_zoo.recording.env_wrappers import RecordEpisodes, parallel_env_of, record_episodes
from marine_zoo.recording.layout import blueprint, observation_kind
from marine_zoo.recording.writer import Recording
from marine_zoo.validation import check_choice, check_positive_int

EVENT_KINDS = ("stage", "evaluation", "promotion")
RECORDING_NAME = "recording.rrd"
#: curves sent as rerun scalars, from the metrics row's keys (loss is sent only where it has a value)
_CURVES = ("return", "length", "success", "success_rate", "epsilon", "p1", "loss", "steps_per_s")


class TrainingRecorder:
    """A ``learn`` callback logging each episode's metrics row as curves, sent in batches.

    Curves of a learner are placed at ``step_offset + row["step"]`` on ``global_step``: a curriculum
    gives each stage's fresh learner the steps of the stages before it (see :meth:`stage`).
    """

    def __init__(self, recording: Recording, flush_every: int = 100) -> None:
        check_positive_int("flush_every", flush_every)
        self.stream, self.flush_every = recording.stream, flush_every
        self.step_offset = 0
        self.global_step = 0  # the last finished episode's global step
        self._rows: list[dict] = []
        self._recent = deque(maxlen=100)
        self._clock = time.perf_counter()

    def __call__(self, agent, row: dict) -> None:
        now = time.perf_counter()
        self._recent.append(row["success"])
        self.global_step = self.step_offset + int(row["step"])
        self._rows.append(
            {
                **row,
                "global_step": self.global_step,
                "success_rate": sum(self._recent) / len(self._recent),
                "steps_per_s": row["length"] / max(now - self._clock, 1e-9),
            }
        )
        self._clock = now
        if len(self._rows) >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        """Send the buffered rows (the runner need not call it: a full batch and ``close`` flush)."""
        rows, self._rows = self._rows, []
        for name in _CURVES:
            kept = [r for r in rows if r[name] != ""]  # "" in a metrics row: no value (no update yet)
            if kept:
                self.stream.send_columns(
                    f"train/{name}",
                    indexes=[
                        rr.TimeColumn("global_step", sequence=[r["global_step"] for r in kept]),
                        rr.TimeColumn("episode", sequence=[r["episode"] for r in kept]),
                    ],
                    columns=rr.Scalars.columns(scalars=[float(r[name]) for r in kept]),
                )

    def event(self, kind: str, text: str, global_step: int | None = None) -> None:
        """A curriculum event as text at ``global_step`` (default: the last finished episode's)."""
        check_choice("event kind", kind, EVENT_KINDS)
        self.stream.reset_time()  # the event sits on global_step alone, not on a recorded episode's step
        self.stream.set_time("global_step", sequence=self.global_step if global_step is None else global_step)
        self.stream.log(f"curriculum/{kind}", rr.TextLog(text))

    def stage(self, text: str, step_offset: int | None = None) -> None:
        """A stage starts: its learner's steps count from ``step_offset`` (default: where the last one
        stopped). Logs ``text`` as the stage event."""
        self.flush()
        self.step_offset = self.global_step if step_offset is None else int(step_offset)
        self.global_step = self.step_offset  # events before the stage's first episode sit at its start
        self._recent.clear()  # success_rate is the new stage's
        self._clock = time.perf_counter()  # steps/s must not count the evaluation between stages
        self.event("stage", text, self.step_offset)


class RunRecorder:
    """What ``--rerun`` writes: ``<run_dir>/recording.rrd`` with the training curves, every
    ``episode_every``-th training episode in full, and the evaluation episodes the runner records.

    An existing recording in ``run_dir`` is carried over (a resumed run adds to it). ``env`` is one of
    the run's marine_zoo Gymnasium envs: its observation type picks the viewer layout.
    """

    def __init__(self, run_dir: str | Path, env, episode_every: int = 100) -> None:
        check_positive_int("episode_every", episode_every)
        self.path = Path(run_dir) / RECORDING_NAME
        self.recording = Recording(
            self.path,
            blueprint(observation_kind(parallel_env_of(env).obs_type), training=True),
            keep_existing=True,
        )
        self.curves = TrainingRecorder(self.recording)
        self.episode_every = episode_every
        self._agent = None  # the stage's learner, once training_env has seen it

    def training_env(self, env, agent):
        """``env`` wrapped so that every ``episode_every``-th of ``agent``'s episodes is recorded. A batched
        env (PQN's) is returned as it is: its training episodes are not recorded, only the curves."""
        self._agent = agent
        if hasattr(env, "single_observation_space"):
            return env
        return RecordEpisodes(
            env,
            self.recording,
            every=self.episode_every,
            first_episode=agent.episode,
            source_fn=lambda: agent.last_source,  # inside env.step: the source of the action it takes
            global_step_fn=lambda: self.curves.step_offset + agent.step,
            label="training",
        )

    def callback(self, agent, row: dict) -> None:
        """Pass as ``learn(..., callback=run_recorder.callback)``."""
        self.curves(agent, row)

    def record_evaluation(self, policy, env, seed: int = 0, label: str = "evaluation") -> str:
        """Roll ``policy`` greedily through one episode of ``env`` (reset with ``seed``) into the
        recording, on the ``step`` and ``episode`` (= ``seed``) timelines; returns the episode's event."""
        # Not on global_step: the next stage's training starts there, and its scenes would mix with this one.
        wrapped = RecordEpisodes(env, self.recording, first_episode=seed, label=label)
        return record_episodes(policy, wrapped, episodes=1, seed=seed)[0]

    def stage(self, text: str, step_offset: int | None = None) -> None:
        """A stage starts (see :meth:`TrainingRecorder.stage`)."""
        self._agent = None
        self.curves.stage(text, step_offset)

    def event(self, kind: str, text: str) -> None:
        """A curriculum event at the stage learner's current step (before its training: the stage's start)."""
        at = None if self._agent is None else self.curves.step_offset + self._agent.step
        self.curves.event(kind, text, at)

    def close(self) -> None:
        self.curves.flush()
        self.recording.close()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
