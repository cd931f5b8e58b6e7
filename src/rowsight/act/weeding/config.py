"""``GantryConfig``: the XYZ weeding gantry, its gripper, drop bins and wrist camera (paper 002's defaults).

Frame: the ``gantry`` frame of :class:`rowsight.core.plants.Plants` — origin at the workspace corner on the
nominal soil plane, x and y along the gantry's axes, z up, metres. This package takes **gantry x along the
crop rows** (the cart's forward direction) and **the back of the cart at low x**: the paper's three buckets
sit behind the workspace (``bins="back"``: x just below 0, spread across y); ``bins="side"`` puts them in the
inter-rows beside the workspace (y just outside 0 and 0.8 m, at two positions along x), the layout the paper
proposes to shorten every drop. Positions are of the **tool tip** (the closed jaws' lowest point).

The tool reaches ``travel_x_m`` × ``travel_y_m`` × ``[z_min_m, z_max_m]``; plants are picked only inside
``workspace_x_m`` × ``workspace_y_m`` (the top camera's patch); the bins lie in the travel range outside it
(they take one side of the gantry's stroke, as on the paper's cart).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from rowsight.core.config import bounded, check_fields, from_mapping
from rowsight.core.errors import ConfigError

Pair = tuple[float, float]
Triple = tuple[float, float, float]

#: ``bins="back"``: the paper's buckets behind the workspace (tool x, y in metres).
BACK_BINS_XY_M: tuple[Pair, ...] = ((-0.08, 0.15), (-0.08, 0.40), (-0.08, 0.65))
#: ``bins="side"``: bins in the inter-rows on both sides of the workspace.
SIDE_BINS_XY_M: tuple[Pair, ...] = ((0.20, -0.08), (0.60, -0.08), (0.20, 0.88), (0.60, 0.88))


@dataclass(frozen=True)
class GantryConfig:
    """The gantry, gripper, bins and timing (all distances metres, times seconds).

    Attributes:
        workspace_x_m, workspace_y_m: Where plants may be picked (the patch under the top camera).
        travel_x_m, travel_y_m: Where the tool tip can go (the workspace plus the bins' strip).
        z_min_m, z_max_m: Tool-tip z travel above the nominal soil plane. A pick point below ``z_min_m``
            (a hollow) or above ``z_max_m`` is unreachable.
        safe_z_m: Lowest travel height (the minimum clearance). A level move flies at ``max(safe_z_m, tallest
            keep-out its ground segment passes over + 0.01)`` (:func:`rowsight.act.weeding.path.segment_floor`);
            no stop is below it but the pick point. Raising it costs vertical time on every pick (the z axis
            is the slow one).
        carry_margin_m: How far a pulled weed hangs below the jaws (its lower half and roots): every move that
            carries one is checked, and flies, this much higher; the lift goes this far above the approach
            height. Raising it keeps dangling roots further off the crops, at about
            ``carry_margin_m / max_speed_z_mps`` more seconds per pick (capped at ``z_max_m``).
        max_speed_xy_mps, max_speed_z_mps: Per-axis speed limits (paper: 0.5 m/s; z slower, geared for torque).
        max_accel_xy_mps2, max_accel_z_mps2: Per-axis acceleration limits.
        max_jerk_xy_mps3, max_jerk_z_mps3: Per-axis jerk limits (lower is smoother and slower; 1e9 gives
            trapezoidal velocity profiles).
        gripper_close_s, gripper_open_s: Jaw close / open time (included in the grasp and release states).
        gripper_radius_m: Half-width of the open jaws around the tool axis (the paper's claws): a descent is
            checked as a vertical tool of this radius against every crop keep-out. Raising it excludes more
            weeds near crops.
        min_plant_height_m: Weeds lower than this are not picked: the jaws need stem or leaves above
            ``min_grasp_above_soil_m`` to close on (the paper's gripper failed on plants under 50 mm, a limit
            of its z axis). Raising it leaves more low weeds in the field; lowering it below
            ``min_grasp_above_soil_m`` plans grasps above the plant.
        min_grasp_above_soil_m: Lowest grasp height above the soil: a low weed is grasped here rather than
            at half its height (the jaw pads must not dig into the soil).
        keep_out_margin_m: Clearance added on every side (and on top) of each crop's volume. With the jaws'
            radius the tool's axis stays at least their sum from a crop's measured box; 10 mm was chosen on
            the simulated tuning patches 100–109 (20 mm left 10 % more weeds in the field, no crop touched
            either way). Raising it protects crops measured too small and leaves more weeds beside them.
        unknown_crop_height_m: Height assumed for a crop without depth (its keep-out still stands).
        max_refine_m: Largest xy correction of the pick point accepted from the wrist camera (paper: ~30 mm);
            a larger one is ignored (the wrist matched another plant) and the top camera's point is used.
        wrist_capture_s: Time the gantry holds still for a wrist-camera capture (settling included).
        wrist_camera_offset_m: Wrist camera optical centre relative to the tool tip (it looks straight down).
        wrist_range_m: The wrist camera's depth range ``(near, far)`` (paper: RealSense 405, 0.07–0.5 m): the
            approach height keeps the camera at least *near* above the weed's top.
        approach_clearance_m: The jaws' clearance above the weed's top at the approach point (the capture
            and the refinement hop happen there).
        bins: ``"back"``, ``"side"`` or ``"custom"`` (then ``custom_bins_xy_m``).
        custom_bins_xy_m: Drop positions ``(x, y)`` for ``bins="custom"``.
        drop_z_m: Release height over a bin (``None``: where the tool arrives,
            :func:`~rowsight.act.weeding.path.bin_height`, no extra vertical move).
        home_xyz_m: Where the tool waits before and after a patch.
        state_timeout_s: Longest time any one state of a target may take (gantry clock); longer is a fault.
        path_sample_s: Time step of the logged tool path.
    """

    workspace_x_m: Pair = (0.0, 0.8)
    workspace_y_m: Pair = (0.0, 0.8)
    travel_x_m: Pair = (-0.10, 0.80)
    travel_y_m: Pair = (-0.10, 0.90)
    z_min_m: float = bounded(-0.05, ge=-1.0, le=1.0, unit="m")
    z_max_m: float = bounded(0.35, ge=-1.0, le=2.0, unit="m")
    safe_z_m: float = bounded(0.10, ge=-1.0, le=2.0, unit="m")
    carry_margin_m: float = bounded(0.03, ge=0, le=1.0, unit="m")
    max_speed_xy_mps: float = bounded(0.5, gt=0, le=5.0, unit="m/s")
    max_speed_z_mps: float = bounded(0.2, gt=0, le=5.0, unit="m/s")
    max_accel_xy_mps2: float = bounded(1.5, gt=0, le=100.0, unit="m/s²")
    max_accel_z_mps2: float = bounded(1.0, gt=0, le=100.0, unit="m/s²")
    max_jerk_xy_mps3: float = bounded(15.0, gt=0, le=1e9, unit="m/s³")
    max_jerk_z_mps3: float = bounded(10.0, gt=0, le=1e9, unit="m/s³")
    gripper_close_s: float = bounded(0.4, ge=0, le=10.0, unit="s")
    gripper_open_s: float = bounded(0.3, ge=0, le=10.0, unit="s")
    gripper_radius_m: float = bounded(0.02, ge=0, le=0.2, unit="m")
    min_plant_height_m: float = bounded(0.015, ge=0, le=1.0, unit="m")
    min_grasp_above_soil_m: float = bounded(0.012, ge=0, le=0.5, unit="m")
    keep_out_margin_m: float = bounded(0.01, ge=0, le=0.5, unit="m")
    unknown_crop_height_m: float = bounded(0.20, gt=0, le=2.0, unit="m")
    max_refine_m: float = bounded(0.03, ge=0, le=0.5, unit="m")
    wrist_capture_s: float = bounded(0.3, ge=0, le=10.0, unit="s")
    wrist_camera_offset_m: Triple = (0.0, 0.05, 0.10)
    wrist_range_m: Pair = (0.07, 0.5)
    approach_clearance_m: float = bounded(0.02, ge=0, le=1.0, unit="m")
    bins: Literal["back", "side", "custom"] = "side"
    custom_bins_xy_m: tuple[Pair, ...] = ()
    drop_z_m: float | None = None
    home_xyz_m: Triple = (0.0, 0.0, 0.30)
    state_timeout_s: float = bounded(15.0, gt=0, le=600.0, unit="s")
    path_sample_s: float = bounded(0.02, gt=0, le=1.0, unit="s")

    def __post_init__(self) -> None:
        check_fields(self, "GantryConfig")
        for name in ("workspace_x_m", "workspace_y_m", "travel_x_m", "travel_y_m", "wrist_range_m"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ConfigError(f"GantryConfig.{name}: expected (low, high) with low < high, got {(lo, hi)}")
        for axis in ("x", "y"):
            ws, tr = getattr(self, f"workspace_{axis}_m"), getattr(self, f"travel_{axis}_m")
            if ws[0] < tr[0] or ws[1] > tr[1]:
                raise ConfigError(f"GantryConfig.workspace_{axis}_m: expected inside travel_{axis}_m {tr}, got {ws}")
        if not self.z_min_m < self.safe_z_m <= self.z_max_m:
            raise ConfigError(f"GantryConfig.safe_z_m: expected in ({self.z_min_m:g}, {self.z_max_m:g}] m, "
                              f"got {self.safe_z_m:g}")
        if self.bins == "custom" and not self.custom_bins_xy_m:
            raise ConfigError("GantryConfig.custom_bins_xy_m: expected at least one bin for bins='custom', got none")
        for i, (x, y) in enumerate(self.bins_xy_m):
            if not self.reachable_xy(x, y):
                raise ConfigError(f"GantryConfig bin {i}: expected inside the travel range, got ({x:g}, {y:g}) m")
        if self.drop_z_m is not None and not self.z_min_m <= self.drop_z_m <= self.z_max_m:
            raise ConfigError(f"GantryConfig.drop_z_m: expected within the z travel, got {self.drop_z_m:g}")
        hx, hy, hz = self.home_xyz_m
        if not (self.reachable_xy(hx, hy) and self.z_min_m <= hz <= self.z_max_m):
            raise ConfigError(f"GantryConfig.home_xyz_m: expected inside the travel range, got {self.home_xyz_m}")

    @property
    def bins_xy_m(self) -> tuple[Pair, ...]:
        """The drop positions ``(x, y)`` of the chosen preset (metres)."""
        if self.bins == "back":
            return BACK_BINS_XY_M
        if self.bins == "side":
            return SIDE_BINS_XY_M
        return tuple((float(x), float(y)) for x, y in self.custom_bins_xy_m)

    @property
    def max_velocity(self) -> Triple:
        return (self.max_speed_xy_mps, self.max_speed_xy_mps, self.max_speed_z_mps)

    @property
    def max_acceleration(self) -> Triple:
        return (self.max_accel_xy_mps2, self.max_accel_xy_mps2, self.max_accel_z_mps2)

    @property
    def max_jerk(self) -> Triple:
        return (self.max_jerk_xy_mps3, self.max_jerk_xy_mps3, self.max_jerk_z_mps3)

    def reachable_xy(self, x: float, y: float) -> bool:
        """Whether the tool can reach ``(x, y)`` (metres)."""
        return self.travel_x_m[0] <= x <= self.travel_x_m[1] and self.travel_y_m[0] <= y <= self.travel_y_m[1]

    def in_workspace(self, x: float, y: float) -> bool:
        """Whether ``(x, y)`` is inside the pick workspace."""
        return (self.workspace_x_m[0] <= x <= self.workspace_x_m[1]
                and self.workspace_y_m[0] <= y <= self.workspace_y_m[1])

    @staticmethod
    def from_mapping(mapping: dict[str, Any] | None, where: str = "gantry") -> GantryConfig:
        """Build from a YAML mapping (unknown keys and out-of-range values raise :class:`ConfigError`)."""
        return from_mapping(GantryConfig, mapping, where=where)
