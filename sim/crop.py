"""The crop in the physics: static plants (``rigid``) or jointed plants that bend (``compliant``).

``[crop] kind = "rigid"`` is the first stage's crop: every plant part a static
geom of the world body, touched through a weak "brush" contact (the arm passes
through it). ``"compliant"`` (the default) makes the worked row's plants in a
stop's window bodies that bend:

* the main stem is a chain of ``stem_segments`` capsules from the ground, each
  jointed to the one below by two hinges (bending about x and y; no twist);
* each branch is a capsule jointed to the stem segment it leaves by two hinges
  about the axes across it, with its capitulum a body (a sphere with mass) fixed
  at its end; a head closer to its stem than its own radius sits on the stem;
* every hinge is a linear spring with a damper. A branch's stiffness is the
  cantilever's, k = 3 E I / L at its root (tip stiffness 3 E I / L^3, L the
  branch to the head's centre). The stem's joints share one stiffness, chosen
  so that the chain's tip stiffness is the whole stem's cantilever value
  3 E I / H^3 (H the plant height): for joints at heights z_i under a tip load,
  the tip compliance is sum((H - z_i)^2) / k. Damping is 2 zeta sqrt(k m) with m
  the joint's own inertia at rest (MuJoCo's ``dof_M0``);
* the plants hold their sampled shape at rest: gravity is compensated on every
  plant body (``gravcomp = 1``), since the field samples the loaded shape.

Arm-crop contacts of the compliant crop are ordinary frictionless contacts
(critically damped, time constant 0.04 s): the nozzle, platform and rods push
the plants aside. Plant parts do not collide with each other (assumed, to keep
the step cheap). Plants outside the window, and the context rows, stay static.

A plant part is damaged when its bending stress passes the tissue's bending
strength: the moment at a hinge is k theta, the stress k theta r / I, so the
damage angle is ``bending_strength * I / (r k)``.

Every figure and its source, measured or assumed: ``assets/safflower/README.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from safpick.sim import names
from safpick.sim.arm_model import CROP_BIT
from safpick.sim.field import BRANCH_RADIUS, HEAD_RADIUS, STEM_RADIUS, Field
from safpick.sim.ranges import check_ranges

CROP_KINDS = ("compliant", "rigid")

HEAD_RGBA = (0.95, 0.35, 0.05, 1.0)
STEM_RGBA = (0.35, 0.55, 0.20, 1.0)
CONTEXT_RGBA = (0.35, 0.55, 0.20, 0.5)
# The rigid crop's contact: a weak "brush" penalty. Static plants with a contact as
# stiff as a real obstacle would jam the arm on the first stem it sweeps, where a real
# stem bends away. Direct stiffness/damping (negative solref) with a tiny impedance
# gives about 0.1 N per contact (median) and 11 N at worst (benchmarks/bench_cell.py).
# priority = 1 makes the crop's settings win in every arm-crop pair; condim 1
# (frictionless) keeps one constraint row per contact.
BRUSH_CONTACT = {
    "priority": 1,
    "condim": 1,
    "solref": [-100.0, -10.0],
    "solimp": [0.0001, 0.0001, 0.001, 0.5, 2.0],
}
COMPLIANT_SOLREF = (0.04, 1.0)
"""Arm-crop contacts of jointed plants: a critically damped contact with twice MuJoCo's default time
constant (0.02 s). At the default, a few plant parts pressed at once between the light rods and the
platform made the closed chains diverge (a seeded stop of field-yuhong1); at 0.04 s they do not, for
a millimetre or two more penetration."""
SLEEP_TOLERANCE = 1e-5
"""Velocity below which MuJoCo may put a still plant to sleep (its default is 1e-3)."""
MAX_OMEGA_DT = 0.5
"""A hinge's natural frequency times the timestep stays below this: MuJoCo integrates joint springs
explicitly, and a head close to its stem would otherwise ring faster than the 2 ms step can follow.
Where a hinge is stiffer, armature is added until it is not (a numerical guard, counted by
:func:`tune_hinges`)."""


CROP_RANGES: dict[str, tuple[float, float, str]] = {
    # Herbaceous stems, from seedlings to a sunflower's; tissue from soft green stems (about 10 MPa)
    # to wood along the grain (10-20 GPa, bending strength to about 150 MPa); any plant tissue's
    # density; a capitulum up to 100 g (a safflower head weighs grams: 20 times the default).
    "stem_base_diameter": (0.0, 0.05, "m"),
    "stem_top_diameter": (0.0, 0.05, "m"),
    "elastic_modulus": (1e6, 5e10, "Pa"),
    "bending_strength": (1e4, 3e8, "Pa"),
    "tissue_density": (50.0, 1500.0, "kg/m^3"),
    "head_mass": (0.0, 0.1, "kg"),
    "damping_ratio": (0.0, 10.0, ""),
}
"""Valid range of each [crop] number (low, high, unit)."""
_CROP_OPEN = frozenset({"stem_base_diameter", "stem_top_diameter", "head_mass", "damping_ratio"})


@dataclass(frozen=True)
class CropConfig:
    """The ``[crop]`` table: which crop, and the plant tissue's mechanics (SI units)."""

    kind: str = "compliant"
    """'compliant' (jointed plants in the stop's window) or 'rigid' (the first stage's static crop)."""
    stem_segments: int = 3
    """Rigid pieces of the main stem, each on two bending hinges."""
    stem_base_diameter: float = 0.010
    """Main stem diameter at the ground (m; assumed, as canola and sunflower stems of this height)."""
    stem_top_diameter: float = 0.005
    """Main stem diameter at its top (m): the neck under a capitulum, 4.73 mm on average (Zhang et al.)."""
    elastic_modulus: float = 1.5e9
    """Young's modulus of stem and branch tissue (Pa): canola stems, 1.57-2.04 GPa (assumed for safflower)."""
    bending_strength: float = 30e6
    """Bending stress at which stem or branch tissue fails (Pa): canola and chickpea stems (assumed)."""
    tissue_density: float = 900.0
    """Density of green stem tissue (kg/m^3), for the parts' mass (assumed)."""
    head_mass: float = 0.005
    """Mass of one capitulum (kg): a 25 x 25 x 22 mm head at 0.6-0.9 g/cm^3 (derived, assumed)."""
    damping_ratio: float = 0.10
    """Damping ratio of every hinge (leafy trees and reeds, Moore & Maguire 2004; assumed); above 1 a
    plant is overdamped (it creeps back instead of swinging)."""

    def __post_init__(self) -> None:
        if self.kind not in CROP_KINDS:
            raise ValueError(f"crop.kind must be one of {', '.join(CROP_KINDS)}, got {self.kind!r}")
        if not (isinstance(self.stem_segments, int) and 3 <= self.stem_segments <= 12):
            raise ValueError(f"crop.stem_segments must be an integer in 3..12, got {self.stem_segments!r}")
        check_ranges("crop", self, CROP_RANGES, _CROP_OPEN)

    @property
    def compliant(self) -> bool:
        return self.kind == "compliant"

    def stem_radius(self, z: NDArray[np.float64] | float, height: float) -> NDArray[np.float64]:
        """The stem's radius (m) at height ``z``: it tapers linearly from base to top."""
        share = np.asarray(z, dtype=np.float64) / height
        return (self.stem_base_diameter + share * (self.stem_top_diameter - self.stem_base_diameter)) / 2

    def stem_radii(self, height: float = 1.0) -> NDArray[np.float64]:
        """Each stem segment's mean radius (m), for its capsule."""
        ends = self.stem_radius(np.linspace(0.0, height, self.stem_segments + 1), height)
        return (ends[:-1] + ends[1:]) / 2

    def _segment_compliance(self, height: float) -> NDArray[np.float64]:
        """Each segment's share of the tapered cantilever's tip compliance, the integral over the
        segment of (H - z)^2 / (E I(z)) (m/N; Gauss-Legendre, exact to rounding for this taper)."""
        nodes, weights = np.polynomial.legendre.leggauss(12)
        edges = height * np.arange(self.stem_segments + 1) / self.stem_segments
        low, high = edges[:-1, None], edges[1:, None]
        z = (low + high) / 2 + (high - low) / 2 * nodes
        inertia = np.pi * self.stem_radius(z, height) ** 4 / 4
        integrand = (height - z) ** 2 / (self.elastic_modulus * inertia)
        return ((high - low)[:, 0] / 2) * (integrand @ weights)

    def stem_hinge_stiffness(self, height: float) -> NDArray[np.float64]:
        """Each stem hinge's stiffness (N m/rad), matched segment by segment to the tapered
        cantilever under a tip load: (H - z_i)^2 over the segment's share of the tip compliance. The
        chain's tip stiffness is then the stem's own (:meth:`stem_tip_stiffness`)."""
        z = height * np.arange(self.stem_segments) / self.stem_segments
        return (height - z) ** 2 / self._segment_compliance(height)

    def stem_tip_stiffness(self, height: float) -> float:
        """The tapered stem's cantilever tip stiffness (N/m): 1 / integral of (H - z)^2 / (E I(z));
        3 E I / H^3 for a stem of one section."""
        return float(1.0 / self._segment_compliance(height).sum())

    def branch_hinge_stiffness(self, length: float) -> float:
        """A branch's root stiffness (N m/rad): the cantilever's 3 E I / L."""
        return 3.0 * self.elastic_modulus * second_moment(BRANCH_RADIUS) / length

    def damage_angle(self, radius: float, stiffness: float) -> float:
        """The hinge angle (rad) at which the part's bending stress reaches the tissue's strength."""
        return self.bending_strength * second_moment(radius) / (radius * stiffness)


