"""What a renderer can render: declared capabilities, checked against a scene before it renders.

Every renderer class declares a :class:`Capabilities` (``Renderer.capabilities``). Planning a
sweep asks :meth:`Capabilities.unsupported_reasons` about each (renderer, scenario) pair and
records the cases a renderer cannot do as ``unsupported`` with the reasons, instead of letting
the renderer fail (or, worse, silently render something else) at ``prepare``. ``vrbench
validate SWEEP`` lists them and ``vrbench render`` refuses them.

The vocabularies are the scenario schema's own (:mod:`vrbench.scenario`): each enum here has
exactly the values of the schema field it names, so a capability can only talk about something
a scene can ask for. A field every renderer must honour (the opacity transfer function, the
background, the up vector, ...) has no capability.

Example, a renderer that draws parallel projections of unshaded scenes only::

    capabilities = Capabilities(projections={Projection.ORTHOGRAPHIC},
                                shading_models={ShadingModel.NONE})
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:
    from vrbench.scenario import Scenario

#: Spacings that differ by less than this (relative) count as isotropic.
ISOTROPY_TOLERANCE = 1e-9


class Projection(StrEnum):
    """``camera.projection`` of a scene."""

    ORTHOGRAPHIC = "orthographic"
    PERSPECTIVE = "perspective"


class ShadingModel(StrEnum):
    """``shading.model`` of a scene."""

    NONE = "none"
    PHONG = "phong"


class OpticalModel(StrEnum):
    """``optical_model`` of a scene."""

    EMISSION_ABSORPTION = "emission_absorption"


class GradientKind(StrEnum):
    """``reconstruction.gradient`` of a shaded scene."""

    CENTRAL_DIFFERENCE = "central_difference"
    ANALYTIC = "analytic"


class ValueFilter(StrEnum):
    """``reconstruction.value_filter`` of a scene."""

    TRILINEAR = "trilinear"


class LightFrame(StrEnum):
    """``lights[i].frame`` of a shaded scene."""

    EYE = "eye"
    WORLD = "world"


class Classification(StrEnum):
    """Where a renderer classifies and shades (a trait of
    :class:`vrbench.renderer.RendererTraits`)."""

    PRE = "pre"    #: at grid points, then the colours are interpolated
    POST = "post"  #: the data are interpolated, then classified and shaded


class Precision(StrEnum):
    """The arithmetic a renderer composites in (a trait)."""

    FLOAT64 = "float64"
    FLOAT32 = "float32"
    FIXED_POINT = "fixed-point"  #: integer arithmetic with a binary point (VTK's 15 bits)
    EIGHT_BIT = "8-bit"          #: an 8-bit-per-channel image or opacity table


class SamplingUnit(StrEnum):
    """How a renderer's sampling parameter relates to the sample distance in voxels."""

    VOXELS = "voxels"        #: the value is the distance between samples, in voxels
    PER_VOXEL = "per-voxel"  #: the value is samples per voxel: the distance is 1 / value


