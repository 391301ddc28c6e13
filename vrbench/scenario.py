"""The scenario schema: everything about a scene that is independent of the rendering algorithm.

Groups follow Williams and Uselton (1999): data, reconstruction, classification, shading and
lights, background, camera (projection), optical model. Views, magnifications and image sizes
belong to sweeps (:mod:`vrbench.sweep`), not to scenarios.

*Model no more than a scene needs*: a scenario file states only what differs from the defaults,
every model forbids unknown fields, and a field the scene cannot use (lights or a gradient
operator in an unshaded scene, a field of view for an orthographic camera, a raw-file layout for a
registered dataset) is rejected.

Cross-field rules are field validators that read the fields declared before them
(``info.data``; pydantic validates fields in declaration order), so an error names the field
that is wrong (``lights``, ``camera.fov_deg``) rather than the whole model. Defaults that depend
on another field (Phong coefficients, the headlight, the perspective field of view, the gradient
operator of a shaded scene) are filled in the same way.
"""

from __future__ import annotations

import difflib
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
)

SCHEMA_VERSION = 1

Unit = Annotated[float, Field(ge=0, le=1, description="A value in [0, 1].")]
Vec3 = Annotated[tuple[float, float, float], Field(description="An (x, y, z) vector.")]
RGB = Annotated[tuple[Unit, Unit, Unit],
                Field(description="A linear RGB colour, each channel in [0, 1].")]
Scalar = float | int | str | bool

PHONG_DEFAULTS = {"ka": 0.1, "kd": 0.6, "ks": 0.3, "ns": 20.0, "ambient": 1.0}
DEFAULT_FOV_DEG = 30.0


#: Largest Phong coefficient (ka, kd, ks, ambient) and light intensity accepted: enough for any
#: deliberate over-exposure, small enough to keep colours finite.
MAX_COEFFICIENT = 100.0
#: Largest specular exponent accepted (beyond it the highlight is narrower than float32 resolves).
MAX_SPECULAR_EXPONENT = 10000.0


class _Model(BaseModel):
    # allow_inf_nan=False: every float of a scenario (control points, domain, unit_distance,
    # coefficients, vectors, spacing, colours) must be finite; NaN or inf is a validation error
    # naming the field.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _nonzero_vector(v, what: str):
    if sum(x * x for x in v) == 0:
        raise ValueError(f"{what} must be a non-zero vector, got {list(v)}")
    return v


# -- data ---------------------------------------------------------------------------------------
class DataSpec(_Model):
    """Where the volume comes from: a registered dataset id, or a file with its layout.

    Give exactly one of ``dataset`` and ``file``. ``params`` belong to (procedural) datasets;
    ``dims``, ``dtype`` and ``endianness`` describe a raw file and are rejected for a dataset.
    """

    dataset: str | None = Field(
        None, min_length=1, description="Registered dataset id (see `vrbench datasets`), e.g. "
        "'fuel' or 'marschner_lobb'. Exclusive with `file`.")
    file: str | None = Field(
        None, min_length=1, validate_default=True,
        description="Path to a .raw, .raw.gz or .nrrd file, relative to the scenario file. "
        "Exclusive with `dataset`.")
    params: dict[str, Scalar] = Field(
        default_factory=dict, description="Parameters of a procedural dataset, e.g. "
        "{resolution = 64}; checked against the dataset's own parameter model. Datasets only.")
    dims: tuple[int, int, int] | None = Field(
        None, description="Grid size (nx, ny, nz) of a raw file, each >= 2; parsed from an Open "
        "SciVis name like 'fuel_64x64x64_uint8.raw' when omitted. Files only.")
    dtype: Literal["uint8", "uint16", "int16", "uint32", "int32", "float32", "float64"] | None = (
        Field(None, description="Voxel type of a raw file; parsed from the name when omitted. "
              "Files only."))
    endianness: Literal["little", "big"] = Field(
        "little", description="Byte order of multi-byte raw voxels. Files only.")
    spacing: tuple[float, float, float] | None = Field(
        None, description="Voxel spacing (sx, sy, sz), each > 0; default: the dataset's own, "
        "or 1, 1, 1 for a file.")

    @field_validator("file")
    @classmethod
    def _one_source(cls, file, info: ValidationInfo):
        if "dataset" not in info.data:  # `dataset` itself failed; it reports its own error
            return file
        dataset = info.data["dataset"]
        if dataset is None and file is None:
            raise ValueError("neither `dataset` nor `file` given: give exactly one, a registered "
                             "dataset id (dataset = 'fuel') or a path (file = 'my.raw')")
        if dataset is not None and file is not None:
            raise ValueError(f"both `dataset` ({dataset!r}) and `file` given: give exactly one")
        return file

    @field_validator("params")
    @classmethod
    def _params_need_dataset(cls, params, info: ValidationInfo):
        if params and info.data.get("file") is not None:
            raise ValueError("`params` configure a registered (procedural) dataset; a file "
                             "takes none (remove them)")
        return params

    @field_validator("dims", "dtype", "endianness")
    @classmethod
    def _layout_needs_file(cls, value, info: ValidationInfo):
        if value is not None and info.data.get("dataset") is not None:
            raise ValueError(f"`{info.field_name}` describes a raw file; a registered dataset "
                             "knows its own layout (remove it, or use `file`)")
        if info.field_name == "dims" and value is not None and min(value) < 2:
            raise ValueError(f"dims must be at least 2 along every axis, got {list(value)}")
        return value

    @field_validator("spacing")
    @classmethod
    def _positive_spacing(cls, spacing):
        if spacing is not None and min(spacing) <= 0:
            raise ValueError(f"spacing must be positive along every axis, got {list(spacing)}")
        return spacing


