"""Rerun recordings of episodes: the scene, the observation, the action and the reward, step by step.

This is the only env-side module that imports rerun. Nothing in the env logs; a recorder reads the env's
world after each step instead, so recording is opt-in per episode and costs nothing when it is off. The
scene is logged as each step happens; the step's scalars and texts (action, source, rewards, a vector
observation) are buffered and sent in one ``send_columns`` batch per entity when the episode ends.

>>> from marine_zoo.recording import Recording, RecordEpisodes, blueprint
>>> with Recording("d.rrd", blueprint=blueprint("vector")) as rec:
...     env = RecordEpisodes(gym.make("marine_zoo/TaskD-v0"), rec)
...     obs, _ = env.reset(seed=0)  # then step as usual: every step of every episode is logged

Layout (what a viewer shows, and what tests read back):

==================  ======================================================================================
entity              what
==================  ======================================================================================
``world``           a transform that flips y, so north is up in the viewer while data stay in world px
``world/boundary``  the water area's edge (line strip)
``world/goal``      the own ship's goal band (box)
``world/obstacles`` static circle obstacles (points with their radii), logged at each episode's start
``world/shapes``    the other static obstacles, logged with them: polygons as closed outlines, segments
                    as strips as wide as they are (empty when there are none, so none stay from before)
``world/ships``     every ship: position, radius, colour (green own ship, red targets), label; ship 0 first
``world/headings``  an arrow per ship along its heading
``world/trails``    each ship's path so far this episode (line strips)
``obs/image``       the observation's newest frame (``pixels``)
``obs/rays``        the observation's rays drawn from the own ship (``lidar``), in world px
``obs/vector``      the observation's values, one series each (``kinematics`` and other vectors)
``agent/action``    the action taken (its index; a continuous action logs one series per dimension)
``agent/source``    where the action came from: ``transfer``, ``explore`` or ``exploit`` (text)
``reward/total``    the step's reward, and ``reward/<name>`` for each of ``info["reward_components"]``
``event``           the episode's end: its event, length and return (text)
==================  ======================================================================================

Timelines: ``step`` counts the scene steps of the whole recording (each episode's start is one row, each
env step another), so scrubbing it plays the recorded episodes one after another instead of on top of
each other; ``episode`` is the episode's number; training recordings add ``global_step``.
"""

from __future__ import annotations

import uuid
import warnings
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from pettingzoo.utils import BaseParallelWrapper

from marine_zoo.env import OWN
from marine_zoo.rendering import RGB_PALETTE

APPLICATION_ID = "marine-zoo"
#: what ``obs/`` holds, by the kind of observation
OBS_KINDS = ("image", "rays", "vector")
_FINISHED_COLOUR = (150, 150, 150)  # a learning target that finished and left the water
_HEADING_LENGTH = 1.8  # heading arrows are this many radii long
_RAY_COLOUR = (60, 120, 220)
_OUTLINE_RADIUS = 1.0  # px: the line radius of a polygon's outline, and the least a segment is drawn with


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
        earlier = _read_chunks(self.path) if keep_existing and self.path.exists() else []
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


def _read_chunks(path: Path) -> list:
    from rerun.chunk import RrdReader

    try:
        with warnings.catch_warnings():  # a killed run's file has no footer; its messages read fine
            warnings.filterwarnings("ignore", message="RRD file has no footer")
            return list(RrdReader(path).stream().to_chunks())
    except RuntimeError as e:
        raise ValueError(f"cannot carry over the recording {str(path)!r}: it is unreadable ({e})") from e


def observation_kind(obs_type) -> str:
    """``"image"`` for 2-D uint8 observations, ``"rays"`` for a ray sensor, else ``"vector"``."""
    space = obs_type.space
    if len(space.shape) == 2 and space.dtype == np.uint8:
        return "image"
    if all(hasattr(obs_type, a) for a in ("n_rays", "max_range", "angles")):
        return "rays"
    return "vector"


