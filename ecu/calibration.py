"""TCU calibration: frozen dataclasses loaded strictly from YAML.

Every value is an integer in the raw units of the CAN contract (pedal 0.1 %,
ratio 0.001, output speed 0.25 rpm), in rpm, or in milliseconds (multiples of
the 10 ms step).  Gains carry their Q format in the name.  Derived step
counts and filter coefficients are computed once, at load, by
``__post_init__`` with integer arithmetic, so the step only reads them.

The shipped ``calibration_default.yaml`` is written by ``cvtbench calibrate``
(see :mod:`ecu.lines`); ``tests/test_calibration_current.py`` checks that it
is current.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from cvtbase.config import load_dataclass

#: the TCU step period
STEP_MS = 10
#: CVT ratio range (raw 0.001) from the AT it replaces: 4.714 .. 0.974
RATIO_MIN_RAW = 974
RATIO_MAX_RAW = 4714

_PEDAL = {"min": 0, "max": 1000}
_RPM = {"min": 0, "max": 8000}
_RATIO = {"min": RATIO_MIN_RAW, "max": RATIO_MAX_RAW}


def _steps(name: str, value_ms: int) -> int:
    if value_ms % STEP_MS:
        raise ValueError(f"{name} = {value_ms} ms is not a multiple of the {STEP_MS} ms step")
    return value_ms // STEP_MS


def _set(obj: object, name: str, value: int) -> None:
    object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class TargetLines:
    """The two target lines as engine speed (rpm) over pedal (raw 0.1 %)."""

    pedal_breakpoints_raw: tuple[int, ...] = field(
        metadata={**_PEDAL, "increasing": True, "min_len": 2}
    )
    sporty_engine_speed_rpm: tuple[int, ...] = field(metadata=_RPM)
    economy_engine_speed_rpm: tuple[int, ...] = field(metadata=_RPM)

    def __post_init__(self) -> None:
        n = len(self.pedal_breakpoints_raw)
        for name in ("sporty_engine_speed_rpm", "economy_engine_speed_rpm"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} needs {n} values, one per pedal breakpoint")


@dataclass(frozen=True)
class ClassifierCal:
    """Sporty/economy classifier after the paper (Sec. III)."""

    window_ms: int = field(metadata={"min": 100, "max": 10000})
    rise_threshold_raw: int = field(metadata=_PEDAL)
    rise_time_ms: int = field(metadata={"min": 10, "max": 10000})
    sporty_pedal_above_raw: int = field(metadata=_PEDAL)
    economy_pedal_min_raw: int = field(metadata=_PEDAL)
    economy_pedal_max_raw: int = field(metadata=_PEDAL)
    economy_max_change_raw: int = field(metadata=_PEDAL)
    dwell_ms: int = field(metadata={"min": 0, "max": 60000})
    window_steps: int = field(init=False)
    rise_steps: int = field(init=False)
    dwell_steps: int = field(init=False)

    def __post_init__(self) -> None:
        _set(self, "window_steps", _steps("window_ms", self.window_ms))
        _set(self, "rise_steps", _steps("rise_time_ms", self.rise_time_ms))
        _set(self, "dwell_steps", _steps("dwell_ms", self.dwell_ms))
        if self.rise_steps > self.window_steps:
            raise ValueError("rise_time_ms must not exceed window_ms")
        if self.economy_pedal_min_raw > self.economy_pedal_max_raw:
            raise ValueError("economy_pedal_min_raw must not exceed economy_pedal_max_raw")


@dataclass(frozen=True)
class ProbabilityCal:
    """Target probability p: first-order approach to 1 (SPORTY) or 0 (ECONOMY)."""

    time_constant_ms: int = field(metadata={"min": 100, "max": 600000})
    initial_raw: int = field(metadata={"min": 0, "max": 1000})
    #: per-step gain dt / tau in Q16, rounded (1 .. 6554)
    alpha_q16: int = field(init=False)

    def __post_init__(self) -> None:
        _steps("time_constant_ms", self.time_constant_ms)
        alpha = (STEP_MS * 65536 + self.time_constant_ms // 2) // self.time_constant_ms
        _set(self, "alpha_q16", max(alpha, 1))


@dataclass(frozen=True)
class RatioCal:
    """Ratio range, rate limit and launch handling (raw 0.001 ratio)."""

    min_raw: int = field(metadata=_RATIO)
    max_raw: int = field(metadata=_RATIO)
    #: command rate limit (the actuator's)
    rate_limit_raw_per_step: int = field(metadata={"min": 1, "max": 500})
    #: set-point rate limit, below the command's so the feedback keeps headroom
    target_rate_limit_raw_per_step: int = field(metadata={"min": 1, "max": 500})
    initial_raw: int = field(metadata=_RATIO)
    launch_raw: int = field(metadata=_RATIO)
    launch_output_speed_raw: int = field(metadata={"min": 1, "max": 40000})

    def __post_init__(self) -> None:
        if self.min_raw >= self.max_raw:
            raise ValueError("ratio min_raw must be below max_raw")
        for name in ("initial_raw", "launch_raw"):
            if not self.min_raw <= getattr(self, name) <= self.max_raw:
                raise ValueError(f"ratio {name} must lie within min_raw .. max_raw")


@dataclass(frozen=True)
class PiCal:
    """PI ratio loop with feed-forward.

    u = target + lead + Kp e + Ki sum(e), e = target - actual, and the lead
    ``target(now) - target(lead_steps ago)`` (= lead_steps x the mean slope)
    compensates the actuator's first-order lag (lead_steps = lag / 10 ms): on
    a set-point ramp the command runs ahead by what the lag takes away.
    """

    kp_q8: int = field(metadata={"min": 0, "max": 4096})
    ki_q16_per_step: int = field(metadata={"min": 0, "max": 6554})
    integral_limit_raw: int = field(metadata={"min": 0, "max": 5000})
    lead_steps: int = field(metadata={"min": 0, "max": 50})


@dataclass(frozen=True)
class StatesCal:
    """State machine: DEGRADED hold and ramp, recovery, limp home."""

    degraded_hold_ms: int = field(metadata={"min": 0, "max": 60000})
    recovery_qualification_ms: int = field(metadata={"min": 0, "max": 60000})
    safe_ratio_raw: int = field(metadata=_RATIO)
    degraded_hold_steps: int = field(init=False)
    recovery_steps: int = field(init=False)

    def __post_init__(self) -> None:
        _set(self, "degraded_hold_steps", _steps("degraded_hold_ms", self.degraded_hold_ms))
        _set(
            self,
            "recovery_steps",
            _steps("recovery_qualification_ms", self.recovery_qualification_ms),
        )


@dataclass(frozen=True)
class Calibration:
    """Everything the TCU step reads, besides its inputs."""

    lines: TargetLines
    classifier: ClassifierCal
    probability: ProbabilityCal
    ratio: RatioCal
    pi: PiCal
    states: StatesCal

    def __post_init__(self) -> None:
        if not self.ratio.min_raw <= self.states.safe_ratio_raw <= self.ratio.max_raw:
            raise ValueError("states.safe_ratio_raw must lie within ratio.min_raw .. max_raw")


def default_calibration_path() -> Path:
    """The shipped calibration, ``ecu/calibration_default.yaml``."""
    return Path(str(resources.files("ecu").joinpath("calibration_default.yaml")))


def load_calibration(path: str | Path | None = None) -> Calibration:
    """Load a calibration YAML (``None``: the shipped default).

    Raises :class:`cvtbase.errors.ConfigError` naming the file and the key.
    """
    return load_dataclass(default_calibration_path() if path is None else path, Calibration)
