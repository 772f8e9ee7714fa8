"""Delta-arm geometry and closed-form kinematics, vectorised over points.

Frames and conventions
----------------------
The *arm frame* has its origin at the centre of the base plate, x along the row
(the chassis' driving direction), y across the row, z up. Every point this module
takes or returns is a TCP position (the nozzle tip) in metres in that frame; the
workspace lies below the base, so its z values are negative.

Shoulder ``i`` sits on the base circle at azimuth ``phi_i`` (0, 120, 240 deg by
default). Its upper arm turns about the horizontal axis tangent to the base
circle; the shoulder angle ``theta_i`` is 0 with the upper arm horizontal and
pointing outwards and grows as the elbow goes down. The forearm (a parallelogram
of two rods in the model, one kinematic link here) joins the elbow to the
platform attachment point on the platform circle at the same azimuth. The
platform stays parallel to the base, so the TCP is the platform centre shifted
down by ``tcp_offset``.

Inverse kinematics is one trigonometric equation per arm,
``A cos(theta) + B sin(theta) = K``; the elbow-out branch is taken. Forward
kinematics intersects three spheres of forearm radius around the elbows
(shifted by the platform offsets) and takes the lower intersection.

Reachability is reported with a reason per point (see :class:`Reach`), the way
ruckig returns a status instead of raising inside a loop.
"""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DeltaGeometry",
    "Reach",
    "check_reach",
    "elbow_positions",
    "fk",
    "ik",
    "jacobian",
    "singularity_measures",
    "workspace_grid",
]


