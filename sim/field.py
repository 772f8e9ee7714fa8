"""Safflower rows, plants and capitula; chassis stops and the heads in reach at each.

World frame: x along the rows, y across them, z up, ground at z = 0. The worked
row (the one the chassis straddles) runs along y = 0; neighbouring rows, kept
for context, sit at multiples of the row spacing.

Sampling model (per plant, then per head), all draws from one seeded generator:

* Plants stand on an exact grid: ``plant_spacing`` along x, ``row_spacing``
  across (the seed paper's field survey in Jimusaer, Xinjiang: 150 mm and
  600 mm, section 1.1.2).
* Plant height (top of the canopy) ~ Normal(mean, sd), clipped to
  [0.5, 1.5] x mean.
* Open capitula per plant (the heads ready at one picking pass) ~ negative
  binomial with the given mean and dispersion ``k`` (variance mu + mu^2/k);
  counts of fruiting bodies per plant are over-dispersed, and a Poisson would
  understate plant-to-plant variation.
* Each head: azimuth uniform about the stem; radial distance from the stem
  ~ Rayleigh(``head_radial_spread``), clipped to ``max_radial``; depth below
  the plant top ~ half-normal(``head_vertical_spread``), clipped to
  ``max_depth``. Whether the camera sees it is the geometry's business
  (sim.perception casts sight lines through the crop).
* Each head hangs on a straight branch from the main stem, leaving the stem
  ``branch_rise`` x radial distance below the head.

The per-variety numbers (scenarios/field-*.toml) are assumptions chosen so that
one arm's workspace holds 31-50 heads on average, as the paper's survey found;
see the scenario files for which are assumed.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray

from safpick.sim.robot import DeltaGeometry, Reach, check_reach, in_workspace

HEAD_RADIUS = 0.014
"""Collision radius of a capitulum (m): heads are 25-30 mm across (assets/safflower/README.md)."""
STEM_RADIUS = 0.005
BRANCH_RADIUS = 0.0025


@dataclass(frozen=True)
class SampledFieldConfig:
    """Parameters of a sampled field (m unless noted)."""

    row_spacing: float = 0.60
    plant_spacing: float = 0.15
    row_length: float = 3.0
    """Length of each row along x, from x = 0 (m). Plants at 0, spacing, ... <= row_length."""
    context_rows: int = 1
    """Rows on each side of the worked row, drawn but out of reach (no collision geoms)."""
    plant_height_mean: float = 0.70
    plant_height_sd: float = 0.05
    heads_per_plant_mean: float = 11.0
    heads_per_plant_dispersion: float = 8.0
    """Negative-binomial k; larger is closer to Poisson."""
    head_radial_spread: float = 0.07
    """Rayleigh scale of the head's distance from its stem (m)."""
    max_radial: float = 0.22
    head_vertical_spread: float = 0.08
    """Half-normal scale of the head's depth below the plant top (m)."""
    max_depth: float = 0.30
    branch_rise: float = 0.6
    """Branch drop below the head per metre of radial distance (dimensionless)."""

    def __post_init__(self) -> None:
        positive = (
            "row_spacing",
            "plant_spacing",
            "row_length",
            "plant_height_mean",
            "heads_per_plant_mean",
            "heads_per_plant_dispersion",
            "head_radial_spread",
            "max_radial",
            "head_vertical_spread",
            "max_depth",
        )
        for key in positive:
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"field.{key} must be a positive number, got {value!r}")
        for key in ("plant_height_sd", "branch_rise"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"field.{key} must be >= 0, got {value!r}")
        if not (isinstance(self.context_rows, int) and 0 <= self.context_rows <= 5):
            raise ValueError(f"field.context_rows must be an integer in 0..5, got {self.context_rows!r}")
        # Upper bounds keep a typo from asking for millions of geoms.
        limits = {
            "row_length": (None, 200.0),
            "plant_spacing": (0.02, None),
            "row_spacing": (0.1, None),
            "heads_per_plant_mean": (None, 100.0),
            "plant_height_mean": (None, 3.0),
        }
        for key, (low, high) in limits.items():
            value = getattr(self, key)
            if (low is not None and value < low) or (high is not None and value > high):
                bound = f">= {low}" if low is not None and value < low else f"<= {high}"
                raise ValueError(f"field.{key} must be {bound}, got {value!r}")
        if self.max_depth >= self.plant_height_mean:
            raise ValueError(
                f"field.max_depth ({self.max_depth}) must be below plant_height_mean "
                f"({self.plant_height_mean})"
            )
        expected = self.expected_heads
        if expected > MAX_FIELD_HEADS:  # within every key's limit, together a field of millions
            raise ValueError(
                f"field: row_length {self.row_length:g} m / plant_spacing {self.plant_spacing:g} m x "
                f"heads_per_plant_mean {self.heads_per_plant_mean:g} x {1 + 2 * self.context_rows} rows "
                f"(context_rows = {self.context_rows}) is about {expected:,.0f} heads, more than the "
                f"{MAX_FIELD_HEADS:,} a cell can hold; shorten the row or thin the plants"
            )

    @property
    def expected_heads(self) -> float:
        """The mean number of heads the field samples: the worked row and its context rows."""
        plants = (self.row_length / self.plant_spacing + 1) * (1 + 2 * self.context_rows)
        return plants * self.heads_per_plant_mean


