"""Experience replay: vectors stored flat, pixel frames stored once.

Both buffers are rings of one-step transitions (obs, action, reward, next_obs, terminated, ended),
stored in the order they happened. A terminated transition does not bootstrap, a truncated one does;
``ended`` (terminated or truncated) marks where an episode stops.

n-step returns are built when a batch is sampled, not when it is stored: from a sampled transition t the
ring is read forward for up to n steps, stopping after the first one that ends its episode (or at the
newest transition), so the target is r_t + gamma r_{t+1} + ... + gamma^(k-1) r_{t+k-1} + gamma^k Q(s_{t+k})
with k <= n, and no bootstrap when step t+k-1 terminated. ``Batch.discounts`` carries gamma^k per sample.
Storing one-step transitions keeps the frame buffer's one-frame-per-step layout and makes n a setting of
the sampler alone.

`FrameReplay` keeps each distinct frame of a (C, H, W) uint8 stack once and each transition as C + C
frame ids, so a stack is rebuilt by indexing. When the next stack is the previous one shifted by one
frame (what a frame-stacking wrapper returns), only the new frame is stored; any other stack (the first
of an episode, or an env that does not stack) stores all C frames. A stack therefore never mixes frames
of two episodes. Frames live in their own ring; a transition whose frames are overwritten is dropped.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from gymnasium import spaces

from marine_zoo.validation import check_positive_int


class Batch(NamedTuple):
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray
    discounts: np.ndarray  # gamma^k of each sample's bootstrap (k = the steps its return spans)


class _Ring:
    """The scalar columns and the [tail, head) window of valid transitions (absolute counts)."""

    def __init__(self, capacity: int, batch_size: int, n_step: int = 1, gamma: float = 0.99):
        check_positive_int("n_step", n_step)
        self.capacity = capacity
        self.n_step, self.gamma = n_step, float(gamma)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.terminated = np.zeros(capacity, np.bool_)
        self.ended = np.zeros(capacity, np.bool_)
        self.head = 0  # transitions ever added
        self.tail = 0  # absolute index of the oldest transition still held
        # sample() fills these in place: one update must not allocate what the next one reuses
        self._slots = np.zeros(batch_size, np.int64)
        self._actions = np.zeros(batch_size, np.int64)
        self._rewards = np.zeros(batch_size, np.float32)
        self._terminated = np.zeros(batch_size, np.bool_)
        self._discounts = np.zeros(batch_size, np.float32)
        self._open = np.zeros(batch_size, np.bool_)  # n-step: the return has not hit an episode end yet
        self._step = np.zeros(batch_size, np.int64)
        self._ended = np.zeros(batch_size, np.bool_)

    def __len__(self) -> int:
        return self.head - self.tail

    def _push(self, action: int, reward: float, terminated: bool, truncated: bool) -> int:
        if len(self) == self.capacity:
            self.tail += 1
        slot = self.head % self.capacity
        self.actions[slot] = action
        self.rewards[slot] = reward
        self.terminated[slot] = terminated
        self.ended[slot] = terminated or truncated
        self.head += 1
        return slot

    def _sample_slots(self, batch_size: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Draw transitions; fill actions, n-step rewards, terminated and discounts in place.

        Returns (slots of the sampled transitions, slots whose next_obs is the bootstrap state).
        """
        if len(self) == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if batch_size != len(self._slots):
            raise ValueError(f"this buffer samples batches of {len(self._slots)}, got {batch_size}")
        slots = self._slots
        slots[:] = rng.integers(0, len(self), batch_size)
        slots += self.tail
        slots %= self.capacity
        np.take(self.actions, slots, out=self._actions)
        np.take(self.rewards, slots, out=self._rewards)
        np.take(self.terminated, slots, out=self._terminated)
        if self.n_step == 1:
            self._discounts.fill(self.gamma)
            return slots, slots
        return slots, self._extend(slots)

    def _extend(self, slots: np.ndarray) -> np.ndarray:
        """Add up to n - 1 later rewards to each sampled one; return the slots of the last steps used."""
        last, step, open_, ended = slots.copy(), self._step, self._open, self._ended
        np.take(self.ended, slots, out=open_)
        np.logical_not(open_, out=open_)
        newest = (self.head - 1) % self.capacity
        open_ &= slots != newest
        self._discounts.fill(self.gamma)
        for j in range(1, self.n_step):
            if not open_.any():
                break
            np.add(last, 1, out=step)
            step %= self.capacity
            np.copyto(last, step, where=open_)
            self._rewards[open_] += self.gamma**j * self.rewards[step[open_]]
            self._discounts[open_] *= self.gamma
            np.take(self.terminated, last, out=ended)
            np.copyto(self._terminated, ended, where=open_)
            np.take(self.ended, last, out=ended)
            open_ &= ~ended & (last != newest)
        return last

    def _columns(self) -> dict:
        n = min(self.head, self.capacity)  # slots ever written; the rest are still zeros
        return {
            "head": self.head,
            "tail": self.tail,
            "actions": torch.from_numpy(self.actions[:n].copy()),
            "rewards": torch.from_numpy(self.rewards[:n].copy()),
            "terminated": torch.from_numpy(self.terminated[:n].copy()),
            "ended": torch.from_numpy(self.ended[:n].copy()),
        }

    def _load_columns(self, state: dict) -> None:
        self.head, self.tail = int(state["head"]), int(state["tail"])
        for name in ("actions", "rewards", "terminated", "ended"):
            values = state[name].numpy()
            getattr(self, name)[: len(values)] = values

    def _batch(self) -> Batch:
        return Batch(
            self._obs,
            self._actions,
            self._rewards,
            self._next_obs,
            self._terminated,
            self._discounts,
        )

    @property
    def nbytes(self) -> int:
        """Bytes held by the buffer's arrays (allocated up front, so this is its full size)."""
        return sum(a.nbytes for a in vars(self).values() if isinstance(a, np.ndarray))


