"""A grasp scenario file (scenarios/*.toml), read and validated into dataclasses.

One dataclass per TOML section. Every problem raises glovesim.errors.ScenarioError naming the
file and the field (`power.toml: [object].position: expected 3 numbers, got 2`); unknown keys
are errors too, so a typo never silently falls back to a default.

Sections (scenarios/power.toml is a commented example):
  name, grasp          the scenario's name and the ADL grasp the glove performs
  [object]             which object (mjcf/objects/), its pose, how it is supported
  [hand]               the approach pose of the wrist, relative to the object; the hand size
  [source]             where the glove signal comes from: reference | synthetic | recording
  [estimator]          for synthetic and recording sources: the method and its calibration
  [phases]             settle, squeeze, release, lift and hold timings
  [squeeze]            degrees added to flexion targets after closing (a grasp past contact)
  [grip]               the grip force controller (glovesim.sim.grip): margin, bounds, gain
  [success]            the criteria: lift, slip and rotation from the release, required
                       contacts during the hold, penetration, the disturbance test
  [physics]            optional: the simulation step for this run (default: the model's 2 ms)

Paths are relative to the scenario file and must stay under its folder or the packaged assets
unless the caller allows otherwise (glovesim.sim.confinement; `glovesim run --allow-outside`).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from glovesim.errors import ScenarioError
from glovesim.joints import FINGERS
from glovesim.limits import MAX_SCENARIO_BYTES
from glovesim.paths import packaged_scenario
from glovesim.sim.confinement import allowed_roots, check_mjcf, confine
from glovesim.sim.grip import GRIP_MODES, GripSettings
from glovesim.sim.phases import CONTROL_DT
from glovesim.subjects import POSTURES

__all__ = [
    "PLACEMENTS",
    "SOURCE_KINDS",
    "SOURCE_POSTURES",
    "TIMESTEP_RANGE_S",
    "EstimatorSection",
    "GripSection",
    "HandSection",
    "ObjectSection",
    "PhaseSection",
    "PhysicsSection",
    "Scenario",
    "SourceSection",
    "SqueezeSection",
    "SuccessSection",
    "load_scenario",
    "scenario_files",
    "timestep_problem",
]

SOURCE_KINDS: tuple[str, ...] = ("reference", "synthetic", "recording")
# How a synthetic subject's grasp meets the scenario's object (SourceSection.posture).
SOURCE_POSTURES: tuple[str, ...] = POSTURES
_SUPPORTS: tuple[str, ...] = ("table", "held")
# How the wrist pose is found: solved per hand and grasp posture (glovesim.sim.placement), or
# the [hand].offset as given (scaled with the hand).
PLACEMENTS: tuple[str, ...] = ("solve", "offset")


@dataclass(frozen=True)
class ObjectSection:
    """name: an object of mjcf/objects/ (or an MJCF path relative to the scenario file).
    position: world position of its centre, m. euler: xyz Euler angles, degrees.
    support: "table" (rests on it) or "held" (held in place until the fingers have closed)."""

    name: str
    position: tuple[float, float, float]
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)
    support: str = "table"


@dataclass(frozen=True)
class HandSection:
    """offset: wrist position minus object centre, world axes, m, for the nominal hand; it is
    scaled with the hand. euler: the hand's orientation in the world, xyz degrees.
    placement: "solve" (default): offset and euler are the nominal pose from which
    glovesim.sim.placement solves the wrist pose for the subject's own hand and reference
    grasp posture; "offset": the nominal pose as it is.
    length_mm: hand length (wrist crease to middle fingertip); None = the subject's own.
    approach: the reach's last stretch, world axes, m (nominal hand; scaled with it): the
    wrist starts this far short of the approach pose and travels in along a minimum-jerk path
    during the last approach_s seconds of the closing phase, as a reaching hand arrives while
    it shapes the grasp. (0, 0, 0): the hand waits at the approach pose."""

    offset: tuple[float, float, float]
    euler: tuple[float, float, float]
    length_mm: float | None = None
    approach: tuple[float, float, float] = (0.0, 0.0, 0.0)
    approach_s: float = 0.5
    placement: str = "solve"


@dataclass(frozen=True)
class SourceSection:
    """kind: "reference" (the synthetic subject's true angles, no estimator), "synthetic" (the
    same subject's DG5 values through the estimator) or "recording" (a CSV with sensor columns).
    subject: "average" or "sNN" (subject NN of glovesim.subjects.make_subjects(NN, seed)).
    seed: seeds the subject's population, the trial and the glove. pattern: the grasp performed
    (default: the scenario's grasp). file / trial: the recording and which of its trials.
    posture: a synthetic subject's grasp of this scenario's object: "object" (default) fits the
    grasp's digits to the object (glovesim.sim.placement.FITTED_DIGITS: their pads end on it,
    as a person's do), "free" keeps the subject's object-free grasp posture (the synthetic
    cohorts' postures; glovesim before 0.3)."""

    kind: str
    subject: str = "average"
    seed: int = 0
    rate_hz: float = 100.0
    pattern: str | None = None
    file: Path | None = None
    trial: str | None = None
    posture: str = "object"


@dataclass(frozen=True)
class EstimatorSection:
    """method: an estimator of glovesim.estimators.ESTIMATORS. calibration: a CALIB.json path
    (relative to the scenario file), or "synthetic" to calibrate on the source's subject
    performing the representative patterns `trials` times each (same glove, same seed)."""

    method: str = "paper"
    calibration: str | Path = "synthetic"
    trials: int = 10


@dataclass(frozen=True)
class PhaseSection:
    """Timings, s (the closing phase lasts as long as the glove signal). thumb_lag_s: the
    thumb's close starts this much later than the fingers' and catches up with them by the end
    of the close (glovesim.sim.phases.lagging_frame; 0: the thumb follows the glove in time)."""

    settle_s: float = 0.3
    squeeze_s: float = 0.3
    release_s: float = 0.2
    lift_s: float = 1.0
    lift_m: float = 0.10
    hold_s: float = 2.0
    thumb_lag_s: float = 0.0


@dataclass(frozen=True)
class SqueezeSection:
    """Degrees added to every flexion target of each finger once the glove has closed the hand,
    ramped in over phases.squeeze_s and kept through the lift: the motor command of a person
    pressing on the object, which a glove measuring the finger's resting shape does not see."""

    degrees: Mapping[str, float] = field(default_factory=lambda: dict.fromkeys(FINGERS, 10.0))


@dataclass(frozen=True)
class GripSection(GripSettings):
    """The grip force controller's settings (glovesim.sim.grip.GripSettings), and `fingers`:
    the fingers it drives (None: glovesim.sim.grip.GRIP_FINGERS of the grasp)."""

    fingers: tuple[str, ...] | None = None


@dataclass(frozen=True)
class SuccessSection:
    """min_lift_m: the object rose at least this much with the hand. max_slip_mm /
    max_rotation_deg: it moved / turned at most this much relative to the palm from the release
    to the end of the hold. max_penetration_mm: no contact between object and hand was deeper
    than this. min_contact_fraction: the grasp's required contacts
    (glovesim.sim.contacts.GRASP_REQUIREMENTS) were all there in at least this fraction of the
    hold's control ticks. disturbance_s: the disturbance test after the hold, gravity turned
    into each of six directions (+x, -x, +y, -y, +z, -z) for this long in turn (0: no test);
    max_disturbance_mm: the object moved at most this much relative to the palm during it
    (DexGraspNet's 2 cm) and still touches the hand at its end."""

    min_lift_m: float = 0.08
    max_slip_mm: float = 10.0
    max_rotation_deg: float = 15.0
    max_penetration_mm: float = 2.0
    min_contact_fraction: float = 0.9
    disturbance_s: float = 0.25
    max_disturbance_mm: float = 20.0


@dataclass(frozen=True)
class PhysicsSection:
    """timestep_s: the physics step of `glovesim run`, s; None keeps the model's own (2 ms,
    mjcf/hand.xml). It must divide the 10 ms control period (glovesim.sim.phases.CONTROL_DT)
    into whole steps. MuJoCo stiffens no contact beyond two steps (solref time constants below
    2 x timestep are raised to it); the model's contacts and welds carry at least two of the
    longest allowed step (5 ms), so every allowed step solves the same contacts."""

    timestep_s: float | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    grasp: str
    path: Path | None
    object: ObjectSection
    hand: HandSection
    source: SourceSection
    estimator: EstimatorSection
    phases: PhaseSection
    squeeze: SqueezeSection
    success: SuccessSection
    description: str = ""
    physics: PhysicsSection = field(default_factory=PhysicsSection)
    grip: GripSection = field(default_factory=GripSection)

    @property
    def pattern(self) -> str:
        return self.source.pattern or self.grasp

    def input_files(self) -> list[Path]:
        """The files this scenario reads: itself, its recording, calibration and object MJCF
        (an output must not be one of them, glovesim.outputs.check_outputs)."""
        files = [self.path, self.source.file]
        if self.estimator.calibration != "synthetic":
            files.append(Path(self.estimator.calibration))
        if self.object.name.endswith(".xml"):
            files.append(Path(self.object.name))
        return [Path(f) for f in files if f is not None]


class _Section:
    """Typed access to one TOML table; every error names file, section and field."""

    def __init__(self, where: str, name: str, table: Any) -> None:
        self.where = where
        self.name = name
        if not isinstance(table, dict):
            raise ScenarioError(f"{where}: [{name}] must be a table")
        self.table = table
        self.used: set[str] = set()

    def error(self, key: str, message: str) -> ScenarioError:
        prefix = f"[{self.name}]." if self.name else ""
        return ScenarioError(f"{self.where}: {prefix}{key}: {message}")

    def _get(self, key: str, default: Any) -> Any:
        self.used.add(key)
        if key not in self.table:
            if default is _REQUIRED:
                raise self.error(key, "missing (required)")
            return default
        return self.table[key]

    def string(self, key: str, default: Any = None, choices: tuple[str, ...] = ()) -> Any:
        value = self._get(key, default)
        if value is None or (value is default and default is not _REQUIRED):
            return value
        if not isinstance(value, str) or not value:
            raise self.error(key, f"expected a non-empty string, got {value!r}")
        if choices and value not in choices:
            raise self.error(key, f"'{value}' is not one of {', '.join(choices)}")
        return value

    def number(
        self,
        key: str,
        default: Any = None,
        *,
        low: float | None = None,
        high: float | None = None,
        positive: bool = False,
    ) -> Any:
        value = self._get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value}")
        if positive and not value > 0:
            raise self.error(key, f"must be positive, got {value}")
        if low is not None and value < low:
            raise self.error(key, f"must be at least {low}, got {value}")
        if high is not None and value > high:
            raise self.error(key, f"must be at most {high}, got {value}")
        return value

    def integer(self, key: str, default: Any = None, *, low: int | None = None) -> Any:
        value = self._get(key, default)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"expected an integer, got {value!r}")
        if low is not None and value < low:
            raise self.error(key, f"must be at least {low}, got {value}")
        return value

    def vector(self, key: str, default: Any = None, n: int = 3) -> Any:
        value = self._get(key, default)
        if value is None:
            return None
        if not isinstance(value, list | tuple) or len(value) != n:
            got = len(value) if isinstance(value, list | tuple) else repr(value)
            raise self.error(key, f"expected {n} numbers, got {got}")
        out = []
        for item in value:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise self.error(key, f"expected {n} numbers, got {item!r} among them")
            if not math.isfinite(float(item)):
                raise self.error(key, f"expected finite numbers, got {item}")
            out.append(float(item))
        return tuple(out)

    def finish(self) -> None:
        unknown = sorted(set(self.table) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used))
            raise self.error(unknown[0], f"unknown field (known: {known})")


