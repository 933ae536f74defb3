"""One greedy episode from a start scenario, judged by COLREG: what `marine-zoo benchmark imazu`, `benchmark
encounters` and `benchmark seas` play (the own ship's situation with each target, its end, compliance, the
per-rule scores of `marine_zoo.rule_scores` and every ship's track)."""

from __future__ import annotations

from agents.policies import reference_policy
from marine_zoo import OwnShipEnv
from marine_zoo.recording.env_wrappers import RecordEpisodes
from marine_zoo.rule_scores import Track, score_episode


def play(scenario: dict, policy, env_kwargs: dict, seed: int = 0, recording=None, episode: int = 0,
         label: str = "") -> dict:  # fmt: skip
    """One greedy episode of ``scenario`` in ``OwnShipEnv(**env_kwargs)`` reset with ``seed``: ``policy`` is a
    policy (``predict(obs, deterministic=True)``) or a reference policy's name (`reference_policy`, seeded
    with ``seed``); with ``recording`` (a `Recording`), the episode is recorded as ``episode``, ``label``."""
    base = OwnShipEnv(**env_kwargs)
    env = base
    if recording is not None:
        env = RecordEpisodes(base, recording, first_episode=episode, label=label)
    if isinstance(policy, str):
        policy = reference_policy(policy, base, seed=seed)
    obs, _ = env.reset(seed=seed, options={"scenario": scenario})
    ships = base.par.world.ships
    tracks = [[] for _ in ships]  # per ship its [x, y, heading, speed] while in the water

    def record():
        for s, track in zip(ships, tracks):
            if s.alive:
                track.append([s.x, s.y, s.heading, s.speed])
            elif s.index == 0:  # taken out of the water at the end, its speed zeroed: keep the one it sailed
                track.append([s.x, s.y, s.heading, track[-1][3]])

    record()
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.predict(obs, deterministic=True))
        done = terminated or truncated
        record()
    compliance = info["compliance"]
    judged = [t["compliant"] for t in compliance["targets"].values() if t["compliant"] is not None]
    own, *targets = (Track.from_rows(rows, s.radius) for rows, s in zip(tracks, ships))
    rules = score_episode(own, {f"target_{i}": t for i, t in enumerate(targets)})
    return {
        "situations": [t["situation"] for t in compliance["targets"].values()],
        "event": info["event"],
        "steps": info["steps"],
        "min_distance": info["min_distance"],
        "compliant": sum(judged),
        "judged": len(judged),
        "first_manoeuvre": compliance["first_manoeuvre"],
        "compliance": compliance,
        "rule_scores": rules,
        "tracks": tracks,
    }
