"""The cell's configuration as data: arm geometry, servo calibration, camera, parts, tolerances.

Everything is a frozen dataclass with units in the field names (mm, deg, us, px). The
defaults built here are the one source of truth (a Lynxmotion AL5D on an SSC-32 above a
light table); `load_cell_config(path)` reads a complete `cell.toml` and
`save_cell_config(path, cfg)` writes one (atomically), e.g. after a servo calibration.

File layout (every section and every field is required; unknown keys are refused)::

    [arm]            base_mm, upper_arm_mm, forearm_mm, tool_mm, limits_deg (4 x [lo, hi]),
                     home_deg (4)
    [servos.base]    channel, centre_us, us_per_deg, sign (+1/-1), offset_deg
    [servos.shoulder] ... [servos.elbow] ... [servos.wrist] ...
    [gripper]        channel, open_us, closed_us
    [camera]         width_px, height_px, focal_px, cx_px, cy_px, position_mm (3),
                     rotation_deg (3), distortion (5: k1, k2, p1, p2, k3)
    [parts]          sizes of A (hammer), B (square frame) and C (triangle), mm
    [tolerances]     grasp_horizontal_mm, grasp_vertical_mm, approach_deg, assembly_mm
    [perception]     threshold, object_is ("dark" | "bright" parts; "light" reads as "bright")
    [sim]            how far the hidden truth differs from the nominal values, noise, scenes

Servo pulse model (`empirobot.robot.servo`):
``pulse_us = centre_us + sign * us_per_deg * (angle_deg + offset_deg)``.
"""

from __future__ import annotations

import math
import tomllib
import types
import typing
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from empirobot.errors import EmpirobotError

JOINTS: tuple[str, ...] = ("base", "shoulder", "elbow", "wrist")
MAX_CHANNEL = 31  # the SSC-32's channels are 0..31
US_PER_DEG_RANGE = (2.0, 50.0)  # a hobby servo: about 2000 us / 180 deg = 11.1
MAX_CAMERA_SIDE_PX = 8192
MAX_CAMERA_PIXELS = 50_000_000  # the same limit as image files (vision.image_io)
MAX_CONFIG_BYTES = 1_000_000
ENGINES: tuple[str, ...] = ("simple", "mujoco")  # the simulated cell's (empirobot.sim.engines)


class ConfigError(EmpirobotError):
    """A `cell.toml` (or a config object) with a missing, unknown or invalid field."""


# --------------------------------------------------------------------------- dataclasses


@dataclass(frozen=True)
class ArmGeometry:
    """A 4-DOF anthropomorphic arm (base yaw, shoulder, elbow, wrist pitch); lengths in mm.

    Joint zero pose: upper arm vertical, forearm horizontal pointing forward, tool in line
    with the forearm. Positive shoulder/elbow/wrist angles pitch the next link down (forward);
    positive base yaw turns the arm counter-clockwise seen from above (from +x toward +y).
    See `empirobot.robot.kinematics` for the frames.
    """

    base_mm: float = 67.31  # table to shoulder axis
    upper_arm_mm: float = 146.05  # shoulder to elbow
    forearm_mm: float = 187.325  # elbow to wrist
    tool_mm: float = 100.0  # wrist to gripper tip
    limits_deg: tuple[tuple[float, float], ...] = ((-90.0, 90.0),) * 4
    home_deg: tuple[float, ...] = (90.0, -10.0, -20.0, 0.0)  # out of the camera's view

    @classmethod
    def al5d(cls) -> ArmGeometry:
        """Lynxmotion AL5D nominal geometry (the default)."""
        return cls()

    @classmethod
    def lynx6(cls) -> ArmGeometry:
        """Lynxmotion Lynx 6 geometry."""
        return cls(base_mm=61.5, upper_arm_mm=91.7, forearm_mm=125.0, tool_mm=94.4)


@dataclass(frozen=True)
class ServoCalibration:
    """One joint servo: ``pulse_us = centre_us + sign * us_per_deg * (angle_deg + offset_deg)``."""

    channel: int
    centre_us: float = 1500.0
    us_per_deg: float = 2000.0 / 180.0
    sign: int = 1
    offset_deg: float = 0.0