def blueprint(obs_kind: str = "vector", training: bool = False) -> rrb.Blueprint:
    """The viewer layout: the scene beside the observation, the step scalars and the episode events below;
    with ``training``, a second tab of training curves and curriculum events."""
    if obs_kind not in OBS_KINDS:
        raise ValueError(f"unknown obs_kind {obs_kind!r}; allowed: {', '.join(map(repr, OBS_KINDS))}")
    scene_contents = ["+ /world/**", *(["+ /obs/rays"] if obs_kind == "rays" else [])]
    scene = rrb.Spatial2DView(name="scene", origin="/", contents=scene_contents)
    if obs_kind == "vector":
        obs_view = rrb.TimeSeriesView(name="observation", origin="/obs/vector")
    elif obs_kind == "image":
        obs_view = rrb.Spatial2DView(name="observation", origin="/obs/image")
    else:
        obs_view = rrb.Spatial2DView(name="observation (rays)", origin="/", contents="+ /obs/rays")
    episode = rrb.Vertical(
        rrb.Horizontal(scene, obs_view, column_shares=[2, 1]),
        rrb.Horizontal(
            rrb.TimeSeriesView(name="action", origin="/agent"),
            rrb.TimeSeriesView(name="reward", origin="/reward"),
            rrb.TextLogView(name="events", contents=["+ /event", "+ /agent/source"]),
        ),
        row_shares=[3, 1],
        name="episode",
    )
    if not training:
        return rrb.Blueprint(episode, collapse_panels=True)
    curves = rrb.Vertical(
        rrb.Grid(
            *(
                rrb.TimeSeriesView(name=name, origin=f"/train/{name}")
                for name in ("return", "success_rate", "length", "epsilon", "p1", "loss", "steps_per_s")
            ),
            rrb.TextLogView(name="curriculum", origin="/curriculum"),
        ),
        name="training",
    )
    return rrb.Blueprint(rrb.Tabs(curves, episode), collapse_panels=True)


