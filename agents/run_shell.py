"""`RunShell`: what every learning loop does around its steps, written once.

The one-env loop (`DQNAgent.learn`), the multi-ship loop (`agents.multi`) and the batched loops (PQN and the
replay DQN, through `agents.batched_run.BatchedRun`) differ in how they step and learn; around that they
share this::

    with RunShell(learner, total_steps, run_dir, callback, progress, logs) as shell:
        while shell.going():
            ...                     # a step (or a round of them)
            shell.ended(row)        # each finished episode: the recent successes, the callback's word
            shell.save()            # where the loop's checkpoint is due
            shell.tick()            # the progress line

``learner`` has ``step``, ``episode``, ``train_seconds`` and ``save(path)``. The shell stops the loop at
``total_steps`` or once the callback returns False, shows the progress line over the last 100 episodes'
successes, closes the metrics logs, and on a clean end (no exception) saves the resumable checkpoint. When a
checkpoint is due between steps is the loop's own rule: a loop knows where it can resume. The loop's wall
time is added to ``learner.train_seconds`` at every save and at the end, so a checkpoint carries the time its
steps took over every resume (what a killed run did after its last checkpoint is done again, counted once).
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path

from agents import checkpoint
from agents.metrics_log import Progress


class RunShell:
    def __init__(self, learner, total_steps: int, run_dir, callback, progress: bool, logs=()) -> None:
        self.learner, self.total_steps, self.callback = learner, total_steps, callback
        self.run_dir = Path(run_dir) if run_dir is not None else None
        self.logs = list(logs)
        self.bar = Progress(learner.step, total_steps, progress)
        self.recent: deque = deque(maxlen=100)  # the last episodes' 0/1 successes
        self.stop = False
        self.start, self.seconds_before = time.monotonic(), learner.train_seconds

    def going(self) -> bool:
        return self.learner.step < self.total_steps and not self.stop

    def ended(self, row: dict) -> None:
        """An episode's metrics row: its success joins the recent ones; the callback may ask to stop (every
        row still reaches it)."""
        self.recent.append(row["success"])
        if self.callback is not None and self.callback(self.learner, row) is False:
            self.stop = True

    def tick(self) -> None:
        self.bar.update(self.learner.step, self.learner.episode, self.recent)

    def _clock(self) -> None:
        """The learner's train_seconds: what it had at the start, plus this loop's time so far."""
        self.learner.train_seconds = self.seconds_before + time.monotonic() - self.start

    def save(self) -> None:
        """The resumable checkpoint, run_dir/checkpoint.pt (a run without a directory saves nothing)."""
        self._clock()
        if self.run_dir is not None:
            self.learner.save(self.run_dir / checkpoint.RESUME_NAME)

    def __enter__(self):
        return self

    def __exit__(self, error, *_) -> None:
        self.bar.update(self.learner.step, self.learner.episode, self.recent, force=True)
        self.bar.close()
        for log in self.logs:
            log.close()
        if error is None:
            self.save()
        else:  # the time up to here stays with the learner in memory, not in its last checkpoint
            self._clock()
