"""Drawing the water area: the 400 x 400 RGB window in the paper's colours, and the canvases behind pixels.

The paper's Figure 4: a green own ship, red obstacles and target ships, an orange goal band, and a dark
slice on each ship showing its heading. One :class:`Painter` draws that scene at any scale, in RGB or in
grayscale (its palette picks which), so the ``render()`` window and both ``pixels`` pipelines share one
drawing routine. World y points north; image rows point down, so rows are flipped.

Coordinates: world point (x, y) lies at continuous image position (x * kx, (H - y) * ky), where pixel
(i, j) covers [j, j + 1) x [i, i + 1); OpenCV puts pixel centres on integers, hence the ``- 0.5``. Shapes
are drawn sub-pixel (``SHIFT`` fractional bits) and anti-aliased. Every disc is an axis-aligned ellipse
with axes (r * kx, r * ky), so a non-square area maps exactly; the heading slice's parametric angles are
then exactly the world's sector.

Polygons and segments are filled by the area they cover, not by OpenCV's anti-aliased fill (which paints
about half a pixel past an edge, so a coastline's long edges came out darker at one drawing size than at
another, and two polygons sharing an edge showed a seam between them): all of them are drawn hard-edged
into one mask of at least ``COVERAGE_SIZE`` pixels across, averaged down to each pixel's covered fraction
and blended over the water once per episode. A segment of radius r is the convex polygon of its sides and
its rounded ends (each end's half circle in ``CAP_POINTS`` corners); one of radius 0 is drawn a pixel wide,
so that it shows.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

#: the paper's colours (RGB)
WATER = (255, 255, 255)
GOAL = (255, 165, 0)
OWN_COLOUR = (40, 230, 40)  # bright, so its gray (152) stands apart from the red ships (83)
OTHER_COLOUR = (230, 20, 20)
SLICE_COLOUR = (20, 20, 20)
#: half-angle of the heading slice, degrees
SLICE_HALF_ANGLE = 25
SHIFT = 4  # sub-pixel drawing: coordinates carry 4 fractional bits
_ONE = 1 << SHIFT
#: corners along each rounded end of a segment obstacle (its half circle)
CAP_POINTS = 9
#: polygons and segments are drawn into a mask at least this many pixels across (a whole multiple of the
#: canvas: 2 x for the 400 px window, 5 x for the 168 px fast canvas)
COVERAGE_SIZE = 800


def to_gray(rgb: tuple[int, int, int]) -> int:
    """The grayscale value OpenCV's RGB -> gray conversion gives a colour (so both pipelines agree)."""
    return int(cv2.cvtColor(np.array([[rgb]], dtype=np.uint8), cv2.COLOR_RGB2GRAY)[0, 0])


#: role -> colour. ``ego`` is the observing ship (the own ship in the render window).
RGB_PALETTE = {"water": WATER, "goal": GOAL, "ego": OWN_COLOUR, "other": OTHER_COLOUR, "slice": SLICE_COLOUR}
GRAY_PALETTE = {role: to_gray(rgb) for role, rgb in RGB_PALETTE.items()}


