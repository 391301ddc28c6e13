"""Sweep files: which scenarios, renderers, views, magnifications and image sizes to benchmark.

A sweep is separate from the scenarios it names: scenarios say *what* a scene is, a sweep says
*how much* of it to measure. Example (TOML)::

    schema_version = 1
    name = "paper2000"
    scenarios = ["fuel.toml", "neghip.toml"]   # relative to the sweep file
    magnifications = [1, 2, 4, 8]
    image_sizes = [64, 128, 256]               # square images
    repeats = 3

    [reference]
    renderer = "reference"
    params = { step = 0.0625, supersampling = 4 }

    [[renderers]]
    name = "raycast"
    params = { step = [0.25, 0.5, 1.0] }       # a list is a grid axis, a scalar is fixed

    [[views]]
    name = "random-00"
    direction = [0.1, 0.2, 0.9749358953]       # unit vector, centre -> eye

    [report]
    baseline = "raycast"    # frame-time ratios are baseline / every other renderer

A *timing-only* sweep says ``reference = false`` (or ``[reference]`` with ``enabled = false``):
its cases get no reference image and no error metrics, only frame times (for large images,
whose references cost minutes a frame). ``vrbench run --no-reference`` does the same for one
run of any sweep.

Scenario paths: :func:`load_sweep` remembers the sweep file, and :meth:`Sweep.scenario_paths`
returns the scenario files as absolute paths (resolved against the sweep file's folder, or a
``base_dir`` you pass). The stored ``scenarios`` field keeps the text as written, so
:func:`sweep_hash` does not depend on where the checkout lives.

The ``[report]`` section says how to report a run, not what to measure, so it is left out of
:func:`sweep_hash`: changing the baseline does not stop a run from being resumed.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    SerializerFunctionWrapHandler,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
)

from vrbench.scenario import ScenarioError, format_validation_error, read_toml

SWEEP_SCHEMA_VERSION = 1
UNIT_TOLERANCE = 1e-6

Scalar = float | int | str | bool
ParamValue = Annotated[
    Scalar | Annotated[list[Scalar], Field(min_length=1)],
    Field(description="A fixed value, or a non-empty list of values (one grid axis)."),
]


#: Largest magnification accepted (a zoom past it shows less than a voxel per image).
MAX_MAGNIFICATION = 1000.0
#: Largest square image size accepted, pixels (a 16384² float32 RGBA image is 4 GiB).
MAX_IMAGE_SIZE = 16384
#: Largest ``repeats`` accepted.
MAX_REPEATS = 1000


class _Model(BaseModel):
    # allow_inf_nan=False: NaN or inf anywhere (magnifications, directions, renderer parameter
    # values) is a validation error naming the field.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _no_duplicates(values, what: str):
    seen = set()
    for v in values:
        key = json.dumps(v, sort_keys=True) if isinstance(v, dict) else v
        if key in seen:
            raise ValueError(f"{what} {v!r} appears more than once (list each once)")
        seen.add(key)
    return values


class ReferenceSpec(_Model):
    """The renderer that makes the reference images every other image is compared with."""

    renderer: str = Field("reference", min_length=1,
                          description="Renderer name (see `vrbench plugins`).")
    params: dict[str, Scalar] = Field(
        default_factory=dict, description="Fixed renderer parameters (no grids: there is one "
        "reference image per scenario, view, magnification and size).")
    enabled: bool = Field(
        True, description="False: a timing-only sweep, with no reference images and no error "
        "metrics (`reference = false` in the sweep file says the same).")

    @model_serializer(mode="wrap")
    def _leave_out_enabled_when_true(self, handler: SerializerFunctionWrapHandler):
        # ``enabled = true`` is the default and is left out, so that the hash and the run
        # identity of every sweep written before the field existed stay what they were
        data = handler(self)
        if isinstance(data, dict) and data.get("enabled") is True:
            data.pop("enabled")
        return data


class RendererSpec(_Model):
    """A renderer under test and its parameter grid."""

    name: str = Field(min_length=1, description="Renderer name (see `vrbench plugins`).")
    params: dict[str, ParamValue] = Field(
        default_factory=dict, description="Renderer parameters; a list is one axis of a grid "
        "(the cartesian product of all lists is run), a scalar is fixed.")

    def param_grid(self) -> list[dict[str, Any]]:
        """Every parameter combination, in file order (the last axis varies fastest).

        Returns
        -------
        list of dict
            One dict per combination; ``[{}]`` when the renderer has no parameters.
        """
        keys = list(self.params)
        axes = [v if isinstance(v, list) else [v] for v in self.params.values()]
        return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*axes)]


class ViewSpec(_Model):
    """One viewing direction, stored explicitly (not regenerated from a seed)."""

    name: str = Field(min_length=1, description="View id, unique within the sweep, e.g. "
                      "'random-00' or 'axis-x'.")
    direction: tuple[float, float, float] = Field(
        description="Unit vector (x, y, z) from the volume centre towards the eye; "
        "|direction| must be 1 within 1e-6.")

    @field_validator("direction")
    @classmethod
    def _unit(cls, d):
        norm = math.sqrt(sum(x * x for x in d))
        if not math.isfinite(norm) or norm == 0:
            raise ValueError(f"direction must be a finite, non-zero unit vector, got {list(d)}")
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            unit = ", ".join(f"{x / norm:.12g}" for x in d)
            raise ValueError(f"direction must be a unit vector (|d| = 1 within "
                             f"{UNIT_TOLERANCE:g}) but |d| = {norm:.9g}; normalise it: "
                             f"[{unit}]")
        return d


class ReportSpec(_Model):
    """How the run's report compares renderers."""

    baseline: str | None = Field(
        None, min_length=1, description="The renderer whose frame times the ratio table divides "
        "by every other renderer's; one of the sweep's [[renderers]]. Default: the first one.")


