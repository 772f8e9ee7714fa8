"""The stereo camera on the chassis: the ``[perception]`` table, the rig's geometry and its error.

The rig is an Intel RealSense D435 (D430 depth module), a stereo depth camera
used on many field robots: 50 mm baseline, 87 x 58 deg depth field of view,
1280 x 720 depth images (so a focal length of 640 / tan(43.5 deg) = 674 px; one
focal length for both axes makes the model's image 1279 x 747), a
minimum depth of 0.28 m at that resolution and 0.08 px RMS subpixel disparity
noise, all from Intel's D400-series datasheet (``assets/delta_arm/README.md``).
It hangs under the arm's base plate at the chassis' side, looking down and
across at the workspace centre, the long image side along the row.

A point at depth ``Z`` (m, along the optical axis) has disparity
``d = f b / Z`` px; disparity noise ``s_d`` px gives depth noise

    s_Z = Z^2 s_d / (f b)

to first order, and a detector's centroid noise ``s_px`` gives lateral noise
``Z s_px / f``. :meth:`StereoRig.measure` draws both on the pixel coordinates
of both eyes and triangulates, so the formula is what comes out, not what is
assumed. A fixed camera-to-arm calibration offset (normal per axis, drawn once
per run) is added on top.

Frames: everything here is in the arm frame (origin at the base plate centre, z
up, axes parallel to the world's). Each eye looks along its own -z axis with
its image x to the right and y up, as MuJoCo's cameras do; the left eye sits at
-baseline/2 along the image x axis.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from safpick.sim import names
from safpick.sim.ranges import check_ranges

PERCEPTION_KINDS = ("stereo", "ground_truth")
REPLAN = ("never", "after_detection")


PERCEPTION_RANGES: dict[str, tuple[float, float, str]] = {
    # Stereo rigs from a 12 mm baseline (phone modules) to a metre; focal lengths of real sensors
    # (the rig's 674 px); fields of view to 170 degrees (a pinhole image grows without bound towards
    # 180); depths of a picking cell; noise up to many times the datasheet's; a calibration error to
    # 0.1 m (40 times Chen et al.'s); the look within a minute; a match gate within the workspace.
    "baseline": (0.0, 1.0, "m"),
    "focal_length": (50.0, 1e4, "px"),
    "horizontal_fov": (0.0, 170.0, "degrees"),
    "vertical_fov": (0.0, 170.0, "degrees"),
    "min_depth": (0.0, 10.0, "m"),
    "max_depth": (0.0, 100.0, "m"),
    "disparity_noise": (0.0, 10.0, "px"),
    "pixel_noise": (0.0, 100.0, "px"),
    "calibration_error": (0.0, 0.1, "m"),
    "detection_time": (0.0, 60.0, "s"),
    "match_gate": (0.0, 0.5, "m"),
    "recall": (0.0, 1.0, ""),
}
"""Valid range of each [perception] number (low, high, unit); see _PERCEPTION_OPEN."""
_PERCEPTION_OPEN = frozenset(
    {"baseline", "horizontal_fov", "vertical_fov", "min_depth", "max_depth", "match_gate", "recall"}
)


@dataclass(frozen=True)
class PerceptionConfig:
    """The ``[perception]`` table: the rig, the detector and when to look (m, px, deg, s)."""

    kind: str = "stereo"
    """'stereo': the planner works from the camera's detections; 'ground_truth': from the field itself
    (the first stage's bench)."""
    baseline: float = 0.050
    focal_length: float = 674.0
    """Focal length of both eyes (px)."""
    horizontal_fov: float = 87.0
    vertical_fov: float = 58.0
    min_depth: float = 0.28
    max_depth: float = 3.0
    mount: tuple[float, float, float] = (0.0, -0.30, -0.05)
    """Rig centre in the arm frame (m): under the base plate at the side, clear of the upper arms."""
    look_at: tuple[float, float, float] = (0.0, 0.0, -0.77)
    """Where the optical axis points (arm frame, m): the workspace cylinder's centre."""
    disparity_noise: float = 0.08
    """RMS disparity error (px): the datasheet's subpixel RMS."""
    pixel_noise: float = 1.0
    """RMS error of a detection's centroid in each image axis (px, assumed)."""
    calibration_error: float = 0.0025
    """Standard deviation per axis of the fixed camera-to-arm offset (m, assumed; with the noise above
    the total error is of the 2.4-3.2 mm per axis that Chen et al. 2025 measured)."""
    samples_per_head: int = 32
    """Points on a capitulum's sphere that sight lines are cast to (about half face each eye)."""
    min_visible_fraction: float = 0.2
    """Below this fraction of its facing surface in sight an eye does not see a head (assumed)."""
    full_visible_fraction: float = 0.6
    """From this fraction on a head is detected with the detector's full ``recall`` (assumed)."""
    recall: float = 0.95
    """Detection probability of a head in full view: YOLO-SaFi-LSDH's 95.0 % (Chen et al. 2025)."""
    redetect_every: int = 1
    """Look again after this many heads are done (picked or given up)."""
    detection_time: float = 0.05
    """The arm holds still this long at each look: one frame and the detector (s, assumed)."""
    replan: str = "after_detection"
    """'never': heads found after the first look wait for a later stop; 'after_detection': the heads
    left are sequenced again from where the arm is after every look."""
    match_gate: float = 0.02
    """A new detection is the known head nearest to it within this distance (m): below a head's
    diameter (25 mm), well above the localisation error."""

    def __post_init__(self) -> None:
        if self.kind not in PERCEPTION_KINDS:
            raise ValueError(
                f"perception.kind must be one of {', '.join(PERCEPTION_KINDS)}, got {self.kind!r}"
            )
        if self.replan not in REPLAN:
            raise ValueError(f"perception.replan must be one of {', '.join(REPLAN)}, got {self.replan!r}")
        check_ranges("perception", self, PERCEPTION_RANGES, _PERCEPTION_OPEN)
        if not self.min_depth < self.max_depth:
            raise ValueError(
                f"perception.max_depth must lie above min_depth ({self.min_depth}), got {self.max_depth!r}"
            )
        if not (0 <= self.min_visible_fraction < self.full_visible_fraction <= 1):
            raise ValueError(
                "perception.min_visible_fraction and full_visible_fraction must satisfy "
                f"0 <= min < full <= 1, got {self.min_visible_fraction!r} and {self.full_visible_fraction!r}"
            )
        if not (isinstance(self.redetect_every, int) and 1 <= self.redetect_every <= 10**6):
            raise ValueError(
                f"perception.redetect_every must be an integer >= 1, got {self.redetect_every!r}"
            )
        if not (isinstance(self.samples_per_head, int) and 4 <= self.samples_per_head <= 1000):
            raise ValueError(
                f"perception.samples_per_head must be an integer in 4..1000, got {self.samples_per_head!r}"
            )
        for key in ("mount", "look_at"):
            if not all(math.isfinite(v) and abs(v) <= 10 for v in getattr(self, key)):
                raise ValueError(
                    f"perception.{key} must be 3 finite numbers within 10 m, got {getattr(self, key)!r}"
                )
        axis = np.subtract(self.look_at, self.mount)
        if np.linalg.norm(axis) < 1e-3:
            raise ValueError("perception.look_at must lie away from perception.mount")
        if np.linalg.norm(np.cross(axis / np.linalg.norm(axis), [1.0, 0.0, 0.0])) < 1e-3:
            raise ValueError("perception.look_at: the camera cannot look along the row (its image x axis)")

    @property
    def enabled(self) -> bool:
        return self.kind == "stereo"

    def detection_probability(self, visible_fraction: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """The detector's curve: 0 below ``min_visible_fraction``, rising linearly to ``recall`` at
        ``full_visible_fraction`` and flat beyond."""
        v = np.asarray(visible_fraction, dtype=np.float64)
        ramp = (v - self.min_visible_fraction) / (self.full_visible_fraction - self.min_visible_fraction)
        return self.recall * np.clip(ramp, 0.0, 1.0) * (v >= self.min_visible_fraction)


@dataclass(frozen=True)
class StereoRig:
    """The two eyes' poses (arm frame) and intrinsics; projection, field of view and triangulation."""

    config: PerceptionConfig

    # The rig's pose is fixed by its configuration: computed once (a look projects thousands of
    # points through it), and read-only so no caller can move the rig by accident.
    @functools.cached_property
    def rotation(self) -> NDArray[np.float64]:
        """Columns: the eyes' image x, image y and backward (-optical) axes in the arm frame."""
        forward = np.subtract(self.config.look_at, self.config.mount)
        forward = forward / np.linalg.norm(forward)
        back = -forward
        x = np.array([1.0, 0.0, 0.0]) - forward[0] * forward
        x /= np.linalg.norm(x)
        y = np.cross(back, x)
        return _read_only(np.column_stack([x, y, back]))

    @functools.cached_property
    def eyes(self) -> NDArray[np.float64]:
        """(2, 3): the left and the right eye's centre."""
        half = 0.5 * self.config.baseline * self.rotation[:, 0]
        mount = np.asarray(self.config.mount, dtype=np.float64)
        return _read_only(np.vstack([mount - half, mount + half]))

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) px: what the field of view spans at the focal length."""
        c = self.config
        width = 2 * c.focal_length * math.tan(math.radians(c.horizontal_fov) / 2)
        height = 2 * c.focal_length * math.tan(math.radians(c.vertical_fov) / 2)
        return max(1, round(width)), max(1, round(height))

    def in_eye(self, points: NDArray[np.float64], eye: int) -> NDArray[np.float64]:
        """(N, 3) points in eye ``eye``'s frame."""
        return (np.asarray(points, dtype=np.float64) - self.eyes[eye]) @ self.rotation

    def depth(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Depth along the optical axis from the left eye (m)."""
        return -self.in_eye(points, 0)[:, 2]

    def in_view(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each point lies in both eyes' field of view and depth range."""
        c = self.config
        tan_h, tan_v = (
            math.tan(math.radians(c.horizontal_fov) / 2),
            math.tan(math.radians(c.vertical_fov) / 2),
        )
        seen = np.ones(len(points), dtype=bool)
        for eye in (0, 1):
            q = self.in_eye(points, eye)
            z = -q[:, 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                seen &= (z >= c.min_depth) & (z <= c.max_depth)
                seen &= (np.abs(q[:, 0]) <= tan_h * z) & (np.abs(q[:, 1]) <= tan_v * z)
        return seen

    def depth_sigma(self, depth: float | NDArray[np.float64]) -> NDArray[np.float64]:
        """The first-order depth noise ``Z^2 s_d / (f b)`` (m)."""
        c = self.config
        return np.asarray(depth, dtype=np.float64) ** 2 * c.disparity_noise / (c.focal_length * c.baseline)

    def measure(self, points: NDArray[np.float64], rng: np.random.Generator) -> NDArray[np.float64]:
        """Where the rig puts each (in view) point: pixel and disparity noise, then triangulation."""
        c = self.config
        f, b = c.focal_length, c.baseline
        left, right = self.in_eye(points, 0), self.in_eye(points, 1)
        z_left, z_right = -left[:, 2], -right[:, 2]
        u_left, v = f * left[:, 0] / z_left, f * left[:, 1] / z_left  # about the principal point
        disparity = u_left - f * right[:, 0] / z_right
        n = len(points)
        u_left = u_left + c.pixel_noise * rng.standard_normal(n)
        v = v + c.pixel_noise * rng.standard_normal(n)
        disparity = np.maximum(disparity + c.disparity_noise * rng.standard_normal(n), 1e-6)
        z = f * b / disparity
        in_left = np.column_stack([u_left * z / f, v * z / f, -z])
        return self.eyes[0] + in_left @ self.rotation.T

    def calibration_offset(self, rng: np.random.Generator) -> NDArray[np.float64]:
        """The rig's fixed camera-to-arm offset (m), one draw per run."""
        return self.config.calibration_error * rng.standard_normal(3)


def _read_only(array: NDArray[np.float64]) -> NDArray[np.float64]:
    array.flags.writeable = False
    return array


def add_cameras(spec: mujoco.MjSpec, config: PerceptionConfig, base: mujoco.MjsBody) -> None:
    """The two eyes as MuJoCo cameras on the arm's base body (which moves with the chassis), and an
    offscreen buffer large enough to render their images."""
    rig = StereoRig(config)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rig.rotation.reshape(-1))
    for name, eye in zip((names.LEFT_EYE_CAMERA, names.RIGHT_EYE_CAMERA), rig.eyes, strict=True):
        base.add_camera(name=name, pos=list(eye), quat=list(quat), fovy=config.vertical_fov)
    width, height = rig.image_size
    spec.visual.global_.offwidth = max(spec.visual.global_.offwidth, width)
    spec.visual.global_.offheight = max(spec.visual.global_.offheight, height)