@dataclass(frozen=True)
class GripperCalibration:
    """The gripper servo: its SSC-32 channel and the open / closed pulse widths (us)."""

    channel: int = 4
    open_us: int = 1200
    closed_us: int = 2000


def _default_servos() -> dict[str, ServoCalibration]:
    return {name: ServoCalibration(channel=i) for i, name in enumerate(JOINTS)}


@dataclass(frozen=True)
class CameraConfig:
    """The nominal camera calibration (pinhole + OpenCV distortion), as a user would have it.

    position_mm: camera centre in the robot base frame. rotation_deg: small tilt (rx, ry, rz)
    applied after the nominal look-down orientation (image x = world -y, image y = world -x,
    optical axis = world -z: the robot stands below the image's bottom edge).
    distortion: OpenCV (k1, k2, p1, p2, k3).
    """

    width_px: int = 640
    height_px: int = 480
    focal_px: float = 1150.0
    cx_px: float = 319.5
    cy_px: float = 239.5
    position_mm: tuple[float, ...] = (190.0, 0.0, 500.0)
    rotation_deg: tuple[float, ...] = (0.0, 0.0, 0.0)
    distortion: tuple[float, ...] = (-0.05, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class PartsConfig:
    """Part sizes, mm. A: a hammer (handle + wider head) grasped on its axis at
    `a_grasp_from_tail_mm` from the handle's free end. B: a square frame with a square hole
    (A fits in the hole in any orientation). C: an equilateral triangle (the unknown part)."""

    a_handle_length_mm: float = 32.0
    a_handle_width_mm: float = 7.0
    a_head_length_mm: float = 9.0
    a_head_width_mm: float = 18.0
    a_height_mm: float = 8.0
    a_grasp_from_tail_mm: float = 18.0
    b_outer_mm: float = 84.0
    b_hole_mm: float = 62.0
    b_height_mm: float = 10.0
    c_side_mm: float = 40.0
    c_height_mm: float = 8.0
    place_clearance_mm: float = 2.0  # tip above B's top face + half of A when placing
    b_hole_shape: str = "square"  # "square" (side b_hole_mm) or "round" (diameter b_hole_mm)

    @classmethod
    def hobby(cls) -> PartsConfig:
        """The hobby cell's parts: A grasped at the centre of its smallest enclosing circle
        (21.34 mm from the tail), B's hole round with 2 mm clearance around that circle
        (diameter 47.2 mm), so A fits at any heading when its grasp point lands within 2 mm
        of the hole's centre."""
        p = cls()
        total = p.a_handle_length_mm + p.a_head_length_mm
        x = (total**2 + (p.a_head_width_mm / 2) ** 2 - (p.a_handle_width_mm / 2) ** 2) / (2 * total)
        r = math.hypot(x, p.a_handle_width_mm / 2)
        return replace(
            p,
            a_grasp_from_tail_mm=round(x, 2),
            b_hole_mm=round(2 * (r + 2.0), 1),
            b_hole_shape="round",
        )

    def b_area_mm2(self) -> float:
        """B's area seen from above (mm^2): the outer square less the hole."""
        hole = self.b_hole_mm**2
        if self.b_hole_shape == "round":
            hole *= math.pi / 4.0
        return self.b_outer_mm**2 - hole

    def enclosing_radius_mm(self) -> float:
        """Largest distance (mm) of A's outline from its grasp point."""
        g = self.a_grasp_from_tail_mm
        far = self.a_handle_length_mm + self.a_head_length_mm - g
        return max(
            math.hypot(g, self.a_handle_width_mm / 2), math.hypot(far, self.a_head_width_mm / 2)
        )

    def hole_clearance_mm(self) -> float:
        """How far (mm) A's grasp point may be from B's centre with A still inside the hole
        at ANY heading (the assembly window guaranteed by the geometry; a square hole
        takes more in some headings)."""
        half = self.b_hole_mm / 2.0
        return half - self.enclosing_radius_mm()


@dataclass(frozen=True)
class Tolerances:
    """Physics-lite rules: grasp window around A's grasp point, near-vertical approach
    (tool pitch within `approach_deg` of -90), assembly tolerance around B's centre."""

    grasp_horizontal_mm: float = 4.0
    grasp_vertical_mm: float = 5.0
    approach_deg: float = 10.0
    assembly_mm: float = 4.0


@dataclass(frozen=True)
class PerceptionConfig:
    """Binarisation: grey >= threshold is background when object_is == "dark"."""

    threshold: int = 128
    object_is: str = "dark"


@dataclass(frozen=True)
class SimConfig:
    """How the simulated cell's hidden truth differs from the nominal values, and scenes."""

    servo_offset_max_deg: float = 3.0  # true offsets = nominal + U(-max, max)
    camera_position_error_mm: float = 3.0
    camera_rotation_error_deg: float = 0.5
    camera_focal_error_frac: float = 0.02
    camera_centre_error_px: float = 4.0
    camera_distortion_error: float = 0.03  # on k1
    noise_sigma: float = 2.0  # grey levels
    # world yaw of A's axis (tail to head); 90: head to the image left, handle (the thin end,
    # where perceive's heading points) to the right, so theta and heading are both near 0
    a_yaw_centre_deg: float = 90.0
    a_yaw_range_deg: float = 75.0
    min_gap_mm: float = 8.0
    border_margin_px: float = 8.0
    nudge_max_mm: float = 3.0
    # "benign": only the servo offsets and the camera are hidden, success by the tolerance
    # rules of [tolerances]; "hobby": everything below too, success from the geometry
    # (finger opening, handle width, clearance in B's hole). See empirobot.sim.hidden.
    profile: str = "benign"
    engine: str = "simple"  # "simple" (this package's renderer and rules) or "mujoco" (physics)
    b_yaw_range_deg: float = 0.0  # B's yaw: U(-range, +range)
    link_length_error_mm: float = 4.0
    servo_gain_error_frac: float = 0.05
    pot_nonlinearity_deg: float = 1.5
    deadband_us: float = 4.0
    backlash_min_deg: float = 0.5
    backlash_max_deg: float = 1.0
    sag_deg: float = 1.0  # shoulder sag at full horizontal reach (elbow: 0.6 of it)
    sag_held_frac: float = 0.3  # the held part adds this share
    light_gain_range: float = 0.12  # scene brightness x U(1 - r, 1 + r/2)
    light_gradient: float = 0.08  # a seeded linear gradient across the image, +- this share
    shadow_strength: float = 0.2  # the arm's shadow darkens the table by this share
    # the teacher (a person): poses off by a bias per teaching run plus noise
    teacher_error_mm: float = 0.7  # per axis, bias and noise each (about 1 mm in all)
    teacher_pitch_error_deg: float = 0.7  # approach pitch, bias and noise each

    @classmethod
    def hobby(cls) -> SimConfig:
        """The hobby profile: A at any heading, B at any yaw, every hidden error on."""
        return cls(profile="hobby", a_yaw_range_deg=180.0, b_yaw_range_deg=180.0)


@dataclass(frozen=True)
class RobotConfig:
    """How the learning robot behaves (`[robot]`; optional in cell.toml, these defaults).

    vigilance, accept: ART-1 vigilance of the part identifier and its looser recognition
    threshold, 0..1. retrain_every: episodes between retrainings of the nets.
    neighbourhood_a (Kx px, Ky px, angle deg), neighbourhood_b (Kx px, Ky px): the memory
    of reliabilities' neighbourhood radius per feature. accept_mm: a chosen output counts as
    carried out when the camera sees the marker this close to its target (else the robot
    corrects it by visual servoing). backlash_takeup_deg: every base move ends turning the
    same way, this far past first when it would not."""

    vigilance: float = 0.8
    accept: float = 0.65
    retrain_every: int = 50
    neighbourhood_a: tuple[float, ...] = (12.0, 12.0, 10.0)
    neighbourhood_b: tuple[float, ...] = (12.0, 12.0)
    accept_mm: float = 0.6
    backlash_takeup_deg: float = 1.5


@dataclass(frozen=True)
class CellConfig:
    """The whole cell; `CellConfig()` is the default (AL5D, SSC-32, 640 x 480 camera)."""

    arm: ArmGeometry = field(default_factory=ArmGeometry)
    servos: dict[str, ServoCalibration] = field(default_factory=_default_servos)
    gripper: GripperCalibration = field(default_factory=GripperCalibration)
    camera: CameraConfig = field(default_factory=CameraConfig)
    parts: PartsConfig = field(default_factory=PartsConfig)
    tolerances: Tolerances = field(default_factory=Tolerances)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)

    def __post_init__(self) -> None:
        validate_cell_config(self)

    @classmethod
    def hobby(cls) -> CellConfig:
        """The hobby cell (`[sim] profile = "hobby"`): `SimConfig.hobby`, `PartsConfig.hobby`."""
        return cls(parts=PartsConfig.hobby(), sim=SimConfig.hobby())

    @classmethod
    def for_profile(cls, profile: str) -> CellConfig:
        """The default cell of a profile: "hobby" or "benign"."""
        if profile == "hobby":
            return cls.hobby()
        if profile == "benign":
            return cls()
        raise ConfigError(f"profile: 'hobby' or 'benign', got {profile!r}")

    def with_engine(self, engine: str | None) -> CellConfig:
        """A copy on another simulated cell's engine, "simple" or "mujoco" (None: this one)."""
        if engine is None:
            return self
        if engine not in ENGINES:
            raise ConfigError(f"the cell's engine: one of {', '.join(ENGINES)}, got {engine!r}")
        return replace(self, sim=replace(self.sim, engine=engine))

    def assembly_window_mm(self) -> float:
        """How far (mm) A's grasp point may land from B's centre and still assemble: a round
        hole's clearance (the hobby cell), else the tolerance rule (the benign cell)."""
        if self.parts.b_hole_shape == "round":
            return self.parts.hole_clearance_mm()
        return self.tolerances.assembly_mm

    def servo_list(self) -> tuple[ServoCalibration, ...]:
        """The four joint servos in joint order (base, shoulder, elbow, wrist)."""
        return tuple(self.servos[name] for name in JOINTS)

    def with_servos(self, servos: dict[str, ServoCalibration]) -> CellConfig:
        """A copy with new joint servo calibrations (e.g. after `calibrate`)."""
        return replace(self, servos=dict(servos))


