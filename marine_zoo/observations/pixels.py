"""``pixels``: the paper's input, the whole water area as one 84 x 84 uint8 grayscale frame.

The observing ship is drawn in its own intensity (``GRAY_PALETTE["ego"]``), every other ship and
obstacle in another (``"other"``), the goal band in a third, each ship with a dark slice for its heading.

=============  ==============================================================================
pipeline       how the frame is made
=============  ==============================================================================
``fast``       drawn in gray at ``supersample`` times ``size`` (anti-aliased, sub-pixel), then
               averaged down by that integer factor (``INTER_AREA``); ``supersample=1`` draws
               straight at ``size x size``
``paper``      the paper's preprocessing: draw the 400 x 400 RGB window, downsize it with
               ``INTER_AREA``, convert to gray (the resize dominates the cost)
=============  ==============================================================================

The two pipelines agree to within :data:`AGREEMENT` (mean and 99th-percentile absolute pixel difference
over random states of every task; they differ only where anti-aliased edges are sampled differently).
``supersample=2`` is the default because at 84 px a ship is only 2 px in radius and OpenCV's anti-aliased
fill bloats its heading slice; drawing at 168 px and halving costs a few microseconds and brings ``fast``
several times closer to ``paper`` (docs/observations.md has the figures).
"""

from __future__ import annotations

import cv2
import numpy as np
from gymnasium import spaces

from marine_zoo.observations.base import ObservationType, register
from marine_zoo.rendering import GRAY_PALETTE, RGB_PALETTE, Painter
from marine_zoo.validation import check_choice, check_int, check_positive_int

PIPELINES = ("fast", "paper")
#: fast-vs-paper bound, checked by tests/test_observations.py over random states of every task:
#: per frame, mean |difference| <= "mean"; over all pixels of all frames, the 99.9th percentile of
#: |difference| <= "p99.9" (for the default ``supersample=2``; the worst 0.1% are slice and hull edges).
AGREEMENT = {"mean": 0.3, "p99.9": 40.0}
#: the same for frames with polygons and segments (the Coast task, the harbour), checked by
#: tests/test_geometry.py: measured 0.26 on average, 0.30 for the worst of 200 frames, p99.9 34
SHAPE_AGREEMENT = {"mean": 0.35, "p99.9": 40.0}


@register("pixels")
class PixelsObservation(ObservationType):
    OPTIONS = ("pipeline", "size", "supersample")  # supersample: the fast pipeline only

    def __init__(
        self, width: float, height: float, pipeline: str = "fast", size: int = 84, supersample: int = 2
    ) -> None:
        super().__init__(width, height)
        check_choice("pixels pipeline", pipeline, PIPELINES)
        self.size = check_int("size", size, minimum=8)
        self.supersample = check_positive_int("supersample", supersample)
        self.pipeline = pipeline
        self.space = spaces.Box(0, 255, shape=(self.size, self.size), dtype=np.uint8)
        self._painter: Painter | None = None  # built at reset, when the goal band is known

    def reset(self, world) -> None:
        geometry = (world.width, world.height, world.goal_band)
        if self._painter is None or geometry != self._geometry:  # canvases are reused across episodes
            self._geometry, n = geometry, self.size
            if self.pipeline == "fast":
                m = n * self.supersample
                self._painter = Painter(*geometry, m, m, GRAY_PALETTE)
            else:
                self._painter = Painter(*geometry, round(world.height), round(world.width), RGB_PALETTE)
            self._small = np.empty((n, n, *self._painter.canvas.shape[2:]), dtype=np.uint8)
        self._painter.set_static(world)

    def mirror(self, obs: np.ndarray) -> None:
        obs[...] = obs[..., ::-1].copy()  # the frame is north up: the mirror flips its columns

    def observe(self, world, ship) -> np.ndarray:
        if self._painter is None:  # observed before any reset (the env always resets first)
            self.reset(world)
        img = self._painter.paint(world, ship)
        if self.pipeline == "fast" and self.supersample == 1:
            return img.copy()
        cv2.resize(img, (self.size, self.size), dst=self._small, interpolation=cv2.INTER_AREA)
        if self.pipeline == "fast":
            return self._small.copy()
        return cv2.cvtColor(self._small, cv2.COLOR_RGB2GRAY)  # a fresh array