MAX_FIELD_HEADS = 100_000
"""The most heads a sampled field may expect (the shipped fields' 10 m rows hold about 2 000 with
their context rows): a field of 11 million was still being built after 300 s."""


MAX_STOP_POINTS = 1000
"""The most heads one explicit stop may list: the workspace disc (0.3 m radius, 0.28 m^2) holds
about 300 capitula of 30 mm side by side, and a 3 000-point stop kept 2-opt, LKH and the learned
planner busy for 2-3 minutes and ACO for ever."""


@dataclass(frozen=True)
class ExplicitFieldConfig:
    """Heads given one by one, for a single stop with the chassis at x = 0.

    ``frame = "arm"``: metres in the arm frame (sim.robot). ``frame = "unit_cube"``:
    the seed paper's normalised coordinates, mapped into the workspace by
    :class:`UnitCubeMapping` with ``mapping_scale`` metres per unit.
    """

    points: tuple[tuple[float, float, float], ...] = ()
    frame: str = "arm"
    mapping_scale: float = 0.30

    def __post_init__(self) -> None:
        if self.frame not in ("arm", "unit_cube"):
            raise ValueError(f"field.frame must be 'arm' or 'unit_cube', got {self.frame!r}")
        if len(self.points) == 0:
            raise ValueError("field.points must hold at least one [x, y, z] point")
        if len(self.points) > MAX_STOP_POINTS:
            raise ValueError(
                f"field.points holds {len(self.points)} points; one stop's workspace holds at most "
                f"{MAX_STOP_POINTS} (a CSV of heads in the world frame spreads more over rows of stops)"
            )
        for i, point in enumerate(self.points):
            if len(point) != 3:
                raise ValueError(f"field.points[{i}] must be [x, y, z], got {list(point)!r}")
            if not all(isinstance(c, int | float) and math.isfinite(c) for c in point):
                raise ValueError(f"field.points[{i}] must be finite numbers, got {list(point)!r}")
        first_at: dict[tuple[float, ...], int] = {}
        for i, point in enumerate(self.points):  # one head cannot be picked twice
            j = first_at.setdefault(tuple(float(c) for c in point), i)
            if j != i:
                raise ValueError(f"field.points[{i}] repeats field.points[{j}] ({list(point)!r})")
        if not (math.isfinite(self.mapping_scale) and self.mapping_scale > 0):
            raise ValueError(f"field.mapping_scale must be positive, got {self.mapping_scale!r}")

    def mapping(self, geometry: DeltaGeometry) -> UnitCubeMapping:
        return UnitCubeMapping.for_workspace(geometry, self.mapping_scale)

    def arm_points(self, geometry: DeltaGeometry) -> np.ndarray:
        pts = np.asarray(self.points, dtype=np.float64)
        return self.mapping(geometry).to_arm(pts) if self.frame == "unit_cube" else pts