def default_cell_config() -> CellConfig:
    """The default cell (AL5D geometry)."""
    return CellConfig()


# --------------------------------------------------------------------------- validation


def _check_number(where: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(f"{where}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(f"{where}: must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise ConfigError(f"{where}: must be >= 0, got {value!r}")


def _check_channel(where: str, value: Any) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MAX_CHANNEL:
        raise ConfigError(
            f"{where}: expected an SSC-32 channel, an integer within 0..{MAX_CHANNEL}, got"
            f" {value!r}"
        )


def validate_cell_config(cfg: CellConfig) -> None:
    """Raise ConfigError naming the first invalid field (negative length, reversed limits...)."""
    a = cfg.arm
    for name in ("base_mm", "upper_arm_mm", "forearm_mm", "tool_mm"):
        _check_number(f"arm.{name}", getattr(a, name), positive=True)
    if len(a.limits_deg) != len(JOINTS):
        raise ConfigError(f"arm.limits_deg: expected {len(JOINTS)} [lo, hi] pairs")
    for name, lim in zip(JOINTS, a.limits_deg, strict=True):
        if len(lim) != 2:
            raise ConfigError(f"arm.limits_deg ({name}): expected [lo, hi], got {lim!r}")
        _check_number(f"arm.limits_deg ({name})", lim[0])
        _check_number(f"arm.limits_deg ({name})", lim[1])
        if not lim[0] < lim[1]:
            raise ConfigError(f"arm.limits_deg ({name}): limits reversed or empty: {list(lim)}")
    if len(a.home_deg) != len(JOINTS):
        raise ConfigError(f"arm.home_deg: expected {len(JOINTS)} angles")
    for name, h, lim in zip(JOINTS, a.home_deg, a.limits_deg, strict=True):
        _check_number(f"arm.home_deg ({name})", h)
        if not lim[0] <= h <= lim[1]:
            raise ConfigError(f"arm.home_deg ({name}): {h} is outside the limits {list(lim)}")
    if set(cfg.servos) != set(JOINTS):
        raise ConfigError(f"servos: expected exactly the joints {list(JOINTS)}")
    channels = []
    for name in JOINTS:
        s = cfg.servos[name]
        where = f"servos.{name}"
        _check_channel(f"{where}.channel", s.channel)
        channels.append(s.channel)
        _check_number(f"{where}.centre_us", s.centre_us)
        if not 500 <= s.centre_us <= 2500:
            raise ConfigError(f"{where}.centre_us: must be within 500..2500, got {s.centre_us}")
        _check_number(f"{where}.us_per_deg", s.us_per_deg, positive=True)
        lo, hi = US_PER_DEG_RANGE
        if not lo <= s.us_per_deg <= hi:
            raise ConfigError(
                f"{where}.us_per_deg: must be within {lo:g}..{hi:g} microseconds per degree"
                f" (a hobby servo: about 11.1), got {s.us_per_deg:g}"
            )
        if s.sign not in (1, -1) or isinstance(s.sign, bool):
            raise ConfigError(f"{where}.sign: must be 1 or -1, got {s.sign!r}")
        _check_number(f"{where}.offset_deg", s.offset_deg)
    g = cfg.gripper
    _check_channel("gripper.channel", g.channel)
    channels.append(g.channel)
    if len(set(channels)) != len(channels):
        raise ConfigError(f"servos/gripper: channels must differ, got {channels}")
    for name in ("open_us", "closed_us"):
        v = getattr(g, name)
        _check_number(f"gripper.{name}", v)
        if not 500 <= v <= 2500:
            raise ConfigError(f"gripper.{name}: must be within 500..2500, got {v}")
    c = cfg.camera
    for name in ("width_px", "height_px"):
        v = getattr(c, name)
        if not isinstance(v, int) or isinstance(v, bool) or not 16 <= v <= MAX_CAMERA_SIDE_PX:
            raise ConfigError(
                f"camera.{name}: expected an integer within 16..{MAX_CAMERA_SIDE_PX}, got {v!r}"
            )
    if c.width_px * c.height_px > MAX_CAMERA_PIXELS:
        raise ConfigError(
            f"camera: {c.width_px} x {c.height_px} = {c.width_px * c.height_px:,} pixels, above"
            f" the limit of {MAX_CAMERA_PIXELS:,}"
        )
    _check_number("camera.focal_px", c.focal_px, positive=True)
    _check_number("camera.cx_px", c.cx_px)
    _check_number("camera.cy_px", c.cy_px)
    for name, n in (("position_mm", 3), ("rotation_deg", 3), ("distortion", 5)):
        v = getattr(c, name)
        if len(v) != n:
            raise ConfigError(f"camera.{name}: expected {n} numbers, got {len(v)}")
        for x in v:
            _check_number(f"camera.{name}", x)
    if c.position_mm[2] <= 0:
        raise ConfigError("camera.position_mm: the camera must be above the table (z > 0)")
    p = cfg.parts
    for f in fields(p):
        if f.name == "b_hole_shape":
            if p.b_hole_shape not in ("square", "round"):
                raise ConfigError(
                    f"parts.b_hole_shape: 'square' or 'round', got {p.b_hole_shape!r}"
                )
            continue
        _check_number(
            f"parts.{f.name}", getattr(p, f.name), positive=f.name != "place_clearance_mm"
        )
    _check_number("parts.place_clearance_mm", p.place_clearance_mm, nonneg=True)
    if p.b_hole_mm >= p.b_outer_mm:
        raise ConfigError("parts.b_hole_mm: the hole must be smaller than b_outer_mm")
    if not 0 < p.a_grasp_from_tail_mm < p.a_handle_length_mm + p.a_head_length_mm:
        raise ConfigError("parts.a_grasp_from_tail_mm: the grasp point must lie on part A")
    for f in fields(cfg.tolerances):
        _check_number(f"tolerances.{f.name}", getattr(cfg.tolerances, f.name), positive=True)
    pc = cfg.perception
    if not isinstance(pc.threshold, int) or isinstance(pc.threshold, bool):
        raise ConfigError(f"perception.threshold: expected an integer, got {pc.threshold!r}")
    if not 0 <= pc.threshold <= 255:
        raise ConfigError(f"perception.threshold: must be within 0..255, got {pc.threshold}")
    if pc.object_is not in ("dark", "bright", "light"):  # "light": old spelling of "bright"
        raise ConfigError(f"perception.object_is: 'dark' or 'bright', got {pc.object_is!r}")
    for f in fields(cfg.sim):
        name = f.name
        v = getattr(cfg.sim, name)
        if name == "profile":
            if v not in ("benign", "hobby"):
                raise ConfigError(f"sim.profile: 'hobby' or 'benign', got {v!r}")
            continue
        if name == "engine":
            if v not in ENGINES:
                raise ConfigError(f"sim.engine: 'simple' or 'mujoco', got {v!r}")
            continue
        _check_number(f"sim.{name}", v, nonneg=name != "a_yaw_centre_deg")
    for name in ("a_yaw_range_deg", "b_yaw_range_deg"):
        if getattr(cfg.sim, name) > 180:
            raise ConfigError(f"sim.{name}: must be <= 180")
    if cfg.sim.backlash_min_deg > cfg.sim.backlash_max_deg:
        raise ConfigError("sim.backlash_min_deg: must not exceed sim.backlash_max_deg")
    if cfg.sim.profile == "hobby" and p.hole_clearance_mm() <= 0:
        raise ConfigError(
            f"parts.b_hole_mm: A (enclosing radius {p.enclosing_radius_mm():.1f} mm) does not "
            "fit in B's hole"
        )
    r = cfg.robot
    for name in ("vigilance", "accept"):
        _check_number(f"robot.{name}", getattr(r, name))
        if not 0 < getattr(r, name) <= 1:
            raise ConfigError(f"robot.{name}: must be within (0, 1], got {getattr(r, name)}")
    if r.accept > r.vigilance:
        raise ConfigError(f"robot.accept: must not exceed robot.vigilance ({r.vigilance})")
    if not isinstance(r.retrain_every, int) or isinstance(r.retrain_every, bool):
        raise ConfigError(f"robot.retrain_every: expected an integer, got {r.retrain_every!r}")
    if not 1 <= r.retrain_every <= 100_000:
        raise ConfigError(f"robot.retrain_every: must be within 1..100000, got {r.retrain_every}")
    for name, n in (("neighbourhood_a", 3), ("neighbourhood_b", 2)):
        v = getattr(r, name)
        if len(v) != n:
            raise ConfigError(f"robot.{name}: expected {n} numbers, got {len(v)}")
        for x in v:
            _check_number(f"robot.{name}", x, positive=True)
    _check_number("robot.accept_mm", r.accept_mm, positive=True)
    _check_number("robot.backlash_takeup_deg", r.backlash_takeup_deg, nonneg=True)


# --------------------------------------------------------------------------- TOML reading


def _from_table(cls: type, table: Any, where: str) -> Any:
    """Build dataclass `cls` from a TOML table; every field required, unknown keys refused."""
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: expected a table, got {type(table).__name__}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in fields(cls)]
    unknown = sorted(set(table) - set(names))
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: unknown key (expected one of {names})")
    kwargs = {}
    for name in names:
        key = f"{where}.{name}"
        if name not in table:
            raise ConfigError(f"{key}: missing")
        kwargs[name] = _convert(hints[name], table[name], key)
    return cls(**kwargs)


def _convert(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected an array, got {value!r}")
        (inner, _ellipsis) = typing.get_args(tp)
        return tuple(_convert(inner, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin in (types.UnionType, typing.Union):  # pragma: no cover - not used yet
        raise ConfigError(f"{where}: unsupported type")
    raise ConfigError(f"{where}: unsupported field type {tp!r}")  # pragma: no cover


_SECTIONS: dict[str, type] = {
    "arm": ArmGeometry,
    "gripper": GripperCalibration,
    "camera": CameraConfig,
    "parts": PartsConfig,
    "tolerances": Tolerances,
    "perception": PerceptionConfig,
    "sim": SimConfig,
    "robot": RobotConfig,
}
OPTIONAL_SECTIONS = ("robot",)  # a cell.toml without them gets the defaults


def cell_config_from_dict(data: dict[str, Any], source: str = "cell.toml") -> CellConfig:
    """Build and validate a CellConfig from parsed TOML; errors name `source` and the field."""
    try:
        known = [*_SECTIONS, "servos"]
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ConfigError(f"[{unknown[0]}]: unknown section (expected one of {known})")
        parts: dict[str, Any] = {}
        for section, cls in _SECTIONS.items():
            if section not in data and section in OPTIONAL_SECTIONS:
                parts[section] = cls()
                continue
            if section not in data:
                raise ConfigError(f"[{section}]: missing section")
            parts[section] = _from_table(cls, data[section], section)
        servos_t = data.get("servos")
        if not isinstance(servos_t, dict):
            raise ConfigError("[servos]: missing section (one table per joint)")
        unknown = sorted(set(servos_t) - set(JOINTS))
        if unknown:
            raise ConfigError(f"servos.{unknown[0]}: unknown joint (expected {list(JOINTS)})")
        servos = {}
        for name in JOINTS:
            if name not in servos_t:
                raise ConfigError(f"servos.{name}: missing")
            servos[name] = _from_table(ServoCalibration, servos_t[name], f"servos.{name}")
        return CellConfig(servos=servos, **parts)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None


def cell_config(path: str | Path | None, profile: str | None = None) -> CellConfig:
    """The cell.toml at ``path`` (`load_cell_config`), or without one the default cell of
    ``profile`` ("hobby" or "benign"; None: `default_cell_config`)."""
    if path is not None:
        return load_cell_config(path)
    return default_cell_config() if profile is None else CellConfig.for_profile(profile)


def load_cell_config(path: str | Path) -> CellConfig:
    """Read and validate a complete `cell.toml`; one ConfigError names the file and field."""
    from empirobot.modelfile import read_text_input

    path = Path(path)
    text = read_text_input(path, "a cell.toml", MAX_CONFIG_BYTES, ConfigError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return cell_config_from_dict(data, source=str(path))


# --------------------------------------------------------------------------- TOML writing


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _toml_table(header: str, obj: Any) -> list[str]:
    lines = [f"[{header}]"]
    for f in fields(obj):
        lines.append(f"{f.name} = {_toml_value(getattr(obj, f.name))}")
    return [*lines, ""]


def cell_config_to_toml(cfg: CellConfig) -> str:
    """The TOML text of a complete cell.toml for `cfg` (read back by `load_cell_config`)."""
    validate_cell_config(cfg)
    lines = ["# empirobot cell configuration (lengths mm, angles deg, pulses us, pixels px)", ""]
    lines += _toml_table("arm", cfg.arm)
    for name in JOINTS:
        lines += _toml_table(f"servos.{name}", cfg.servos[name])
    for section in ("gripper", "camera", "parts", "tolerances", "perception", "sim", "robot"):
        lines += _toml_table(section, getattr(cfg, section))
    return "\n".join(lines)


def save_cell_config(path: str | Path, cfg: CellConfig) -> Path:
    """Write `cfg` as a complete cell.toml at `path`, atomically."""
    from empirobot.modelfile import atomic_write_text

    if not isinstance(cfg, CellConfig):
        raise TypeError(f"cfg must be a CellConfig, got {type(cfg).__name__}")
    return atomic_write_text(path, cell_config_to_toml(cfg))


__all__ = [
    "JOINTS",
    "ArmGeometry",
    "CameraConfig",
    "CellConfig",
    "ConfigError",
    "GripperCalibration",
    "PartsConfig",
    "PerceptionConfig",
    "RobotConfig",
    "ServoCalibration",
    "SimConfig",
    "Tolerances",
    "cell_config_from_dict",
    "default_cell_config",
    "load_cell_config",
    "save_cell_config",
    "validate_cell_config",
]