class Painter:
    """Draws the world onto one preallocated canvas of ``(rows, cols)`` pixels covering the whole area.

    ``set_static(world)`` paints the water, goal band and obstacles into a background once per episode;
    ``paint(world, ego)`` copies the background and draws the ships, the ``ego`` ship last in its own
    colour. The returned canvas is reused by the next call: copy it to keep it.
    """

    def __init__(self, width: float, height: float, goal_band: float, rows: int, cols: int, palette: dict):
        self.height = float(height)
        self.kx, self.ky = cols / float(width), rows / float(height)
        self.palette = palette
        channels = () if isinstance(palette["water"], int) else (3,)
        self.background = np.empty((rows, cols, *channels), dtype=np.uint8)
        self.canvas = np.empty_like(self.background)
        self._colour = {role: _cv_colour(c) for role, c in palette.items()}
        self._water_and_goal = np.empty_like(self.background)
        self._water_and_goal[:] = palette["water"]
        _fill_top_band(self._water_and_goal, goal_band * self.ky, palette["goal"], palette["water"])
        self._static_of = None

    def set_static(self, world) -> None:
        """Paint the parts that do not move during an episode (water, goal band, obstacles)."""
        np.copyto(self.background, self._water_and_goal)
        if world.shapes:
            self.fill_shapes(self.background, world.shapes, self.palette["other"])
        for o in world.circles:
            self._disc(self.background, o.x, o.y, o.radius, self._colour["other"], None)
        self._static_of = world

    def paint(self, world, ego=None) -> np.ndarray:
        """The scene with ``ego`` (a ship, or None) in the ego colour; returns the reused canvas."""
        if world is not self._static_of:  # a new episode's world: its obstacles are not painted yet
            self.set_static(world)
        np.copyto(self.canvas, self.background)
        other, slice_ = self._colour["other"], self._colour["slice"]
        for s in world.live:
            if s is not ego:
                self._disc(self.canvas, s.x, s.y, s.radius, other, s.heading, slice_)
        if ego is not None and ego.alive:
            self._disc(self.canvas, ego.x, ego.y, ego.radius, self._colour["ego"], ego.heading, slice_)
        return self.canvas

    def water_and_goal(self) -> np.ndarray:
        """The canvas of water and goal band alone (the same array each call: copy it to change it)."""
        return self._water_and_goal

    def fill_shapes(self, img, shapes, colour) -> None:
        """Blend ``colour`` over ``img`` by the fraction of each pixel that the polygons and segments
        (`marine_zoo.world.Obstacle`) cover, found on a finer mask (``COVERAGE_SIZE``)."""
        rows, cols = img.shape[:2]
        f = -(-COVERAGE_SIZE // max(rows, cols))  # the whole factor that reaches COVERAGE_SIZE
        mask = np.zeros((rows * f, cols * f), np.uint8)
        for o in shapes:
            if o.kind == "segment" and o.edge_radius == 0.0:
                cv2.line(mask, *(self._pixel(x, y, f) for x, y in o.vertices), 255, f, cv2.LINE_8, SHIFT)
            else:
                corners = np.array([self._pixel(x, y, f) for x, y in _outline(o)], np.int32)
                cv2.fillConvexPoly(mask, corners, 255, cv2.LINE_8, SHIFT)
        cover = cv2.resize(mask, (cols, rows), interpolation=cv2.INTER_AREA)
        img[cover == 255] = colour
        edge = (cover > 0) & (cover < 255)  # blend only the partly covered pixels: few, and it is float work
        alpha = cover[edge].astype(np.float64) / 255.0
        if img.ndim == 3:
            alpha = alpha[:, None]
        img[edge] = np.round(img[edge] * (1.0 - alpha) + np.asarray(colour, np.float64) * alpha)

    def _pixel(self, x: float, y: float, scale: int = 1) -> tuple[int, int]:
        """A world point's sub-pixel position (``SHIFT`` fractional bits, pixel centres on integers) on the
        canvas, or on an image ``scale`` times finer."""
        column = x * self.kx * scale - 0.5
        row = (self.height - y) * self.ky * scale - 0.5
        return round(column * _ONE), round(row * _ONE)

    def _disc(self, img, x, y, r, colour, heading, slice_colour=None) -> None:
        """A filled disc, with a dark sector along ``heading`` unless it is None (an obstacle)."""
        c = self._pixel(x, y)
        axes = (max(round(r * self.kx * _ONE), 1), max(round(r * self.ky * _ONE), 1))
        cv2.ellipse(img, c, axes, 0, 0, 360, colour, -1, cv2.LINE_AA, SHIFT)
        if heading is not None:
            a = -math.degrees(heading)  # image y points down, so angles turn the other way
            half = SLICE_HALF_ANGLE
            cv2.ellipse(img, c, axes, 0, a - half, a + half, slice_colour, -1, cv2.LINE_AA, SHIFT)


def _outline(o) -> np.ndarray:
    """The corners of a polygon obstacle, or of a segment obstacle's rounded outline (world px)."""
    if o.kind == "polygon":
        return np.array(o.vertices)
    ((ax, ay), (bx, by)), r = o.vertices, o.edge_radius
    along = math.atan2(by - ay, bx - ax)
    half = np.linspace(-math.pi / 2, math.pi / 2, CAP_POINTS)
    angles = np.concatenate([along + half, along + math.pi + half])  # round b's end, then a's
    ends = np.repeat([[bx, by], [ax, ay]], CAP_POINTS, axis=0)
    return ends + r * np.stack([np.cos(angles), np.sin(angles)], axis=1)


def _cv_colour(c) -> tuple:
    return (c,) if isinstance(c, int) else tuple(c)


def _fill_top_band(img: np.ndarray, extent: float, colour, water) -> None:
    """Rows [0, extent) in ``colour``; a partly covered last row gets the area-weighted blend."""
    full = int(extent)
    img[:full] = colour
    frac = extent - full
    if frac > 0 and full < img.shape[0]:
        blend = frac * np.asarray(colour, dtype=np.float64) + (1 - frac) * np.asarray(water, dtype=np.float64)
        img[full] = np.round(blend).astype(np.uint8)


def window_painter(world) -> Painter:
    """A painter for the full-resolution RGB window (one image pixel per world px)."""
    rows, cols = round(world.height), round(world.width)
    return Painter(world.width, world.height, world.goal_band, rows, cols, RGB_PALETTE)


class Window:
    """An env's ``render()`` window: one full-resolution painter kept from frame to frame, so the static
    scene is painted once per episode, not once per frame (filling a coastline's polygons by their
    covered area takes milliseconds)."""

    def __init__(self) -> None:
        self._painter: Painter | None = None
        self._geometry = None

    def render(self, world) -> np.ndarray:
        """The window as a fresh (H, W, 3) uint8 array: the own ship green, everything else red."""
        geometry = (world.width, world.height, world.goal_band)
        if geometry != self._geometry:  # a task of another size: a canvas to match
            self._painter, self._geometry = window_painter(world), geometry
        return self._painter.paint(world, world.ships[0]).copy()