class EpisodeRecorder:
    """Logs a marine_zoo ParallelEnv's episodes into a :class:`Recording`: call ``reset`` after each env
    reset and ``step`` after each env step. It reads the env's world; it never changes the env.

    Episodes are numbered from ``first_episode`` by the resets; episode n is recorded when n % every == 0,
    and the others cost nothing. ``label`` prefixes the end event's text. ``source_fn()`` names the last
    action's source (``"transfer"``, ``"explore"`` or ``"exploit"``; default: always ``"exploit"``, a
    greedy rollout). ``global_step_fn()``, if given, is asked at each recorded episode's start for the
    global step there; every row then carries ``global_step`` too (the start's plus the steps into the
    episode), so a training episode's scene lines up with the curves.
    """

    def __init__(
        self,
        recording: Recording,
        par_env,
        every: int = 1,
        first_episode: int = 0,
        source_fn: Callable[[], str] | None = None,
        global_step_fn: Callable[[], int] | None = None,
        label: str = "",
    ) -> None:
        if not isinstance(every, int) or isinstance(every, bool) or every < 1:
            raise ValueError(f"every must be an int >= 1, got {every!r}")
        self.recording, self.stream, self.par = recording, recording.stream, par_env
        self.every, self.label = every, label
        self.source_fn = source_fn or (lambda: "exploit")
        self.global_step_fn = global_step_fn
        self.kind = observation_kind(par_env.obs_type)
        self._obs_ndim = len(par_env.obs_type.space.shape)
        self._scalars: dict[str, tuple[list[int], list]] = {}  # entity -> (row numbers, values)
        self.episode = first_episode - 1  # the episode in progress; the first reset starts first_episode
        self.recording_now = False
        recording.recorders.append(self)

    def reset(self, obs) -> None:
        """A new episode started with observation ``obs``; if it is one to record, log its first row."""
        self.flush()  # an episode cut short (the env reset before it ended) keeps what it logged
        self.episode += 1
        self.recording_now = self.episode % self.every == 0
        if self.recording_now:
            self._start(obs)

    def _start(self, obs) -> None:
        """The episode's static scene and its start state."""
        self.ret, self.length = 0.0, 0
        self.global_start = None if self.global_step_fn is None else int(self.global_step_fn())
        self._times: list[tuple[int, int | None]] = []  # (step, global_step) of each row
        w = self.par.world
        self._trails = np.empty((self.par.max_cycles + 1, len(w.ships), 2))
        self._set_time()
        log = self.stream.log
        log("world", rr.Transform3D(translation=[0.0, w.height, 0.0], scale=[1.0, -1.0, 1.0]))
        corners = [(0.0, 0.0), (w.width, 0.0), (w.width, w.height), (0.0, w.height), (0.0, 0.0)]
        log("world/boundary", rr.LineStrips2D([corners], colors=[(40, 40, 40)]))
        log(
            "world/goal",
            rr.Boxes2D(mins=[(0.0, w.height - w.goal_band)], sizes=[(w.width, w.goal_band)],
                       colors=[RGB_PALETTE["goal"]], labels=["goal"]),
        )  # fmt: skip
        log(
            "world/obstacles",
            rr.Points2D([(o.x, o.y) for o in w.circles], radii=[o.radius for o in w.circles],
                        colors=[RGB_PALETTE["other"]] * len(w.circles)),
        )  # fmt: skip
        outlines = [(*o.vertices, o.vertices[0]) if o.kind == "polygon" else o.vertices for o in w.shapes]
        widths = [max(o.edge_radius, _OUTLINE_RADIUS) for o in w.shapes]
        log(
            "world/shapes",
            rr.LineStrips2D(outlines, radii=widths, colors=[RGB_PALETTE["other"]] * len(w.shapes)),
        )
        # What stays put all episode is logged once; the viewer joins it with each step's positions.
        self.radii = np.array([s.radius for s in w.ships])
        labels = ["own_ship" if s.index == 0 else f"target_{s.index - 1}" for s in w.ships]
        log("world/ships", rr.Points2D.from_fields(radii=self.radii, labels=labels))
        if self.kind == "rays":
            log("obs/rays", rr.Transform3D(translation=[0.0, w.height, 0.0], scale=[1.0, -1.0, 1.0]))
        self._finished = None
        self._log_state(obs)

    def step(self, action, obs, reward: float, info: dict, done: bool) -> None:
        """Log one env step: the new state, the action that led to it, the reward; at the end, the event.

        The step's scalars and texts are buffered and sent in one batch per entity when the episode ends
        (or at :meth:`flush`): a log call per value would cost more than the env step itself."""
        if not self.recording_now:
            return
        self.ret += float(reward)
        self.length += 1
        self._set_time()
        self._log_state(obs)
        self._buffer("agent/action", np.atleast_1d(np.asarray(action, dtype=np.float64)))
        self._buffer("agent/source", self.source_fn())
        self._buffer("reward/total", float(reward))
        for name, value in info.get("reward_components", {}).items():
            self._buffer(f"reward/{name}", float(value))
        if done:
            self.flush()
            event = info.get("event") or "terminated"
            what = f"{self.label} episode" if self.label else "episode"
            text = f"{what} {self.episode}: {event} after {self.length} steps, return {self.ret:.1f}"
            self.stream.log("event", rr.TextLog(text, level="INFO" if event == "goal" else "WARN"))
            self.recording_now = False

    def flush(self) -> None:
        """Send the buffered scalars and texts of the episode so far."""
        for entity, (row_numbers, values) in self._scalars.items():
            times = [self._times[i] for i in row_numbers]
            indexes = [
                rr.TimeColumn("step", sequence=[t[0] for t in times]),
                rr.TimeColumn("episode", sequence=[self.episode] * len(times)),
            ]
            if self.global_start is not None:
                indexes.append(rr.TimeColumn("global_step", sequence=[t[1] for t in times]))
            if entity == "agent/source":
                columns = rr.TextLog.columns(text=values)
            else:
                array = np.asarray(values, dtype=np.float64)
                columns = rr.Scalars.columns(scalars=array.reshape(-1)).partition(
                    [array[0].size] * len(array)
                )
            self.stream.send_columns(entity, indexes=indexes, columns=columns)
        self._scalars = {}

    def _buffer(self, entity: str, value) -> None:
        row_numbers, values = self._scalars.setdefault(entity, ([], []))
        row_numbers.append(len(self._times) - 1)
        values.append(value)

    def _set_time(self) -> None:
        s = self.stream
        s.reset_time()  # only this row's timelines: none left over from other writers of the stream
        step = self.recording.step
        s.set_time("step", sequence=step)
        s.set_time("episode", sequence=self.episode)
        global_step = None
        if self.global_start is not None:
            global_step = self.global_start + self.length
            s.set_time("global_step", sequence=global_step)
        self._times.append((step, global_step))
        self.recording.step += 1

    def _log_state(self, obs) -> None:
        w, log = self.par.world, self.stream.log
        ships = w.ships
        positions = np.array([(s.x, s.y) for s in ships])
        headings = np.array([s.heading for s in ships])
        vectors = (_HEADING_LENGTH * self.radii)[:, None] * np.stack([np.cos(headings), np.sin(headings)], 1)
        self._trails[self.length] = positions
        # Colours change only when a learning target finishes and leaves the water (the own ship's end
        # ends the episode, and it keeps its colour to the last row).
        finished = tuple(s.index > 0 and not s.alive for s in ships)
        if finished != self._finished:
            self._finished = finished
            colours = [
                _FINISHED_COLOUR if done else RGB_PALETTE["ego"] if s.index == 0 else RGB_PALETTE["other"]
                for s, done in zip(ships, finished, strict=True)
            ]
            log("world/ships", rr.Points2D.from_fields(colors=colours))
            log("world/headings", rr.Arrows2D.from_fields(colors=colours))
            log("world/trails", rr.LineStrips2D.from_fields(colors=colours))
        log("world/ships", rr.Points2D.from_fields(positions=positions))
        log("world/headings", rr.Arrows2D.from_fields(origins=positions, vectors=vectors))
        log(
            "world/trails",
            rr.LineStrips2D.from_fields(strips=self._trails[: self.length + 1].transpose(1, 0, 2)),
        )
        frame = np.asarray(obs)
        if frame.ndim > self._obs_ndim:  # frame-stacked: show the newest frame
            frame = frame[-1]
        if self.kind == "image":
            log("obs/image", rr.Image(frame))
        elif self.kind == "vector":
            self._buffer("obs/vector", frame.astype(np.float64))
        else:
            self._log_rays(frame)

    def _log_rays(self, frame: np.ndarray) -> None:
        sensor, own = self.par.obs_type, self.par.world.ships[0]
        ranges = frame[: sensor.n_rays].astype(np.float64) * sensor.max_range
        angles = sensor.angles + own.heading
        strips = np.empty((sensor.n_rays, 2, 2))  # one two-point strip per ray: the ship, the ray's end
        strips[:, 0] = own.x, own.y
        strips[:, 1, 0] = own.x + ranges * np.cos(angles)
        strips[:, 1, 1] = own.y + ranges * np.sin(angles)
        self.stream.log("obs/rays", rr.LineStrips2D(strips, colors=[_RAY_COLOUR]))


