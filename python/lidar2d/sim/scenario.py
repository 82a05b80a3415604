"""Scenarios: the world, the robot and its route, the LIDAR and the pedestrians, from TOML
or a dict, validated once. The schema is documented in ``docs/scenario.md``.

Every error names the offending key with its path, e.g. ``robot.speed must be > 0`` or
``unknown key world.wals``.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from .._validate import finite
from ..errors import InvalidInputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

Point = tuple[float, float]


def _num(value: Any, key: str, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(f"{key} must be a number, got {value!r}")
    return finite(value, key, positive=positive, nonnegative=nonnegative)


def _int(value: Any, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidInputError(f"{key} must be an integer, got {value!r}")
    if value < minimum:
        raise InvalidInputError(f"{key} must be >= {minimum}, got {value}")
    return int(value)


def _vec(value: Any, key: str, n: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise InvalidInputError(f"{key} must be a list of {n} numbers, got {value!r}")
    return tuple(_num(v, f"{key}[{i}]") for i, v in enumerate(value))


def _pt(value: Any, key: str) -> Point:
    x, y = _vec(value, key, 2)
    return (x, y)


def _points(value: Any, key: str, minimum: int) -> tuple[Point, ...]:
    if not isinstance(value, (list, tuple)) or len(value) < minimum:
        raise InvalidInputError(f"{key} must be a list of at least {minimum} [x, y] points")
    return tuple(_pt(p, f"{key}[{i}]") for i, p in enumerate(value))


def _str(value: Any, key: str, choices: tuple[str, ...] | None = None) -> str:
    if not isinstance(value, str):
        raise InvalidInputError(f"{key} must be a string, got {value!r}")
    if choices is not None and value not in choices:
        raise InvalidInputError(f"{key} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def _table(value: Any, key: str, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InvalidInputError(f"{key} must be a table, got {value!r}")
    for k in value:
        if k not in allowed:
            raise InvalidInputError(f"unknown key {key + '.' if key else ''}{k}")
    return value


@dataclass(frozen=True)
class BoxSpec:
    """A rectangle: centre (m), full ``size`` (width, height) (m), ``angle`` (rad), role."""

    center: Point
    size: Point
    angle: float = 0.0
    role: str = "obstacle"


@dataclass(frozen=True)
class CircleSpec:
    """A static disc: centre (m), radius (m), role (e.g. ``"target"``)."""

    center: Point
    radius: float
    role: str = "obstacle"


@dataclass(frozen=True)
class WorldSpec:
    """Static shapes: wall segments, polylines, boxes, circles (world frame)."""

    walls: tuple[tuple[Point, Point], ...] = ()
    polylines: tuple[tuple[Point, ...], ...] = ()
    boxes: tuple[BoxSpec, ...] = ()
    circles: tuple[CircleSpec, ...] = ()


@dataclass(frozen=True)
class OdometryNoise:
    """Wheel odometry errors, see :class:`~lidar2d.sim.robot.WheelOdometry` for the units."""

    translation: float = 0.0
    rotation: float = 0.0
    heading: float = 0.0
    scale_bias: float = 0.0
    heading_bias: float = 0.0


@dataclass(frozen=True)
class RobotSpec:
    """The robot: initial pose of C, route, speed of C (m/s), model and Table 1 parameters."""

    pose: tuple[float, float, float]
    waypoints: tuple[Point, ...]
    speed: float = 0.10
    model: str = "dynamic"
    lookahead: float = 0.4
    mass: float = 4.0
    offset: float = 0.25
    inertia: float = 2.0
    wheel_radius: float = 0.15
    half_width: float = 2.0
    gain: float = 5.0
    disturbance: Point = (0.0, 0.0)
    radius: float = 0.3
    odometry_noise: OdometryNoise = field(default_factory=OdometryNoise)


@dataclass(frozen=True)
class LidarSpec:
    """The LIDAR, see :class:`~lidar2d.sim.lidar.Lidar`; presets in :data:`lidar2d.sim.SENSORS`."""

    beams: int = 720
    fov: float = 2 * math.pi
    max_range: float = 18.0
    min_range: float = 0.0
    range_noise: float = 0.0
    dropout: float = 0.0
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time_increment: float = 0.0


@dataclass(frozen=True)
class PedestrianSpec:
    """A pedestrian: initial ``(x, y, psi)``, speed (m/s), radius (m) and behaviour."""

    pose: tuple[float, float, float]
    speed: float = 0.3
    radius: float = 0.18
    behavior: str = "wander"
    waypoints: tuple[Point, ...] = ()
    loop: bool = True
    standoff: float = 1.2
    turn_rate: float = 0.4
    speed_variation: float = 0.2
    heading_variation: float = 0.3
    role: str = ""


_TOP = {"name", "dt", "frames", "seed", "world", "robot", "lidar", "pedestrians"}
_WORLD = {"walls", "polylines", "boxes", "circles"}
_BOX = {"center", "size", "angle", "role"}
_CIRCLE = {"center", "radius", "role"}
_ROBOT = {f for f in RobotSpec.__dataclass_fields__}
_ODOM = {f for f in OdometryNoise.__dataclass_fields__}
_LIDAR = {f for f in LidarSpec.__dataclass_fields__}
_PED = {f for f in PedestrianSpec.__dataclass_fields__}
_BEHAVIORS = ("pursuer", "waypoints", "wander")


def _world(d: Any) -> WorldSpec:
    d = _table(d, "world", _WORLD)
    walls = d.get("walls", [])
    if not isinstance(walls, list):
        raise InvalidInputError("world.walls must be a list of [[x0, y0], [x1, y1]] segments")
    segs = []
    for i, w in enumerate(walls):
        k = f"world.walls[{i}]"
        if not isinstance(w, (list, tuple)) or len(w) != 2:
            raise InvalidInputError(f"{k} must be [[x0, y0], [x1, y1]]")
        p0, p1 = _pt(w[0], f"{k}[0]"), _pt(w[1], f"{k}[1]")
        if p0 == p1:
            raise InvalidInputError(f"world.walls[{i}] has zero length")
        segs.append((p0, p1))
    polys = d.get("polylines", [])
    if not isinstance(polys, list):
        raise InvalidInputError("world.polylines must be a list of point lists")
    polylines = tuple(_points(p, f"world.polylines[{i}]", 2) for i, p in enumerate(polys))
    boxes = []
    for i, raw in enumerate(_list(d.get("boxes", []), "world.boxes")):
        k = f"world.boxes[{i}]"
        b = _table(raw, k, _BOX)
        size = b.get("size")
        if isinstance(size, (int, float)) and not isinstance(size, bool):
            size = [size, size]
        if size is None:
            raise InvalidInputError(f"{k}.size is required")
        sz = _pt(size, f"{k}.size")
        if min(sz) <= 0:
            raise InvalidInputError(f"{k}.size must be > 0, got {list(sz)}")
        boxes.append(
            BoxSpec(
                _pt(_req(b, "center", k), f"{k}.center"),
                sz,
                _num(b.get("angle", 0.0), f"{k}.angle"),
                _str(b.get("role", "obstacle"), f"{k}.role"),
            )
        )
    circles = []
    for i, raw in enumerate(_list(d.get("circles", []), "world.circles")):
        k = f"world.circles[{i}]"
        c = _table(raw, k, _CIRCLE)
        circles.append(
            CircleSpec(
                _pt(_req(c, "center", k), f"{k}.center"),
                _num(_req(c, "radius", k), f"{k}.radius", positive=True),
                _str(c.get("role", "obstacle"), f"{k}.role"),
            )
        )
    return WorldSpec(tuple(segs), polylines, tuple(boxes), tuple(circles))


def _list(value: Any, key: str) -> list[Any]:
    if not isinstance(value, list):
        raise InvalidInputError(f"{key} must be a list (an array of tables)")
    return value


def _req(d: dict[str, Any], name: str, key: str) -> Any:
    if name not in d:
        raise InvalidInputError(f"{key}.{name} is required")
    return d[name]


def _robot(d: Any) -> RobotSpec:
    d = _table(d, "robot", _ROBOT)
    k = "robot"
    kw: dict[str, Any] = {
        "pose": _vec(_req(d, "pose", k), "robot.pose", 3),
        "waypoints": _points(_req(d, "waypoints", k), "robot.waypoints", 1),
    }
    for name in ("speed", "lookahead", "mass", "inertia", "wheel_radius", "half_width", "gain"):
        if name in d:
            kw[name] = _num(d[name], f"robot.{name}", positive=True)
    if "offset" in d:
        kw["offset"] = _num(d["offset"], "robot.offset", positive=True)
    if "radius" in d:
        kw["radius"] = _num(d["radius"], "robot.radius", nonnegative=True)
    if "model" in d:
        kw["model"] = _str(d["model"], "robot.model", ("dynamic", "kinematic"))
    if "disturbance" in d:
        kw["disturbance"] = _vec(d["disturbance"], "robot.disturbance", 2)
    if "odometry_noise" in d:
        o = _table(d["odometry_noise"], "robot.odometry_noise", _ODOM)
        nk: dict[str, float] = {}
        for name in ("translation", "rotation", "heading"):
            if name in o:
                nk[name] = _num(o[name], f"robot.odometry_noise.{name}", nonnegative=True)
        for name in ("scale_bias", "heading_bias"):
            if name in o:
                nk[name] = _num(o[name], f"robot.odometry_noise.{name}")
        kw["odometry_noise"] = OdometryNoise(**nk)
    return RobotSpec(**kw)


def _lidar(d: Any) -> LidarSpec:
    d = _table(d, "lidar", _LIDAR)
    kw: dict[str, Any] = {}
    if "beams" in d:
        kw["beams"] = _int(d["beams"], "lidar.beams", 1)
    for name in ("fov", "max_range"):
        if name in d:
            kw[name] = _num(d[name], f"lidar.{name}", positive=True)
    for name in ("min_range", "range_noise", "dropout", "time_increment"):
        if name in d:
            kw[name] = _num(d[name], f"lidar.{name}", nonnegative=True)
    if kw.get("fov", 0.0) > 2 * math.pi + 1e-12:
        raise InvalidInputError(f"lidar.fov must be <= 2*pi, got {kw['fov']}")
    if kw.get("dropout", 0.0) >= 1:
        raise InvalidInputError(f"lidar.dropout must be < 1, got {kw['dropout']}")
    if kw.get("min_range", 0.0) >= kw.get("max_range", 18.0):
        raise InvalidInputError("lidar.min_range must be smaller than lidar.max_range")
    if "mount" in d:
        kw["mount"] = _vec(d["mount"], "lidar.mount", 3)
    return LidarSpec(**kw)


def _pedestrian(d: Any, k: str) -> PedestrianSpec:
    d = _table(d, k, _PED)
    kw: dict[str, Any] = {"pose": _vec(_req(d, "pose", k), f"{k}.pose", 3)}
    for name in ("speed", "radius", "standoff"):
        if name in d:
            kw[name] = _num(d[name], f"{k}.{name}", positive=True)
    for name in ("turn_rate", "speed_variation", "heading_variation"):
        if name in d:
            kw[name] = _num(d[name], f"{k}.{name}", nonnegative=True)
    if "behavior" in d:
        kw["behavior"] = _str(d["behavior"], f"{k}.behavior", _BEHAVIORS)
    if "waypoints" in d:
        kw["waypoints"] = _points(d["waypoints"], f"{k}.waypoints", 0)
    if kw.get("behavior") == "waypoints" and not kw.get("waypoints"):
        raise InvalidInputError(f"{k}.waypoints is required for behavior 'waypoints'")
    if "loop" in d:
        if not isinstance(d["loop"], bool):
            raise InvalidInputError(f"{k}.loop must be true or false")
        kw["loop"] = d["loop"]
    if "role" in d:
        kw["role"] = _str(d["role"], f"{k}.role")
    return PedestrianSpec(**kw)


@dataclass(frozen=True)
class Scenario:
    """A complete simulation set-up. Build it with :meth:`from_dict`, :meth:`from_toml` or
    :meth:`paper`; the fields are validated, frozen value objects.

    Attributes:
        name: label of the scenario.
        dt: frame period (s), > 0; the robot and pedestrians are integrated at this step.
        frames: number of frames, >= 1.
        seed: default seed of every random process (noise, behaviours).
        world, robot, lidar, pedestrians: the parts, see the ``*Spec`` classes.
    """

    name: str
    dt: float
    frames: int
    seed: int
    world: WorldSpec
    robot: RobotSpec
    lidar: LidarSpec
    pedestrians: tuple[PedestrianSpec, ...] = ()

    @classmethod
    def from_dict(cls, data: Any) -> Scenario:
        """Validate a scenario given as nested dicts and lists (the TOML layout)."""
        d = _table(data, "", _TOP)
        seed = d.get("seed", 0)
        pedestrians = tuple(
            _pedestrian(p, f"pedestrians[{i}]") for i, p in enumerate(_list(d.get("pedestrians", []), "pedestrians"))
        )
        dt = _num(d.get("dt", 0.1), "dt", positive=True)
        lidar = _lidar(d.get("lidar", {}))
        sweep = lidar.time_increment * (lidar.beams - 1)
        if sweep > dt:
            raise InvalidInputError(
                f"lidar.time_increment * (lidar.beams - 1) = {sweep:g} s must be <= dt = {dt:g} s "
                "(a sweep ends before the next frame)"
            )
        return cls(
            name=_str(d.get("name", "scenario"), "name"),
            dt=dt,
            frames=_int(d.get("frames", 100), "frames", 1),
            seed=_int(seed, "seed", 0),
            world=_world(d.get("world", {})),
            robot=_robot(_req(d, "robot", "scenario")),
            lidar=lidar,
            pedestrians=pedestrians,
        )

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read and validate a TOML scenario file."""
        p = Path(path)
        if not p.is_file():
            what = "is not a file" if p.exists() else "does not exist"
            raise InvalidInputError(
                f"scenario file {p} {what}; the built-in scenarios are {', '.join(cls.builtins())}"
            )
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInputError(f"{p}: invalid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise InvalidInputError(f"{p}: not a UTF-8 TOML file: {exc}") from None
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as nested dicts and lists in the TOML layout (:meth:`from_dict`
        gives it back); every field is written, defaults included."""

        def plain(value: Any) -> Any:
            if isinstance(value, tuple):
                return [plain(v) for v in value]
            return value

        def table(spec: Any) -> dict[str, Any]:
            return {k: plain(v) for k, v in vars(spec).items()}

        robot = table(self.robot)
        robot["odometry_noise"] = table(self.robot.odometry_noise)
        world: dict[str, Any] = {
            "walls": plain(self.world.walls),
            "polylines": plain(self.world.polylines),
            "boxes": [table(b) for b in self.world.boxes],
            "circles": [table(c) for c in self.world.circles],
        }
        return {
            "name": self.name,
            "dt": self.dt,
            "frames": self.frames,
            "seed": self.seed,
            "world": world,
            "robot": robot,
            "lidar": table(self.lidar),
            "pedestrians": [table(p) for p in self.pedestrians],
        }

    def to_toml(self, path: str | Path) -> Path:
        """Write the scenario as a TOML file (atomically) that :meth:`from_toml` reads back
        into an equal scenario; returns the path."""
        import tomli_w

        from .._atomic import write_text

        header = f"# lidar2d scenario {self.name!r}; schema: docs/scenario.md\n"
        return write_text(path, header + tomli_w.dumps(self.to_dict()))

    @classmethod
    def builtins(cls) -> tuple[str, ...]:
        """Names of the built-in scenarios (the TOML files shipped in ``lidar2d/sim/scenarios``)."""
        folder = resources.files("lidar2d.sim").joinpath("scenarios")
        return tuple(sorted(f.name[: -len(".toml")] for f in folder.iterdir() if f.name.endswith(".toml")))

    @classmethod
    def builtin(cls, name: str) -> Scenario:
        """A built-in scenario by name (see :meth:`builtins`)."""
        if name not in cls.builtins():
            raise InvalidInputError(f"unknown scenario {name!r}; the built-in scenarios are {', '.join(cls.builtins())}")
        text = resources.files("lidar2d.sim").joinpath(f"scenarios/{name}.toml").read_text("utf-8")
        return cls.from_dict(tomllib.loads(text))

    @classmethod
    def paper(cls) -> Scenario:
        """The paper's experiment (built-in ``scenarios/paper.toml``; see ``docs/scenario.md``)."""
        return cls.builtin("paper")

    @classmethod
    def load(cls, name_or_path: str | Path) -> Scenario:
        """A built-in scenario's name (see :meth:`builtins`), else a TOML file path."""
        name = str(name_or_path)
        if name in cls.builtins():
            return cls.builtin(name)
        path = Path(name_or_path)
        if not (isinstance(name_or_path, Path) or path.suffix == ".toml" or len(path.parts) > 1 or path.exists()):
            raise InvalidInputError(
                f"unknown scenario {name!r}: neither a built-in scenario ({', '.join(cls.builtins())}) nor a TOML file"
            )
        return cls.from_toml(name_or_path)

__all__ = [
    "BoxSpec",
    "CircleSpec",
    "LidarSpec",
    "OdometryNoise",
    "PedestrianSpec",
    "RobotSpec",
    "Scenario",
    "WorldSpec",
]
