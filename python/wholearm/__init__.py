"""wholearm: whole-arm planning and control of multisection continuum robots, from numpy.

The compiled module ``wholearm._wholearm`` holds the Rust core; this package re-exports it and adds plain
Python wrappers for what a run and a sweep return.

    >>> import wholearm as wa
    >>> robot = wa.Robot.from_file("scenarios/robots/octarm.toml")
    >>> tips = robot.position(q)              # q: (N, m) actuator values -> (N, 3) tip positions
    >>> J = robot.jacobian(q)                 # (N, 6, m)
    >>> ctl = wa.Controller(robot, {"collision": {"safe_distance": 0.02}})
    >>> rates, status, diagnostics = ctl.tick(q[0], 0.002, wa.Command.position([0.2, 0.0, 0.9]))
    >>> summary = wa.run(wa.Scenario.load("scenarios/reach-pillar.toml"))
    >>> summary.verdict, summary["min_true_clearance"]

Units are SI (m, rad, s, Pa); frames are right-handed with z along the backbone at a section's base; section
shapes are rows ``[s, kx, ky]`` (arc length, curvature components). Errors are Python exceptions carrying
the Rust messages: ``InputFileError`` (file, line, field, value), ``CannotDo`` (a planner's refusal),
``LogError``, ``WholearmError`` (their base), and ``ValueError`` for bad arrays.
"""

from __future__ import annotations

from typing import Any, Dict, Iterator, List, Mapping, Optional, Sequence, Union
import os

from ._wholearm import (  # noqa: F401  (re-exports)
    BUILD_COMMIT,
    STATUS_NAMES,
    TELEMETRY_FIELDS,
    CannotDo,
    Command,
    Controller,
    IkResult,
    InputFileError,
    LogError,
    Obstacles,
    Plan,
    Robot,
    Scenario,
    WholearmError,
    __version__,
    log_channel,
    log_topics,
    run_scenario as _run_scenario,
    sweep as _sweep,
)

__all__ = [
    "BUILD_COMMIT",
    "STATUS_NAMES",
    "TELEMETRY_FIELDS",
    "CannotDo",
    "Command",
    "Controller",
    "IkResult",
    "InputFileError",
    "Log",
    "LogError",
    "Obstacles",
    "Plan",
    "Report",
    "Robot",
    "Scenario",
    "Summary",
    "WholearmError",
    "diagnostics_dict",
    "read_log",
    "run",
    "sweep",
]

PathLike = Union[str, "os.PathLike[str]"]


class _Record(Mapping[str, Any]):
    """A read-only record over a dict of the Rust side's serde fields: ``r.field`` and ``r["field"]`` alike."""

    __slots__ = ("_data",)

    def __init__(self, data: Dict[str, Any]) -> None:
        object.__setattr__(self, "_data", data)

    def __getattr__(self, name: str) -> Any:
        try:
            return self._data[name]
        except KeyError:
            raise AttributeError(f"{type(self).__name__} has no field {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only")

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __dir__(self) -> List[str]:
        return sorted(set(super().__dir__()) | set(self._data))

    def to_dict(self) -> Dict[str, Any]:
        """The fields as a plain dict (a deep copy: what ``summary.json`` / ``report.json`` hold)."""
        import copy

        return copy.deepcopy(self._data)


class Summary(_Record):
    """What a run produced: the fields of ``summary.json`` (``scenario``, ``verdict``, ``outcome``, ``criteria``,
    ``min_true_clearance``, ``max_penetration``, ``sim_time``, ...), as attributes and as keys."""

    @property
    def passed(self) -> bool:
        """Whether every criterion held (``outcome == "pass"``)."""
        return self._data.get("outcome") == "pass"

    def __repr__(self) -> str:
        d = self._data
        return f"Summary({d.get('scenario')!r}: {d.get('verdict')}, {d.get('task')} on {d.get('robot')})"


class Report(_Record):
    """What a sweep produced: the fields of ``report.json`` (``runs``, ``families``, ``unexpected``, ...)."""

    def __repr__(self) -> str:
        d = self._data
        runs = d.get("runs", [])
        passed = sum(1 for r in runs if r.get("outcome") == "pass")
        return f"Report({passed}/{len(runs)} passed, {d.get('unexpected')} unexpected, shard {d.get('shard')})"


def run(scenario: Union[Scenario, PathLike], log: Optional[PathLike] = None) -> Summary:
    """Runs a scenario (a ``Scenario`` or a path) to its end, with the physics check and its criteria; with
    ``log``, writes its MCAP log there. Ctrl-C cancels the run (its log is finished) and raises
    KeyboardInterrupt."""
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(os.fspath(scenario))
    return Summary(_run_scenario(scenario, None if log is None else os.fspath(log)))


def sweep(
    paths: Union[PathLike, Sequence[PathLike]],
    *,
    out: Optional[PathLike] = None,
    shard: Optional[tuple] = None,
    logs: str = "none",
    threads: Optional[int] = None,
) -> Report:
    """Runs every scenario of ``paths`` (files or directories; families expanded into their instances) on all
    cores (or ``threads``) and returns the report. ``shard=(k, n)`` runs the k-th of n slices; with ``out`` the
    report is written to ``out.json`` and ``out.md`` and kept logs (``logs="failed"`` or ``"all"``) go beside
    it in ``runs/``."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    return Report(
        _sweep(
            [os.fspath(p) for p in paths],
            out=None if out is None else os.fspath(out),
            shard=shard,
            logs=logs,
            threads=threads,
        )
    )


def diagnostics_dict(diagnostics: Sequence[float]) -> Dict[str, float]:
    """A tick's telemetry array as a dict keyed by ``TELEMETRY_FIELDS``."""
    if len(diagnostics) != len(TELEMETRY_FIELDS):
        raise ValueError(f"diagnostics: {len(diagnostics)} values, expected {len(TELEMETRY_FIELDS)}")
    return {name: float(v) for name, v in zip(TELEMETRY_FIELDS, diagnostics)}


class Log:
    """A run's MCAP log, read with the schemas it carries. ``topics`` maps each topic to (schema, messages);
    ``channel(topic)`` returns that topic's fields as numpy arrays (``log_time`` in s)."""

    def __init__(self, path: PathLike) -> None:
        self.path = os.fspath(path)
        self.topics, ending = log_topics(self.path)
        self.finished: bool = ending["finished"]
        self.truncated: Optional[str] = ending["truncated"]
        self.bytes: int = ending["bytes"]

    def channel(self, topic: str) -> Dict[str, Any]:
        """The fields of ``topic``, one entry per message: numbers as 1-D arrays, repeated numbers as 2-D arrays,
        strings as lists, and ``log_time`` (s)."""
        if topic not in self.topics:
            raise LogError(f"{self.path}: no topic {topic!r}; the topics are {', '.join(sorted(self.topics))}")
        columns = log_channel(self.path, topic)
        columns.pop("_ending", None)
        return columns

    def controller(self) -> Dict[str, Any]:
        """The controller's per-tick channel (``/controller/state``): the telemetry, rates and actuator values."""
        return self.channel("/controller/state")

    def __repr__(self) -> str:
        state = "finished" if self.finished else f"not finished ({self.truncated})"
        return f"Log({self.path!r}: {len(self.topics)} topics, {self.bytes} bytes, {state})"


def read_log(path: PathLike) -> Log:
    """Opens a run's MCAP log (see ``Log``)."""
    return Log(path)