def parallel_env_of(env: gym.Env):
    """The marine_zoo ParallelEnv under a Gymnasium env (``OwnShipEnv``, or what ``gym.make`` returns)."""
    par = getattr(env.unwrapped, "par", None)
    if par is None or not hasattr(par, "world"):
        raise ValueError(f"a marine_zoo Gymnasium env (an OwnShipEnv) is needed, got {env.unwrapped!r}")
    return par


class RecordEpisodes(gym.Wrapper):
    """Records every ``every``-th episode of a marine_zoo Gymnasium env (``OwnShipEnv`` or ``gym.make``'s);
    the arguments are :class:`EpisodeRecorder`'s. Other episodes pass through untouched."""

    def __init__(
        self,
        env: gym.Env,
        recording: Recording,
        every: int = 1,
        first_episode: int = 0,
        source_fn: Callable[[], str] | None = None,
        global_step_fn: Callable[[], int] | None = None,
        label: str = "",
    ) -> None:
        super().__init__(env)
        self.recorder = EpisodeRecorder(
            recording, parallel_env_of(env), every, first_episode, source_fn, global_step_fn, label
        )

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        self.recorder.reset(obs)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.recorder.step(action, obs, reward, info, terminated or truncated)
        return obs, reward, terminated, truncated, info


class RecordParallelEpisodes(BaseParallelWrapper):
    """Records every ``every``-th episode of the marine_zoo PettingZoo ParallelEnv: the scene with every
    ship (learning targets included), and the own ship's observation, action and reward."""

    def __init__(
        self, env, recording: Recording, every: int = 1, first_episode: int = 0, label: str = ""
    ) -> None:
        super().__init__(env)
        if not hasattr(env.unwrapped, "world"):
            raise ValueError(f"a marine_zoo ParallelEnv is needed, got {env.unwrapped!r}")
        self.recorder = EpisodeRecorder(recording, env.unwrapped, every, first_episode, label=label)

    def reset(self, seed: int | None = None, options: dict | None = None):
        observations, infos = self.env.reset(seed=seed, options=options)
        self.recorder.reset(observations[OWN])
        return observations, infos

    def step(self, actions: dict):
        observations, rewards, terminations, truncations, infos = self.env.step(actions)
        if OWN in rewards:  # the own ship was live this step
            done = terminations[OWN] or truncations[OWN]
            self.recorder.step(actions[OWN], observations[OWN], rewards[OWN], infos[OWN], done)
        return observations, rewards, terminations, truncations, infos