class Sweep(_Model):
    """A benchmark sweep: scenarios x renderers (x parameter grids) x views x magnifications x
    image sizes, each measured ``repeats`` times and compared with the reference renderer."""

    schema_version: Literal[1] = Field(
        SWEEP_SCHEMA_VERSION, description="Version of the sweep schema; only 1 exists.")
    name: str = Field(min_length=1, description="Sweep id, e.g. 'paper2000'.")
    description: str = Field("", description="What the sweep measures and why.")
    scenarios: list[str] = Field(
        min_length=1, description="Scenario TOML files, relative to the sweep file (or absolute).")
    magnifications: list[Annotated[float, Field(gt=0, le=MAX_MAGNIFICATION)]] = Field(
        min_length=1, description="Zoom factors, each in (0, 1000]; 1 makes the bounding sphere "
        "fill the "
        "shorter image side (see vrbench.camera).")
    image_sizes: list[Annotated[int, Field(gt=0, le=MAX_IMAGE_SIZE)]] = Field(
        min_length=1, description="Square image sizes in pixels (width = height), each in "
        "[1, 16384].")
    repeats: int = Field(3, ge=1, le=MAX_REPEATS, description="Timed renders per configuration "
                         "(1 to 1000); the first, compiling call is never timed.")
    reference: ReferenceSpec = Field(
        default_factory=ReferenceSpec, description="The reference renderer; `false` for a "
        "timing-only sweep (no reference images, no error metrics).")
    case_timeout_s: float | None = Field(
        None, gt=0, allow_inf_nan=False, description="Time limit in seconds of each case (and "
        "of each group's prepare and warm-up) when cases run in worker processes; a case past "
        "it is recorded failed. Default: vrbench.workers.DEFAULT_CASE_TIMEOUT_S; "
        "`vrbench run --case-timeout` overrides it.")
    group_timeout_s: float | None = Field(
        None, gt=0, allow_inf_nan=False, description="Time limit in seconds of each (renderer, "
        "parameters, scenario) group as a whole; its unfinished cases are recorded failed. "
        "Default: none beyond the per-case limit.")
    renderers: list[RendererSpec] = Field(min_length=1, description="Renderers under test.")
    views: list[ViewSpec] = Field(min_length=1, description="Viewing directions, explicit.")
    report: ReportSpec = Field(default_factory=ReportSpec,
                               description="How the report compares renderers.")

    _source: Path | None = PrivateAttr(default=None)

    @field_validator("reference", mode="before")
    @classmethod
    def _false_is_timing_only(cls, v):
        if v is False:
            return {"enabled": False}
        if v is True:
            raise ValueError("`reference = true` is not a reference renderer; leave it out for "
                             "the default reference, give a [reference] table, or write "
                             "`reference = false` for a timing-only sweep")
        return v

    @field_validator("scenarios")
    @classmethod
    def _unique_scenarios(cls, v):
        return _no_duplicates(v, "scenario")

    @field_validator("magnifications")
    @classmethod
    def _unique_magnifications(cls, v):
        return _no_duplicates(v, "magnification")

    @field_validator("image_sizes")
    @classmethod
    def _unique_sizes(cls, v):
        return _no_duplicates(v, "image size")

    @field_validator("renderers")
    @classmethod
    def _unique_renderers(cls, v):
        _no_duplicates([r.model_dump() for r in v], "renderer entry")
        return v

    @field_validator("views")
    @classmethod
    def _unique_views(cls, v):
        _no_duplicates([view.name for view in v], "view name")
        return v

    @field_validator("report")
    @classmethod
    def _baseline_is_a_renderer(cls, report, info: ValidationInfo):
        names = [r.name for r in info.data.get("renderers") or []]
        if report.baseline is not None and names and report.baseline not in names:
            raise ValueError(f"baseline {report.baseline!r} is not one of the sweep's renderers "
                             f"({', '.join(dict.fromkeys(names))}); name one of them, or remove "
                             "it for the first")
        return report

    @property
    def baseline(self) -> str:
        """The report's baseline renderer: ``report.baseline``, else the first renderer."""
        return self.report.baseline or self.renderers[0].name

    @property
    def timing_only(self) -> bool:
        """Whether the sweep turns references off (``reference = false``)."""
        return not self.reference.enabled

    @property
    def source(self) -> Path | None:
        """The file this sweep was loaded from (absolute), or None."""
        return self._source

    def scenario_paths(self, base_dir: str | Path | None = None) -> list[Path]:
        """The scenario files as absolute paths.

        Parameters
        ----------
        base_dir : path, optional
            Folder relative entries are resolved against; default: the sweep file's folder
            (from :func:`load_sweep`), else the current directory.
        """
        if base_dir is None:
            base_dir = self._source.parent if self._source is not None else Path.cwd()
        base = Path(base_dir)
        return [(base / Path(s).expanduser()).resolve() for s in self.scenarios]

    def view(self, name: str) -> ViewSpec:
        """The view called ``name``; :class:`KeyError` naming the known views otherwise."""
        for v in self.views:
            if v.name == name:
                return v
        raise KeyError(f"sweep {self.name!r} has no view {name!r}; views: "
                       f"{', '.join(v.name for v in self.views)}")


