"""Compiled drawing of the ``pixels`` observation's ships and circle obstacles (the ``fast`` pipeline).

One routine draws every disc, in the single env (`marine_zoo.observations.pixels`, one world) and in the
batched env (`marine_zoo.pixel_stacks`, every world in one call), so both give the same bytes from the same
state. A pixel's new gray is the area-weighted mix of what was there, the disc's colour and, inside the
heading slice, the slice's colour, with the areas counted on ``samples x samples`` points per pixel::

    value = (old * (S - n_disc) + colour * (n_disc - n_slice) + slice * n_slice + S // 2) // S

with S = samples^2 and the counts n of those points inside the disc and inside the disc's slice. Integer
arithmetic: the result is exact, with no rounding that could differ between the two envs.

Coordinates are the rendering module's: world point (x, y) lies at image position (x * kx, (H - y) * ky),
pixel (i, j) covering rows [i, i + 1) and columns [j, j + 1). The slice is the sector of half-angle
`marine_zoo.rendering.SLICE_HALF_ANGLE` about the heading (counter-clockwise from east, world frame).

Most pixels a disc touches are settled without testing their points one by one: a pixel whose points all
lie inside the disc (outside it) has n_disc = S (0), and one whose points all lie clear of the slice has
n_slice = 0. These tests bound the points' offsets from the centre by the rectangle from a pixel's first
to its last point, computed with the very float operations that place the points (rounding is monotone, so
every point lies in that rectangle), and keep a margin (`MARGIN`) far above float rounding: a pixel they
cannot settle has its points counted, so the counts are those of the point-by-point definition above.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: the whole-pixel tests' relative margin: far above float rounding, in them and in the point tests (1e-16
#: relative; 1e-8 in the slice test of a slice of almost no width)
MARGIN = 1e-6
#: the ``pixels`` observation's default ``supersample`` (`disc` compiles its point loops for it)
DEFAULT_SAMPLES = 4


@numba.njit(cache=True)
def scratch(cols, samples):
    """The working space `disc` and `ships` take for images ``cols`` pixels wide: per column of a disc's
    box, its points' x offsets times cos(heading), their squares, and the column's part in the pixel tests."""
    return np.empty((3, cols, max(samples, 6)))


@intrinsic
def copy(typingctx, dst, src):
    """``dst[:] = src`` for two C-contiguous arrays of one shape and dtype, as one ``memcpy`` (LLVM's
    intrinsic, so the compiled callers stay cacheable): numba's slice assignment is over twenty times
    slower, a loop over the flat views a third slower (the batched env copies 35 KB a world a step)."""
    arrays = (dst, src)
    if not all(isinstance(a, types.Array) and a.layout == "C" and a.dtype == dst.dtype for a in arrays):
        return None  # not C-contiguous arrays of one dtype: numba reports no matching signature

    def codegen(context, builder, signature, args):
        to, of = (
            context.make_array(t)(context, builder, a) for t, a in zip(signature.args, args, strict=True)
        )
        itemsize = context.get_abi_sizeof(context.get_data_type(dst.dtype))
        cgutils.raw_memcpy(builder, to.data, of.data, to.nitems, itemsize)

    return types.void(dst, src), codegen


@numba.njit(cache=True)
def _extent(lo, hi):
    """The least and the most |v| over v in [lo, hi]."""
    if lo <= 0.0 <= hi:
        return 0.0, max(-lo, hi)
    return min(abs(lo), abs(hi)), max(abs(lo), abs(hi))


@numba.njit(cache=True)
def disc(img, kx, ky, height, x, y, r, colour, heading, slice_colour, cos_half, samples, work):
    """Draw a disc of world radius ``r`` at world (x, y) into the 2-D uint8 ``img``; with ``heading``
    finite, its slice in ``slice_colour`` (an obstacle passes ``nan``). ``work``: `scratch`."""
    if samples == DEFAULT_SAMPLES:  # a constant here: the compiler unrolls the point loops (a quarter faster)
        _disc(img, kx, ky, height, x, y, r, colour, heading, slice_colour, cos_half, DEFAULT_SAMPLES, work)
    else:
        _disc(img, kx, ky, height, x, y, r, colour, heading, slice_colour, cos_half, samples, work)


@numba.njit(cache=True)
def _disc(img, kx, ky, height, x, y, r, colour, heading, slice_colour, cos_half, samples, work):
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
    last_x, last_y = (samples - 1) * wx, (samples - 1) * wy  # a pixel's first point to its last
    inner, outer = r2 * (1.0 - MARGIN), r2 * (1.0 + MARGIN)
    # The slice is {along >= 0, |perp| <= t along} (along / perp: the offset's components along the heading
    # and to its left): a rectangle misses it when it lies behind the centre or past one of its two edges.
    sides = 1e-4 < c2 <= 1.0  # else only the behind test (t would be huge, or the slice empty)
    t = math.sqrt(1.0 - c2) / math.sqrt(c2) if sides else 0.0
    along_x, square_x, column = work[0], work[1], work[2]
    for j in range(j1 - j0):
        dx0 = (j0 + j + 0.5 * step - cc) / kx
        for b in range(samples):
            dx = dx0 + b * wx
            along_x[j, b], square_x[j, b] = dx * ch, dx * dx
        near, far = _extent(dx0, dx0 + last_x)
        column[j, 0], column[j, 1], column[j, 2] = near * near, far * far, far
        if sliced:  # these terms are linear in the offset: over the rectangle, at its corners
            a0, a1, p0, p1 = dx0 * ch, (dx0 + last_x) * ch, -dx0 * sh, -(dx0 + last_x) * sh
            column[j, 3] = max(a0, a1)
            column[j, 4] = min(p0 - t * a0, p1 - t * a1)
            column[j, 5] = min(-p0 - t * a0, -p1 - t * a1)
    for i in range(i0, i1):
        dy0 = (cr - i - 0.5 * step) / ky  # world frame: y points north, rows down
        near_y, far_y = _extent(dy0 - last_y, dy0)
        near_y2, far_y2 = near_y * near_y, far_y * far_y
        a0, a1, p0, p1 = dy0 * sh, (dy0 - last_y) * sh, dy0 * ch, (dy0 - last_y) * ch
        ahead, left, right = max(a0, a1), min(p0 - t * a0, p1 - t * a1), min(-p0 - t * a0, -p1 - t * a1)
        for j in range(j1 - j0):
            if column[j, 0] + near_y2 > outer:
                continue  # every point outside the disc
            cut = sliced
            if sliced:
                m = MARGIN * (column[j, 2] + far_y)
                behind = column[j, 3] + ahead < -m
                past = sides and (column[j, 4] + left > m or column[j, 5] + right > m)
                cut = not (behind or past)
            if not cut and column[j, 1] + far_y2 < inner:
                n_disc, n_slice = total, 0  # every point inside the disc, none in the slice
            else:
                n_disc, n_slice = 0, 0
                for a in range(samples):
                    dy = dy0 - a * wy
                    dy2 = dy * dy
                    if cut:
                        along_y = dy * sh
                        for b in range(samples):
                            d2 = square_x[j, b] + dy2
                            along = along_x[j, b] + along_y
                            inside = d2 <= r2
                            n_disc += inside
                            # inside the slice: cos(angle to the heading) >= cos_half, squared (no root)
                            n_slice += inside & (along >= 0.0) & (along * along >= c2 * d2)
                    else:
                        for b in range(samples):
                            n_disc += square_x[j, b] + dy2 <= r2
            if n_disc:
                old = np.int64(img[i, j0 + j])
                mixed = old * (total - n_disc) + colour * (n_disc - n_slice) + slice_colour * n_slice
                img[i, j0 + j] = (mixed + total // 2) // total


@numba.njit(cache=True)
def ships(img, background, x, y, heading, radius, alive, ego, kx, ky, height, colours, cos_half, samples,
          work):  # fmt: skip
    """One world's frame: ``background``, every live ship but ``ego`` in ``colours[1]`` (in index order),
    then ``ego`` (an index, or -1 for none) in ``colours[0]`` if it is alive; each with its slice in
    ``colours[2]``. ``work``: `scratch`."""
    copy(img, background)
    for k in range(len(x)):
        if alive[k] and k != ego:
            disc(img, kx, ky, height, x[k], y[k], radius[k], colours[1], heading[k], colours[2], cos_half,
                 samples, work)  # fmt: skip
    if ego >= 0 and alive[ego]:
        disc(img, kx, ky, height, x[ego], y[ego], radius[ego], colours[0], heading[ego], colours[2], cos_half,
             samples, work)  # fmt: skip


@numba.njit(cache=True)
def obstacles(img, ox, oy, orad, kx, ky, height, colour, samples):
    """Circle obstacles (no slice) onto ``img``: a background, drawn once per episode."""
    work = scratch(img.shape[1], samples)
    for k in range(len(ox)):
        disc(img, kx, ky, height, ox[k], oy[k], orad[k], colour, np.nan, colour, 1.0, samples, work)


@numba.njit(cache=True)
def background(img, base, ox, oy, orad, kx, ky, height, colour, samples):
    """One world's background into ``img``: ``base`` (water and goal band) and its obstacles."""
    copy(img, base)
    obstacles(img, ox, oy, orad, kx, ky, height, colour, samples)


@numba.njit(cache=True)
def backgrounds(idx, base, out, ox, oy, orad, kx, ky, height, colour, samples):
    """Worlds ``idx``' backgrounds (``out[i]``, `background`)."""
    for i in idx:
        background(out[i], base, ox[i], oy[i], orad[i], kx, ky, height, colour, samples)