_REQUIRED = object()


def _object(sec: _Section) -> ObjectSection:
    result = ObjectSection(
        name=sec.string("name", _REQUIRED),
        position=sec.vector("position", _REQUIRED),
        euler=sec.vector("euler", (0.0, 0.0, 0.0)),
        support=sec.string("support", "table", choices=_SUPPORTS),
    )
    sec.finish()
    return result


def _hand(sec: _Section) -> HandSection:
    length = sec._get("length_mm", "subject")
    sec.used.add("length_mm")
    if length == "subject":
        length_mm = None
    else:
        length_mm = sec.number("length_mm", None, low=120.0, high=250.0)
    result = HandSection(
        offset=sec.vector("offset", _REQUIRED),
        euler=sec.vector("euler", _REQUIRED),
        length_mm=length_mm,
        approach=sec.vector("approach", (0.0, 0.0, 0.0)),
        approach_s=sec.number("approach_s", 0.5, low=0.0, high=10.0),
        placement=sec.string("placement", "solve", choices=PLACEMENTS),
    )
    if math.hypot(*result.approach) > 0.2:
        raise sec.error("approach", f"{math.hypot(*result.approach):.3f} m is longer than 0.2 m")
    sec.finish()
    return result


def _source(sec: _Section, base: Path | None, allow_outside: bool) -> SourceSection:
    kind = sec.string("kind", _REQUIRED, choices=SOURCE_KINDS)
    subject = sec.string("subject", "average")
    if subject != "average" and not (
        len(subject) >= 2 and subject[0] == "s" and subject[1:].isdigit() and int(subject[1:]) > 0
    ):
        raise sec.error("subject", f"'{subject}' is neither 'average' nor sNN (s01, s02, ...)")
    file = sec.string("file", None)
    trial = sec.string("trial", None)
    if kind == "recording":
        if file is None:
            raise sec.error("file", "missing (required when kind = 'recording')")
        path = Path(file)
        if not path.is_absolute() and base is not None:
            path = base / path
        roots = allowed_roots(base or Path.cwd())
        file_path: Path | None = confine(
            path, roots, sec.where, "[source].file", written=file, allow_outside=allow_outside
        )
    else:
        if file is not None:
            raise sec.error("file", f"only a 'recording' source reads a file (kind = '{kind}')")
        file_path = None
    pattern = sec.string("pattern", None)
    if pattern is not None:
        from glovesim.subjects import ALL_PATTERNS

        if pattern not in ALL_PATTERNS:
            raise sec.error("pattern", f"'{pattern}' is not one of {', '.join(ALL_PATTERNS)}")
    result = SourceSection(
        kind=kind,
        subject=subject,
        seed=sec.integer("seed", 0, low=0),
        rate_hz=sec.number("rate_hz", 100.0, low=10.0, high=2000.0),
        pattern=pattern,
        file=file_path,
        trial=trial,
        posture=sec.string("posture", "object", choices=SOURCE_POSTURES),
    )
    sec.finish()
    return result