def second_moment(radius: float) -> float:
    """Area moment of inertia of a solid round section (m^4)."""
    return math.pi * radius**4 / 4.0


@dataclass(frozen=True)
class CropParts:
    """What the builder made of the crop in a cell (names, so later code resolves its own ids)."""

    stem_hinges: tuple[str, ...] = ()
    branch_hinges: tuple[str, ...] = ()
    hinge_damage_angle: tuple[float, ...] = ()
    """Per hinge (stem hinges first, then branch hinges): the angle that breaks the part (rad)."""
    hinge_stiffness: tuple[float, ...] = ()
    hinge_plant: tuple[int, ...] = ()
    """The plant each hinge belongs to (field index)."""
    head_bodies: tuple[int, ...] = ()
    """Field index of every head that is a body of its own (it can move)."""
    plants: tuple[int, ...] = ()
    """Field index of every jointed plant."""


# -- building --------------------------------------------------------------------------------------


def crop_in_window(
    field_: Field, window: tuple[float, float] | None, context: bool
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Plants and heads to build: stems (or free heads) inside ``window`` along x, and
    the context rows only if ``context``."""
    lo, hi = window if window is not None else (-np.inf, np.inf)
    plant_x = field_.plant_positions[:, 0]
    wanted = (plant_x >= lo) & (plant_x <= hi)
    if not context:
        wanted &= field_.plant_row == 0
    plants = np.flatnonzero(wanted)
    keep_plant = np.zeros(field_.n_plants, dtype=bool)
    keep_plant[plants] = True
    free = field_.head_plant < 0
    head_x = field_.head_positions[:, 0]
    in_window = np.where(free, (head_x >= lo) & (head_x <= hi), False)
    in_window[~free] = keep_plant[field_.head_plant[~free]]
    return plants, np.flatnonzero(in_window)


def add_crop(
    spec: mujoco.MjSpec,
    field_: Field,
    config: CropConfig,
    window: tuple[float, float] | None,
    context: bool,
) -> CropParts:
    """The crop of ``window`` (world x) into ``spec``: jointed worked-row plants for the compliant
    crop, static geoms for everything else. Head geoms are named after their field index."""
    plants, heads = crop_in_window(field_, window, context)
    jointed = {int(p) for p in plants if field_.plant_row[p] == 0} if config.compliant else set()
    static_heads = [h for h in heads if int(field_.head_plant[h]) not in jointed]
    _add_static_crop(spec, field_, [p for p in plants if int(p) not in jointed], static_heads, config)
    if not jointed:
        return CropParts()
    # Plants at rest sleep (MuJoCo's sleeping trees): a stop's crop costs little until the arm
    # touches it, and contact wakes a plant. The robot never sleeps.
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    # Asleep a plant is frozen where it is: it may fall asleep only all but still, within a few
    # hundredths of a millimetre of its rest (MuJoCo's default tolerance left stems 1.6 mm off).
    spec.option.sleep_tolerance = SLEEP_TOLERANCE
    for body in spec.worldbody.bodies:
        body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    moving = [h for h in heads if h not in static_heads]
    return _add_jointed_plants(spec, field_, sorted(jointed), moving, config)


def _collision(config: CropConfig, jointed: bool) -> dict:
    """Contact settings of a crop geom: real contacts for the parts that can give way (jointed plants),
    the brush for static parts, which would jam the arm."""
    if jointed:
        return {
            "contype": CROP_BIT,
            "conaffinity": 0,
            "priority": 1,
            "condim": 1,  # frictionless, as the rigid crop's: with friction 0.5 the chains diverged
            "solref": list(COMPLIANT_SOLREF),
        }
    return {"contype": CROP_BIT, "conaffinity": 0, **BRUSH_CONTACT}


def _add_static_crop(
    spec: mujoco.MjSpec, field_: Field, plants: list[int], heads: list[int], config: CropConfig
) -> None:
    """Static geoms of the world body; only the worked row's collide."""
    world = spec.worldbody
    collide = np.zeros(field_.n_heads, dtype=bool)
    collide[field_.worked_row_heads()] = True
    crop = _collision(config, jointed=False)
    drawn = {"contype": 0, "conaffinity": 0}
    for p in plants:
        base = field_.plant_positions[p]
        top = base + np.array([0.0, 0.0, field_.plant_heights[p]])
        worked = field_.plant_row[p] == 0
        world.add_geom(
            name=names.stem_geom(p),
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[*base, *top],
            size=[STEM_RADIUS, 0, 0],
            rgba=list(STEM_RGBA if worked else CONTEXT_RGBA),
            group=2,
            **(crop if worked else drawn),
        )
    for h in heads:
        head = field_.head_positions[h]
        kind = crop if collide[h] else drawn
        root = field_.branch_roots[h]
        if np.all(np.isfinite(root)) and np.linalg.norm(head - root) > HEAD_RADIUS:
            # The branch stops at the head's surface so the two do not overlap.
            direction = (head - root) / np.linalg.norm(head - root)
            world.add_geom(
                name=names.branch_geom(h),
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*root, *(head - HEAD_RADIUS * direction)],
                size=[BRANCH_RADIUS, 0, 0],
                rgba=list(STEM_RGBA if collide[h] else CONTEXT_RGBA),
                group=2,
                **kind,
            )
        world.add_geom(
            name=names.head_geom(h) if collide[h] else f"context_head_{h}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=list(head),
            size=[HEAD_RADIUS, 0, 0],
            rgba=list(HEAD_RGBA),
            group=2,
            **kind,
        )


