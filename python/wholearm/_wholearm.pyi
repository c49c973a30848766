"""Type stubs of wholearm's compiled module (the Rust side). Arrays are float64 numpy arrays; "..." in a shape is
any leading batch shape (one state has none). Shapes of sections are rows [s, kx, ky] (m, 1/m, 1/m)."""

import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Array = npt.NDArray[np.float64]
PathLike = Union[str, os.PathLike]

__version__: str
BUILD_COMMIT: str
TELEMETRY_FIELDS: List[str]
STATUS_NAMES: List[str]

class WholearmError(Exception): ...

class InputFileError(WholearmError):
    path: Optional[str]
    line: Optional[int]
    field: Optional[str]
    value: Optional[str]

class CannotDo(WholearmError):
    reason: str

class LogError(WholearmError): ...

class Robot:
    """A validated robot file: sections, drive, limits, and batched kinematics."""

    @staticmethod
    def from_file(path: PathLike) -> Robot: ...
    @staticmethod
    def from_toml(text: str, origin: str = "<text>") -> Robot: ...
    @property
    def name(self) -> str: ...
    @property
    def n_sections(self) -> int: ...
    @property
    def n_actuators(self) -> int: ...
    @property
    def kind(self) -> str:
        """ "lengths" (cables, m) or "pressures" (pneumatic, Pa)."""
    @property
    def unit(self) -> str: ...
    @property
    def travel_limits(self) -> Array:
        """(m, 2): [min, max] per actuator."""
    @property
    def rate_limits(self) -> Array:
        """(m,): largest |rate| per actuator."""
    @property
    def length_limits(self) -> Array:
        """(n, 2): [min, max] arc length per section, m."""
    @property
    def max_curvature(self) -> Array:
        """(n,): 1/m."""
    @property
    def body_radii(self) -> Array:
        """(n,): m."""
    def home_shapes(self) -> Array:
        """(n, 3): straight, mid length."""
    def home_actuators(self) -> Array:
        """(m,)."""
    def sample(self, count: int, *, seed: int = 0, curvature: float = 1.0) -> Tuple[Array, Array]:
        """count random states the robot can take: (shapes (count, n, 3), actuators (count, m)), seeded."""
    def shapes(self, q: ArrayLike, *, on_invalid: str = "raise") -> Array:
        """Actuator values (..., m) -> section shapes (..., n, 3) (the drive's f2). on_invalid: "raise" or
        "nan"."""
    def actuators(self, shapes: ArrayLike, *, on_invalid: str = "raise") -> Array:
        """Section shapes (..., n, 3) -> actuator values (..., m) (f2 inverse)."""
    def pose(
        self,
        q: Optional[ArrayLike] = None,
        *,
        shapes: Optional[ArrayLike] = None,
        section: Optional[int] = None,
        fraction: float = 1.0,
        on_invalid: str = "raise",
    ) -> Array:
        """Pose of a backbone point (default the tip) in the base frame: (..., 4, 4)."""
    def position(
        self,
        q: Optional[ArrayLike] = None,
        *,
        shapes: Optional[ArrayLike] = None,
        section: Optional[int] = None,
        fraction: float = 1.0,
        on_invalid: str = "raise",
    ) -> Array:
        """Position of a backbone point (default the tip): (..., 3), m."""
    def backbone(
        self,
        q: Optional[ArrayLike] = None,
        *,
        shapes: Optional[ArrayLike] = None,
        per_section: int = 8,
        on_invalid: str = "raise",
    ) -> Array:
        """The base and per_section points of each section: (..., 1 + n * per_section, 3)."""
    def jacobian(
        self,
        q: Optional[ArrayLike] = None,
        *,
        shapes: Optional[ArrayLike] = None,
        section: Optional[int] = None,
        fraction: float = 1.0,
        wrt: str = "actuators",
        on_invalid: str = "raise",
    ) -> Array:
        """Jacobian of a backbone point, rows linear then angular velocity (base frame): (..., 6, m) for
        wrt="actuators", (..., 6, 3n) for wrt="shapes"."""
    def inverse_kinematics(
        self,
        position: ArrayLike,
        rotation: Optional[ArrayLike] = None,
        *,
        section: Optional[int] = None,
        fraction: float = 1.0,
        start: Optional[ArrayLike] = None,
        starts: int = 12,
        tolerance: float = 1e-4,
        rotation_tolerance: float = 1e-3,
        seed: int = 1,
    ) -> IkResult:
        """Shapes within the limits putting a backbone point at position (and rotation, 3 x 3): sequential QP
        with Clarabel subproblems over several starts."""

class IkResult:
    reached: bool
    reason: Optional[str]
    position_error: float
    rotation_error: float
    violation: float
    starts: int
    iterations: int
    @property
    def shapes(self) -> Array:
        """(n, 3)."""
    @property
    def actuators(self) -> Array:
        """(m,)."""

class Command:
    """A task for the controller: a tip target (position, pose, twist), shape targets, or nothing (hold)."""

    def __init__(self) -> None: ...
    @staticmethod
    def position(position: ArrayLike, *, gain: float = 4.0, max_speed: float = 0.1, weight: float = 1.0) -> Command: ...
    @staticmethod
    def pose(
        position: ArrayLike, rotation: ArrayLike, *, max_speed: float = 0.1, max_angular_speed: float = 0.5
    ) -> Command: ...
    @staticmethod
    def twist(linear: ArrayLike, angular: ArrayLike) -> Command: ...
    def with_shape(
        self,
        section: int,
        *,
        length: Optional[float] = None,
        kappa: Optional[float] = None,
        phi: float = 0.0,
        gain: float = 4.0,
    ) -> Command: ...
    def set_position(self, position: ArrayLike) -> None: ...
    @property
    def kind(self) -> str: ...