def _estimator(sec: _Section, base: Path | None, allow_outside: bool) -> EstimatorSection:
    method = sec.string("method", "paper")
    from glovesim.estimators import ESTIMATORS

    if method not in ESTIMATORS:
        raise sec.error("method", f"'{method}' is not one of {', '.join(ESTIMATORS)}")
    calibration = sec.string("calibration", "synthetic")
    if calibration != "synthetic":
        path = Path(calibration)
        if not path.is_absolute() and base is not None:
            path = base / path
        roots = allowed_roots(base or Path.cwd())
        field = "[estimator].calibration"
        calibration = confine(
            path, roots, sec.where, field, written=calibration, allow_outside=allow_outside
        )
    result = EstimatorSection(
        method=method, calibration=calibration, trials=sec.integer("trials", 10, low=2)
    )
    sec.finish()
    return result


def _phases(sec: _Section) -> PhaseSection:
    defaults = PhaseSection()
    values = {
        key: sec.number(key, getattr(defaults, key), low=0.0, high=60.0)
        for key in ("settle_s", "squeeze_s", "release_s", "hold_s")
    }
    values["lift_s"] = sec.number("lift_s", defaults.lift_s, positive=True, high=60.0)
    values["lift_m"] = sec.number("lift_m", defaults.lift_m, low=0.0, high=1.0)
    values["thumb_lag_s"] = sec.number("thumb_lag_s", defaults.thumb_lag_s, low=0.0, high=5.0)
    sec.finish()
    return PhaseSection(**values)