def _across(direction: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit axes perpendicular to ``direction`` and to each other: a part's bending axes."""
    u = np.cross(direction, [0.0, 0.0, 1.0])
    if np.linalg.norm(u) < 1e-6:  # a vertical part bends about x and y
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(direction, u)


def _add_hinges(body: mujoco.MjsBody, name: str, axes: tuple, stiffness: float) -> list[str]:
    made = []
    for k, axis in enumerate(axes):
        joint_name = f"{name}_bend{k}"
        body.add_joint(
            name=joint_name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis), stiffness=[stiffness, 0, 0]
        )
        made.append(joint_name)
    return made


def jointed_stem_height(field_: Field, plant: int, heads: list[int]) -> float:
    """How tall a jointed stem is: up to the highest point it carries (a branch root, or a head sitting
    on it), not to the sampled canopy top. A bare stem tip standing above the heads would be pushed
    down along its axis by the platform, which a straight chain of hinges cannot buckle away from."""
    carried = [
        float(field_.branch_roots[h, 2])
        if np.linalg.norm(field_.head_positions[h] - field_.branch_roots[h]) > HEAD_RADIUS
        else float(field_.head_positions[h, 2])
        for h in heads
    ]
    return max(carried, default=float(field_.plant_heights[plant]))


def _add_jointed_plants(
    spec: mujoco.MjSpec, field_: Field, plants: list[int], heads: list[int], config: CropConfig
) -> CropParts:
    crop = _collision(config, jointed=True)
    by_plant: dict[int, list[int]] = {p: [] for p in plants}
    for h in heads:
        by_plant[int(field_.head_plant[h])].append(int(h))
    stem_hinges, branch_hinges, stem_limits, branch_limits = [], [], [], []
    stem_k, branch_k, head_bodies, stem_plant, branch_plant = [], [], [], [], []
    for p in plants:
        base = field_.plant_positions[p]
        height = jointed_stem_height(field_, p, by_plant[p])
        piece = height / config.stem_segments
        k_stems = config.stem_hinge_stiffness(height)
        radii = config.stem_radii(height)
        hinge_radii = config.stem_radius(piece * np.arange(config.stem_segments), height)
        parent, parent_origin = spec.worldbody, np.zeros(3)
        segments = []
        for i in range(config.stem_segments):
            origin = base + np.array([0.0, 0.0, i * piece])
            body = parent.add_body(name=names.stem_body(p, i), pos=list(origin - parent_origin), gravcomp=1.0)
            k_stem = float(k_stems[i])
            made = _add_hinges(body, names.stem_body(p, i), _across(np.array([0.0, 0.0, 1.0])), k_stem)
            stem_hinges += made
            stem_k += [k_stem] * len(made)
            stem_limits += [config.damage_angle(float(hinge_radii[i]), k_stem)] * len(made)
            stem_plant += [p] * len(made)
            body.add_geom(
                name=names.stem_geom(p) if i == 0 else names.stem_piece_geom(p, i),
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, 0, 0, piece],
                size=[float(radii[i]), 0, 0],
                density=config.tissue_density,
                rgba=list(STEM_RGBA),
                group=2,
                **crop,
            )
            segments.append((body, origin))
            parent, parent_origin = body, origin
        for h in by_plant[p]:
            made, k_branch = _add_branch(segments, piece, field_, h, config, crop, spec.option.timestep)
            head_bodies.append(h)
            if made:
                branch_hinges += made
                branch_plant += [p] * len(made)
                branch_k += [k_branch] * len(made)
                branch_limits += [config.damage_angle(BRANCH_RADIUS, k_branch)] * len(made)
    return CropParts(
        stem_hinges=tuple(stem_hinges),
        branch_hinges=tuple(branch_hinges),
        hinge_damage_angle=tuple(stem_limits + branch_limits),
        hinge_stiffness=tuple(stem_k + branch_k),
        hinge_plant=tuple(stem_plant + branch_plant),
        head_bodies=tuple(head_bodies),
        plants=tuple(plants),
    )