def record_episodes(policy, env: gym.Env, episodes: int = 1, seed: int = 0) -> list[str]:
    """Roll ``policy.predict(obs, deterministic=True)`` through ``episodes`` episodes of ``env`` (episode i
    reset with ``seed + i``, as the evaluation protocol does); returns each episode's end event.
    Wrap ``env`` in :class:`RecordEpisodes` to record them."""
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1, got {episodes!r}")
    events = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs, deterministic=True))
            done = terminated or truncated
        events.append(info.get("event") or "terminated")
    return events


def summarize(path: str | Path) -> str:
    """A few lines on what a recording holds: entities, timelines' ranges, episodes and their ends,
    training rows."""
    from rerun.chunk import RrdReader

    entities: set[str] = set()
    ranges: dict[str, list[int]] = {}
    train_rows = 0
    for chunk in RrdReader(Path(path)).stream().to_chunks():
        entities.add(chunk.entity_path)
        table = chunk.to_record_batch()
        for name in chunk.timeline_names:
            values = table.column(name).to_pylist()
            lo, hi = ranges.get(name, [min(values), max(values)])
            ranges[name] = [min(lo, *values), max(hi, *values)]
        if chunk.entity_path == "/train/return":
            train_rows += chunk.num_rows
    ends = [text for _, text, _ in read_text_events(path, "/event")]
    outcomes: dict[str, int] = {}
    for text in ends:
        event = text.split(": ", 1)[1].split(" ", 1)[0]
        outcomes[event] = outcomes.get(event, 0) + 1
    lines = [
        f"{path}: {Path(path).stat().st_size / 1e6:.2f} MB, {len(entities)} entities",
        "timelines: " + ", ".join(f"{k} {lo}..{hi}" for k, (lo, hi) in sorted(ranges.items())),
        f"episodes recorded: {len(ends)}"
        + (f" ({', '.join(f'{k} {n}' for k, n in sorted(outcomes.items()))})" if outcomes else ""),
    ]
    if train_rows:
        lines.append(f"training curves: {train_rows} episodes")
    return "\n".join(lines)


def read_text_events(
    path: str | Path, prefix: str = "", timeline: str = "step"
) -> list[tuple[str, str, dict[str, int]]]:
    """Every ``TextLog`` in a recording under entity paths starting with ``prefix`` (e.g. ``"/curriculum"``),
    as ``(entity_path, text, {timeline: value})``, ordered by ``timeline`` as a viewer's text log lists them
    (events without that timeline come last, in the order they were logged)."""
    from rerun.chunk import RrdReader

    events = []
    for chunk in RrdReader(Path(path)).stream().to_chunks():
        if not chunk.entity_path.startswith(prefix):
            continue
        table = chunk.to_record_batch().to_pydict()
        if "TextLog:text" not in table:
            continue
        for i, text in enumerate(table["TextLog:text"]):
            times = {name: table[name][i] for name in chunk.timeline_names}
            events.append((chunk.entity_path, text[0], times, table["rerun.controls.RowId"][i]))
    # Row ids grow in logging order: they order events logged at the same time.
    events.sort(key=lambda e: (timeline not in e[2], e[2].get(timeline, 0), e[3]))
    return [e[:3] for e in events]