@dataclass(frozen=True)
class DeltaGeometry:
    """Dimensions, limits and workspace of the delta arm (SI units, angles in rad).

    The defaults are those of ``assets/delta_arm/README.md``, where each number
    is derived. Every field can be overridden in a scenario's ``[robot]`` table.
    """

    base_radius: float = 0.20
    """Distance from the base centre to each shoulder axis (m)."""
    platform_radius: float = 0.05
    """Distance from the platform centre to each forearm attachment (m)."""
    upper_arm: float = 0.35
    """Shoulder axis to elbow (m)."""
    forearm: float = 0.80
    """Elbow to platform attachment, the parallelogram rod length (m)."""
    tcp_offset: float = 0.05
    """Nozzle tip below the platform centre (m)."""
    rod_spacing: float = 0.08
    """Distance between the two rods of one parallelogram (m)."""
    shoulder_azimuths: tuple[float, float, float] = (0.0, 2 * math.pi / 3, 4 * math.pi / 3)
    """Azimuth of each shoulder about the base z axis (rad)."""
    joint_min: float = math.radians(-65.0)
    """Lower shoulder angle limit, upper arm raised above horizontal (rad)."""
    joint_max: float = math.radians(85.0)
    """Upper shoulder angle limit, upper arm lowered (rad)."""
    max_joint_velocity: float = 5.0
    """Shoulder speed limit (rad/s)."""
    max_joint_acceleration: float = 50.0
    """Shoulder acceleration limit (rad/s^2)."""
    max_joint_jerk: float = 5000.0
    """Shoulder jerk (rad/s^3) that sets the drive timing's moving average, 2 x max_joint_acceleration
    / max_joint_jerk (20 ms): the jerk along the path stays within it, the path's curvature adds up to
    about 1.4x more (sim.topp). Assumed; not a constraint of the timing."""
    workspace_radius: float = 0.30
    """Radius of the workspace cylinder around the base z axis (m)."""
    workspace_height: float = 0.30
    """Height of the workspace cylinder (m)."""
    workspace_top: float = -0.62
    """z of the top face of the workspace cylinder for the TCP (m, negative: below the base)."""
    min_parallel_measure: float = 0.15
    """Reject points whose normalised forearm determinant falls below this (parallel singularity)."""
    min_serial_measure: float = 0.15
    """Reject points where some forearm is this close to collinear with its upper arm."""

    def __post_init__(self) -> None:
        positive = (
            "base_radius",
            "platform_radius",
            "upper_arm",
            "forearm",
            "rod_spacing",
            "max_joint_velocity",
            "max_joint_acceleration",
            "max_joint_jerk",
            "workspace_radius",
            "workspace_height",
        )
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"DeltaGeometry.{name} must be a positive finite number, got {value!r}")
            # Upper ends: a picking delta is metres across at most, and its shoulders' limits within
            # what a motor can do; 1e300 m arms overflowed the kinematics.
            high = {"max_joint_velocity": 1e3, "max_joint_acceleration": 1e5, "max_joint_jerk": 1e7}.get(
                name, 5.0
            )
            if value > high:
                raise ValueError(f"DeltaGeometry.{name} must be at most {high:g}, got {value!r}")
        for name in ("tcp_offset", "workspace_top", "joint_min", "joint_max"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ValueError(f"DeltaGeometry.{name} must be a finite number, got {value!r}")
        if not 0 <= self.tcp_offset <= 1:
            raise ValueError(f"DeltaGeometry.tcp_offset must lie in [0, 1] m, got {self.tcp_offset!r}")
        if not -10 <= self.workspace_top <= 0:
            raise ValueError(
                f"DeltaGeometry.workspace_top must lie in [-10, 0] m, got {self.workspace_top!r}"
            )
        for name in ("joint_min", "joint_max"):
            if not -2 * math.pi <= getattr(self, name) <= 2 * math.pi:
                raise ValueError(
                    f"DeltaGeometry.{name} must lie within +-2 pi rad, got {getattr(self, name)!r}"
                )
        if self.platform_radius >= self.base_radius:
            raise ValueError(
                "DeltaGeometry.platform_radius must be smaller than base_radius, got "
                f"{self.platform_radius!r} >= {self.base_radius!r}"
            )
        if self.joint_min >= self.joint_max:
            raise ValueError(
                f"DeltaGeometry.joint_min ({self.joint_min!r}) must be below joint_max ({self.joint_max!r})"
            )
        if self.workspace_top >= 0:
            raise ValueError(
                f"DeltaGeometry.workspace_top must be below the base (negative), got {self.workspace_top!r}"
            )
        azimuths = self.shoulder_azimuths
        if len(azimuths) != 3 or not all(isinstance(a, int | float) and math.isfinite(a) for a in azimuths):
            raise ValueError(f"DeltaGeometry.shoulder_azimuths must be three finite angles, got {azimuths!r}")
        for i in range(3):
            for j in range(i + 1, 3):
                gap = abs((azimuths[i] - azimuths[j] + math.pi) % (2 * math.pi) - math.pi)
                if gap < math.radians(30):
                    raise ValueError(
                        f"DeltaGeometry.shoulder_azimuths {i} and {j} are {math.degrees(gap):.1f} deg apart; "
                        "a delta needs its shoulders spread around the base (at least 30 deg apart)"
                    )
        for name in ("min_parallel_measure", "min_serial_measure"):
            value = getattr(self, name)
            if not (0 <= value < 1):
                raise ValueError(f"DeltaGeometry.{name} must lie in [0, 1), got {value!r}")

    @property
    def home_tcp(self) -> NDArray[np.float64]:
        """The arm's home pose: TCP at the top centre of the workspace cylinder (arm frame, m).

        Every move starts and ends here: the picks of a stop, the drive between stops."""
        return np.array([0.0, 0.0, self.workspace_top])

    @property
    def workspace_bottom(self) -> float:
        """z of the bottom face of the workspace cylinder (m)."""
        return self.workspace_top - self.workspace_height

    @property
    def workspace_centre(self) -> NDArray[np.float64]:
        """Centre of the workspace cylinder in the arm frame (m)."""
        return np.array([0.0, 0.0, self.workspace_top - 0.5 * self.workspace_height])

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


class Reach(enum.IntEnum):
    """Why a TCP point can or cannot be picked; stored as small integers in arrays."""

    OK = 0
    OUTSIDE_WORKSPACE = 1
    """Outside the workspace cylinder (the task's limit, not the arm's)."""
    BEYOND_REACH = 2
    """No real IK solution: some forearm cannot span the distance."""
    JOINT_LIMIT = 3
    """The IK solution needs a shoulder angle outside [joint_min, joint_max]."""
    NEAR_SINGULARITY = 4
    """Solvable, but too close to a serial or parallel singularity to control well."""

    @property
    def description(self) -> str:
        return _REACH_TEXT[self]


_REACH_TEXT = {
    Reach.OK: "reachable",
    Reach.OUTSIDE_WORKSPACE: "outside the workspace cylinder",
    Reach.BEYOND_REACH: "beyond the arm's reach",
    Reach.JOINT_LIMIT: "needs a shoulder angle beyond its limit",
    Reach.NEAR_SINGULARITY: "too close to a singularity",
}


def _as_points(points: ArrayLike, name: str = "points") -> NDArray[np.float64]:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    return arr


def _azimuth_rotations(geometry: DeltaGeometry) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    phi = np.asarray(geometry.shoulder_azimuths, dtype=np.float64)
    return np.cos(phi), np.sin(phi)


def platform_offsets(geometry: DeltaGeometry) -> NDArray[np.float64]:
    """Forearm attachment points on the platform relative to its centre, shape (3, 3)."""
    cos_phi, sin_phi = _azimuth_rotations(geometry)
    r = geometry.platform_radius
    return np.stack([r * cos_phi, r * sin_phi, np.zeros(3)], axis=1)


def shoulder_positions(geometry: DeltaGeometry) -> NDArray[np.float64]:
    """Shoulder axis points on the base circle, shape (3, 3)."""
    cos_phi, sin_phi = _azimuth_rotations(geometry)
    r = geometry.base_radius
    return np.stack([r * cos_phi, r * sin_phi, np.zeros(3)], axis=1)


def elbow_positions(geometry: DeltaGeometry, angles: ArrayLike) -> NDArray[np.float64]:
    """Elbow points for shoulder angles ``(N, 3)``; returns ``(N, 3 arms, 3 xyz)``."""
    theta = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    cos_phi, sin_phi = _azimuth_rotations(geometry)
    radial = geometry.base_radius + geometry.upper_arm * np.cos(theta)
    return np.stack([radial * cos_phi, radial * sin_phi, -geometry.upper_arm * np.sin(theta)], axis=-1)


def _elbow_tangents(geometry: DeltaGeometry, angles: NDArray[np.float64]) -> NDArray[np.float64]:
    """d(elbow)/d(theta) per arm, ``(N, 3, 3)``."""
    cos_phi, sin_phi = _azimuth_rotations(geometry)
    radial_rate = -geometry.upper_arm * np.sin(angles)
    return np.stack(
        [radial_rate * cos_phi, radial_rate * sin_phi, -geometry.upper_arm * np.cos(angles)],
        axis=-1,
    )


def ik(geometry: DeltaGeometry, points: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Closed-form inverse kinematics.

    Args:
        geometry: the arm.
        points: TCP positions ``(N, 3)`` (or one ``(3,)``) in the arm frame, metres.

    Returns:
        ``(angles, reachable)``: shoulder angles ``(N, 3)`` in rad (NaN where no
        solution exists) and a ``(N,)`` mask that is True where a solution exists
        within the joint limits. Singularity margins and the workspace cylinder are
        judged by :func:`check_reach`.
    """
    tcp = _as_points(points)
    platform = tcp + np.array([0.0, 0.0, geometry.tcp_offset])
    cos_phi, sin_phi = _azimuth_rotations(geometry)
    # Platform attachment point in each arm's own frame (x radial, y tangent),
    # relative to that arm's shoulder axis.
    qx = platform[:, 0:1] * cos_phi + platform[:, 1:2] * sin_phi + geometry.platform_radius
    qx = qx - geometry.base_radius
    qy = -platform[:, 0:1] * sin_phi + platform[:, 1:2] * cos_phi
    qz = np.broadcast_to(platform[:, 2:3], qx.shape)
    upper, fore = geometry.upper_arm, geometry.forearm
    # |elbow - q|^2 = fore^2 with elbow = upper * (cos t, 0, -sin t):
    # qx cos t - qz sin t = K
    k = (upper**2 + qx**2 + qy**2 + qz**2 - fore**2) / (2.0 * upper)
    rho = np.hypot(qx, qz)
    ratio = k / np.where(rho > 0, rho, np.nan)
    solvable = np.abs(ratio) <= 1.0
    with np.errstate(invalid="ignore"):
        angles = np.arctan2(-qz, qx) - np.arccos(np.where(solvable, ratio, np.nan))
    # Wrap into (-pi, pi] so limits compare sensibly.
    angles = (angles + np.pi) % (2 * np.pi) - np.pi
    angles = np.where(solvable, angles, np.nan)
    within = (angles >= geometry.joint_min) & (angles <= geometry.joint_max)
    reachable = np.all(solvable & within, axis=1)
    return angles, reachable


def _forearm_centres(geometry: DeltaGeometry, angles: NDArray[np.float64]) -> NDArray[np.float64]:
    return elbow_positions(geometry, angles) - platform_offsets(geometry)[None]


def fk(geometry: DeltaGeometry, angles: ArrayLike) -> NDArray[np.float64]:
    """Closed-form forward kinematics: shoulder angles ``(N, 3)`` -> TCP points ``(N, 3)``.

    The platform centre is the lower intersection of three spheres of forearm
    radius around the elbows shifted by the platform offsets; NaN rows where the
    spheres do not meet.
    """
    theta = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    centres = _forearm_centres(geometry, theta)
    c1, c2, c3 = centres[:, 0], centres[:, 1], centres[:, 2]
    d12 = c2 - c1
    d = np.linalg.norm(d12, axis=1, keepdims=True)
    ex = d12 / d
    d13 = c3 - c1
    i = np.sum(ex * d13, axis=1, keepdims=True)
    ey_raw = d13 - i * ex
    j = np.linalg.norm(ey_raw, axis=1, keepdims=True)
    ey = ey_raw / j
    ez = np.cross(ex, ey)
    # Equal radii simplify the usual trilateration formulas.
    x = d / 2.0
    y = (i**2 + j**2) / (2.0 * j) - (i / j) * x
    h2 = geometry.forearm**2 - x**2 - y**2
    with np.errstate(invalid="ignore"):
        h = np.sqrt(np.where(h2 >= 0, h2, np.nan))
    base_point = c1 + x * ex + y * ey
    lower = np.where(ez[:, 2:3] > 0, -1.0, 1.0)  # pick the intersection below
    platform = base_point + lower * h * ez
    return platform - np.array([0.0, 0.0, geometry.tcp_offset])


def _constraint_rows(
    geometry: DeltaGeometry, angles: NDArray[np.float64], tcp: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Forearm vectors ``s_i`` (N, 3, 3) and joint terms ``b_i = s_i . dE_i/dtheta`` (N, 3)."""
    platform = tcp + np.array([0.0, 0.0, geometry.tcp_offset])
    s = platform[:, None, :] - _forearm_centres(geometry, angles)
    b = np.sum(s * _elbow_tangents(geometry, angles), axis=-1)
    return s, b


def jacobian(geometry: DeltaGeometry, angles: ArrayLike, tcp: ArrayLike | None = None) -> NDArray[np.float64]:
    """TCP velocity per shoulder rate, ``J`` with ``v = J @ theta_dot``; shape (N, 3, 3).

    From differentiating ``|p + c_i - E_i(theta_i)|^2 = l^2``:
    ``s_i . p_dot = b_i theta_dot_i``, hence ``J = S^-1 diag(b)``. Singular
    configurations give inf/NaN entries rather than an exception.
    """
    theta = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    tcp = fk(geometry, theta) if tcp is None else np.asarray(tcp, dtype=np.float64).reshape(-1, 3)
    s, b = _constraint_rows(geometry, theta, tcp)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_inv = np.linalg.inv(s)
    return s_inv * b[:, None, :]


def singularity_measures(
    geometry: DeltaGeometry, angles: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distances from singularity, both in [0, 1] (0 = singular).

    Returns:
        ``(parallel, serial)`` of shape (N,): ``parallel`` is ``|det|`` of the
        three unit forearm directions (0 when the forearms become coplanar and the
        platform gains a free motion); ``serial`` is the smallest, over arms, of
        ``|cos|`` of the angle between a forearm and its elbow's direction of
        travel (0 when a forearm lines up with its upper arm and the arm loses a
        direction).
    """
    theta = np.asarray(angles, dtype=np.float64).reshape(-1, 3)
    tcp = fk(geometry, theta)
    s, b = _constraint_rows(geometry, theta, tcp)
    s_norm = np.linalg.norm(s, axis=-1)
    parallel = np.abs(np.linalg.det(s / s_norm[..., None]))
    serial = np.min(np.abs(b) / (s_norm * geometry.upper_arm), axis=1)
    return parallel, serial


def in_workspace(geometry: DeltaGeometry, points: ArrayLike) -> NDArray[np.bool_]:
    """True for TCP points inside the workspace cylinder (boundary included, 1 um slack)."""
    pts = _as_points(points)
    slack = 1e-6
    radial = np.hypot(pts[:, 0], pts[:, 1]) <= geometry.workspace_radius + slack
    vertical = (pts[:, 2] <= geometry.workspace_top + slack) & (
        pts[:, 2] >= geometry.workspace_bottom - slack
    )
    return radial & vertical


def check_reach(geometry: DeltaGeometry, points: ArrayLike) -> NDArray[np.int8]:
    """A :class:`Reach` code per TCP point, ``(N,)`` int8; the first failing test wins.

    Order: workspace cylinder, IK solvability, joint limits, singularity margins.
    """
    pts = _as_points(points)
    reason = np.full(len(pts), Reach.OK, dtype=np.int8)
    if not np.all(np.isfinite(pts)):
        bad = np.flatnonzero(~np.all(np.isfinite(pts), axis=1))
        raise ValueError(f"points hold NaN or inf at rows {bad.tolist()}")
    angles, _ = ik(geometry, pts)
    solvable = np.all(np.isfinite(angles), axis=1)
    within = np.zeros(len(pts), dtype=bool)
    within[solvable] = np.all(
        (angles[solvable] >= geometry.joint_min) & (angles[solvable] <= geometry.joint_max), axis=1
    )
    parallel = np.zeros(len(pts))
    serial = np.zeros(len(pts))
    if np.any(solvable):
        parallel[solvable], serial[solvable] = singularity_measures(geometry, angles[solvable])
    # NaN measures (FK failed on a degenerate arm) count as singular.
    singular = ~(parallel >= geometry.min_parallel_measure) | ~(serial >= geometry.min_serial_measure)
    reason[singular] = Reach.NEAR_SINGULARITY
    reason[~within] = Reach.JOINT_LIMIT
    reason[~solvable] = Reach.BEYOND_REACH
    reason[~in_workspace(geometry, pts)] = Reach.OUTSIDE_WORKSPACE
    return reason


def workspace_grid(geometry: DeltaGeometry, spacing: float = 0.01) -> NDArray[np.float64]:
    """A regular grid filling the workspace cylinder (boundary included), ``(N, 3)``."""
    r = geometry.workspace_radius
    xs = np.arange(-r, r + 0.5 * spacing, spacing)
    zs = np.linspace(
        geometry.workspace_bottom,
        geometry.workspace_top,
        max(2, round(geometry.workspace_height / spacing) + 1),
    )
    gx, gy, gz = np.meshgrid(xs, xs, zs, indexing="ij")
    pts = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)
    pts = pts[np.hypot(pts[:, 0], pts[:, 1]) <= r + 1e-12]
    # Add the rim so the boundary circle itself is checked.
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    rim = np.stack(
        [
            np.repeat(r * np.cos(ang), len(zs)),
            np.repeat(r * np.sin(ang), len(zs)),
            np.tile(zs, len(ang)),
        ],
        axis=1,
    )
    return np.concatenate([pts, rim])


def home_angles(geometry: DeltaGeometry) -> NDArray[np.float64]:
    """Shoulder angles of the home pose (:attr:`DeltaGeometry.home_tcp`)."""
    angles, ok = ik(geometry, geometry.home_tcp[None])
    if not ok[0]:
        raise ValueError(
            "DeltaGeometry: the home pose (top centre of the workspace) is not reachable; "
            "check workspace_top against the arm's dimensions"
        )
    return angles[0]
