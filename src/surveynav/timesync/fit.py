"""Exact lines over a sliding window of integer points: least squares, or the lower envelope.

The clock model fits ``offset(ticks) = ref_ns - ticks_ns`` as a straight line of ``ticks_ns``.
Both are integer nanoseconds, so the sums of the normal equations are kept as Python ints and the
fitted line is the exact rational ``y(x) = (A + B x) / D``; only the final division rounds, once,
to the nanosecond. Nothing is lost to float64, whose 53 bits cannot hold the 61 bits of a GPS time
in ns (STYLE habit 12, gpsd: "you cannot do PPS math with doubles").

Running sums make adding and dropping a point O(1), which matters at a 200 Hz sample clock. The
sums are taken relative to an origin that is moved to the oldest point once per window length,
which keeps the integers small without changing any result.

:class:`LowerEnvelopeFit` is for points whose errors have one sign: a sample's arrival at the host
can be late (a busy loop, a stall, USB polling) but never early, so the line that matters runs
under the points, not through them.
"""

from __future__ import annotations

import math
from collections import deque
from itertools import islice

from .gpstime import div_round


class LineFit:
    """Least-squares fit of ``y = a + b (x - x0)`` over the points in a sliding window.

    Parameters
    ----------
    fit_slope : bool
        False fits the mean only (``b = 0``); kept to show, in tests, what a model without a
        drift term does.
    """

    def __init__(self, fit_slope: bool = True) -> None:
        self.fit_slope = fit_slope
        self._points: deque[tuple[int, int]] = deque()
        self.clear()

    # -- window --------------------------------------------------------------------------------
    def clear(self) -> None:
        """Forget every point."""
        self._points.clear()
        self._x0 = self._y0 = 0
        self._n = self._sx = self._sy = self._sxx = self._sxy = self._syy = 0
        self._since_rebase = 0

    def __len__(self) -> int:
        return self._n

    @property
    def first_x(self) -> int:
        return self._points[0][0]

    @property
    def last_x(self) -> int:
        return self._points[-1][0]

    def add(self, x: int, y: int) -> None:
        """Append a point (x in ns, y in ns)."""
        if self._n == 0:
            self._x0, self._y0 = x, y
        self._points.append((x, y))
        self._accumulate(x - self._x0, y - self._y0, +1)
        self._since_rebase += 1
        if self._since_rebase > max(16, self._n):
            self._rebase()

    def drop_oldest(self) -> None:
        """Remove the oldest point."""
        x, y = self._points.popleft()
        self._accumulate(x - self._x0, y - self._y0, -1)

    def _accumulate(self, dx: int, dy: int, sign: int) -> None:
        self._n += sign
        self._sx += sign * dx
        self._sy += sign * dy
        self._sxx += sign * dx * dx
        self._sxy += sign * dx * dy
        self._syy += sign * dy * dy

    def _rebase(self) -> None:
        points = list(self._points)
        self.clear()
        for x, y in points:
            self.add(x, y)
        self._since_rebase = 0

    # -- the fitted line ---------------------------------------------------------------------
    def _coefficients(self) -> tuple[int, int, int]:
        """``(A, B, D)`` with ``y - y0 = (A + B (x - x0)) / D``; B = 0 without a slope."""
        n, sx, sy = self._n, self._sx, self._sy
        d = n * self._sxx - sx * sx
        if not self.fit_slope or n < 2 or d == 0:
            return sy, 0, n
        a = sy * self._sxx - sx * self._sxy
        b = n * self._sxy - sx * sy
        return a, b, d

    def predict(self, x: int) -> int:
        """The fitted y at x (ns), rounded to the nearest ns. Needs at least one point."""
        a, b, d = self._coefficients()
        return self._y0 + div_round(a + b * (x - self._x0), d)

    def slope(self) -> float:
        """dy/dx (dimensionless; for display: the clock's rate error)."""
        _a, b, d = self._coefficients()
        return b / d

    def ssr(self) -> float:
        """Sum of squared residuals (ns^2), exact up to the final conversion to float."""
        a, b, d = self._coefficients()
        if self._n == 0:
            return 0.0
        # Least squares: SSR = Syy - a Sy - b Sxy with a = A/D, b = B/D.
        return max(0.0, (self._syy * d - a * self._sy - b * self._sxy) / d)

    def dof(self) -> int:
        """Degrees of freedom left for the residuals."""
        return self._n - (2 if self.fit_slope else 1)

    def leverage(self, x: int) -> float:
        """``1/n + (x - mean x)^2 / Sxx_centred``: the prediction variance at x over sigma^2."""
        n = self._n
        if n == 0:
            return math.inf
        if not self.fit_slope or n < 2:
            return 1.0 / n
        sxx_c = (n * self._sxx - self._sx * self._sx) / n
        if sxx_c <= 0.0:
            return math.inf
        dx = (x - self._x0) - self._sx / n
        return 1.0 / n + dx * dx / sxx_c

    def residuals(self) -> list[int]:
        """Each window point's residual y - fit (ns), oldest first (O(n); for tests and logs)."""
        return [y - self.predict(x) for x, y in self._points]