def _squeeze(sec: _Section) -> SqueezeSection:
    default = SqueezeSection().degrees
    degrees = {f: sec.number(f, default[f], low=-30.0, high=60.0) for f in FINGERS}
    sec.finish()
    return SqueezeSection(degrees=degrees)


def _success(sec: _Section) -> SuccessSection:
    d = SuccessSection()
    result = SuccessSection(
        min_lift_m=sec.number("min_lift_m", d.min_lift_m, low=0.0, high=1.0),
        max_slip_mm=sec.number("max_slip_mm", d.max_slip_mm, positive=True),
        max_rotation_deg=sec.number("max_rotation_deg", d.max_rotation_deg, positive=True),
        max_penetration_mm=sec.number("max_penetration_mm", d.max_penetration_mm, positive=True),
        min_contact_fraction=sec.number(
            "min_contact_fraction", d.min_contact_fraction, low=0.0, high=1.0
        ),
        disturbance_s=sec.number("disturbance_s", d.disturbance_s, low=0.0, high=10.0),
        max_disturbance_mm=sec.number("max_disturbance_mm", d.max_disturbance_mm, positive=True),
    )
    sec.finish()
    return result


def _grip(sec: _Section) -> GripSection:
    d = GripSection()
    fingers = sec._get("fingers", None)
    if fingers is not None:
        if (
            not isinstance(fingers, list)
            or not fingers
            or any(f not in FINGERS for f in fingers)
            or len(set(fingers)) != len(fingers)
        ):
            raise sec.error("fingers", f"expected distinct names of {', '.join(FINGERS)}")
        fingers = tuple(fingers)
    result = GripSection(
        mode=sec.string("mode", d.mode, choices=GRIP_MODES),
        safety_margin=sec.number("safety_margin", d.safety_margin, low=1.0, high=20.0),
        min_finger_n=sec.number("min_finger_n", d.min_finger_n, low=0.0, high=50.0),
        max_offset_deg=sec.number("max_offset_deg", d.max_offset_deg, low=0.0, high=60.0),
        gain=sec.number("gain", d.gain, low=0.0, high=100.0),
        close_rate_deg_s=sec.number("close_rate_deg_s", d.close_rate_deg_s, low=0.0, high=1000.0),
        reach_rate_mm_s=sec.number("reach_rate_mm_s", d.reach_rate_mm_s, low=0.0, high=500.0),
        reach_max_mm=sec.number("reach_max_mm", d.reach_max_mm, low=0.0, high=50.0),
        preshape_deg=sec.number("preshape_deg", d.preshape_deg, low=0.0, high=40.0),
        touch_stop_deg=sec.number("touch_stop_deg", d.touch_stop_deg, low=0.0, high=45.0),
        retry_shift_mm=sec.number("retry_shift_mm", d.retry_shift_mm, low=0.0, high=40.0),
        retry_retreat_mm=sec.number("retry_retreat_mm", d.retry_retreat_mm, low=0.0, high=80.0),
        fingers=fingers,
    )
    sec.finish()
    return result