@dataclass(frozen=True)
class Field:
    """Rows, plants and heads in the world frame. Arrays are read-only.

    Shapes: ``P`` plants, ``H`` heads.
    """

    head_positions: NDArray[np.float64]
    """(H, 3) capitulum centres (m)."""
    head_plant: NDArray[np.int64]
    """(H,) index of the carrying plant, -1 for a free-standing head (explicit lists)."""
    branch_roots: NDArray[np.float64]
    """(H, 3) where each head's branch leaves the stem; NaN rows where there is no plant."""
    plant_positions: NDArray[np.float64]
    """(P, 3) stem bases on the ground (z = 0)."""
    plant_heights: NDArray[np.float64]
    """(P,) canopy top of each plant (m)."""
    plant_row: NDArray[np.int64]
    """(P,) row index, 0 for the worked row, +-1... for context rows."""
    row_spacing: float = 0.60
    plant_spacing: float = 0.15
    row_length: float = 0.0
    metadata: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        heads = self.head_positions
        if heads.ndim != 2 or heads.shape[1] != 3:
            raise ValueError(f"Field.head_positions must have shape (H, 3), got {heads.shape}")
        n = len(heads)
        if self.head_plant.shape != (n,):
            raise ValueError(f"Field.head_plant must have shape ({n},)")
        if self.branch_roots.shape != (n, 3):
            raise ValueError(f"Field.branch_roots must have shape ({n}, 3)")
        if not np.all(np.isfinite(heads)):
            raise ValueError("Field.head_positions holds NaN or inf")
        p = len(self.plant_positions)
        if self.plant_heights.shape != (p,) or self.plant_row.shape != (p,):
            raise ValueError("Field plant arrays disagree in length")
        for arr in (
            heads,
            self.head_plant,
            self.branch_roots,
            self.plant_positions,
            self.plant_heights,
            self.plant_row,
        ):
            arr.setflags(write=False)

    @property
    def n_heads(self) -> int:
        return len(self.head_positions)

    @property
    def n_plants(self) -> int:
        return len(self.plant_positions)

    def worked_row_heads(self) -> NDArray[np.int64]:
        """Indices of heads on the worked row (or free-standing), which get collision geoms."""
        free = self.head_plant < 0
        rows = np.zeros(self.n_heads, dtype=np.int64)
        rows[~free] = self.plant_row[self.head_plant[~free]]
        return np.flatnonzero(rows == 0)


def _negative_binomial(rng: np.random.Generator, mean: float, k: float, size: int) -> NDArray:
    # Gamma-Poisson mixture: rate ~ Gamma(k, mean / k), count ~ Poisson(rate).
    return rng.poisson(rng.gamma(k, mean / k, size=size))