# -- classification -----------------------------------------------------------------------------
OpacityPoint = Annotated[tuple[float, Unit],
                         Field(description="An opacity control point [value, alpha].")]
ColorPoint = Annotated[tuple[float, Unit, Unit, Unit],
                       Field(description="A colour control point [value, r, g, b].")]


class TransferFunction(_Model):
    """Piecewise-linear 1D transfer functions over data values.

    An iso-surface is a steep opacity ramp around the iso-value; there is no separate
    iso-surface system. Control-point values are strictly increasing and lie inside
    ``domain`` when one is given.
    """

    domain: tuple[float, float] | None = Field(
        None, description="Data-value range (min, max), max > min, the control points live in; "
        "default: the range of the dataset's voxel type (0..255 for uint8).")
    unit_distance: float = Field(
        1.0, gt=0, description="The length Δs₀ (world units) the opacities refer to: a sample "
        "taken Δs apart gets α' = 1 - (1 - α)^(Δs/Δs₀).")
    opacity: list[OpacityPoint] = Field(
        description="Opacity control points [[value, alpha], ...], values strictly increasing, "
        "alpha in [0, 1]; constant beyond the first and last point.", min_length=1)
    color: list[ColorPoint] = Field(
        default_factory=lambda: [(0.0, 1.0, 1.0, 1.0)],
        description="Colour control points [[value, r, g, b], ...], values strictly increasing, "
        "channels in [0, 1]; constant beyond the first and last point; default: white.",
        min_length=1)

    @field_validator("domain")
    @classmethod
    def _ordered_domain(cls, domain):
        if domain is not None and not domain[1] > domain[0]:
            raise ValueError(f"domain must be [min, max] with max > min, got {list(domain)}")
        return domain

    @field_validator("opacity", "color")
    @classmethod
    def _increasing_in_domain(cls, points, info: ValidationInfo):
        values = [p[0] for p in points]
        for i, (a, b) in enumerate(zip(values, values[1:], strict=False)):
            if not b > a:
                raise ValueError(f"control-point values must be strictly increasing, but point "
                                 f"{i + 1} has value {b} after {a} (sort the points and remove "
                                 "duplicates)")
        domain = info.data.get("domain")
        if domain is not None:
            lo, hi = domain
            for i, v in enumerate(values):
                if not lo <= v <= hi:
                    raise ValueError(f"control point {i} at value {v} lies outside the domain "
                                     f"[{lo}, {hi}] (move it inside, or widen `domain`)")
        return points


# -- shading and lights -------------------------------------------------------------------------
class Shading(_Model):
    """Shading model: none (emission-absorption only) or Phong as in the paper's eq. 9.

    ``C = CLUT[f]·(ka·Ia + kd·(N·L)·IL) + ks·(N·H)^ns·IL`` with N the normalised gradient turned
    to face the viewer (two-sided), summed over lights. A zero gradient gives ambient only.
    No clamping is applied; keep ``ka·Ia + kd + ks <= 1`` to stay in [0, 1]. With
    ``model = 'phong'`` unset coefficients take the defaults ka 0.1, kd 0.6, ks 0.3, ns 20,
    ambient 1; with ``model = 'none'`` setting any of them is an error.
    """

    model: Literal["none", "phong"] = Field("none", description="'none' or 'phong'.")
    ka: float | None = Field(None, ge=0, le=MAX_COEFFICIENT, validate_default=True,
                             description="Ambient coefficient (Phong only; default 0.1; <= 100).")
    kd: float | None = Field(None, ge=0, le=MAX_COEFFICIENT, validate_default=True,
                             description="Diffuse coefficient (Phong only; default 0.6; <= 100).")
    ks: float | None = Field(None, ge=0, le=MAX_COEFFICIENT, validate_default=True,
                             description="Specular coefficient (Phong only; default 0.3; <= 100).")
    ns: float | None = Field(None, gt=0, le=MAX_SPECULAR_EXPONENT, validate_default=True,
                             description="Specular exponent n_s (Phong only; default 20; in "
                             "(0, 10000]).")
    ambient: float | None = Field(None, ge=0, le=MAX_COEFFICIENT, validate_default=True,
                                  description="Ambient intensity Ia (Phong only; default 1; at "
                                  "most 100).")

    @field_validator("ka", "kd", "ks", "ns", "ambient")
    @classmethod
    def _coefficients_need_phong(cls, value, info: ValidationInfo):
        model = info.data.get("model")
        if model == "phong":
            return PHONG_DEFAULTS[info.field_name] if value is None else value
        if model == "none" and value is not None:
            raise ValueError(f"`{info.field_name}` set but shading model is 'none'; set "
                             "model = 'phong' or remove it")
        return value