class Obstacles:
    """Obstacles in the arm's base frame, kept at the safe distance by the controller."""

    def __init__(self) -> None: ...
    def add_sphere(self, radius: float, position: ArrayLike, *, name: Optional[str] = None) -> int: ...
    def add_box(
        self,
        half_extents: ArrayLike,
        position: ArrayLike,
        rotation: Optional[ArrayLike] = None,
        *,
        name: Optional[str] = None,
    ) -> int: ...
    def add_cylinder(
        self,
        radius: float,
        half_length: float,
        position: ArrayLike,
        rotation: Optional[ArrayLike] = None,
        *,
        name: Optional[str] = None,
    ) -> int: ...
    def add_capsule(
        self,
        radius: float,
        half_length: float,
        position: ArrayLike,
        rotation: Optional[ArrayLike] = None,
        *,
        name: Optional[str] = None,
    ) -> int: ...
    def add_cloud(
        self,
        points: ArrayLike,
        *,
        capacity: Optional[int] = None,
        point_radius: float = 0.005,
        cell_size: float = 0.1,
        name: Optional[str] = None,
    ) -> int:
        """A point cloud (k, 3) kept clear of like a surface of balls; capacity bounds later frames."""
    def set_cloud(self, index: int, points: ArrayLike) -> None:
        """A new frame for cloud index (no allocation)."""
    def cloud_len(self, index: int) -> Tuple[int, int]:
        """(points held, points of the last frame skipped as not finite)."""
    def set_pose(self, index: int, position: ArrayLike, rotation: Optional[ArrayLike] = None) -> None: ...
    @property
    def names(self) -> List[str]: ...
    def __len__(self) -> int: ...

class Controller:
    """The per-tick QP controller. config: overrides by Rust field path (see CONFIG_KEYS)."""

    CONFIG_KEYS: List[str]
    def __init__(self, robot: Robot, config: Optional[Dict[str, Any]] = None) -> None: ...
    @property
    def n_actuators(self) -> int: ...
    def set_command(self, command: Command) -> None: ...
    def reset_faults(self) -> None: ...
    def tick(
        self,
        measured: ArrayLike,
        dt: float,
        command: Optional[Command] = None,
        obstacles: Optional[Obstacles] = None,
        *,
        time: float = 0.0,
        elapsed: float = 0.0,
        out: Optional[Array] = None,
        diagnostics: Optional[Array] = None,
        tip_reading: Optional[Tuple[float, ArrayLike]] = None,
        shape_reading: Optional[Tuple[float, ArrayLike, ArrayLike]] = None,
    ) -> Tuple[Array, str, Array]:
        """(rates (m,), status in STATUS_NAMES, telemetry in TELEMETRY_FIELDS order)."""
    def tick_into(
        self,
        measured: Array,
        dt: float,
        out: Array,
        diagnostics: Array,
        command: Optional[Command] = None,
        obstacles: Optional[Obstacles] = None,
        *,
        time: float = 0.0,
        elapsed: float = 0.0,
        tip_reading: Optional[Tuple[float, ArrayLike]] = None,
        shape_reading: Optional[Tuple[float, ArrayLike, ArrayLike]] = None,
    ) -> str:
        """The allocation-free tick: rates into out, telemetry into diagnostics; returns the status."""
    def diagnostics(self) -> Dict[str, float]: ...
    def tip_pose(self, q: ArrayLike) -> Array: ...

class Scenario:
    @staticmethod
    def load(path: PathLike, instance: Optional[int] = None) -> Scenario: ...
    @staticmethod
    def from_toml(text: str, path: PathLike) -> Scenario: ...
    @staticmethod
    def instances(path: PathLike) -> List[Scenario]: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def path(self) -> "os.PathLike[str]":
        """The scenario file (a pathlib.Path)."""
    @property
    def task(self) -> str: ...
    @property
    def duration(self) -> float: ...
    @property
    def rate(self) -> float: ...
    @property
    def expect(self) -> str: ...
    @property
    def robot(self) -> Robot: ...
    @property
    def start(self) -> Array: ...
    @property
    def base(self) -> Array: ...
    @property
    def family_count(self) -> Optional[int]: ...
    @property
    def drawn(self) -> Optional[Tuple[int, Dict[str, float]]]: ...
    def obstacles(self, objects: bool = True) -> Obstacles: ...
    def plan(self) -> Plan:
        """Raises CannotDo when the robot cannot do the task."""

class Plan:
    def update(self, t: float, q: ArrayLike, command: Command, *, object_pose: Optional[ArrayLike] = None) -> str: ...
    @property
    def phase(self) -> str: ...
    @property
    def note(self) -> Optional[str]: ...
    @property
    def search(self) -> Optional[Dict[str, Union[int, float]]]:
        """{"iterations": int, "violation": float, "time": float}, or None."""

def run_scenario(scenario: Scenario, log: Optional[PathLike] = None) -> Dict[str, Any]: ...
def sweep(
    paths: Sequence[PathLike],
    *,
    out: Optional[PathLike] = None,
    shard: Optional[Tuple[int, int]] = None,
    logs: str = "none",
    threads: Optional[int] = None,
) -> Dict[str, Any]: ...
def log_topics(path: PathLike) -> Tuple[Dict[str, Tuple[str, int]], Dict[str, Any]]: ...
def log_channel(path: PathLike, topic: str) -> Dict[str, Any]: ...
