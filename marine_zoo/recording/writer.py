"""`Recording`: one ``.rrd`` file and the ``step`` counter its episodes share.

This side's only writer of rerun files: the episode recorder (`marine_zoo.recording.recorder`) and the
training recorder (`agents.training_recording`) log into a `Recording`'s stream.
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import TYPE_CHECKING

import rerun as rr
import rerun.blueprint as rrb

from marine_zoo.recording.reader import read_chunks

if TYPE_CHECKING:
    from marine_zoo.recording.recorder import EpisodeRecorder

APPLICATION_ID = "marine-zoo"


class Recording:
    """One ``.rrd`` file: its own ``RecordingStream`` (nothing global) and the ``step`` counter that its
    episodes share.

    ``keep_existing=True`` carries over what an earlier recording at ``path`` holds (a resumed run, also
    one that was killed: what it had written reads back); a file that cannot be read raises ValueError
    rather than being overwritten.
    Use it as a context manager, or call ``close()``: the file is complete (it has its footer) only then.
    """

    def __init__(
        self,
        path: str | Path,
        blueprint: rrb.Blueprint | None = None,
        keep_existing: bool = False,
        recording_id: str | None = None,
    ) -> None:
        self.path = Path(path)
        earlier = read_chunks(self.path) if keep_existing and self.path.exists() else []
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # No properties and no wall-clock timelines: a file holds only the timelines we log, and the same
        # run gives the same data.
        self.stream = rr.RecordingStream(
            APPLICATION_ID, recording_id=recording_id or str(uuid.uuid4()), send_properties=False
        )
        self.stream.set_log_time_enabled(False)
        self.stream.set_log_tick_enabled(False)
        self.stream.save(self.path, default_blueprint=blueprint)
        if earlier:
            self.stream.send_chunks(earlier)
        self.step = 0  # the next scene row's `step`
        self.recorders: list[EpisodeRecorder] = []  # flushed at close: an episode in progress keeps its data
        for chunk in earlier:
            if "step" in chunk.timeline_names and chunk.num_rows:
                steps = chunk.to_record_batch().column("step").to_pylist()
                self.step = max(self.step, max(steps) + 1)

    def close(self) -> None:
        """Flush everything and close the file (writes its footer)."""
        for recorder in self.recorders:
            recorder.flush()
        self.stream.flush()
        self.stream.disconnect()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