class LowerEnvelopeFit(LineFit):
    """The highest line under every point of the window, for points only ever displaced upwards.

    Fits the linear program of Moon, Skelly & Towsley (1999), "Estimation and removal of clock
    skew from network delay measurements" (IEEE INFOCOM): minimise ``sum(y_i - a - b x_i)``
    subject to ``y_i >= a + b x_i``. The sum is ``n (mean y - a - b mean x)``, so the optimum
    is the line highest at ``mean x``: the edge of the window's lower convex hull that spans
    ``mean x``. A late point lies above the hull and moves the line not at all, however late;
    an early one becomes a hull vertex at once. The edge's end points are window points, so the
    line is an exact rational of integers like the least-squares one.

    The slope is held within ``max_slope_ppb`` (the worst crystal's rate error): over a short
    window, a few late points at its start can make a hull edge far steeper than any clock,
    and extrapolating along it stamps the next samples early by milliseconds. The bound makes
    the line the one of that slope under every point (the same linear program, constrained).

    The running sums of :class:`LineFit` are kept for :meth:`ssr` and :meth:`leverage`.
    Points come in increasing x, so the hull is kept incrementally (Andrew's monotone chain):
    adding a point is amortised O(1); dropping the oldest point re-examines only the points
    up to the hull's next vertex.

    Parameters
    ----------
    fit_slope : bool
        As for :class:`LineFit` (False: a constant under the lowest point).
    max_slope_ppb : int or None
        Bound on ``|dy/dx|``, ppb; None leaves the slope free.
    """

    def __init__(self, fit_slope: bool = True, max_slope_ppb: int | None = None) -> None:
        self.max_slope_ppb = max_slope_ppb
        super().__init__(fit_slope)

    def clear(self) -> None:
        super().clear()
        self._hull: deque[tuple[int, int]] = deque()
        self._line: tuple[int, int, int] | None = None

    def add(self, x: int, y: int) -> None:
        _push_lower(self._hull, (x, y))
        self._line = None
        super().add(x, y)  # a rebase in here clears and re-adds every point, hull included

    def drop_oldest(self) -> None:
        oldest = self._points[0]
        super().drop_oldest()
        self._line = None
        hull = self._hull
        if hull[0] != oldest:
            return
        hull.popleft()
        # Points that were hidden behind the dropped vertex may now be on the hull: those
        # before the next vertex. That vertex and the ones after it stay vertices (removing
        # points cannot make a vertex of the hull interior), so they are kept as they are.
        stop = hull[0][0] if hull else None
        chain: deque[tuple[int, int]] = deque()
        for p in self._points:
            if stop is not None and p[0] >= stop:
                break
            _push_lower(chain, p)
        if hull:
            _push_lower(chain, hull.popleft())
            chain.extend(hull)
        self._hull = chain

    def _coefficients(self) -> tuple[int, int, int]:
        """``(A, B, D)`` of the envelope: the hull edge over mean x (a constant at the lowest
        point without a slope or with one point)."""
        if self._line is None:
            self._line = self._envelope()
        return self._line

    def _envelope(self) -> tuple[int, int, int]:
        hull, n = self._hull, self._n
        if not self.fit_slope or len(hull) < 2:
            return min(y for _x, y in hull) - self._y0, 0, 1
        mean_n = n * self._x0 + self._sx  # n * mean x, exactly
        left = hull[0]
        for right in islice(hull, 1, None):
            if n * right[0] >= mean_n:
                break
            left = right
        (x1, y1), (x2, y2) = left, right
        d, b = x2 - x1, y2 - y1
        bound = self.max_slope_ppb
        if bound is not None and abs(b) * _PPB > bound * d:
            # The line of the bounding slope s under every point touches the vertex where
            # y - s x is least.
            d, b = _PPB, bound if b > 0 else -bound
            x1, y1 = min(hull, key=lambda p: p[1] * d - b * p[0])
        return (y1 - self._y0) * d - b * (x1 - self._x0), b, d

    def ssr(self) -> float:
        """Sum of squared heights of the points above the envelope (ns^2)."""
        a, b, d = self._coefficients()
        if self._n == 0:
            return 0.0
        # sum (dy - (a + b dx) / d)^2 over the running sums, exact until the one division
        num = (self._syy * d * d - 2 * d * (a * self._sy + b * self._sxy)
               + a * a * self._n + 2 * a * b * self._sx + b * b * self._sxx)
        return max(0.0, num / (d * d))


_PPB = 1_000_000_000  # parts per billion in one


def _push_lower(chain: deque[tuple[int, int]], p: tuple[int, int]) -> None:
    """Append ``p`` (x beyond the chain's last) to a lower convex chain, dropping the points it
    hides: those where the chain would not turn left (collinear ones included)."""
    px, py = p
    while len(chain) >= 2:
        (ox, oy), (ax, ay) = chain[-2], chain[-1]
        if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 0:
            break
        chain.pop()
    chain.append(p)