class Light(_Model):
    """A directional light."""

    direction: Vec3 = Field(
        (0.0, 0.0, 1.0), description="Direction from the scene towards the light (L in N·L), "
        "non-zero; normalised when used. Default [0, 0, 1] in the eye frame is a headlight.")
    frame: Literal["eye", "world"] = Field(
        "eye", description="'eye' (x right, y up, z towards the viewer; the light moves with the "
        "camera) or 'world'.")
    color: RGB = Field((1.0, 1.0, 1.0), description="Light colour (linear RGB).")
    intensity: float = Field(1.0, ge=0, le=MAX_COEFFICIENT,
                             description="Scale of the colour: IL = color·intensity, in [0, 100].")

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, v):
        return _nonzero_vector(v, "light direction")


# -- reconstruction -----------------------------------------------------------------------------
class Reconstruction(_Model):
    """How values and gradients are reconstructed between grid points (the ideal to aim at)."""

    value_filter: Literal["trilinear"] = Field(
        "trilinear", description="Value reconstruction filter of the ideal image.")
    gradient: Literal["central_difference", "analytic"] | None = Field(
        None, description="Gradient operator, shaded scenes only: central differences at grid "
        "points, interpolated like the data (the default when shaded), or the analytic gradient "
        "of a procedural field (reference images only).")


# -- camera -------------------------------------------------------------------------------------
class CameraSpec(_Model):
    """Projection and up vector. Views and magnifications come from the sweep."""

    projection: Literal["orthographic", "perspective"] = Field(
        "orthographic", description="Orthographic (default, as in the paper) or perspective.")
    fov_deg: float | None = Field(
        None, gt=0, lt=180, validate_default=True,
        description="Full field of view across the shorter image side, degrees, in (0, 180) "
        "(perspective only; default 30).")
    up: Vec3 = Field((0.0, 0.0, 1.0), description="World up vector, non-zero (see "
                     "vrbench.camera for the fallback when a view is parallel to it).")

    @field_validator("fov_deg")
    @classmethod
    def _fov_needs_perspective(cls, fov, info: ValidationInfo):
        projection = info.data.get("projection")
        if projection == "perspective":
            return DEFAULT_FOV_DEG if fov is None else fov
        if projection == "orthographic" and fov is not None:
            raise ValueError("fov_deg set for an orthographic camera; set projection = "
                             "'perspective' or remove it")
        return fov

    @field_validator("up")
    @classmethod
    def _nonzero_up(cls, v):
        return _nonzero_vector(v, "up")