TIMESTEP_RANGE_S: tuple[float, float] = (0.0005, 0.005)


def timestep_problem(timestep: float) -> str | None:
    """Why `timestep` (s) cannot be a physics step, or None: it must lie in TIMESTEP_RANGE_S
    and divide the control period into whole steps. ([physics].timestep_s and
    `glovesim evaluate --timestep` both check with it.)"""
    low, high = TIMESTEP_RANGE_S
    if not math.isfinite(timestep):
        return f"expected a finite number, got {timestep}"
    if timestep < low:
        return f"must be at least {low}, got {timestep}"
    if timestep > high:
        return f"must be at most {high}, got {timestep}"
    steps = CONTROL_DT / timestep
    if abs(steps - round(steps)) > 1e-6:
        return (
            f"{timestep} s does not divide the {CONTROL_DT * 1000:.0f} ms control period "
            "into whole steps (e.g. 0.002, 0.0025, 0.005)"
        )
    return None


def _physics(sec: _Section) -> PhysicsSection:
    timestep = sec.number("timestep_s", None)
    if timestep is not None:
        problem = timestep_problem(timestep)
        if problem is not None:
            raise sec.error("timestep_s", problem)
    sec.finish()
    return PhysicsSection(timestep_s=timestep)


def parse_scenario(
    payload: dict[str, Any],
    where: str,
    base: Path | None = None,
    *,
    allow_outside: bool = False,
) -> Scenario:
    """Validate an already-parsed TOML document (`where` names it in errors). Relative paths
    are taken from `base` (default: the working directory), and every path must stay under it
    or the packaged assets unless `allow_outside`."""
    from glovesim.subjects import ADL_GRASPS

    top = _Section(where, "", payload)
    name = top.string("name", _REQUIRED)
    grasp = top.string("grasp", _REQUIRED, choices=ADL_GRASPS)
    description = top.string("description", "")
    sections: dict[str, _Section] = {}
    for key in (
        "object", "hand", "source", "estimator", "phases", "squeeze", "grip", "success",
        "physics",
    ):  # fmt: skip
        top.used.add(key)
        if key in payload:
            sections[key] = _Section(where, key, payload[key])
        elif key in ("object", "hand", "source"):
            raise ScenarioError(f"{where}: [{key}]: missing section (required)")
        else:
            sections[key] = _Section(where, key, {})
    top.finish()
    obj = _object(sections["object"])
    from glovesim.sim.hand import OBJECTS

    if obj.name not in OBJECTS:
        # Not a packaged object: an MJCF path, relative to the scenario, confined like all.
        model = Path(obj.name)
        if base is not None and not model.is_absolute():
            model = base / model
        roots = allowed_roots(base or Path.cwd())
        field = "[object].name"
        confine(model, roots, where, field, written=obj.name, allow_outside=allow_outside)
        if not model.is_file():
            raise ScenarioError(
                f"{where}: [object].name: '{obj.name}' is neither one of {', '.join(OBJECTS)} "
                "nor an existing MJCF file"
            )
        check_mjcf(model, roots, where, field, allow_outside=allow_outside)
        obj = ObjectSection(str(model), obj.position, obj.euler, obj.support)
    source = _source(sections["source"], base, allow_outside)
    if source.kind == "reference" and "estimator" in payload:
        # Harmless but misleading: say so rather than silently ignore it.
        raise ScenarioError(
            f"{where}: [estimator]: a 'reference' source uses no estimator; remove the section"
        )
    return Scenario(
        name=name,
        grasp=grasp,
        path=None,
        object=obj,
        hand=_hand(sections["hand"]),
        source=source,
        estimator=_estimator(sections["estimator"], base, allow_outside),
        phases=_phases(sections["phases"]),
        squeeze=_squeeze(sections["squeeze"]),
        success=_success(sections["success"]),
        description=description,
        physics=_physics(sections["physics"]),
        grip=_grip(sections["grip"]),
    )