class VectorReplay(_Ring):
    def __init__(
        self, obs_shape: tuple[int, ...], capacity: int, batch_size: int, dtype=np.float32, **n_step_kwargs
    ):
        super().__init__(capacity, batch_size, **n_step_kwargs)
        self.obs = np.zeros((capacity, *obs_shape), dtype)
        self.next_obs = np.zeros((capacity, *obs_shape), dtype)
        self._obs = np.zeros((batch_size, *obs_shape), dtype)
        self._next_obs = np.zeros((batch_size, *obs_shape), dtype)

    def add(self, obs, action: int, reward: float, next_obs, terminated: bool, truncated: bool) -> None:
        slot = self._push(action, reward, terminated, truncated)
        self.obs[slot] = obs
        self.next_obs[slot] = next_obs

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """A batch of arrays that the next call overwrites (copy them to keep them)."""
        slots, last = self._sample_slots(batch_size, rng)
        np.take(self.obs, slots, axis=0, out=self._obs)
        np.take(self.next_obs, last, axis=0, out=self._next_obs)
        return self._batch()

    def relink(self, obs: np.ndarray) -> None:
        """Nothing to do: vectors are stored whole (the same call as FrameReplay's)."""

    def state_dict(self) -> dict:
        n = min(self.head, self.capacity)
        return self._columns() | {
            "obs": torch.from_numpy(self.obs[:n].copy()),
            "next_obs": torch.from_numpy(self.next_obs[:n].copy()),
        }

    def load_state_dict(self, state: dict) -> None:
        self._load_columns(state)
        n = len(state["obs"])
        self.obs[:n] = state["obs"].numpy()
        self.next_obs[:n] = state["next_obs"].numpy()


