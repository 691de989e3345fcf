"""The report's headline: a few metrics in engineering units, judged against thresholds. ROS-free.

``HEADLINES`` lists the metrics of ``metrics.compute_metrics`` the first screen shows, each with
its display unit (mm, mm/s, deg, %, s) and the key of its limit in the thresholds file
(``config/report_thresholds.yaml``: the defaults; ``ductbot analyze --thresholds FILE``
overrides some of them). A limit is a maximum in the unit its key names (``rms_e_y_mm: 30``),
``unstable: false`` is the value required, and ``null`` shows the metric without judging it.

``judge(metrics, thresholds)`` gives one :class:`Cell` per headline (text with its unit, and
``pass`` / ``fail`` / ``""`` when there is no limit or no value) and ``verdict`` the run's
PASS / FAIL; ``difference`` the change of a headline against the first run (absolute, in the
headline's unit, and relative).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ductbot_bringup.yaml_files import read_yaml_mapping
from ductbot_control.core.config_files import config_path

THRESHOLDS_FILE = "report_thresholds.yaml"


@dataclass(frozen=True)
class Headline:
    """One headline metric: ``metrics[key] * scale`` shown in ``unit`` with ``digits``."""

    key: str            # metrics.compute_metrics key (SI)
    label: str
    unit: str           # display unit ('' for a yes/no metric)
    scale: float        # SI -> display unit
    digits: int
    limit_key: str      # key of its limit in the thresholds file


HEADLINES: tuple[Headline, ...] = (
    Headline("rms_e_y_m", "e_y (lateral), RMS", "mm", 1e3, 1, "rms_e_y_mm"),
    Headline("peak_abs_e_y_m", "e_y (lateral), peak", "mm", 1e3, 1, "peak_abs_e_y_mm"),
    Headline("rms_e_x_m", "e_x (longitudinal), RMS", "mm", 1e3, 1, "rms_e_x_mm"),
    Headline("rms_e_yaw_rad", "e_phi (heading), RMS", "deg", 180.0 / math.pi, 2, "rms_e_yaw_deg"),
    Headline("settling_time_s", "settling time", "s", 1.0, 1, "settling_time_s"),
    Headline("rms_e_v_r_mps", "v_r - v_x (speed), RMS", "mm/s", 1e3, 1, "rms_e_v_r_mmps"),
    Headline("saturation_fraction", "torque saturation", "%", 100.0, 1, "saturation_pct"),
    Headline("wall_contact_fraction", "wall contact", "%", 100.0, 1, "wall_contact_pct"),
    Headline("max_abs_slip", "wheel slip, max", "%", 100.0, 1, "max_abs_slip_pct"),
    Headline("unstable", "unstable", "", 1.0, 0, "unstable"),
)
_BY_LIMIT = {h.limit_key: h for h in HEADLINES}
PASS, FAIL = "pass", "fail"


@dataclass(frozen=True)
class Cell:
    """A headline of one run: display text (with unit) and ``pass`` / ``fail`` / ``''``."""

    text: str
    status: str


def _check_limit(key: str, value: Any, where: str) -> Any:
    if key not in _BY_LIMIT:
        raise ValueError(f"{where}: unknown threshold {key!r} (known: {', '.join(_BY_LIMIT)})")
    if value is None:
        return None
    if key == "unstable":
        if not isinstance(value, bool):
            raise ValueError(f"{where}: threshold 'unstable' must be true, false or null, "
                             f"got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}: threshold {key!r} must be a finite number or null, "
                         f"got {value!r}")
    return float(value)


def read_thresholds(path: str | Path) -> dict[str, Any]:
    """The limits in the YAML mapping at ``path`` (checked: known keys, numbers / booleans)."""
    where = f"thresholds file {path}"
    data = read_yaml_mapping(path, where)
    return {str(k): _check_limit(str(k), v, where) for k, v in data.items()}


def load_thresholds(override: str | Path | None = None) -> dict[str, Any]:
    """The shipped defaults (every headline's limit key), with ``override``'s keys on top."""
    limits = {h.limit_key: None for h in HEADLINES}
    limits.update(read_thresholds(config_path("ductbot_bringup", THRESHOLDS_FILE)))
    if override is not None:
        limits.update(read_thresholds(override))
    return limits


def _number(headline: Headline, value: float) -> str:
    return f"{value * headline.scale:.{headline.digits}f} {headline.unit}"


def value_text(headline: Headline, value: Any) -> str:
    """``value`` (SI, from the metrics) in the headline's unit; words for the special cases."""
    if value is None:
        return "not recorded"
    if isinstance(value, bool) or headline.unit == "":
        return "yes" if value else "no"
    value = float(value)
    if math.isnan(value):
        return "no samples"
    if math.isinf(value):
        return "never" if headline.key == "settling_time_s" else "inf"
    return _number(headline, value)


def limit_text(headline: Headline, limit: Any) -> str:
    """The limit as the summary shows it (``<= 30.0 mm``, ``no``, ``-`` for none)."""
    if limit is None:
        return "-"
    if headline.unit == "":
        return "yes" if limit else "no"
    return f"<= {_number(headline, limit / headline.scale)}"


def _status(headline: Headline, value: Any, limit: Any) -> str:
    if limit is None or value is None:
        return ""
    if headline.unit == "":
        return PASS if bool(value) == limit else FAIL
    value = float(value) * headline.scale
    if math.isnan(value):
        return ""
    return PASS if value <= limit + 1e-9 else FAIL  # inf (never settled) fails


def judge(metrics: Mapping[str, Any], thresholds: Mapping[str, Any]) -> list[Cell]:
    """One :class:`Cell` per :data:`HEADLINES` entry for a run's ``metrics``."""
    return [Cell(value_text(h, metrics.get(h.key)),
                 _status(h, metrics.get(h.key), thresholds.get(h.limit_key)))
            for h in HEADLINES]


def verdict(cells: Sequence[Cell]) -> str:
    """``FAIL`` if any headline fails, ``PASS`` if some passed, else ``NOT JUDGED``."""
    statuses = {c.status for c in cells}
    if FAIL in statuses:
        return "FAIL"
    return "PASS" if PASS in statuses else "NOT JUDGED"


def difference(headline: Headline, value: Any, first: Any) -> tuple[str, str]:
    """(absolute, relative) change of ``value`` against the first run's ``first``, as text;
    ``-`` where either is missing or not finite (relative also when ``first`` is 0)."""
    if headline.unit == "":
        same = value is None or first is None or bool(value) == bool(first)
        return ("same" if same else "differs"), "-"
    try:
        v, f = float(value), float(first)
    except (TypeError, ValueError):
        return "-", "-"
    if not (math.isfinite(v) and math.isfinite(f)):
        return "-", "-"
    delta = round((v - f) * headline.scale, headline.digits) + 0.0  # + 0.0: no "-0.0"
    absolute = f"{delta:+.{headline.digits}f} {headline.unit}"
    relative = f"{round(100.0 * (v - f) / abs(f)) + 0:+d} %" if f != 0.0 else "-"
    return absolute, relative