def sample_field(config: SampledFieldConfig, rng: np.random.Generator) -> Field:
    """Sample plants, then heads per plant, for the worked row and its context rows."""
    n_per_row = math.floor(config.row_length / config.plant_spacing + 1e-9) + 1
    rows = np.arange(-config.context_rows, config.context_rows + 1)
    # Worked row first: its plants and heads get the lowest indices.
    rows = np.array(sorted(rows, key=lambda r: (abs(r), r)))
    plant_x = np.arange(n_per_row) * config.plant_spacing
    plant_positions = np.array(
        [[x, r * config.row_spacing, 0.0] for r in rows for x in plant_x], dtype=np.float64
    ).reshape(-1, 3)
    plant_row = np.repeat(rows, n_per_row).astype(np.int64)
    n_plants = len(plant_positions)
    heights = rng.normal(config.plant_height_mean, config.plant_height_sd, size=n_plants)
    heights = np.clip(heights, 0.5 * config.plant_height_mean, 1.5 * config.plant_height_mean)
    counts = _negative_binomial(rng, config.heads_per_plant_mean, config.heads_per_plant_dispersion, n_plants)
    total = int(counts.sum())
    head_plant = np.repeat(np.arange(n_plants), counts).astype(np.int64)
    azimuth = rng.uniform(0.0, 2 * np.pi, size=total)
    radial = np.minimum(rng.rayleigh(config.head_radial_spread, size=total), config.max_radial)
    depth = np.minimum(np.abs(rng.normal(0.0, config.head_vertical_spread, size=total)), config.max_depth)
    stem = plant_positions[head_plant]
    heads = np.column_stack(
        [
            stem[:, 0] + radial * np.cos(azimuth),
            stem[:, 1] + radial * np.sin(azimuth),
            heights[head_plant] - depth,
        ]
    )
    root_z = np.maximum(heads[:, 2] - config.branch_rise * radial, 0.05)
    roots = np.column_stack([stem[:, 0], stem[:, 1], root_z])
    return Field(
        head_positions=heads,
        head_plant=head_plant,
        branch_roots=roots,
        plant_positions=plant_positions,
        plant_heights=heights,
        plant_row=plant_row,
        row_spacing=config.row_spacing,
        plant_spacing=config.plant_spacing,
        row_length=config.row_length,
        metadata={"kind": "sampled", **asdict(config)},
    )


def explicit_field(head_positions: NDArray[np.float64], metadata: dict | None = None) -> Field:
    """Free-standing heads at given world positions (no plants, no stems)."""
    heads = np.asarray(head_positions, dtype=np.float64).reshape(-1, 3)
    n = len(heads)
    return Field(
        head_positions=heads.copy(),
        head_plant=np.full(n, -1, dtype=np.int64),
        branch_roots=np.full((n, 3), np.nan),
        plant_positions=np.zeros((0, 3)),
        plant_heights=np.zeros(0),
        plant_row=np.zeros(0, dtype=np.int64),
        metadata={"kind": "explicit", **(metadata or {})},
    )