# -- the scenario -------------------------------------------------------------------------------
class Scenario(_Model):
    """One scene: a dataset and everything needed to render it, algorithm-independent.

    Fields are declared in validation order: ``lights`` and ``reconstruction`` come after
    ``shading`` because their rules and defaults depend on it.
    """

    schema_version: Literal[1] = Field(
        SCHEMA_VERSION, description="Version of the scenario schema; only 1 exists.")
    name: str = Field(description="Scenario id, e.g. 'paper2000/fuel'.", min_length=1)
    description: str = Field("", description="What the scene shows and why it was chosen.")
    data: DataSpec = Field(description="The volume.")
    classification: TransferFunction = Field(description="Transfer functions.")
    shading: Shading = Field(default_factory=Shading, description="Shading model.")
    lights: list[Light] | None = Field(
        None, min_length=1, validate_default=True,
        description="Directional lights, shaded scenes only (default: one white headlight).")
    reconstruction: Reconstruction = Field(
        default_factory=Reconstruction, validate_default=True,
        description="Value and gradient reconstruction.")
    camera: CameraSpec = Field(default_factory=CameraSpec, description="Projection and up.")
    background: RGB = Field((0.0, 0.0, 0.0), description="Background colour (linear RGB) the "
                            "premultiplied image is composited over for display and metrics.")
    optical_model: Literal["emission_absorption"] = Field(
        "emission_absorption", description="Low-albedo emission-absorption model, composited "
        "front to back with opacity correction (paper eq. 3 and 10).")

    @field_validator("lights")
    @classmethod
    def _lights_need_shading(cls, lights, info: ValidationInfo):
        shading = info.data.get("shading")
        if shading is None:
            return lights
        if shading.model == "none":
            if lights is not None:
                raise ValueError("lights given but shading.model is 'none': an unshaded scene "
                                 "uses no lights (set shading.model = 'phong' or remove lights)")
            return None
        return [Light()] if lights is None else lights

    @field_validator("reconstruction")
    @classmethod
    def _gradient_needs_shading(cls, rec, info: ValidationInfo):
        shading = info.data.get("shading")
        if shading is None:
            return rec
        if shading.model == "none":
            if rec.gradient is not None:
                raise ValueError(f"gradient = {rec.gradient!r} set but shading.model is 'none': "
                                 "an unshaded scene computes no gradients (remove it)")
        elif rec.gradient is None:
            rec = rec.model_copy(update={"gradient": "central_difference"})
        data = info.data.get("data")
        if rec.gradient == "analytic" and data is not None and data.file is not None:
            raise ValueError("gradient = 'analytic' needs a procedural dataset with a known "
                             "field; a file has none (use 'central_difference')")
        return rec

    @property
    def shaded(self) -> bool:
        """Whether the scene needs gradients and lights."""
        return self.shading.model != "none"


# -- loading ------------------------------------------------------------------------------------
class ScenarioError(ValueError):
    """A scenario or sweep file that cannot be read or validated; the message says what to fix."""


def _model_class(annotation) -> type[BaseModel] | None:
    """The pydantic model inside an annotation (``X``, ``X | None``, ``list[X]``), if any."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = get_origin(annotation)
    if origin in (Union, list, Annotated) or str(origin) == "<class 'types.UnionType'>":
        for arg in get_args(annotation):
            found = _model_class(arg)
            if found is not None:
                return found
    return None


def _model_at(root: type[BaseModel] | None, loc) -> type[BaseModel] | None:
    """Walk an error location from ``root`` to the model that holds its last element."""
    model = root
    for part in loc[:-1]:
        if model is None:
            return None
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        model = _model_class(field.annotation) if field is not None else None
    return model


def _format_loc(loc) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def format_validation_error(source: str, err: ValidationError,
                            model: type[BaseModel] | None = None) -> str:
    """One line per problem: file, field path, what is wrong or allowed, and the bad value.

    Parameters
    ----------
    source : str
        The file (or other origin) the data came from; it heads the message.
    err : pydantic.ValidationError
        The error to format.
    model : type of BaseModel, optional
        The model that was validated; with it an unknown field lists the allowed ones and the
        closest match.
    """
    lines = [f"{source}: {err.error_count()} problem(s)"]
    for e in err.errors():
        loc = e["loc"]
        msg = e["msg"]
        if msg.startswith("Value error, "):
            msg = msg[len("Value error, "):]
        if e["type"] == "extra_forbidden":
            msg = "unknown field (not part of the schema; check the spelling, see `vrbench schema`)"
            holder = _model_at(model, loc)
            if holder is not None and loc and isinstance(loc[-1], str):
                allowed = list(holder.model_fields)
                close = difflib.get_close_matches(loc[-1], allowed, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                msg = f"unknown field; {hint}allowed here: {', '.join(allowed)}"
        value = e.get("input")
        shown = repr(value)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        lines.append(f"  {_format_loc(loc)}: {msg} [got {shown}]")
    return "\n".join(lines)


def read_toml(path: Path) -> dict:
    """Read a TOML file, turning a missing file or a syntax error into :class:`ScenarioError`."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a folder, not a TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


def scenario_from_dict(raw: dict[str, Any], *, source: str = "<scenario>") -> Scenario:
    """Validate a mapping into a :class:`Scenario`; errors name the source and field paths."""
    try:
        return Scenario.model_validate(raw)
    except ValidationError as exc:
        raise ScenarioError(format_validation_error(source, exc, Scenario)) from None


def load_scenario(path) -> Scenario:
    """Load and validate one scenario TOML file.

    A relative ``data.file`` is resolved against the file's folder.

    Raises
    ------
    ScenarioError
        The file is missing, not TOML, or not a valid scenario; the message names the file and
        every bad field.
    """
    path = Path(path)
    raw = read_toml(path)
    data = raw.get("data")
    if isinstance(data, dict) and isinstance(data.get("file"), str):
        f = Path(data["file"]).expanduser()
        if not f.is_absolute():
            data["file"] = str((path.parent / f).resolve())
    return scenario_from_dict(raw, source=str(path))
