"""The TCP's geometric paths: straight lines, and arches over the canopy with blended corners.

An arch from ``a`` to ``b`` lifts straight up from ``a`` to the apex height,
traverses level, and descends straight to ``b``. Each corner is blended by a
quintic Bezier curve whose first three and last three control points lie
evenly spaced on the two legs: the blend leaves and joins the lines with the
same tangent and zero curvature, so the path is curvature-continuous
(geometric C2) and the TCP's acceleration has no step where it turns; a
circular fillet would jump from zero to ``v^2 / r`` there. The control points
all lie within the corner, so the blend stays inside it (convex hull): the
path never rises above the apex nor leaves the vertical plane through ``a``
and ``b``.

The path parameter ``s`` (m) is the arc length on the lines and a parameter of
unit speed at both ends of each blend, so ``dp/ds`` and ``d2p/ds2`` are
continuous along the whole path; both are exact (closed form), as the
time-optimal timing (sim.topp) needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

MIN_TRAVERSE = 1e-3
"""Heads closer than this in plan view (m) get no arch: straight up and down is one vertical line."""
BLEND_DEGREE = 5
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class _Piece:
    """A polynomial curve in its parameter, run over ``[0, span]`` of the path parameter: a line
    (two control points) or a blend (six)."""

    control: NDArray[np.float64]
    """(k + 1, 3) Bezier control points."""
    span: float

    def at(self, s: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        """Position (order 0) or its first or second derivative in ``s`` (N, 3)."""
        points = _hodograph(self.control, order)
        u = np.clip(s / self.span, 0.0, 1.0)
        return (_bernstein(points.shape[-2] - 1, u) @ points) / self.span**order


def _hodograph(control: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Control points (..., k + 1, 3) of a Bezier curve's ``order``-th derivative in its parameter:
    each derivative is a curve of one degree less; a constant's is zero."""
    for _ in range(order):
        degree = control.shape[-2] - 1
        control = degree * np.diff(control, axis=-2) if degree > 0 else np.zeros_like(control[..., :1, :])
    return control


def _bernstein(degree: int, u: NDArray[np.float64]) -> NDArray[np.float64]:
    """The Bernstein basis of ``degree`` at parameters ``u`` (N,): (N, degree + 1)."""
    return np.stack([comb(degree, i) * u**i * (1 - u) ** (degree - i) for i in range(degree + 1)], axis=-1)


@dataclass(frozen=True)
class TcpPath:
    """A TCP path of lines and blends, evaluated by its path parameter ``s`` in ``[0, span]``."""

    pieces: tuple[_Piece, ...]
    kind: str
    """'line' or 'arch'."""

    @property
    def span(self) -> float:
        """The range of the path parameter (m): the length where the path is straight."""
        return float(sum(p.span for p in self.pieces))

    @property
    def start(self) -> NDArray[np.float64]:
        return self.pieces[0].control[0]

    @property
    def end(self) -> NDArray[np.float64]:
        return self.pieces[-1].control[-1]

    def at(self, s: ArrayLike, order: int = 0) -> NDArray[np.float64]:
        """Points (order 0) or their derivatives in ``s`` (order 1, 2), (N, 3)."""
        s = np.clip(np.asarray(s, dtype=np.float64).ravel(), 0.0, self.span)
        out = np.empty((len(s), 3))
        offset = 0.0
        for k, piece in enumerate(self.pieces):
            end = offset + piece.span
            mask = (s >= offset) & ((s <= end) if k == len(self.pieces) - 1 else (s < end))
            out[mask] = piece.at(s[mask] - offset, order)
            offset = end
        return out

    def length(self, samples: int = 400) -> float:
        """Arc length (m): exact for a line, by dense sampling across the blends."""
        if self.kind == "line":
            return float(np.linalg.norm(self.end - self.start))
        points = self.at(np.linspace(0.0, self.span, samples))
        return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _line(a: NDArray[np.float64], b: NDArray[np.float64]) -> _Piece:
    return _Piece(np.stack([a, b]), float(np.linalg.norm(b - a)))


