"""Scenarios: one plain YAML description of a run for the offline runner and the ROS graph.

A scenario is a YAML mapping with the top-level keys of :class:`Scenario` and the sections
``initial_pose``, ``plant``, ``brush``, ``duct``, ``sensors``, ``controller``, ``reference``
(every key, unit and default: docs/scenarios.md; the sections and the checks of plain data:
``scenario_schema``). :func:`load_scenario` reads a file or a shipped scenario name, applies
``key.path=value`` overrides (values parsed as YAML scalars) and validates everything: unknown
keys, wrong types and out-of-range values raise ValueError naming the key. The result is a tree
of frozen dataclasses; the builder methods (``build_plant_params()``, ``build_controller()``,
``build_reference()``, ``build_initial_state()``, ...) make the core objects from it, so the
ROS nodes and the offline runner share one interpretation.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import yaml

from ductbot_bringup.offline.scenario_schema import (
    FEEDBACKS,
    ControllerSection,
    DuctSection,
    InitialPose,
    PlantSection,
    SensorsSection,
    choice,
    fields_of,
    from_data,
    require,
    thaw,
)
from ductbot_bringup.yaml_files import read_yaml_mapping
from ductbot_control.core.config_files import config_path
from ductbot_control.core.controller import (
    TrackingController,
    load_controller_config,
    make_controller,
)
from ductbot_control.core.duct_map import DuctMap, make_duct_map
from ductbot_control.core.params import PlatformParams, load_platform_params
from ductbot_control.core.reference_anchor import anchor_spec
from ductbot_control.core.references import DuctPathReference, Reference, make_reference
from ductbot_sim.core.brush import BrushParams
from ductbot_sim.core.duct import Duct, UltrasonicSensor, default_sensors, polyline_duct
from ductbot_sim.core.plant import PlantParams, PlantState, initial_state


@dataclass(frozen=True)
class Scenario:
    """One resolved, validated scenario (see module docstring and docs/scenarios.md)."""

    name: str
    description: str = ""
    duration_s: float = 60.0
    seed: int = 1
    control_rate_hz: float = 100.0
    physics_rate_hz: float = 1000.0
    initial_pose: InitialPose = field(default_factory=InitialPose)
    plant: PlantSection = field(default_factory=PlantSection)
    brush: BrushParams = field(default_factory=BrushParams)
    duct: DuctSection = field(default_factory=DuctSection)
    sensors: SensorsSection = field(default_factory=SensorsSection)
    controller: ControllerSection = field(default_factory=ControllerSection)
    reference: Mapping[str, Any] = field(
        default_factory=lambda: MappingProxyType({"type": "paper_sine"})
    )
    # what the controller runs on (docs/sensing.md): the true pose, the motor driver's wheel
    # odometry, or the duct localizer on wheel odometry + gyro + side rangers
    feedback: str = "truth"

    def __post_init__(self) -> None:
        require(bool(self.name), "name", self.name, "must be a non-empty string")
        choice("feedback", self.feedback, FEEDBACKS)
        require(self.feedback != "localizer" or self.duct.enabled, "feedback", self.feedback,
                 "needs a duct to localize in (duct.enabled: true)")
        require(self.duration_s > 0.0, "duration_s", self.duration_s, "must be > 0")
        require(self.seed >= 0, "seed", self.seed, "must be >= 0")
        require(self.control_rate_hz > 0.0, "control_rate_hz", self.control_rate_hz, "must be > 0")
        ratio = self.physics_rate_hz / self.control_rate_hz
        require(
            ratio >= 1.0 and abs(ratio - round(ratio)) < 1e-9,
            "physics_rate_hz",
            self.physics_rate_hz,
            f"must be an integer multiple of control_rate_hz={self.control_rate_hz}",
        )
        for key, build in (
            ("reference", self.build_reference),
            ("plant", self.build_platform_params),
            ("controller.gains", self.build_controller_gains),
            ("controller", self.build_controller),
            ("brush", self.build_brush_params),
            ("plant", self.build_plant_params),
            ("duct", self.build_duct),
            ("sensors", self.build_sensors),
        ):
            try:
                build()
            except (ValueError, TypeError) as exc:
                raise ValueError(f"scenario key {key!r}: {exc}") from None

    @property
    def dt_s(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def substeps(self) -> int:
        """Physics substeps per control period."""
        return round(self.physics_rate_hz / self.control_rate_hz)

    @property
    def n_steps(self) -> int:
        """Number of control periods in ``duration_s`` (rounded to the nearest period)."""
        return max(1, round(self.duration_s * self.control_rate_hz))

    def reference_spec(self) -> dict[str, Any]:
        """The reference spec as it runs here: ``start: at_robot`` anchored at the initial pose
        at t = 0 (core/reference_anchor.py), as the graph's simulator starts there."""
        spec = thaw(self.reference)
        if spec.get("start") != "at_robot":
            return dict(spec)
        p = self.initial_pose
        return anchor_spec(spec, p.x_m, p.y_m, p.yaw_rad)

    def build_reference(self) -> Reference:
        """The reference trajectory, ``references.make_reference(self.reference_spec())``."""
        return make_reference(self.reference_spec())

    def build_platform_params(self) -> PlatformParams:
        """``load_platform_params(set_name=plant.parameter_set, overrides=plant.overrides)``."""
        return load_platform_params(
            set_name=self.plant.parameter_set, overrides=dict(self.plant.overrides)
        )

    def build_controller_gains(self) -> dict[str, Any]:
        """The gain set ``controller.gain_set`` of controller.yaml for this ``feedback`` (the
        set's ``feedback_overrides``) with ``controller.gains`` merged in: plain keys override
        the section of ``controller.type``, an ``icr_estimator``, ``disturbance`` or
        ``arm_feedforward`` mapping overrides that section. The one place the offline runner
        and the graph's tracking_controller (graph/node_params.py) get their gains from."""
        config = load_controller_config(gain_set=self.controller.gain_set,
                                        feedback=self.feedback)
        merged = {k: dict(v or {}) for k, v in config.items()}
        for key, value in thaw(self.controller.gains).items():
            if key in ("icr_estimator", "disturbance", "arm_feedforward"):
                if not isinstance(value, dict):
                    raise ValueError(f"{key} must be a mapping, got {value!r}")
                merged.setdefault(key, {}).update(value)
            else:
                merged.setdefault(self.controller.type, {})[key] = value
        return merged

    def build_controller_params(self, params: PlatformParams | None = None) -> PlatformParams:
        """The controller's nominal model: ``params`` (default: the plant's platform), or the
        parameter set without ``plant.overrides`` if ``controller.nominal_model`` (the offline
        runner and the graph's tracking_controller both use this)."""
        if self.controller.nominal_model:
            return load_platform_params(set_name=self.plant.parameter_set)
        return params or self.build_platform_params()

    def build_controller(self, params: PlatformParams | None = None) -> TrackingController:
        """A fresh controller of ``controller.type`` with the merged gains; its model is
        :meth:`build_controller_params` (``params``: the plant's platform, if already built)."""
        return make_controller(
            self.controller.type,
            self.build_controller_params(params),
            self.build_controller_gains(),
            icr_x_mode=self.controller.icr_x_mode,
            icr_x_m=self.controller.icr_x_m,
        )

    def build_brush_params(self) -> BrushParams:
        """The ``brush`` section: it is a ``ductbot_sim.core.brush.BrushParams``."""
        return self.brush

    def build_plant_params(self, platform: PlatformParams | None = None) -> PlantParams:
        """Plant configuration: platform, brush, fidelity, rigid ICR_x, physics step."""
        return PlantParams(
            platform=platform or self.build_platform_params(),
            brush=self.build_brush_params(),
            fidelity=self.plant.fidelity,
            icr_x_m=self.plant.icr_x_m,
            physics_dt_s=1.0 / self.physics_rate_hz,
        )

    def build_initial_state(self, params: PlantParams | None = None) -> PlantState:
        """Plant state at ``initial_pose``, at rest, t = 0."""
        p = self.initial_pose
        return initial_state(p.x_m, p.y_m, p.yaw_rad, params=params or self.build_plant_params())

    def build_duct_map(self) -> DuctMap | None:
        """The duct map (centre line + width, shared by the simulator and the localizer);
        None if the duct is disabled.

        The paper gives no duct geometry. ``paper_sine``: a straight duct along +X centred on
        the sine's axis y0 (the platform weaves inside it); a sine turned by ``yaw0_rad``
        (``start: at_robot``), a ``line`` or a ``duct_path``: the duct centre line follows the
        reference path (sampled every second; a ``duct_path``'s exact centre line, not its
        clothoid-eased path). Both extend 2 m beyond the path ends so the start pose and
        overruns stay inside.
        """
        if not self.duct.enabled:
            return None
        ext = 2.0
        ref = self.build_reference()
        if isinstance(ref, DuctPathReference):
            ref = ref.centreline()
        spec = self.reference_spec()
        if spec["type"] == "paper_sine" and float(spec.get("yaw0_rad", 0.0)) == 0.0:
            x0 = float(spec.get("x0_m", 0.0))
            y0 = float(spec.get("y0_m", 0.0))
            length = float(ref.sample(self.duration_s).x_m) - x0 + 2.0 * ext
            return make_duct_map([(x0 - ext, y0), (x0 - ext + length, y0)], self.duct.width_m)
        smp = ref.sample(np.linspace(0.0, self.duration_s, max(2, round(self.duration_s) + 1)))
        pts = np.stack([smp.x_m, smp.y_m], axis=-1)
        pts = pts[np.r_[True, np.hypot(*np.diff(pts, axis=0).T) > 1e-6]]
        yaw0, yaw1 = float(smp.yaw_rad[0]), float(smp.yaw_rad[-1])
        start = pts[0] - ext * np.array([math.cos(yaw0), math.sin(yaw0)])
        end = pts[-1] + ext * np.array([math.cos(yaw1), math.sin(yaw1)])
        return make_duct_map(np.vstack([start, pts, end]), self.duct.width_m)

    def build_duct(self, duct_map: DuctMap | None = None) -> Duct | None:
        """Duct walls of the :meth:`build_duct_map` centre line (mitred polyline); None if
        the duct is disabled. ``duct_map``: that map if already built (the runner's batches
        build each scenario's map once)."""
        duct_map = duct_map or self.build_duct_map()
        if duct_map is None:
            return None
        return polyline_duct(duct_map.centreline_m, duct_map.width_m)

    def build_sensors(self, platform: PlatformParams | None = None) -> tuple[UltrasonicSensor, ...]:
        """Left/right ultrasonic sensors (``duct.default_sensors``) with the ``sensors`` noise,
        dropout and maximum range."""
        sec = self.sensors
        return tuple(
            dataclasses.replace(
                s,
                noise_std_m=sec.ultrasonic_noise_std_m,
                dropout_prob=sec.ultrasonic_dropout_prob,
                max_range_m=sec.ultrasonic_max_range_m,
            )
            for s in default_sensors(platform or self.build_platform_params())
        )

    def rngs(self) -> tuple[np.random.Generator, np.random.Generator]:
        """Independent generators (brush r_n, sensor noise) spawned from ``seed``."""
        brush_seq, sensor_seq = np.random.SeedSequence(self.seed).spawn(2)
        return np.random.default_rng(brush_seq), np.random.default_rng(sensor_seq)

    def to_dict(self) -> dict[str, Any]:
        """The resolved scenario as plain YAML-able data (loads back to an equal Scenario)."""
        return {
            f.name: thaw(fields_of(getattr(self, f.name)))
            for f in dataclasses.fields(Scenario)
        }

    def with_overrides(self, overrides: Iterable[str]) -> Scenario:
        """A new scenario with ``key.path=value`` overrides applied (validated)."""
        return scenario_from_dict(apply_overrides(self.to_dict(), overrides))


