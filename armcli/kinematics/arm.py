"""The arm: geometry, joint limits and home pose of a yaw + three-pitch arm, validated on construction."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from armcli.errors import ArmSpecError

TWO_PI = 2.0 * math.pi


#: Joint angles may exceed a limit by this much from rounding before they count as violating it (rad).
LIMIT_ROUNDING_RAD = 1e-12
#: The sizes an arm's lengths and radii may have, m: from a millimetre (smaller, and the solvers' fixed
#: tolerances stop making sense) to a kilometre (larger, and no teleoperation study needs it).
MIN_SIZE_M = 1e-3
MAX_SIZE_M = 1e3


@dataclass(frozen=True)
class ArmSpec:
    """Geometry, limits and home pose of a yaw + three-pitch arm.

    Parameters
    ----------
    name : str
        Short name shown in output.
    base_height_m : float
        Height of the first pitch joint (the shoulder) above the floor, m.
    link_lengths_m : tuple of 3 float
        Lengths of the upper arm, forearm and hand (to the end-effector centre), m.
    yaw_limits_rad : tuple of 2 float
        Lower and upper base yaw, rad; the span may not exceed 2 pi.
    pitch_limits_rad : tuple of 3 (float, float)
        Lower and upper angle of each pitch joint, rad; each span may not exceed 2 pi.
    speed_limits_rad_s : tuple of 4 float
        Largest joint speed of yaw and each pitch joint, rad/s.
    end_effector_radius_m : float
        Radius of the end-effector sphere used for contacts, m.
    home_rad : tuple of 4 float
        Home pose ``(yaw, q1, q2, q3)``, rad, within the limits.

    Raises
    ------
    ArmSpecError
        When a field is not finite, a length or speed is not positive, a lower limit is not below its upper
        limit, or the home pose lies outside the limits.
    """

    name: str
    base_height_m: float
    link_lengths_m: tuple[float, float, float]
    yaw_limits_rad: tuple[float, float]
    pitch_limits_rad: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    speed_limits_rad_s: tuple[float, float, float, float]
    end_effector_radius_m: float
    home_rad: tuple[float, float, float, float]

    def __post_init__(self) -> None:
        _require_finite("base_height_m", [self.base_height_m])
        if not 0 <= self.base_height_m <= MAX_SIZE_M:
            raise ArmSpecError("base_height_m", f"must be in [0, {MAX_SIZE_M:g}] m, got {self.base_height_m}")
        _require_positive("link_lengths_m", self.link_lengths_m, count=3, bounds=(MIN_SIZE_M, MAX_SIZE_M))
        _require_positive("speed_limits_rad_s", self.speed_limits_rad_s, count=4, bounds=(1e-3, 100.0))
        _require_positive(
            "end_effector_radius_m", [self.end_effector_radius_m], count=1, bounds=(MIN_SIZE_M, MAX_SIZE_M)
        )
        _require_interval("yaw_limits_rad", self.yaw_limits_rad)
        if len(self.pitch_limits_rad) != 3:
            raise ArmSpecError("pitch_limits_rad", f"needs 3 [lower, upper] pairs, got {len(self.pitch_limits_rad)}")
        for i, pair in enumerate(self.pitch_limits_rad):
            _require_interval(f"pitch_limits_rad[{i}]", pair)
        _require_finite("home_rad", self.home_rad, count=4)
        for i, (angle, (lo, hi)) in enumerate(zip(self.home_rad, self.limits_rad)):
            if not lo <= angle <= hi:
                raise ArmSpecError("home_rad", f"joint {i} = {angle} rad lies outside its limits [{lo}, {hi}]")

    @property
    def limits_rad(self) -> tuple[tuple[float, float], ...]:
        """Limits of all four joints, ``((yaw_lo, yaw_hi), (q1_lo, q1_hi), ...)``, rad."""
        (ylo, yhi), pitch = self.yaw_limits_rad, self.pitch_limits_rad
        return ((ylo, yhi), *((lo, hi) for lo, hi in pitch))

    @property
    def reach_m(self) -> float:
        """Largest distance from the shoulder to the end-effector centre, m."""
        return float(sum(self.link_lengths_m))

    @property
    def shoulder_m(self) -> tuple[float, float, float]:
        """World position of the shoulder (first pitch joint), m."""
        return (0.0, self.base_height_m, 0.0)


def _require_finite(name: str, values: Sequence[float], count: int | None = None) -> None:
    values = list(values)
    if count is not None and len(values) != count:
        raise ArmSpecError(name, f"needs {count} numbers, got {len(values)}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or abs(v) > 1e300 or not math.isfinite(v):
            raise ArmSpecError(name, f"must be finite numbers, got {str(v)[:40]}")


def _require_positive(name: str, values: Sequence[float], count: int, bounds: tuple[float, float]) -> None:
    _require_finite(name, values, count)
    lo, hi = bounds
    for v in values:
        if not lo <= v <= hi:
            raise ArmSpecError(name, f"must be in [{lo:g}, {hi:g}], got {v}")


def _require_interval(name: str, pair: Sequence[float]) -> None:
    _require_finite(name, pair, count=2)
    lo, hi = pair
    if not lo < hi:
        raise ArmSpecError(name, f"lower limit {lo} must be below upper limit {hi}")
    if hi - lo > TWO_PI + 1e-9:
        raise ArmSpecError(name, f"span {hi - lo:.6g} rad exceeds a full turn (2 pi)")


def default_arm() -> ArmSpec:
    """The shipped default arm (the same numbers as ``data/arms/titan4.toml``), for examples and tests."""
    return ArmSpec(
        name="titan4",
        base_height_m=0.3,
        link_lengths_m=(0.5, 0.4, 0.25),
        yaw_limits_rad=(-math.pi, math.pi),
        pitch_limits_rad=((-2.6, 2.6), (-2.6, 2.6), (-2.6, 2.6)),
        speed_limits_rad_s=(1.0, 1.0, 1.2, 1.5),
        end_effector_radius_m=0.04,
        home_rad=(0.0, 1.0, -1.8, -0.8),
    )