def load_scenario(path: str | Path, *, allow_outside: bool = False) -> Scenario:
    """Read and validate one scenario file (or packaged scenario, by name: "paper/power");
    `allow_outside` lets its paths leave its folder."""
    path = _named(Path(path))
    where = str(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read(MAX_SCENARIO_BYTES + 1)
        if len(raw) > MAX_SCENARIO_BYTES:
            raise ScenarioError(
                f"{where}: larger than {MAX_SCENARIO_BYTES // 1024} kB: not a scenario"
            )
        text = raw.decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{where}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{where}: is a directory, not a scenario file") from None
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{where}: not UTF-8 text ({error})") from None
    except OSError as error:
        raise ScenarioError(f"{where}: cannot read: {error.strerror or error}") from None
    try:
        payload = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{where}: not valid TOML: {error}") from None
    except RecursionError:
        raise ScenarioError(f"{where}: not valid TOML: nested too deeply") from None
    scenario = parse_scenario(
        payload, where, base=path.resolve().parent, allow_outside=allow_outside
    )
    return Scenario(**{**scenario.__dict__, "path": path})


def scenario_files(path: str | Path) -> list[Path]:
    """The scenario files a path names: the file itself, or a folder's *.toml, sorted. A path
    that does not exist may name a packaged scenario or folder ("power", "paper/power",
    "paper"; glovesim.paths.packaged_scenario)."""
    path = _named(Path(path))
    if path.is_dir():
        files = sorted(path.glob("*.toml"))
        if not files:
            raise ScenarioError(f"{path}: no *.toml scenario files in this folder")
        return files
    if not path.exists():
        raise ScenarioError(
            f"{path}: no such scenario file or folder (`glovesim scenarios` lists the packaged "
            "ones, which run by name)"
        )
    return [path]


def _named(path: Path) -> Path:
    """A path as given, or, where nothing exists there and it has no suffix, the packaged
    scenario of that name (a file of the user's always wins over a packaged one)."""
    if path.exists() or path.suffix:
        return path
    return packaged_scenario(path.as_posix())
