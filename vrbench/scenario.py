"""The scenario schema: everything about a scene that is independent of the rendering algorithm.

Groups follow Williams and Uselton (1999): data, reconstruction, classification, shading and
lights, background, camera (projection), optical model. Views, magnifications and image sizes
belong to sweeps (:mod:`vrbench.sweep`), not to scenarios.

*Model no more than a scene needs*: a scenario file states only what differs from the defaults,
every model forbids unknown fields, and a field the scene cannot use (lights or a gradient
operator in an unshaded scene, a field of view for an orthographic camera) is rejected.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

SCHEMA_VERSION = 1

Vec3 = Annotated[tuple[float, float, float], Field(description="An (x, y, z) vector.")]
RGB = Annotated[
    tuple[Annotated[float, Field(ge=0, le=1)], Annotated[float, Field(ge=0, le=1)],
          Annotated[float, Field(ge=0, le=1)]],
    Field(description="A linear RGB colour, each channel in [0, 1]."),
]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# -- data ---------------------------------------------------------------------------------------
class DataSpec(_Model):
    """Where the volume comes from: a registered dataset id, or a file with its layout."""

    dataset: str | None = Field(
        None, description="Registered dataset id (see `vrbench datasets`), e.g. 'fuel' or "
        "'marschner_lobb'. Exclusive with `file`.")
    params: dict[str, float | int | str | bool] = Field(
        default_factory=dict, description="Parameters of a procedural dataset, e.g. "
        "{resolution = 64}; checked against the dataset's own parameter model.")
    file: str | None = Field(
        None, description="Path to a .raw, .raw.gz or .nrrd file, relative to the scenario file. "
        "Exclusive with `dataset`.")
    dims: tuple[int, int, int] | None = Field(
        None, description="Grid size (nx, ny, nz) of a raw file; parsed from an Open SciVis name "
        "like 'fuel_64x64x64_uint8.raw' when omitted.")
    dtype: Literal["uint8", "uint16", "int16", "uint32", "int32", "float32", "float64"] | None = (
        Field(None, description="Voxel type of a raw file; parsed from the name when omitted."))
    endianness: Literal["little", "big"] = Field(
        "little", description="Byte order of multi-byte raw voxels.")
    spacing: tuple[float, float, float] | None = Field(
        None, description="Voxel spacing (sx, sy, sz); default: the dataset's own, or 1, 1, 1.")

    @model_validator(mode="after")
    def _one_source(self):
        if (self.dataset is None) == (self.file is None):
            raise ValueError("give exactly one of `dataset` (a registered id) or `file` (a path)")
        if self.dataset is not None:
            for name in ("dims", "dtype"):
                if getattr(self, name) is not None:
                    raise ValueError(f"`{name}` describes a file; a registered dataset knows its "
                                     "own layout (remove it, or use `file`)")
        elif self.params:
            raise ValueError("`params` configure a procedural dataset; a file takes none")
        if self.dims is not None and min(self.dims) < 2:
            raise ValueError(f"dims must be at least 2 along every axis, got {self.dims}")
        if self.spacing is not None and min(self.spacing) <= 0:
            raise ValueError(f"spacing must be positive, got {self.spacing}")
        return self


# -- reconstruction -----------------------------------------------------------------------------
class Reconstruction(_Model):
    """How values and gradients are reconstructed between grid points (the ideal renderers aim at)."""

    value_filter: Literal["trilinear"] = Field(
        "trilinear", description="Value reconstruction filter of the ideal image.")
    gradient: Literal["central_difference", "analytic"] | None = Field(
        None, description="Gradient operator, used only by shaded scenes: central differences at "
        "grid points, interpolated like the data (default when shaded), or the analytic gradient "
        "of a procedural field (reference images only).")


# -- classification -----------------------------------------------------------------------------
class TransferFunction(_Model):
    """Piecewise-linear 1D transfer functions over data values.

    An iso-surface is a steep opacity ramp around the iso-value; there is no separate
    iso-surface system.
    """

    domain: tuple[float, float] | None = Field(
        None, description="Data-value range (min, max) the control points live in; default: the "
        "range of the dataset's voxel type (0..255 for uint8).")
    unit_distance: float = Field(
        1.0, gt=0, description="The length Δs₀ (world units) the opacities refer to: a sample "
        "taken Δs apart gets α' = 1 - (1 - α)^(Δs/Δs₀).")
    opacity: list[tuple[float, Annotated[float, Field(ge=0, le=1)]]] = Field(
        description="Opacity control points [[value, alpha], ...], values strictly increasing; "
        "constant beyond the first and last point.", min_length=1)
    color: list[tuple[float, Annotated[float, Field(ge=0, le=1)], Annotated[float, Field(ge=0, le=1)],
                      Annotated[float, Field(ge=0, le=1)]]] = Field(
        default_factory=lambda: [(0.0, 1.0, 1.0, 1.0)],
        description="Colour control points [[value, r, g, b], ...], values strictly increasing; "
        "default: white everywhere.", min_length=1)

    @field_validator("opacity", "color")
    @classmethod
    def _increasing(cls, points):
        values = [p[0] for p in points]
        for a, b in zip(values, values[1:], strict=False):
            if not b > a:
                raise ValueError(f"control-point values must be strictly increasing, got {a} "
                                 f"then {b} (sort the points and remove duplicates)")
        return points

    @model_validator(mode="after")
    def _in_domain(self):
        if self.domain is not None:
            lo, hi = self.domain
            if not hi > lo:
                raise ValueError(f"domain must be (min, max) with max > min, got {self.domain}")
            for name in ("opacity", "color"):
                for p in getattr(self, name):
                    if not lo <= p[0] <= hi:
                        raise ValueError(f"{name} control point at value {p[0]} lies outside the "
                                         f"domain {list(self.domain)}")
        return self


# -- shading and lights -------------------------------------------------------------------------
class Shading(_Model):
    """Shading model: none (emission-absorption only) or Phong as in the paper's eq. 9.

    ``C = CLUT[f]·(ka·Ia + kd·(N·L)·IL) + ks·(N·H)^ns·IL`` with N the normalised gradient turned
    to face the viewer (two-sided), summed over lights. A zero gradient gives ambient only.
    No clamping is applied; keep ``ka·Ia + kd + ks <= 1`` to stay in [0, 1].
    """

    model: Literal["none", "phong"] = Field("none", description="'none' or 'phong'.")
    ka: float | None = Field(None, ge=0, description="Ambient coefficient (Phong; default 0.1).")
    kd: float | None = Field(None, ge=0, description="Diffuse coefficient (Phong; default 0.6).")
    ks: float | None = Field(None, ge=0, description="Specular coefficient (Phong; default 0.3).")
    ns: float | None = Field(None, gt=0, description="Specular exponent n_s (Phong; default 20).")
    ambient: float | None = Field(None, ge=0, description="Ambient intensity Ia (Phong; default 1).")

    @model_validator(mode="after")
    def _coefficients_need_phong(self):
        given = [n for n in ("ka", "kd", "ks", "ns", "ambient") if getattr(self, n) is not None]
        if self.model == "none" and given:
            raise ValueError(f"{', '.join(given)} set but shading model is 'none'; set "
                             "model = 'phong' or remove them")
        if self.model == "phong":
            defaults = {"ka": 0.1, "kd": 0.6, "ks": 0.3, "ns": 20.0, "ambient": 1.0}
            for n, v in defaults.items():
                if getattr(self, n) is None:
                    object.__setattr__(self, n, v)
        return self


class Light(_Model):
    """A directional light."""

    direction: Vec3 = Field(
        (0.0, 0.0, 1.0), description="Direction from the scene towards the light (L in N·L). "
        "Default [0, 0, 1] in the eye frame is a headlight.")
    frame: Literal["eye", "world"] = Field(
        "eye", description="'eye' (x right, y up, z towards the viewer) or 'world'.")
    color: RGB = Field((1.0, 1.0, 1.0), description="Light colour.")
    intensity: float = Field(1.0, ge=0, description="Scale of the colour: IL = color·intensity.")

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, v):
        if sum(x * x for x in v) == 0:
            raise ValueError("light direction must be a non-zero vector")
        return v


# -- camera -------------------------------------------------------------------------------------
class CameraSpec(_Model):
    """Projection and up vector. Views and magnifications come from the sweep."""

    projection: Literal["orthographic", "perspective"] = Field(
        "orthographic", description="Orthographic (default, as in the paper) or perspective.")
    fov_deg: float | None = Field(
        None, gt=0, lt=180, description="Field of view across the shorter image side, degrees "
        "(perspective only; default 30).")
    up: Vec3 = Field((0.0, 0.0, 1.0), description="World up vector (see vrbench.camera).")

    @model_validator(mode="after")
    def _fov_needs_perspective(self):
        if self.projection == "orthographic" and self.fov_deg is not None:
            raise ValueError("fov_deg set for an orthographic camera; set projection = "
                             "'perspective' or remove it")
        if self.projection == "perspective" and self.fov_deg is None:
            object.__setattr__(self, "fov_deg", 30.0)
        return self


# -- the scenario -------------------------------------------------------------------------------
class Scenario(_Model):
    """One scene: a dataset and everything needed to render it, algorithm-independent."""

    schema_version: Literal[1] = Field(SCHEMA_VERSION, description="Version of this schema.")
    name: str = Field(description="Scenario id, e.g. 'paper2000/fuel'.", min_length=1)
    description: str = Field("", description="What the scene shows and why it was chosen.")
    data: DataSpec = Field(description="The volume.")
    reconstruction: Reconstruction = Field(
        default_factory=Reconstruction, description="Value and gradient reconstruction.")
    classification: TransferFunction = Field(description="Transfer functions.")
    shading: Shading = Field(default_factory=Shading, description="Shading model.")
    lights: list[Light] | None = Field(
        None, description="Directional lights (shaded scenes only; default one headlight).")
    background: RGB = Field((0.0, 0.0, 0.0), description="Background colour (linear RGB).")
    camera: CameraSpec = Field(default_factory=CameraSpec, description="Projection and up.")
    optical_model: Literal["emission_absorption"] = Field(
        "emission_absorption", description="Low-albedo emission-absorption model, composited "
        "front to back with opacity correction (paper eq. 3 and 10).")

    @model_validator(mode="after")
    def _shading_consistency(self):
        shaded = self.shading.model != "none"
        if not shaded:
            if self.lights is not None:
                raise ValueError("lights given but shading.model is 'none': an unshaded scene "
                                 "uses no lights (set shading.model = 'phong' or remove lights)")
            if self.reconstruction.gradient is not None:
                raise ValueError("reconstruction.gradient set but shading.model is 'none': an "
                                 "unshaded scene computes no gradients")
        else:
            if self.lights is None:
                object.__setattr__(self, "lights", [Light()])
            if self.reconstruction.gradient is None:
                object.__setattr__(self, "reconstruction",
                                   self.reconstruction.model_copy(
                                       update={"gradient": "central_difference"}))
        return self

    @property
    def shaded(self) -> bool:
        """Whether the scene needs gradients and lights."""
        return self.shading.model != "none"


# -- loading ------------------------------------------------------------------------------------
class ScenarioError(ValueError):
    """A scenario or sweep file that cannot be read or validated; the message says what to fix."""


def format_validation_error(source: str, err: ValidationError) -> str:
    """One line per problem: file, field path, bad value and what is allowed."""
    lines = [f"{source}: {err.error_count()} problem(s)"]
    for e in err.errors():
        path = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field (not part of the schema; check the spelling, see `vrbench schema`)"
        value = e.get("input")
        shown = repr(value)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        lines.append(f"  {path}: {msg} [got {shown}]")
    return "\n".join(lines)


def read_toml(path: Path) -> dict:
    """Read a TOML file, turning syntax errors into :class:`ScenarioError`."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


def scenario_from_dict(raw: dict, *, source: str = "<scenario>") -> Scenario:
    """Validate a mapping into a :class:`Scenario`; errors name the source and field paths."""
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(source, exc)) from None


def load_scenario(path) -> Scenario:
    """Load and validate one scenario TOML file.

    A relative ``data.file`` is resolved against the file's folder.
    """
    path = Path(path)
    raw = read_toml(path)
    data = raw.get("data")
    if isinstance(data, dict) and isinstance(data.get("file"), str):
        f = Path(data["file"]).expanduser()
        if not f.is_absolute():
            data["file"] = str((path.parent / f).resolve())
    return scenario_from_dict(raw, source=str(path))