def sweep_from_dict(raw: dict[str, Any], *, source: str = "<sweep>") -> Sweep:
    """Validate a mapping into a :class:`Sweep`; errors name the source and field paths."""
    try:
        return Sweep.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(source, exc, Sweep)) from None


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep TOML file (the scenarios it names are not loaded).

    Raises
    ------
    ScenarioError
        The file is missing, not TOML, or not a valid sweep; the message names the file and
        every bad field.
    """
    path = Path(path).resolve()
    sweep = sweep_from_dict(read_toml(path), source=str(path))
    sweep._source = path
    return sweep


#: Sweep fields that say how a run is reported or guarded, not what it measures: left out of
#: :func:`sweep_hash` and of a run's identity, so changing them does not stop a resume.
NOT_MEASURED_FIELDS = ("report", "case_timeout_s", "group_timeout_s")


def sweep_hash(sweep: Sweep) -> str:
    """SHA-256 (hex) of the sweep's canonical JSON (sorted keys, no whitespace).

    Covers the sweep's own fields as written (scenario paths as text, not the scenario files'
    contents), so it identifies a sweep definition across checkouts. The ``report`` section
    and the time limits are left out (:data:`NOT_MEASURED_FIELDS`): they change how a run is
    reported or guarded, not what it measures.
    """
    canonical = json.dumps(sweep.model_dump(mode="json", exclude=set(NOT_MEASURED_FIELDS)),
                           sort_keys=True,
                           separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()
