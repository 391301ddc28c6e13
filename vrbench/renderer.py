"""The renderer interface: what a plugin implements and what the runner calls.

A renderer is a class registered under the entry-point group ``vrbench.renderers``. The class
lives in a light module: importing it must not import numba or compile anything (keep kernels in
a separate module imported inside :meth:`Renderer.prepare`). The runner calls

1. ``prepare(volume, scenario, params)`` once per (scenario, parameters): view-independent work
   such as gradient volumes, run-length encodings or voxel lists; timed on its own.
2. ``render(prepared, camera, width, height)`` per view: returns a :class:`RenderOutput`.

Before either, the runner asks :meth:`Renderer.unsupported_reasons` whether the renderer can do
the scene at all, from the class's declared :attr:`Renderer.capabilities`
(:mod:`vrbench.capabilities`); a scene it cannot do is recorded as ``unsupported`` and never
prepared. How the runner times these calls is :mod:`vrbench.timing`.

Images are float32 arrays of shape ``(height, width, 4)``: linear, premultiplied RGBA, *not*
composited over the background (the metrics do that), row 0 at the top.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from vrbench.capabilities import Capabilities, Classification, Precision

if TYPE_CHECKING:
    from vrbench.camera import Camera
    from vrbench.scenario import Scenario
    from vrbench.volume import Volume


class RendererTraits(BaseModel):
    """What kind of algorithm a renderer is, as the paper's Table 1 describes one."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    algorithm: str = Field(description="Family, e.g. 'raycasting', 'shear-warp', 'splatting'.")
    classification: Classification = Field(
        description="Pre-classified (classify/shade at grid points, then interpolate) or "
        "post-classified (interpolate the data, then classify and shade).")
    opacity_weighted: bool = Field(
        True, description="Whether colours are opacity-weighted before interpolation.")
    kernel: str = Field(description="Reconstruction kernel, e.g. 'trilinear', 'gaussian r=2'.")
    acceleration: str = Field(description="Acceleration, e.g. 'early ray termination'.")
    precision: Precision = Field(description="Arithmetic of the compositing: 'float64', "
                                 "'float32', 'fixed-point' or '8-bit'.")
    reference: bool = Field(False, description="True for the renderer references are made with.")


class RendererParams(BaseModel):
    """Base class of renderer parameter models: unknown parameters are rejected, and so is NaN
    or infinity in any float parameter."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


@dataclass
class RenderOutput:
    """One rendered frame.

    Attributes
    ----------
    image : ndarray
        float32 ``(height, width, 4)`` premultiplied linear RGBA.
    counters : dict
        Work counters, e.g. ``samples``, ``rays_terminated_early``, ``voxels_projected``.
    """

    image: np.ndarray
    counters: dict[str, float] = field(default_factory=dict)


class Renderer(ABC):
    """Base class of every renderer plugin.

    Subclasses set the class attributes and implement :meth:`prepare` and :meth:`render`.
    """

    #: Registered name (must match the entry-point name).
    name: ClassVar[str]
    #: One-line description shown by ``vrbench plugins``.
    summary: ClassVar[str] = ""
    traits: ClassVar[RendererTraits]
    #: The pydantic model of the renderer's parameters, with defaults.
    Params: ClassVar[type[RendererParams]] = RendererParams
    #: The scene features it honours; scenes beyond them are ``unsupported``, never rendered.
    capabilities: ClassVar[Capabilities] = Capabilities()
    #: For a reference renderer (``traits.reference``): the RMSE (linear RGB) below which its
    #: images are converged, recorded in each run's manifest; ``None`` for other renderers.
    reference_tolerance: ClassVar[float | None] = None

    @classmethod
    def unavailable_reason(cls) -> str | None:
        """``None`` when the renderer can run here; otherwise why not and how to install it.

        Must be cheap and must not raise; peers wrapping an external library override it.
        """
        return None

    @classmethod
    def unsupported_reasons(cls, scenario: Scenario, *,
                            spacing: tuple[float, float, float] | None = None) -> list[str] | None:
        """``None`` when the renderer can render ``scenario``; otherwise why not, one line each.

        The default checks :attr:`capabilities`; override it (calling ``super()``) for a limit
        the capabilities cannot express. Must be cheap: it runs while a sweep is planned, before
        any volume is loaded (``spacing`` is given once the volume is).
        """
        return cls.capabilities.unsupported_reasons(scenario, spacing=spacing,
                                                    renderer=getattr(cls, "name", cls.__name__))

    @classmethod
    def make_params(cls, values: dict[str, Any] | None = None) -> RendererParams:
        """Validate parameter values (e.g. from ``--param`` or a sweep) into the params model."""
        return cls.Params(**(values or {}))

    @abstractmethod
    def prepare(self, volume: Volume, scenario: Scenario, params: RendererParams) -> Any:
        """View-independent preparation; the result is passed to every :meth:`render` call."""

    @abstractmethod
    def render(self, prepared: Any, camera: Camera, width: int, height: int) -> RenderOutput:
        """Render one view into a ``(height, width, 4)`` float32 premultiplied RGBA image."""