class SamplingParameter(BaseModel):
    """The renderer parameter that sets its sampling distance (ray step, slice spacing, slab
    width, intermediate-image resolution), so that a stability sweep can vary every renderer's
    sampling on one axis, in voxels, without knowing renderers by name."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, description="The parameter's name in the renderer's Params.")
    unit: SamplingUnit = Field(SamplingUnit.VOXELS, description="'voxels': the value is the "
                               "sample distance in voxels; 'per-voxel': samples per voxel.")
    integer: bool = Field(False, description="Whether the parameter takes integers only.")

    def spacing(self, value: float) -> float:
        """The sample distance in voxels of parameter value ``value``."""
        value = float(value)
        return value if self.unit is SamplingUnit.VOXELS else 1.0 / value

    def value(self, spacing: float) -> float | int | None:
        """The parameter value of sample distance ``spacing`` voxels; None when an integer
        parameter cannot express it exactly."""
        v = float(spacing) if self.unit is SamplingUnit.VOXELS else 1.0 / float(spacing)
        if self.integer:
            return int(round(v)) if abs(v - round(v)) < 1e-9 and round(v) >= 1 else None
        return v


def _all(enum) -> frozenset:
    return frozenset(enum)


class Capabilities(BaseModel):
    """The scene features a renderer honours. The defaults are what most renderers do.

    A field set to a subset of its vocabulary makes every scene asking for something outside
    the subset ``unsupported`` for that renderer. A renderer with no declaration gets the
    defaults: every projection, shading model, light frame and any number of coloured lights,
    central-difference gradients (not analytic ones), anisotropic spacing and colour transfer
    functions.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    projections: frozenset[Projection] = Field(
        _all(Projection), min_length=1, description="Camera projections it renders.")
    shading_models: frozenset[ShadingModel] = Field(
        _all(ShadingModel), min_length=1, description="Shading models it evaluates; a renderer "
        "that ignores shading declares {'none'}.")
    max_lights: int | None = Field(
        None, ge=1, description="Most directional lights of a shaded scene; None: any number.")
    light_frames: frozenset[LightFrame] = Field(
        _all(LightFrame), min_length=1, description="Light frames it honours (eye, world).")
    coloured_lights: bool = Field(True, description="Whether lights may have non-grey colours.")
    gradients: frozenset[GradientKind] = Field(
        frozenset({GradientKind.CENTRAL_DIFFERENCE}), min_length=1,
        description="Gradient operators of shaded scenes it computes.")
    value_filters: frozenset[ValueFilter] = Field(
        _all(ValueFilter), min_length=1, description="Value reconstruction filters.")
    optical_models: frozenset[OpticalModel] = Field(
        _all(OpticalModel), min_length=1, description="Optical models it composites.")
    anisotropic_spacing: bool = Field(
        True, description="Whether voxels may have different spacings along x, y and z.")
    colour_transfer: bool = Field(
        True, description="Whether the colour transfer function may vary with the data value "
        "(False: only a constant colour is honoured).")
    sampling: SamplingParameter | None = Field(
        None, description="The parameter that sets the sampling distance (used by the "
        "stability sweeps and their failure maps); None: the renderer has none.")

    def unsupported_reasons(self, scenario: Scenario, *,
                            spacing: Sequence[float] | None = None,
                            renderer: str = "this renderer") -> list[str] | None:
        """Why ``scenario`` is beyond these capabilities, or ``None`` when it is not.

        Parameters
        ----------
        scenario : vrbench.scenario.Scenario
            The scene (its camera gives the projection).
        spacing : (sx, sy, sz), optional
            The volume's voxel spacing when known (the loaded volume's); default: the
            scenario's ``data.spacing``, and no spacing check when that is unset.
        renderer : str
            Name used in the messages.

        Returns
        -------
        list of str or None
            One sentence per unsupported feature, naming the scene field, what the scene asks
            for and what the renderer supports.
        """
        reasons: list[str] = []

        def check(field: str, asked, allowed: frozenset) -> None:
            if asked is not None and asked not in allowed:
                reasons.append(f"{field} = {str(asked)!r}: {renderer} supports "
                               f"{_listing(allowed)} only")

        check("camera.projection", scenario.camera.projection, self.projections)
        check("shading.model", scenario.shading.model, self.shading_models)
        check("optical_model", scenario.optical_model, self.optical_models)
        check("reconstruction.value_filter", scenario.reconstruction.value_filter,
              self.value_filters)
        if scenario.shaded and scenario.shading.model in self.shading_models:
            check("reconstruction.gradient", scenario.reconstruction.gradient, self.gradients)
            lights = scenario.lights or []
            if self.max_lights is not None and len(lights) > self.max_lights:
                reasons.append(f"lights: {len(lights)} lights, {renderer} supports at most "
                               f"{self.max_lights}")
            for frame in sorted({str(light.frame) for light in lights}):
                check("lights[].frame", frame, self.light_frames)
            if not self.coloured_lights and any(
                    len(set(light.color)) > 1 for light in lights):
                reasons.append(f"lights[].color: a coloured light; {renderer} supports grey "
                               "lights only")
        if not self.colour_transfer and len({tuple(p[1:]) for p in
                                             scenario.classification.color}) > 1:
            reasons.append(f"classification.color: the colour varies with the value; "
                           f"{renderer} supports a constant colour only")
        if spacing is None:
            spacing = scenario.data.spacing
        if not self.anisotropic_spacing and spacing is not None and is_anisotropic(spacing):
            reasons.append(f"data.spacing = {list(spacing)}: anisotropic voxels; {renderer} "
                           "supports equal spacing along x, y and z only")
        return reasons or None


def is_anisotropic(spacing: Sequence[float]) -> bool:
    """Whether the spacings differ (relative tolerance :data:`ISOTROPY_TOLERANCE`)."""
    lo, hi = min(spacing), max(spacing)
    return hi - lo > ISOTROPY_TOLERANCE * hi


def _listing(values) -> str:
    return ", ".join(repr(str(v)) for v in sorted(values, key=str))
