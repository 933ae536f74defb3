"""The 400 x 400 RGB window in the paper's colours (Figure 4).

Green own ship, red obstacles and target ships, an orange goal band, and a dark slice on each ship
showing its heading. World y points north; image rows point down, so rows are flipped.
"""

from __future__ import annotations

import cv2
import numpy as np

WATER = (255, 255, 255)
GOAL = (255, 165, 0)
OWN_COLOUR = (0, 170, 0)
OTHER_COLOUR = (220, 30, 30)
SLICE_COLOUR = (30, 30, 30)
#: half-angle of the heading slice, degrees
SLICE_HALF_ANGLE = 25
_SHIFT = 4  # sub-pixel drawing: coordinates carry 4 fractional bits
_ONE = 1 << _SHIFT


def draw_ship(img: np.ndarray, x: float, y: float, r: float, heading, colour, slice_colour) -> None:
    """A filled circle, with a dark sector pointing along ``heading`` unless it is None (an obstacle).

    Coordinates are image pixels (rows down), drawn sub-pixel and anti-aliased."""
    c = (int(round(x * _ONE)), int(round(y * _ONE)))
    rr = max(int(round(r * _ONE)), 1)
    cv2.circle(img, c, rr, colour, -1, cv2.LINE_AA, _SHIFT)
    if heading is None:
        return
    angle = -np.degrees(heading)  # image y points down, so angles turn the other way
    cv2.ellipse(
        img, c, (rr, rr), angle, -SLICE_HALF_ANGLE, SLICE_HALF_ANGLE, slice_colour, -1, cv2.LINE_AA, _SHIFT
    )


def render_rgb(world) -> np.ndarray:
    """The window as an (H, W, 3) uint8 array."""
    h, w = int(world.height), int(world.width)
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = WATER
    img[: int(round(world.goal_band))] = GOAL
    for o in world.obstacles:
        draw_ship(img, o.x, h - o.y, o.radius, None, OTHER_COLOUR, SLICE_COLOUR)
    for s in world.live:
        draw_ship(
            img, s.x, h - s.y, s.radius, s.heading, OWN_COLOUR if s.index == 0 else OTHER_COLOUR, SLICE_COLOUR
        )
    return img