def line(a: ArrayLike, b: ArrayLike) -> TcpPath:
    """The straight path from ``a`` to ``b``."""
    return TcpPath((_line(np.asarray(a, np.float64), np.asarray(b, np.float64)),), "line")


def _blend(corner: NDArray[np.float64], d_in: NDArray[np.float64], d_out: NDArray[np.float64], reach: float):
    """The corner's blend: it leaves the incoming leg ``reach`` before the corner and joins the
    outgoing one ``reach`` after it."""
    thirds = np.array([1.0, 2 / 3, 1 / 3])
    control = np.vstack(
        [corner - reach * thirds[:, None] * d_in, corner + reach * thirds[::-1, None] * d_out]
    )
    # Unit speed at the ends: d/du of a Bezier at u = 0 is degree * (P1 - P0) = degree * reach / 3.
    return _Piece(control, BLEND_DEGREE * reach / 3)


def arch(a: ArrayLike, b: ArrayLike, apex_z: float, blend_radius: float) -> TcpPath:
    """Up from ``a`` to ``apex_z``, level to above ``b``, down to ``b``, corners blended.

    ``blend_radius`` is how far before and after a corner its blend starts and
    ends, shortened where a leg is shorter (two blends share the traverse).
    Heads (nearly) above each other get the vertical line between them: there
    is nothing to arch over in plan view.
    """
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    flat = b[:2] - a[:2]
    traverse = float(np.hypot(*flat))
    if traverse < MIN_TRAVERSE:
        return line(a, b)
    rise, fall = max(apex_z - a[2], 0.0), max(apex_z - b[2], 0.0)
    across = np.array([flat[0] / traverse, flat[1] / traverse, 0.0])
    top_a = np.array([a[0], a[1], apex_z])
    top_b = np.array([b[0], b[1], apex_z])
    share = traverse / 2 if rise > 0 and fall > 0 else traverse
    pieces: list[_Piece] = []
    here = a
    if rise > 0:  # a corner exists only where there is a leg to turn from
        blend = _blend(top_a, _UP, across, min(blend_radius, rise, share))
        pieces += [_line(a, blend.control[0]), blend]
        here = blend.control[-1]
    if fall > 0:
        blend = _blend(top_b, across, -_UP, min(blend_radius, fall, share))
        pieces += [_line(here, blend.control[0]), blend, _line(blend.control[-1], b)]
    else:
        pieces.append(_line(here, b))
    return TcpPath(tuple(p for p in pieces if p.span > 1e-12), "arch")


def sample_alike(
    paths: list[TcpPath], steps: tuple[int, ...]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Paths of the same make (the same pieces of the same degrees) sampled together, each piece
    at ``steps[k]`` even steps, its ends included: path parameters (P, N) and points, first and
    second derivatives (P, N, 3), in one pass over the pieces rather than one per path."""
    s_parts, p_parts, d1_parts, d2_parts = [], [], [], []
    offset = np.zeros(len(paths))
    for k, count in enumerate(steps):
        control = np.stack([path.pieces[k].control for path in paths])  # (P, degree + 1, 3)
        span = np.array([path.pieces[k].span for path in paths])
        u = np.linspace(0.0, 1.0, count + 1)[(0 if k == 0 else 1) :]
        s_parts.append(offset[:, None] + span[:, None] * u[None])
        for order, out in enumerate((p_parts, d1_parts, d2_parts)):
            points = _hodograph(control, order)
            basis = _bernstein(points.shape[1] - 1, u)
            out.append(np.einsum("nd,pdc->pnc", basis, points) / span[:, None, None] ** order)
        offset = offset + span
    return tuple(np.concatenate(parts, axis=1) for parts in (s_parts, p_parts, d1_parts, d2_parts))
