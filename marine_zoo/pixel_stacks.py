"""The batched env's ``pixels`` observation: every world's frame drawn by `marine_zoo.raster` (the routine
the single env's fast pipeline draws with) and stacked as the own-ship env stacks it.

A world's background (water, goal band and its circle obstacles) is drawn when the world starts; each
step draws every world's ships onto its background, straight into the next slot of the world's ring of its
last frames, from which the stacks are put together, oldest first. A world that starts anew has its stack
filled with its first frame, as `marine_zoo.own_ship.FrameStack` does, so the batch returns, bit for bit,
the stacks of N own-ship envs from the same placements.
"""

from __future__ import annotations

import numba
import numpy as np
from gymnasium import spaces

from marine_zoo import raster
from marine_zoo.observations.pixels import COLOURS, COS_HALF, PixelsObservation
from marine_zoo.rendering import GRAY_PALETTE


@numba.njit(cache=True, inline="always")
def _frame(i, fresh, ring, head, background, x, y, heading, radius, alive, kx, ky, height, colours, cos_half,
           samples, work):  # fmt: skip
    """World i's new frame, seen by its own ship (column 0), on ``background``, into its ring: a fresh
    world's every slot, any other's next slot. Inlined into the loops below (a call would pass a dozen
    arrays, with their reference counts, per world)."""
    n_stack = ring.shape[1]
    head[i] = n_stack - 1 if fresh else (head[i] + 1) % n_stack
    frame = ring[i, head[i]]
    raster.ships(frame, background, x[i], y[i], heading[i], radius[i], alive[i], 0, kx, ky, height, colours,
                 cos_half, samples, work)  # fmt: skip
    if fresh:
        for f in range(n_stack - 1):
            raster.copy(ring[i, f], frame)


@numba.njit(cache=True, inline="always")
def _stack(i, ring, head, out):
    """World i's stack, oldest frame first, into ``out[i]``."""
    n_stack = ring.shape[1]
    for f in range(n_stack):
        raster.copy(out[i, f], ring[i, (head[i] + 1 + f) % n_stack])


@numba.njit(cache=True)
def _draw(idx, fresh, ring, head, background, base, shared, x, y, heading, radius, alive, kx, ky, height,
          colours, cos_half, samples):  # fmt: skip
    """Worlds ``idx``' new frames (`_frame`). ``shared``: every background is ``base`` (no obstacles), so
    frames start from that one image, which stays in cache, rather than from each world's copy."""
    work = raster.scratch(ring.shape[3], samples)
    for i in idx:
        _frame(i, fresh[i], ring, head, base if shared else background[i], x, y, heading, radius, alive, kx,
               ky, height, colours, cos_half, samples, work)  # fmt: skip


@numba.njit(cache=True)
def _assemble(idx, ring, head, out):
    """Worlds ``idx``' stacks into ``out`` (`_stack`)."""
    for i in idx:
        _stack(i, ring, head, out)


@numba.njit(cache=True)
def _step(started, ring, head, background, base, ox, oy, orad, x, y, heading, radius, alive, kx, ky, height,
          colours, cos_half, samples, out):  # fmt: skip
    """A step of every world in one pass, its stack into ``out``: the ``started`` worlds' backgrounds
    (``base`` and their obstacles), every world's new frame (`_frame`; ``shared`` as in `_draw`) and stack
    (`_stack`). One call a step, and each world's frames are still in cache when its stack is copied."""
    shared = ox.shape[1] == 0
    work = raster.scratch(ring.shape[3], samples)
    for i in range(len(started)):
        if started[i]:  # obstacles in the colour of every object but the own ship, as `start` draws them
            raster.background(background[i], base, ox[i], oy[i], orad[i], kx, ky, height, colours[1], samples)
        _frame(i, started[i], ring, head, base if shared else background[i], x, y, heading, radius, alive, kx,
               ky, height, colours, cos_half, samples, work)  # fmt: skip
        _stack(i, ring, head, out)


class PixelStacks:
    """The frames and stacks of ``num_envs`` worlds of one area (``observation``: the fast pipeline's
    settings; the paper pipeline draws through OpenCV one world at a time, so it is refused). Each world's
    last frames live in a ring, so a step writes one frame per world, not a shifted stack."""

    def __init__(self, observation: PixelsObservation, num_envs: int, n_stack: int, geometry) -> None:
        if observation.pipeline != "fast":
            raise ValueError(
                f"the batched env draws pixels with the 'fast' pipeline only, got pipeline "
                f"{observation.pipeline!r}; use the single env for 'paper'"
            )
        width, height, goal_band = geometry
        n = observation.size
        self.samples = observation.supersample
        self.scale = (n / width, n / height, float(height))
        self.base = observation.painter(width, height, goal_band).water_and_goal().copy()
        self.background = np.zeros((num_envs, n, n), np.uint8)
        self.ring = np.zeros((num_envs, n_stack, n, n), np.uint8)
        self.head = np.zeros(num_envs, np.int64)  # each ring's newest frame
        inner = observation.space
        self.space = spaces.Box(
            np.repeat(inner.low[None], n_stack, axis=0), np.repeat(inner.high[None], n_stack, axis=0),
            dtype=np.uint8,
        )  # fmt: skip
        self._fresh = np.zeros(num_envs, dtype=np.bool_)
        self._every = np.arange(num_envs)

    def observe(self, out: np.ndarray | None = None, idx=None) -> np.ndarray:
        """The stacks (``num_envs``, n_stack, size, size), as a new array or into ``out`` (worlds ``idx``)."""
        out = np.empty(self.ring.shape, np.uint8) if out is None else out
        _assemble(self._every if idx is None else idx, self.ring, self.head, out)
        return out

    def start(self, idx, ships, alive, obstacles) -> None:
        """Worlds ``idx`` have just started: their backgrounds, first frames and filled stacks."""
        raster.backgrounds(idx, self.base, self.background, *obstacles, *self.scale, GRAY_PALETTE["other"],
                           self.samples)  # fmt: skip
        self._fresh[:] = False
        self._fresh[idx] = True
        shared = obstacles[0].shape[1] == 0
        _draw(idx, self._fresh, self.ring, self.head, self.background, self.base, shared, *ships, alive,
              *self.scale, COLOURS, COS_HALF, self.samples)  # fmt: skip

    def step(self, started, ships, alive, obstacles) -> np.ndarray:
        """Every world has stepped, and those of the mask ``started`` have begun anew in it: the new stacks,
        a new array (the caller may keep it; the rings are this object's)."""
        out = np.empty(self.ring.shape, np.uint8)
        _step(started, self.ring, self.head, self.background, self.base, *obstacles, *ships, alive,
              *self.scale, COLOURS, COS_HALF, self.samples, out)  # fmt: skip
        return out
