"""Compiled drawing of the ``pixels`` observation's ships and circle obstacles (the ``fast`` pipeline).

One routine draws every disc, in the single env (`marine_zoo.observations.pixels`, one world) and in the
batched env (`marine_zoo.vector`, every world in one call), so both give the same bytes from the same
state. A pixel's new gray is the area-weighted mix of what was there, the disc's colour and, inside the
heading slice, the slice's colour, with the areas counted on ``samples x samples`` points per pixel::

    value = (old * (S - n_disc) + colour * (n_disc - n_slice) + slice * n_slice + S // 2) // S

with S = samples^2 and the counts n of those points inside the disc and inside the disc's slice. Integer
arithmetic: the result is exact, with no rounding that could differ between the two envs.

Coordinates are the rendering module's: world point (x, y) lies at image position (x * kx, (H - y) * ky),
pixel (i, j) covering rows [i, i + 1) and columns [j, j + 1). The slice is the sector of half-angle
`marine_zoo.rendering.SLICE_HALF_ANGLE` about the heading (counter-clockwise from east, world frame).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def copy(dst, src):
    """``dst[:] = src`` for two images (numba's slice assignment of 2-D arrays is ten times slower)."""
    for i in range(dst.shape[0]):
        for j in range(dst.shape[1]):
            dst[i, j] = src[i, j]


@numba.njit(cache=True)
def disc(img, kx, ky, height, x, y, r, colour, heading, slice_colour, cos_half, samples):
    """Draw a disc of world radius ``r`` at world (x, y) into the 2-D uint8 ``img``; with ``heading``
    finite, its slice in ``slice_colour`` (an obstacle passes ``nan``)."""
    rows, cols = img.shape
    cc, cr = x * kx, (height - y) * ky  # the centre in image coordinates
    j0, j1 = max(int(math.floor(cc - r * kx)), 0), min(int(math.ceil(cc + r * kx)), cols)
    i0, i1 = max(int(math.floor(cr - r * ky)), 0), min(int(math.ceil(cr + r * ky)), rows)
    total = samples * samples
    step = 1.0 / samples
    r2 = r * r
    c2 = cos_half * cos_half
    sliced = not math.isnan(heading)
    ch, sh = (math.cos(heading), math.sin(heading)) if sliced else (0.0, 0.0)
    wx, wy = step / kx, step / ky  # one sample's width in world px
    for i in range(i0, i1):
        dy0 = (cr - i - 0.5 * step) / ky  # world frame: y points north, rows down
        for j in range(j0, j1):
            dx0 = (j + 0.5 * step - cc) / kx
            n_disc = 0
            n_slice = 0
            for a in range(samples):
                dy = dy0 - a * wy
                for b in range(samples):
                    dx = dx0 + b * wx
                    d2 = dx * dx + dy * dy
                    if d2 <= r2:
                        n_disc += 1
                        # inside the slice: cos(angle to the heading) >= cos_half, squared (no root)
                        along = dx * ch + dy * sh
                        if sliced and along >= 0.0 and along * along >= c2 * d2:
                            n_slice += 1
            if n_disc:
                old = np.int64(img[i, j])
                mixed = old * (total - n_disc) + colour * (n_disc - n_slice) + slice_colour * n_slice
                img[i, j] = (mixed + total // 2) // total


@numba.njit(cache=True)
def ships(img, background, x, y, heading, radius, alive, ego, kx, ky, height, colours, cos_half, samples):
    """One world's frame: ``background``, every live ship but ``ego`` in ``colours[1]`` (in index order),
    then ``ego`` (an index, or -1 for none) in ``colours[0]`` if it is alive; each with its slice in
    ``colours[2]``."""
    copy(img, background)
    for k in range(len(x)):
        if alive[k] and k != ego:
            disc(img, kx, ky, height, x[k], y[k], radius[k], colours[1], heading[k], colours[2], cos_half,
                 samples)  # fmt: skip
    if ego >= 0 and alive[ego]:
        disc(img, kx, ky, height, x[ego], y[ego], radius[ego], colours[0], heading[ego], colours[2], cos_half,
             samples)  # fmt: skip


@numba.njit(cache=True)
def obstacles(img, ox, oy, orad, kx, ky, height, colour, samples):
    """Circle obstacles (no slice) onto ``img``: a background, drawn once per episode."""
    for k in range(len(ox)):
        disc(img, kx, ky, height, ox[k], oy[k], orad[k], colour, np.nan, colour, 1.0, samples)


@numba.njit(cache=True)
def backgrounds(idx, base, out, ox, oy, orad, kx, ky, height, colour, samples):
    """Worlds ``idx``' backgrounds (``out[i]``): ``base`` (water and goal band) and their obstacles."""
    for i in idx:
        copy(out[i], base)
        obstacles(out[i], ox[i], oy[i], orad[i], kx, ky, height, colour, samples)


@numba.njit(cache=True)
def frames(idx, out, background, x, y, heading, radius, alive, kx, ky, height, colours, cos_half, samples):
    """Worlds ``idx``' frames (``out[i]``), each seen by its own ship (column 0, the ego)."""
    for i in idx:
        ships(out[i], background[i], x[i], y[i], heading[i], radius[i], alive[i], 0, kx, ky, height, colours,
              cos_half, samples)  # fmt: skip