class FrameReplay(_Ring):
    def __init__(self, obs_shape: tuple[int, int, int], capacity: int, batch_size: int, **n_step_kwargs):
        super().__init__(capacity, batch_size, **n_step_kwargs)
        c, h, w = obs_shape
        # Room for one new frame per transition, plus 1/16 spare for the C frames of each episode start;
        # with episodes of >= ~50 steps the buffer still holds `capacity` transitions.
        self.frame_capacity = capacity + capacity // 16 + 2 * c
        self.frames = np.zeros((self.frame_capacity, h, w), np.uint8)
        self.obs_ids = np.zeros((capacity, c), np.int64)  # absolute frame counts
        self.next_ids = np.zeros((capacity, c), np.int64)
        self.n_frames = 0  # frames ever written
        self._last_next = None  # the previous next_obs object and its frame ids
        self._last_next_ids = np.zeros(c, np.int64)
        self._obs = np.zeros((batch_size, c, h, w), np.uint8)
        self._next_obs = np.zeros((batch_size, c, h, w), np.uint8)
        self._ids = np.zeros((batch_size, c), np.int64)

    def _write_frame(self, frame: np.ndarray) -> int:
        frame_id = self.n_frames
        overwritten = frame_id - self.frame_capacity
        # ids grow along the ring, so the transitions that lose a frame are the oldest ones
        while len(self) and self.obs_ids[self.tail % self.capacity, 0] <= overwritten:
            self.tail += 1
        self.frames[frame_id % self.frame_capacity] = frame
        self.n_frames += 1
        return frame_id

    def add(self, obs, action: int, reward: float, next_obs, terminated: bool, truncated: bool) -> None:
        last = self._last_next
        # the env's previous next_obs: its frames are stored already (a batched env's episodes arrive whole,
        # each step's stack a copy, so compare by value where the object differs)
        if last is not None and (obs is last or np.array_equal(obs, last)):
            obs_ids = self._last_next_ids.copy()
        else:
            obs_ids = np.array([self._write_frame(f) for f in obs], np.int64)
        if np.array_equal(next_obs[:-1], obs[1:]):
            next_ids = np.append(obs_ids[1:], self._write_frame(next_obs[-1]))
        else:
            next_ids = np.array([self._write_frame(f) for f in next_obs], np.int64)
        slot = self._push(action, reward, terminated, truncated)
        self.obs_ids[slot] = obs_ids
        self.next_ids[slot] = next_ids
        self._last_next, self._last_next_ids[:] = next_obs, next_ids

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """A batch of arrays that the next call overwrites (copy them to keep them)."""
        slots, last = self._sample_slots(batch_size, rng)
        for ids, at, out in ((self.obs_ids, slots, self._obs), (self.next_ids, last, self._next_obs)):
            np.take(ids, at, axis=0, out=self._ids)
            self._ids %= self.frame_capacity
            np.take(self.frames, self._ids.ravel(), axis=0, out=out.reshape(-1, *self.frames.shape[1:]))
        return self._batch()

    def relink(self, obs: np.ndarray) -> None:
        """After a load: mark ``obs`` (the env's current stack) as the last next_obs, if it is, so the
        next add reuses its frames exactly as an uninterrupted run would."""
        if self.head and np.array_equal(obs, self.frames[self._last_next_ids % self.frame_capacity]):
            self._last_next = obs

    def state_dict(self) -> dict:
        n = min(self.head, self.capacity)
        f = min(self.n_frames, self.frame_capacity)
        return self._columns() | {
            "n_frames": self.n_frames,
            "frames": torch.from_numpy(self.frames[:f].copy()),
            "obs_ids": torch.from_numpy(self.obs_ids[:n].copy()),
            "next_ids": torch.from_numpy(self.next_ids[:n].copy()),
            "last_next_ids": torch.from_numpy(self._last_next_ids.copy()),
        }

    def load_state_dict(self, state: dict) -> None:
        self._load_columns(state)
        self.n_frames = int(state["n_frames"])
        for name in ("frames", "obs_ids", "next_ids"):
            values = state[name].numpy()
            getattr(self, name)[: len(values)] = values
        self._last_next_ids[:] = state["last_next_ids"].numpy()
        self._last_next = None  # until relink() names the env's current stack


def make_replay(
    observation_space: spaces.Box, capacity: int, batch_size: int, **options
) -> VectorReplay | FrameReplay:
    """A frame buffer for uint8 (C, H, W) observations, a flat one otherwise. ``options``: ``n_step``,
    ``gamma``."""
    shape = observation_space.shape
    if observation_space.dtype == np.uint8 and len(shape) == 3:
        return FrameReplay(shape, capacity, batch_size, **options)
    return VectorReplay(shape, capacity, batch_size, **options)