def branch_mass(config: CropConfig, length: float) -> float:
    return config.tissue_density * math.pi * BRANCH_RADIUS**2 * length


def _add_branch(
    segments: list, piece: float, field_: Field, h: int, config: CropConfig, crop: dict, timestep: float
) -> tuple[list[str], float]:
    """Head ``h`` on its branch, jointed to the stem segment the branch leaves (or fixed on the stem
    where the head touches it); returns the branch's hinges and their stiffness."""
    head = field_.head_positions[h]
    root = field_.branch_roots[h]
    stem_body, stem_origin = segments[min(int(root[2] // piece), len(segments) - 1)]
    length = float(np.linalg.norm(head - root))
    head_geom = {
        "name": names.head_geom(h),
        "type": mujoco.mjtGeom.mjGEOM_SPHERE,
        "size": [HEAD_RADIUS, 0, 0],
        "mass": config.head_mass,
        "rgba": list(HEAD_RGBA),
        "group": 2,
        **crop,
    }
    if length <= HEAD_RADIUS:  # the head sits on the stem
        carrier = stem_body.add_body(name=names.head_body(h), pos=list(head - stem_origin), gravcomp=1.0)
        carrier.add_geom(**head_geom)
        return [], 0.0
    direction = (head - root) / length
    branch = stem_body.add_body(name=names.branch_body(h), pos=list(root - stem_origin), gravcomp=1.0)
    stiffness = config.branch_hinge_stiffness(length)
    inertia = config.head_mass * length**2 + branch_mass(config, length) * length**2 / 3.0
    # A branch that would ring faster than the step can follow is too stiff to matter (its head moves
    # well under a millimetre under a newton): it is fixed to the stem, which saves two joints.
    made = (
        _add_hinges(branch, names.branch_body(h), _across(direction), stiffness)
        if math.sqrt(stiffness / inertia) * timestep <= MAX_OMEGA_DT
        else []
    )
    branch.add_geom(
        name=names.branch_geom(h),
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, *((length - HEAD_RADIUS) * direction)],
        size=[BRANCH_RADIUS, 0, 0],
        density=config.tissue_density,
        rgba=list(STEM_RGBA),
        group=2,
        **crop,
    )
    carrier = branch.add_body(name=names.head_body(h), pos=list(head - root), gravcomp=1.0)
    carrier.add_geom(**head_geom)
    return made, stiffness


def tune_hinges(spec: mujoco.MjSpec, model: mujoco.MjModel, parts: CropParts, config: CropConfig) -> int:
    """Armature where a hinge would ring too fast for the step, and damping, from ``model`` (compiled at
    rest), written into ``spec``; returns how many hinges needed armature.

    Damping is stiffness-proportional per plant, c = 2 zeta k / omega_1, with omega_1 the plant's
    lowest natural frequency (the generalized eigenproblem of its hinges' stiffness and mass
    matrices): its first sway mode then has the damping ratio asked for, and faster modes more."""
    omega_max = MAX_OMEGA_DT / model.opt.timestep
    hinges = (*parts.stem_hinges, *parts.branch_hinges)
    dofs = np.array([model.jnt_dofadr[model.joint(name).id] for name in hinges], dtype=np.int64)
    stiffness = np.asarray(parts.hinge_stiffness, dtype=np.float64)
    armature = np.maximum(stiffness / omega_max**2 - model.dof_M0[dofs], 0.0)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    plant_of = np.asarray(parts.hinge_plant, dtype=np.int64)
    damping = np.zeros(len(hinges))
    for plant in np.unique(plant_of):
        mine = np.flatnonzero(plant_of == plant)
        m = mass[np.ix_(dofs[mine], dofs[mine])] + np.diag(armature[mine])
        scale = 1.0 / np.sqrt(stiffness[mine])  # K^-1/2 M K^-1/2: its largest eigenvalue is 1 / omega_1^2
        omega_1 = 1.0 / math.sqrt(float(np.linalg.eigvalsh(scale[:, None] * m * scale[None, :]).max()))
        damping[mine] = 2.0 * config.damping_ratio * stiffness[mine] / omega_1
    for k, name in enumerate(hinges):
        joint = spec.joint(name)
        joint.armature = float(armature[k])
        joint.damping = [float(damping[k]), 0, 0]
    return int(np.sum(armature > 0))
