"""``FertilizeConfig``: the nozzle path, the dose, the valve, the order and the need rule of a fertilizing arm."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from rowsight.act.fertilize.need import NeedRule, need_rule
from rowsight.core.config import bounded, check_fields

ORDERS: tuple[str, ...] = ("paper", "optimised")


@dataclass(frozen=True)
class FertilizeConfig:
    """How the arm fertilizes each plant (defaults are a reading of paper 001, section 3.5).

    Attributes:
        order: ``"paper"`` (the plant nearest the arm base's axis first) or ``"optimised"`` (a short tour
            from home through the circles' starts and back).
        radial_clearance_m: The nozzle circles at the canopy radius R plus this (metres).
        vertical_clearance_m: ... and this high above the canopy top (metres).
        clearance_m: Least distance every nozzle pose and the nozzle's body keep from the canopy volume
            (metres); a path that comes closer excludes the plant ("leaves in the way").
        tool_body_m: Length of the nozzle body behind the tip that is checked against the canopy (metres).
        samples_per_circle: Poses per circle (each solved by IK, seeded from the previous one).
        dose_ml_per_m2: Fertilizer per square metre of canopy area: ``dose = dose_ml_per_m2 · π R²`` (ml).
        min_dose_ml, max_dose_ml: The dose is clipped to these (ml).
        flow_ml_per_s: The nozzle's flow (ml/s): a circle lasts ``dose / flow`` unless the arm is slower.
        min_flow_ml_per_s: Lowest flow the nozzle sprays properly (ml/s): a circle that the arm's speed
            limits would make slower than that (a lower flow) is refused.
        valve_latency_s: Delay between a valve command and the spray starting or stopping (seconds); the
            open and close commands are sent this much early.
        travel_clearance_m: Transit moves between plants at this height above the highest canopy top plus
            the vertical clearance (metres).
        transit_samples: Poses checked on each transit segment (joint-space interpolation, by FK).
        need: Need rule name (``threshold`` or ``percentile``, :mod:`rowsight.act.fertilize.need`).
        ndvi_threshold: ``threshold``'s NDVI below which a plant needs fertilizer. Crop- and sensor-specific: set
            it for yours. The default 0.69 separates the simulator's nitrogen-deficient cabbages from the
            well-fed ones on its tuning seeds (100–111); it is not an agronomic constant.
        ndvi_percentile: ``percentile``'s share of the lowest-NDVI plants per group (%).
    """

    order: Literal["paper", "optimised"] = "paper"
    radial_clearance_m: float = bounded(0.03, ge=0.0, le=0.5, unit="m")
    vertical_clearance_m: float = bounded(0.05, ge=0.0, le=0.5, unit="m")
    clearance_m: float = bounded(0.02, ge=0.0, le=0.5, unit="m")
    tool_body_m: float = bounded(0.10, ge=0.0, le=1.0, unit="m")
    samples_per_circle: int = bounded(36, ge=8, le=720)
    dose_ml_per_m2: float = bounded(200.0, gt=0.0, le=1e5, unit="ml/m2")
    min_dose_ml: float = bounded(0.5, ge=0.0, le=1e4, unit="ml")
    max_dose_ml: float = bounded(100.0, gt=0.0, le=1e4, unit="ml")
    flow_ml_per_s: float = bounded(2.0, gt=0.0, le=1e3, unit="ml/s")
    min_flow_ml_per_s: float = bounded(0.5, gt=0.0, le=1e3, unit="ml/s")
    valve_latency_s: float = bounded(0.05, ge=0.0, le=5.0, unit="s")
    travel_clearance_m: float = bounded(0.10, ge=0.0, le=1.0, unit="m")
    transit_samples: int = bounded(8, ge=2, le=200)
    need: str = "threshold"
    ndvi_threshold: float = bounded(0.69, ge=-1.0, le=1.0)
    ndvi_percentile: float = bounded(20.0, ge=0.0, le=100.0, unit="%")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.min_dose_ml > self.max_dose_ml:
            from rowsight.core.errors import ConfigError

            raise ConfigError(f"FertilizeConfig: expected min_dose_ml <= max_dose_ml, got {self.min_dose_ml:g} > "
                              f"{self.max_dose_ml:g}")
        self.need_rule()  # an unknown rule is refused here, with the known ones listed

    def need_rule(self) -> NeedRule:
        """The configured :class:`~rowsight.act.fertilize.need.NeedRule`."""
        if self.need == "threshold":
            return need_rule("threshold", {"threshold": self.ndvi_threshold})
        if self.need == "percentile":
            return need_rule("percentile", {"percentile": self.ndvi_percentile})
        return need_rule(self.need)
