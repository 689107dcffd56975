"""Clamped multilinear interpolation on rectilinear grids, scalar and vectorised.

The scalar path (`Bilinear.at`, `Trilinear.at`) works on Python floats and lists so the
1 Hz loop pays no numpy call overhead; the vectorised path (`at_many`) uses numpy for
whole profiles. Both apply the same formula, so they agree to rounding.

Outside the grid the value is clamped to the edge (never NaN, never extrapolated) and the
caller is told which axis was left, so an estimator sees a continuous function and the
result can still be flagged.
"""

from __future__ import annotations

from bisect import bisect_right

import numpy as np
from numpy.typing import ArrayLike, NDArray


def _locate(axis: list[float], x: float) -> tuple[int, float, bool]:
    """Cell index and fraction of `x` on a strictly increasing axis; clamped, with an outside flag."""
    if x <= axis[0]:
        return 0, 0.0, x < axis[0]
    if x >= axis[-1]:
        return len(axis) - 2, 1.0, x > axis[-1]
    i = bisect_right(axis, x) - 1
    return i, (x - axis[i]) / (axis[i + 1] - axis[i]), False


def _locate_many(axis: NDArray[np.float64], x: NDArray[np.float64]):
    """Vectorised `_locate`: indices, fractions and outside-the-grid mask."""
    outside = (x < axis[0]) | (x > axis[-1])
    xc = np.clip(x, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, xc, side="right") - 1, 0, len(axis) - 2)
    frac = (xc - axis[i]) / (axis[i + 1] - axis[i])
    return i, frac, outside


class Bilinear:
    """K values interpolated bilinearly over axes (x, y); `values` has shape (nx, ny, K).

    An axis of length 1 is allowed (the value is constant along it).
    """

    def __init__(self, x: ArrayLike, y: ArrayLike, values: NDArray[np.float64]):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        v = np.asarray(values, dtype=float)
        # Pad length-1 axes to two equal points so one code path serves all shapes.
        if len(self.x) == 1:
            self.x = np.array([self.x[0], self.x[0] + 1.0])
            v = np.concatenate([v, v], axis=0)
        if len(self.y) == 1:
            self.y = np.array([self.y[0], self.y[0] + 1.0])
            v = np.concatenate([v, v], axis=1)
        self.values = v
        self.k = v.shape[2]
        self._x = self.x.tolist()
        self._y = self.y.tolist()
        # Per cell, the four corner rows zipped per output: ((v00, v01, v10, v11), ...).
        nx, ny = len(self._x), len(self._y)
        v = v.tolist()  # Python floats: numpy scalars are slow in scalar arithmetic
        self._cells = [
            [
                tuple(zip(v[i][j], v[i][j + 1], v[i + 1][j], v[i + 1][j + 1], strict=True))
                for j in range(ny - 1)
            ]
            for i in range(nx - 1)
        ]

    def at(self, x: float, y: float) -> tuple[list[float], bool, bool]:
        """Values at (x, y), and whether x and y were outside the grid (clamped)."""
        xs, ys = self._x, self._y
        # `_locate` inlined for both axes: this is the 1 Hz loop's hottest line.
        if x <= xs[0]:
            i, u, ox = 0, 0.0, x < xs[0]
        elif x >= xs[-1]:
            i, u, ox = len(xs) - 2, 1.0, x > xs[-1]
        else:
            i = bisect_right(xs, x) - 1
            u, ox = (x - xs[i]) / (xs[i + 1] - xs[i]), False
        if y <= ys[0]:
            j, w, oy = 0, 0.0, y < ys[0]
        elif y >= ys[-1]:
            j, w, oy = len(ys) - 2, 1.0, y > ys[-1]
        else:
            j = bisect_right(ys, y) - 1
            w, oy = (y - ys[j]) / (ys[j + 1] - ys[j]), False
        w11 = u * w
        w10 = u - w11
        w01 = w - w11
        w00 = 1.0 - u - w01
        return (
            [w00 * a + w01 * b + w10 * c + w11 * d for a, b, c, d in self._cells[i][j]],
            ox,
            oy,
        )

    def at_many_one_y(self, x: NDArray[np.float64], y: float) -> NDArray[np.float64]:
        """First value (K = 0) at an array of x and one y, clamped: the column interpolated
        to y, then numpy.interp along x (the bilinear formula, with y located once)."""
        ys = self._y
        if y <= ys[0]:
            col = self.values[:, 0, 0]
        elif y >= ys[-1]:
            col = self.values[:, -1, 0]
        else:
            j = bisect_right(ys, y) - 1
            w = (y - ys[j]) / (ys[j + 1] - ys[j])
            col = self.values[:, j, 0] * (1.0 - w) + self.values[:, j + 1, 0] * w
        return np.interp(x, self.x, col)

    def at_many(self, x: NDArray[np.float64], y: NDArray[np.float64]):
        """Values (N, K) at arrays x, y, and the two outside-the-grid masks."""
        i, u, ox = _locate_many(self.x, np.asarray(x, dtype=float))
        j, w, oy = _locate_many(self.y, np.asarray(y, dtype=float))
        v = self.values
        w11 = (u * w)[:, None]
        w10 = u[:, None] - w11
        w01 = w[:, None] - w11
        w00 = 1.0 - u[:, None] - w01
        out = w00 * v[i, j] + w01 * v[i, j + 1] + w10 * v[i + 1, j] + w11 * v[i + 1, j + 1]
        return out, ox, oy


class Trilinear:
    """K values interpolated trilinearly over axes (x, y, z); `values` has shape (nx, ny, nz, K)."""

    def __init__(
        self,
        x: ArrayLike,
        y: ArrayLike,
        z: ArrayLike,
        values: NDArray[np.float64],
    ):
        v = np.asarray(values, dtype=float)
        zs = np.asarray(z, dtype=float)
        if len(zs) == 1:
            zs = np.array([zs[0], zs[0] + 1.0])
            v = np.concatenate([v, v], axis=2)
        self.z = zs
        self._z = zs.tolist()
        # One bilinear interpolator per z level; z is then interpolated linearly.
        self._planes = [Bilinear(x, y, v[:, :, m, :]) for m in range(len(zs))]
        self.x, self.y = self._planes[0].x, self._planes[0].y
        self.k = v.shape[3]

    def at(self, x: float, y: float, z: float) -> tuple[list[float], bool, bool, bool]:
        """Values at (x, y, z), and whether each coordinate was outside the grid."""
        m, f, oz = _locate(self._z, z)
        lo, ox, oy = self._planes[m].at(x, y)
        hi, _, _ = self._planes[m + 1].at(x, y)
        g = 1.0 - f
        return [g * a + f * b for a, b in zip(lo, hi, strict=True)], ox, oy, oz

    def at_many(self, x: NDArray[np.float64], y: NDArray[np.float64], z: NDArray[np.float64]):
        """Values (N, K) at arrays x, y, z, and the three outside-the-grid masks."""
        m, f, oz = _locate_many(self.z, np.asarray(z, dtype=float))
        out = np.empty((len(m), self.k))
        ox = np.zeros(len(m), dtype=bool)
        oy = np.zeros(len(m), dtype=bool)
        for level in np.unique(m):
            sel = m == level
            lo, ox_l, oy_l = self._planes[level].at_many(np.asarray(x)[sel], np.asarray(y)[sel])
            hi, _, _ = self._planes[level + 1].at_many(np.asarray(x)[sel], np.asarray(y)[sel])
            fs = f[sel][:, None]
            out[sel] = (1.0 - fs) * lo + fs * hi
            ox[sel], oy[sel] = ox_l, oy_l
        return out, ox, oy, oz