@dataclass(frozen=True)
class UnitCubeMapping:
    """Maps the paper's normalised coordinates into the workspace, isotropically.

    ``arm = centre + scale * (u - 0.5)``. One scale on every axis keeps tours
    similar: a Euclidean length in metres is ``scale`` times its paper-unit value,
    a squared length ``scale**2`` times. The default 0.30 m puts the unit cube
    (side 0.30 m, half-diagonal of its square 0.21 m) inside the 0.30 x 0.30 m
    workspace cylinder.

    The paper's coordinates are in its stereo camera's frame; they are taken as
    the arm frame's x, y and z directly (z up). Which axis is which changes where
    the heads sit, not any tour length.
    """

    scale: float = 0.30
    centre: tuple[float, float, float] = (0.0, 0.0, -0.77)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"mapping.scale must be positive, got {self.scale!r}")
        if len(self.centre) != 3 or not all(math.isfinite(c) for c in self.centre):
            raise ValueError(f"mapping.centre must be three finite numbers, got {self.centre!r}")

    @classmethod
    def for_workspace(cls, geometry: DeltaGeometry, scale: float = 0.30) -> UnitCubeMapping:
        return cls(scale=scale, centre=tuple(float(c) for c in geometry.workspace_centre))

    def to_arm(self, unit_points: NDArray[np.float64]) -> NDArray[np.float64]:
        u = np.asarray(unit_points, dtype=np.float64)
        return np.asarray(self.centre) + self.scale * (u - 0.5)

    def to_unit(self, arm_points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(arm_points, dtype=np.float64)
        return (p - np.asarray(self.centre)) / self.scale + 0.5

    def length_to_paper(self, length_m: float) -> float:
        """A Euclidean length in metres expressed in the paper's normalised units."""
        return length_m / self.scale

    def squared_length_to_paper(self, squared_m2: float) -> float:
        return squared_m2 / self.scale**2


@dataclass(frozen=True)
class UnreachableHead:
    """A head that no pick can reach, and why (a :class:`Reach` description)."""

    head: int
    """Field head index (-1 for a bare point with no field head)."""
    reason: str
    point: int = -1
    """Index into the sequenced points, or -1 for a head ruled out before sequencing (at the stop)."""


@dataclass(frozen=True)
class Stop:
    """One chassis stop: where the arm base is and what it can reach there."""

    index: int
    chassis_x: float
    """Chassis position along the row (m); the arm frame origin is (chassis_x, 0, mount_height)."""
    in_workspace: NDArray[np.int64]
    """Head indices inside the workspace cylinder at this stop."""
    reachable: NDArray[np.int64]
    """Subset of ``in_workspace`` that passes every reach test."""
    unreachable: dict[str, int]
    """Count per :class:`Reach` reason name for heads in the cylinder's footprint that fail."""
    unreachable_heads: list[UnreachableHead] = field(default_factory=list)
    """The same heads one by one."""


def stop_positions(row_length: float, workspace_radius: float, overlap: float) -> NDArray:
    """Chassis x positions that cover a row of ``row_length`` with workspace discs.

    Consecutive stops are ``2 * radius - overlap`` apart; the first has its
    workspace starting at x = -overlap/2 so the row's first plant is well inside.
    """
    spacing = 2 * workspace_radius - overlap
    if spacing <= 0:
        raise ValueError(
            f"trial.stop_overlap ({overlap}) must be smaller than the workspace diameter "
            f"({2 * workspace_radius})"
        )
    first = workspace_radius - overlap / 2
    count = max(1, math.ceil((row_length - (first + workspace_radius)) / spacing - 1e-9) + 1)
    return first + spacing * np.arange(count)


def heads_in_arm_frame(field_: Field, chassis_x: float, mount_height: float) -> NDArray[np.float64]:
    return field_.head_positions - np.array([chassis_x, 0.0, mount_height])


def plan_stops(
    field_: Field,
    geometry: DeltaGeometry,
    mount_height: float,
    chassis_xs: NDArray[np.float64],
    every_head: bool = False,
) -> list[Stop]:
    """Which heads lie in the workspace, and which of them are reachable, at each stop.

    Heads above or below the cylinder but within its radius are counted as
    unreachable with reason ``OUTSIDE_WORKSPACE``: they stand in the arm's way
    but cannot be picked from this stop. With ``every_head`` (explicit lists,
    where each head is meant for this stop) every head that fails is counted.
    """
    stops = []
    candidates = field_.worked_row_heads()
    for k, x in enumerate(chassis_xs):
        local = heads_in_arm_frame(field_, float(x), mount_height)[candidates]
        footprint = np.hypot(local[:, 0], local[:, 1]) <= geometry.workspace_radius
        if every_head:
            footprint[:] = True
        idx = candidates[footprint]
        pts = local[footprint]
        reason = check_reach(geometry, pts) if len(pts) else np.zeros(0, dtype=np.int8)
        inside = in_workspace(geometry, pts) if len(pts) else np.zeros(0, dtype=bool)
        counts = {Reach(code).name: int(np.sum(reason == code)) for code in np.unique(reason) if code != 0}
        failing = [
            UnreachableHead(head=int(h), reason=Reach(int(r)).description)
            for h, r in zip(idx, reason, strict=True)
            if r != Reach.OK
        ]
        stops.append(
            Stop(
                index=k,
                chassis_x=float(x),
                in_workspace=idx[inside],
                reachable=idx[reason == Reach.OK],
                unreachable=counts,
                unreachable_heads=failing,
            )
        )
    return stops