def scenario_from_dict(data: Mapping[str, Any], default_name: str = "scenario") -> Scenario:
    """Validate plain data (as read from YAML) into a :class:`Scenario`."""
    if not isinstance(data, Mapping):
        raise ValueError(f"scenario must be a mapping, got {type(data).__name__}")
    data = dict(data)
    data.setdefault("name", default_name)
    scenario: Scenario = from_data(Scenario, data)
    return scenario


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``'a.b.c=value'`` into (['a', 'b', 'c'], value parsed as a YAML scalar)."""
    key, sep, raw = text.partition("=")
    path = key.strip().split(".")
    if not sep or not all(path):
        raise ValueError(f"override {text!r}: expected key.path=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ValueError(f"override {text!r}: value is not valid YAML ({exc})") from None
    return path, value


def apply_overrides(data: Mapping[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Return a deep copy of ``data`` with each ``key.path=value`` override set."""
    out: dict[str, Any] = thaw(data)
    for text in overrides:
        path, value = parse_override(text)
        node = out
        for i, part in enumerate(path[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ValueError(
                    f"override {text!r}: {'.'.join(path[: i + 1])!r} is not a section"
                )
            node = child
        node[path[-1]] = value
    return out


def scenario_dirs() -> list[Path]:
    """Where shipped scenarios live: ``ductbot_bringup/config/scenarios`` (source tree, else
    installed)."""
    path = config_path("ductbot_bringup", "scenarios")
    return [path] if path.is_dir() else []


def resolve_path(path_or_name: str | Path) -> Path:
    """A file path, or a bare name -> the shipped ``config/scenarios/<name>.yaml``."""
    candidate = Path(path_or_name)
    if candidate.suffix in (".yaml", ".yml") or len(candidate.parts) > 1:
        if not candidate.is_file():
            raise ValueError(f"scenario file {str(candidate)!r} does not exist")
        return candidate
    for d in scenario_dirs():
        if (d / f"{candidate}.yaml").is_file():
            return d / f"{candidate}.yaml"
    raise ValueError(
        f"scenario {str(path_or_name)!r}: no such file and no shipped scenario of that name "
        f"(shipped: {shipped_scenarios()})"
    )


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (all of :func:`scenario_dirs`)."""
    return sorted({p.stem for d in scenario_dirs() for p in d.glob("*.yaml")})


def load_scenario(path_or_name: str | Path, overrides: Sequence[str] = ()) -> Scenario:
    """Load, override and validate a scenario (see module docstring)."""
    path = resolve_path(path_or_name)
    data = read_yaml_mapping(path, f"scenario file {str(path)!r}")
    return scenario_from_dict(apply_overrides(data, overrides), default_name=path.stem)


def expand_grid(scenario: Scenario, grid: Sequence[str]) -> list[Scenario]:
    """Cartesian product of ``key=v1,v2,...`` specs; names get ``-key=value`` suffixes."""
    axes: list[list[str]] = []
    for spec in grid:
        key, sep, values = spec.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise ValueError(f"grid {spec!r}: expected key.path=v1,v2,...")
        axes.append([f"{key.strip()}={v.strip()}" for v in values.split(",")])
    out = []
    for combo in itertools.product(*axes):
        suffix = "".join(f"-{c}" for c in combo)
        varied = scenario.with_overrides(combo)
        out.append(dataclasses.replace(varied, name=scenario.name + suffix))
    return out
