"""Property-based checks of the conformance kit: random small scenes and named edge cases.

:func:`check_renderer_properties` (also reachable as
:func:`vrbench.testing.check_renderer_properties`) renders many small scenes with a renderer and
checks on each frame what must hold for any input: an image of shape ``(height, width, 4)``
and dtype float32, no NaN or infinity, alpha in [0, 1], colour non-negative, premultiplied
colour in unshaded scenes, an empty image for a transfer function without opacity, and
identical bits when the same frame is rendered twice. The scenes come from two sources:

Random examples (hypothesis)
    Volumes of 2 to 7 voxels per axis with isotropic or anisotropic spacing, filled with noise,
    a smooth blob, a constant or noise with a constant block (zero-gradient regions); transfer
    functions of 1 to 4 opacity and 1 to 3 colour control points; shaded or not; any view
    direction (the six axis views, the 45 degree views and the body diagonal among them), up
    vectors that are default, random, parallel or antiparallel to the view; magnification 0.25
    to 8, exactly 1 or exactly 64; images of 1 to 20 pixels per side. A seeded, bounded search
    (``max_examples``), so a run is fast and the same test run repeats its examples (hypothesis
    also draws on constants of the code loaded so far, so another set of imported modules, e.g.
    another test order, can draw other examples); a failing example is shrunk to a minimal one
    and written out in full, so it replays whatever drew it.
Edge cases (:func:`edge_cases`)
    1x1x1 and one-voxel-thick volumes, a 2x2x2 volume, a non-cubic volume with anisotropic
    spacing, views exactly on an axis and exactly at 45 degrees, up parallel to the view and
    within 1e-4 of it, constant volumes and constant regions in shaded scenes (zero
    gradients), all-transparent and all-opaque transfer functions, magnification 64, a 1x1
    image and a 2048x2048 image (on a 3x3x3 volume, rendered once).

What the renderer may decline
    A scene its :attr:`~vrbench.renderer.Renderer.capabilities` (or its
    ``unsupported_reasons``) rule out is not rendered: random scenes are drawn from what the
    capabilities allow, and an edge case the renderer declares unsupported is listed in
    :attr:`PropertyReport.unsupported` with the reason. A degenerate volume (fewer than 2 voxels
    along an axis; the scenario schema refuses such raw files too) may be refused with a
    ``ValueError`` that says what is wrong (listed in :attr:`PropertyReport.refused`); any other
    exception, or a refusal of a valid scene, fails.
Up parallel to the view
    Defined, not an error: :func:`vrbench.camera.camera_frame` then uses the documented
    fallback up vector (+y, then +x). The check renders such a view again with the fallback
    given explicitly and requires identical bits.

Failures are collected like :func:`vrbench.testing.check_renderer`'s: one
:class:`AssertionError` lists every failed check with the scene it failed in, written out in
full (dims, spacing, transfer function, view, up, magnification, size) so it can be replayed
with :meth:`PropertyCase.volume`, :meth:`PropertyCase.scenario` and
:meth:`PropertyCase.camera`. A process crash (a segmentation fault in native code) cannot be
caught in-process: run the checks in a subprocess to survive one.

Hypothesis is needed for the random examples (``pip install hypothesis``, part of vrbench's
``test`` extra); ``max_examples=0`` runs the edge cases without it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from vrbench.camera import Camera
from vrbench.capabilities import Projection, ShadingModel
from vrbench.renderer import Renderer
from vrbench.scenario import Scenario, scenario_from_dict
from vrbench.testing import (
    EMPTY_TOLERANCE,
    CheckReport,
    _available_instance,
    _CallThread,
    _check_contract,
    _check_frame,
    _Checker,
    _describe_exception,
    _fmt,
    _resolve,
    _TimedOut,
)
from vrbench.volume import Volume

if TYPE_CHECKING:
    from vrbench.plugins import RendererRegistry

__all__ = [
    "DEFAULT_MAX_EXAMPLES",
    "LARGE_IMAGE_SIZE",
    "PropertyCase",
    "PropertyCheckError",
    "PropertyReport",
    "case_strategy",
    "check_renderer_properties",
    "edge_cases",
]

#: Random examples per :func:`check_renderer_properties` call by default.
DEFAULT_MAX_EXAMPLES = 20
#: Side of the large-image edge case, in pixels.
LARGE_IMAGE_SIZE = 2048
#: Default time limit (seconds) of one ``prepare`` or ``render`` call, first-use compilation and
#: the large image included.
PROPERTY_TIMEOUT_S = 600.0
#: Largest random volume side and image side (kept small: many examples, little time).
MAX_RANDOM_DIM = 7
MAX_RANDOM_IMAGE = 20
#: Data patterns of the case volumes.
PATTERNS = ("noise", "blob", "constant", "block")

_S2 = 1.0 / math.sqrt(2.0)
_S3 = 1.0 / math.sqrt(3.0)
#: Views the random examples favour: the axes, the 45 degree views, the body diagonal.
SPECIAL_VIEWS: tuple[tuple[float, float, float], ...] = (
    (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, -1.0, 0.0),
    (0.0, 0.0, 1.0), (0.0, 0.0, -1.0),
    (_S2, _S2, 0.0), (0.0, _S2, _S2), (_S2, 0.0, _S2), (-_S2, _S2, 0.0), (0.0, -_S2, _S2),
    (_S3, _S3, _S3), (-_S3, _S3, -_S3),
)
DEFAULT_UP = (0.0, 0.0, 1.0)


# -- the cases ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class PropertyCase:
    """One scene of the property checks, small enough to write out in a failure message.

    Attributes
    ----------
    label : str
        What the case is (an edge case's name, or ``"random example"``).
    dims : (nx, ny, nz)
        Grid size.
    spacing : (sx, sy, sz)
        Voxel spacing.
    pattern : str
        Data: ``"noise"`` (uniform in [0, 1]), ``"blob"`` (a smooth radial falloff, 1 at the
        centre), ``"constant"`` (``value`` everywhere: zero gradient), ``"block"`` (noise with
        the lower half along x set to ``value``: a zero-gradient region).
    value : float
        The constant of ``"constant"`` and ``"block"``.
    seed : int
        Seed of the noise.
    opacity, color : tuple
        Transfer-function control points ``(value, alpha)`` and ``(value, r, g, b)`` over the
        domain [0, 1] (unit distance 1).
    shaded : bool
        Phong with the default headlight, else emission-absorption only.
    projection : str
        ``"orthographic"`` or ``"perspective"`` (then ``fov_deg``).
    view, up : (x, y, z)
        View direction (centre towards the eye) and world up vector.
    magnification : float
        Zoom (1: the bounding sphere fills the shorter image side).
    width, height : int
        Image size in pixels.
    repeat : bool
        Render the frame a second time and require identical bits.
    """

    label: str
    dims: tuple[int, int, int] = (5, 4, 3)
    spacing: tuple[float, float, float] = (1.0, 1.0, 1.0)
    pattern: str = "noise"
    value: float = 0.6
    seed: int = 0
    opacity: tuple[tuple[float, float], ...] = ((0.0, 0.0), (1.0, 0.8))
    color: tuple[tuple[float, float, float, float], ...] = ((0.0, 1.0, 0.6, 0.2),
                                                            (1.0, 0.3, 0.7, 1.0))
    shaded: bool = False
    projection: str = "orthographic"
    fov_deg: float | None = None
    view: tuple[float, float, float] = (0.48, -0.64, 0.6)
    up: tuple[float, float, float] = DEFAULT_UP
    magnification: float = 1.0
    width: int = 9
    height: int = 7
    repeat: bool = True

    @property
    def degenerate(self) -> bool:
        """Fewer than 2 voxels along some axis: a renderer may refuse it with a ValueError."""
        return min(self.dims) < 2

    @property
    def transparent(self) -> bool:
        """The transfer function has no opacity anywhere: the image must be empty."""
        return max(a for _, a in self.opacity) == 0.0

    @property
    def opaque(self) -> bool:
        """The transfer function is fully opaque everywhere."""
        return min(a for _, a in self.opacity) == 1.0

    @property
    def up_parallel(self) -> bool:
        """The view is (nearly) parallel to up: the camera uses its fallback up vector."""
        d = np.asarray(self.view, dtype=np.float64)
        u = np.asarray(self.up, dtype=np.float64)
        return abs(float(d @ u)) / float(np.linalg.norm(d) * np.linalg.norm(u)) > 1.0 - 1e-6

    def data(self) -> np.ndarray:
        """The float32 ``(nz, ny, nx)`` voxel values, in [0, 1]."""
        nx, ny, nz = self.dims
        shape = (nz, ny, nx)
        if self.pattern == "constant":
            return np.full(shape, self.value, dtype=np.float32)
        if self.pattern == "blob":
            axes = [np.linspace(-1.0, 1.0, n) if n > 1 else np.zeros(1) for n in shape]
            z, y, x = np.meshgrid(*axes, indexing="ij")
            return np.clip(1.0 - np.sqrt(x * x + y * y + z * z) / math.sqrt(3.0), 0.0,
                           1.0).astype(np.float32)
        data = np.random.default_rng(self.seed).random(shape).astype(np.float32)
        if self.pattern == "block":
            data[..., : max(1, nx // 2)] = self.value
        elif self.pattern != "noise":
            raise ValueError(f"unknown pattern {self.pattern!r}; one of {', '.join(PATTERNS)}")
        return data

    def volume(self) -> Volume:
        """The case's volume."""
        return Volume(name=f"properties/{self.label}", data=self.data(), spacing=self.spacing,
                      value_range=(0.0, 1.0),
                      metadata={"generator": "vrbench.conformance_properties"})

    def scenario(self) -> Scenario:
        """The case's scene (the dataset it names is not loaded: the kit passes its volume)."""
        camera: dict[str, Any] = {"projection": self.projection, "up": list(self.up)}
        if self.projection == "perspective":
            camera["fov_deg"] = self.fov_deg
        raw: dict[str, Any] = {
            "name": "properties/case",
            "description": f"vrbench property check: {self.label}",
            "data": {"dataset": "sphere_shell"},
            "classification": {"domain": [0.0, 1.0], "unit_distance": 1.0,
                               "opacity": [list(p) for p in self.opacity],
                               "color": [list(p) for p in self.color]},
            "camera": camera,
        }
        if self.shaded:
            raw["shading"] = {"model": "phong"}
        return scenario_from_dict(raw, source="vrbench.conformance_properties")

    def camera(self, volume: Volume | None = None, *, up=None) -> Camera:
        """The case's camera (``up`` overrides the case's up vector)."""
        volume = volume if volume is not None else self.volume()
        return Camera.looking_at_volume(self.view, volume.shape, volume.spacing,
                                        magnification=self.magnification,
                                        projection=self.projection, fov_deg=self.fov_deg,
                                        up=self.up if up is None else up)

    def describe(self) -> str:
        """The case written out in full (enough to rebuild it)."""
        def vec(v) -> str:
            return "(" + ", ".join(_fmt(float(x)) for x in v) + ")"

        nx, ny, nz = self.dims
        data = self.pattern
        if self.pattern in ("noise", "block"):
            data += f" seed {self.seed}"
        if self.pattern in ("constant", "block"):
            data += f" value {_fmt(self.value)}"
        proj = self.projection if self.fov_deg is None else \
            f"{self.projection} fov {_fmt(self.fov_deg)}"
        return (f"{self.label}: volume {nx}x{ny}x{nz} (x, y, z) spacing {vec(self.spacing)}, "
                f"{data}; opacity {[list(p) for p in self.opacity]}, colour "
                f"{[list(p) for p in self.color]}; {'Phong' if self.shaded else 'unshaded'}; "
                f"{proj}, view {vec(self.view)}, up {vec(self.up)}, magnification "
                f"{_fmt(self.magnification)}; {self.width}x{self.height} px")


def edge_cases(*, large_images: bool = True) -> list[PropertyCase]:
    """The named edge cases (see the module docstring); ``large_images=False`` leaves out the
    2048x2048 image."""
    oblique = (0.48, -0.64, 0.6)
    ramp = ((0.0, 0.0), (1.0, 0.8))
    base = PropertyCase(label="base")
    cases = [
        replace(base, label="1x1x1 volume", dims=(1, 1, 1)),
        replace(base, label="one voxel thick (4x3x1)", dims=(4, 3, 1)),
        replace(base, label="2x2x2 volume", dims=(2, 2, 2)),
        replace(base, label="2x2x2 volume, all-opaque TF", dims=(2, 2, 2),
                opacity=((0.0, 1.0),)),
        replace(base, label="non-cubic 3x5x7, anisotropic spacing (0.5, 1, 3)", dims=(3, 5, 7),
                spacing=(0.5, 1.0, 3.0)),
        replace(base, label="non-cubic, anisotropic, shaded", dims=(7, 3, 5),
                spacing=(2.0, 0.75, 1.0), pattern="blob", shaded=True),
    ]
    for name, view in [("+x", (1.0, 0.0, 0.0)), ("-y", (0.0, -1.0, 0.0)),
                       ("+z", (0.0, 0.0, 1.0)), ("-z", (0.0, 0.0, -1.0))]:
        cases.append(replace(base, label=f"view exactly on the {name} axis", dims=(6, 5, 4),
                             spacing=(1.0, 1.0, 1.5), view=view))
    for name, view in [("x-y", (_S2, _S2, 0.0)), ("y-z", (0.0, _S2, _S2)),
                       ("x-z", (-_S2, 0.0, _S2))]:
        cases.append(replace(base, label=f"view exactly at 45 degrees ({name})", dims=(6, 5, 4),
                             view=view))
    cases += [
        replace(base, label="up parallel to the view", view=(0.0, 0.0, 1.0), up=(0.0, 0.0, 1.0)),
        replace(base, label="up antiparallel to the view", view=(0.0, 1.0, 0.0),
                up=(0.0, -1.0, 0.0)),
        replace(base, label="up oblique and parallel to the view", view=oblique, up=oblique),
        replace(base, label="view within 1e-4 of up", view=(1e-4, 0.0, 1.0)),
        replace(base, label="zero gradient: constant volume, shaded", pattern="constant",
                shaded=True),
        replace(base, label="zero gradient: constant volume, unshaded", pattern="constant"),
        replace(base, label="zero-gradient region, shaded", pattern="block", value=0.9,
                dims=(6, 5, 4), shaded=True),
        replace(base, label="all-transparent TF", opacity=((0.0, 0.0), (1.0, 0.0))),
        replace(base, label="all-transparent TF, shaded", opacity=((0.0, 0.0),), shaded=True),
        replace(base, label="all-opaque TF", opacity=((0.0, 1.0), (1.0, 1.0))),
        replace(base, label="all-opaque TF, shaded", opacity=((0.0, 1.0),), shaded=True,
                view=(0.0, 0.0, -1.0)),
        replace(base, label="magnification 64", dims=(4, 4, 4), magnification=64.0,
                width=15, height=13),
        replace(base, label="magnification 64, on an axis", dims=(4, 4, 4), magnification=64.0,
                view=(1.0, 0.0, 0.0), width=15, height=13),
        replace(base, label="1x1 image", width=1, height=1, opacity=ramp),
        replace(base, label="1x1 image, all-opaque TF", width=1, height=1,
                opacity=((0.0, 1.0),)),
        replace(base, label="1xN and Nx1 images (1x16)", width=1, height=16),
        replace(base, label="1xN and Nx1 images (16x1)", width=16, height=1),
        replace(base, label="perspective", projection="perspective", fov_deg=40.0,
                magnification=1.5),
    ]
    if large_images:
        cases.append(replace(base, label=f"{LARGE_IMAGE_SIZE}x{LARGE_IMAGE_SIZE} image",
                             dims=(3, 3, 3), width=LARGE_IMAGE_SIZE, height=LARGE_IMAGE_SIZE,
                             repeat=False))
    return cases


def _within_capabilities(case: PropertyCase, cls: type[Renderer]) -> PropertyCase:
    """``case`` moved inside what the renderer declares (used for random examples only)."""
    caps = cls.capabilities
    changes: dict[str, Any] = {}
    if Projection(case.projection) not in caps.projections:
        changes.update(projection="orthographic", fov_deg=None)
    want = ShadingModel.PHONG if case.shaded else ShadingModel.NONE
    if want not in caps.shading_models:
        changes["shaded"] = not case.shaded
    if not caps.anisotropic_spacing and len(set(case.spacing)) > 1:
        changes["spacing"] = (case.spacing[0],) * 3
    if not caps.colour_transfer and len({c[1:] for c in case.color}) > 1:
        changes["color"] = (case.color[0],)
    return replace(case, **changes) if changes else case


def case_strategy(renderer: type[Renderer] | None = None):
    """A hypothesis strategy of random :class:`PropertyCase` scenes (the search space of the
    random examples); with ``renderer``, moved inside its declared capabilities."""
    from hypothesis import strategies as st

    unit = st.integers(0, 1000).map(lambda i: i / 1000.0)
    knots = st.lists(st.integers(0, 1000), min_size=1, max_size=4, unique=True).map(sorted)

    @st.composite
    def opacity(draw):
        values = draw(knots)
        alpha = st.one_of(st.sampled_from([0.0, 1.0]), unit)
        return tuple((v / 1000.0, draw(alpha)) for v in values)

    @st.composite
    def color(draw):
        values = draw(knots.map(lambda v: v[:3]))
        return tuple((v / 1000.0, draw(unit), draw(unit), draw(unit)) for v in values)

    @st.composite
    def spacing(draw):
        s = st.integers(25, 400).map(lambda i: i / 100.0)
        if draw(st.booleans()):
            return (draw(s),) * 3
        return (draw(s), draw(s), draw(s))

    vector = st.tuples(*[st.integers(-100, 100)] * 3).filter(any).map(
        lambda v: tuple(x / 100.0 for x in v))
    view = st.one_of(st.sampled_from(SPECIAL_VIEWS), vector)

    @st.composite
    def cases(draw):
        v = draw(view)
        up_kind = draw(st.sampled_from(["default", "default", "parallel", "antiparallel",
                                        "random"]))
        up = {"default": DEFAULT_UP, "parallel": v, "antiparallel": tuple(-x for x in v)}.get(
            up_kind) or draw(vector)
        projection = draw(st.sampled_from(["orthographic", "orthographic", "perspective"]))
        case = PropertyCase(
            label="random example",
            dims=draw(st.tuples(*[st.integers(2, MAX_RANDOM_DIM)] * 3)),
            spacing=draw(spacing()),
            pattern=draw(st.sampled_from(PATTERNS)),
            value=draw(unit),
            seed=draw(st.integers(0, 2**16)),
            opacity=draw(opacity()),
            color=draw(color()),
            shaded=draw(st.booleans()),
            projection=projection,
            fov_deg=float(draw(st.integers(10, 120))) if projection == "perspective" else None,
            view=v,
            up=up,
            magnification=draw(st.one_of(st.just(64.0), st.just(1.0),
                                         st.integers(25, 800).map(lambda i: i / 100.0))),
            width=draw(st.integers(1, MAX_RANDOM_IMAGE)),
            height=draw(st.integers(1, MAX_RANDOM_IMAGE)),
        )
        return _within_capabilities(case, renderer) if renderer is not None else case

    return cases()


# -- the report ---------------------------------------------------------------------------------
@dataclass
class PropertyReport(CheckReport):
    """Result of :func:`check_renderer_properties` (a :class:`~vrbench.testing.CheckReport`).

    Attributes
    ----------
    examples : int
        Random examples rendered (hypothesis; a failing one's shrinking included).
    edge_cases : int
        Edge cases run (declared-unsupported ones included).
    unsupported : list of str
        Cases not rendered because the renderer declares them unsupported, with the reasons.
    refused : list of str
        Degenerate volumes the renderer refused with a ValueError, with its message.
    """

    examples: int = 0
    edge_cases: int = 0
    unsupported: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)

    def summary(self) -> str:
        """Multi-line text: the verdict, what was skipped or refused, then every failure."""
        head = (f"renderer {self.renderer!r}: {len(self.failures)} property check(s) failed, "
                f"{len(self.passed)} passed; {self.examples} random example(s), "
                f"{self.edge_cases} edge case(s), {self.frames} frame(s) in "
                f"{self.seconds:.2f} s")
        if self.skipped:
            head += f"; skipped: {self.skipped}"
        lines = [head] + [f"  - {f}" for f in self.failures]
        lines += [f"  (unsupported, not rendered) {u}" for u in self.unsupported]
        lines += [f"  (refused with a ValueError) {r}" for r in self.refused]
        return "\n".join(lines)

    __str__ = summary


class PropertyCheckError(AssertionError):
    """Some property check failed; the message lists every failure, ``report`` holds them."""

    def __init__(self, report: PropertyReport):
        super().__init__(report.summary())
        self.report = report


# -- running one case ---------------------------------------------------------------------------
class _Stop(Exception):
    """A call ran past the time limit: the remaining cases cannot run."""


@dataclass
class _Runner:
    cls: type[Renderer]
    instance: Renderer
    params: Any
    report: PropertyReport
    thread: _CallThread
    timeout_s: float
    timed_out: bool = False

    def call(self, fn, *args):
        return self.thread.call(self.timeout_s, fn, *args)

    def run(self, case: PropertyCase, check: _Checker) -> None:
        """Render ``case`` and check its frame; record outcomes in ``check``."""
        if self.timed_out:
            return
        ctx = case.describe()
        volume = case.volume()
        scenario = case.scenario()
        try:
            reasons = self.cls.unsupported_reasons(scenario, spacing=volume.spacing)
        except Exception as exc:
            reasons = [f"unsupported_reasons() raised {_describe_exception(exc)}"]
        if reasons:
            note = f"{case.label}: {'; '.join(reasons)}"
            if note not in self.report.unsupported:
                self.report.unsupported.append(note)
            return
        prepared = self._guarded(check, ctx, case, "prepare", self.instance.prepare, volume,
                                 scenario, self.params)
        if prepared is _FAILED:
            return
        camera = case.camera(volume)
        width, height = case.width, case.height
        out = self._guarded(check, ctx, case, "render", self.instance.render, prepared, camera,
                            width, height)
        if out is _FAILED:
            return
        self.report.frames += 1
        img = _check_frame(out, width, height, premultiplied=not case.shaded, ctx=ctx,
                           check=check, renderer_name=self.report.renderer)
        if img is None:
            return
        if case.transparent:
            m = float(np.abs(img).max())
            check("an all-transparent TF gives an empty image", m <= EMPTY_TOLERANCE,
                  lambda: f"largest |RGBA| {_fmt(m)} with opacity 0 for every value", ctx)
        if case.opaque and width % 2 == 1 and height % 2 == 1:
            centre = float(img[height // 2, width // 2, 3])
            check("an all-opaque TF covers the centre pixel", centre > 0.5,
                  lambda: f"alpha {_fmt(centre)} at the centre pixel (row {height // 2}, col "
                  f"{width // 2}), whose ray crosses the volume's centre; expected > 0.5 with "
                  "opacity 1 for every value", ctx)
        if case.repeat:
            again = self._guarded(check, ctx, case, "render", self.instance.render, prepared,
                                  camera, width, height)
            if again is not _FAILED:
                self.report.frames += 1
                check("same inputs give identical bits",
                      _same_bits(out.image, getattr(again, "image", None)),
                      "rendering the same prepared scene and camera twice gave different "
                      "images (uninitialised memory? a race in a parallel loop? unseeded "
                      "randomness?)", ctx)
        if case.up_parallel:
            alt_up = _fallback_up(case.view)
            explicit = case.camera(volume, up=alt_up)
            if np.allclose(explicit.right, camera.right) and np.allclose(explicit.up, camera.up):
                alt = self._guarded(check, ctx, case, "render", self.instance.render, prepared,
                                    explicit, width, height)
                if alt is not _FAILED:
                    self.report.frames += 1
                    check("up parallel to the view renders as the documented fallback up",
                          _same_bits(out.image, getattr(alt, "image", None)),
                          lambda: f"the view is parallel to up {list(case.up)}, so the camera "
                          f"falls back to up {list(alt_up)} (vrbench.camera.camera_frame); "
                          "giving that up vector explicitly rendered a different image: take "
                          "the frame from camera.right and camera.up, not from "
                          "camera.world_up or the scenario", ctx)

    def _guarded(self, check: _Checker, ctx: str, case: PropertyCase, what: str, fn, *args):
        """``fn(*args)`` under the time limit; ``_FAILED`` after recording why it failed."""
        try:
            return self.call(fn, *args)
        except _TimedOut as exc:
            self.timed_out = True
            check("finishes within the time limit", False,
                  f"{exc} (a hang, an endless loop, or far too slow for this scene)", ctx)
            raise _Stop from exc
        except ValueError as exc:
            if case.degenerate:
                message = " ".join(str(exc).split())
                if check("a degenerate volume is refused with a clear ValueError",
                         bool(message), f"{what}() raised ValueError with no message; say "
                         "what is wrong with the input and what to do", ctx):
                    note = f"{case.label} ({what}): {message[:200]}"
                    if note not in self.report.refused:
                        self.report.refused.append(note)
                return _FAILED
            check(f"{what} runs on a valid scene", False,
                  f"{what}() raised {_describe_exception(exc)}; the scene is valid (declare "
                  "what the renderer cannot do in its capabilities or unsupported_reasons)",
                  ctx)
            return _FAILED
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - SystemExit of a plugin included
            if case.degenerate:
                check("a degenerate volume is refused with a clear ValueError", False,
                      f"{what}() raised {_describe_exception(exc)}; a volume with fewer than 2 "
                      "voxels along an axis must render or be refused with a ValueError that "
                      "says so", ctx)
            else:
                check(f"{what} runs on a valid scene", False,
                      f"{what}() raised {_describe_exception(exc)}", ctx)
            return _FAILED


_FAILED = object()


def _fallback_up(view) -> tuple[float, float, float]:
    """The up vector :func:`~vrbench.camera.camera_frame` falls back to for ``view``."""
    d = np.asarray(view, dtype=np.float64)
    d = d / np.linalg.norm(d)
    for candidate in ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0)):
        if abs(float(d @ np.asarray(candidate))) <= 1.0 - 1e-6:
            return candidate
    return (1.0, 0.0, 0.0)


def _same_bits(a, b) -> bool:
    return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape
            and a.dtype == b.dtype and a.tobytes() == b.tobytes())


# -- the entry point ----------------------------------------------------------------------------
class _CaseFailed(AssertionError):
    """A random example failed some check (raised inside hypothesis so that it shrinks)."""


def check_renderer_properties(renderer: str | type[Renderer], *,
                              max_examples: int = DEFAULT_MAX_EXAMPLES, seed: int = 0,
                              params: dict | None = None,
                              registry: RendererRegistry | None = None,
                              include_edge_cases: bool = True, large_images: bool = True,
                              cases: Iterable[PropertyCase] | None = None,
                              shrink: bool = True, allow_unavailable: bool = False,
                              timeout_s: float = PROPERTY_TIMEOUT_S) -> PropertyReport:
    """Check that a renderer's frames keep their properties on random scenes and edge cases.

    Parameters
    ----------
    renderer : str or type[Renderer]
        A registered plugin name (looked up in ``registry``) or the class itself.
    max_examples : int
        Random examples (hypothesis); 0 runs no random examples (and needs no hypothesis).
    seed : int
        Seed of the random search: the same seed draws the same examples in the same process
        state (see the module docstring).
    params : dict, optional
        Renderer parameters (validated by ``make_params``); default: the defaults.
    registry : RendererRegistry, optional
        Where to look a name up; default :func:`vrbench.plugins.default_renderer_registry`.
    include_edge_cases : bool
        Run :func:`edge_cases` (default True).
    large_images : bool
        Include the 2048x2048 edge case (default True).
    cases : iterable of PropertyCase, optional
        Further cases to run after the edge cases.
    shrink : bool
        Shrink a failing random example to a minimal one before reporting it (default True).
    allow_unavailable : bool
        When the renderer reports ``unavailable_reason()``, skip (``report.skipped`` says why)
        instead of failing.
    timeout_s : float
        Time limit of each ``prepare`` and ``render`` call; a call past it fails "finishes
        within the time limit" and ends the checks.

    Returns
    -------
    PropertyReport
        Passed checks, examples and edge cases run, unsupported and refused cases (only
        returned when nothing failed).

    Raises
    ------
    PropertyCheckError
        (an :class:`AssertionError`) If any check failed; the message lists every failed check
        with the scene it failed in, and its ``report`` attribute holds the report.
    """
    t0 = time.perf_counter()
    label = renderer if isinstance(renderer, str) else getattr(renderer, "name", repr(renderer))
    report = PropertyReport(renderer=str(label))
    check = _Checker(report)
    try:
        _run(renderer, params, registry, allow_unavailable, max_examples, seed,
             include_edge_cases, large_images, cases, shrink, timeout_s, check, report)
    except _Stop:
        pass  # recorded as a failed check; the remaining cases cannot run
    finally:
        check.finish()
        report.seconds = time.perf_counter() - t0
    if report.failures:
        raise PropertyCheckError(report)
    return report


def _run(renderer, params, registry, allow_unavailable, max_examples, seed, include_edge_cases,
         large_images, cases, shrink, timeout_s, check: _Checker, report: PropertyReport):
    cls = _resolve(renderer, registry, check)
    if cls is None:
        return
    report.renderer = str(getattr(cls, "name", report.renderer))
    scratch = _Checker(CheckReport(renderer=report.renderer))  # contract: check_renderer's job
    p = _check_contract(cls, params, scratch)
    scratch.finish()
    for f in scratch.report.failures:
        check(f.check, False, f.message)
    if p is None or scratch.report.failures:
        return  # the scenes below rely on the contract (capabilities, params)
    instance = _available_instance(cls, allow_unavailable, check, report, "the scenes")
    if instance is None:
        return
    thread = _CallThread()
    runner = _Runner(cls, instance, p, report, thread, timeout_s)
    try:
        todo = list(edge_cases(large_images=large_images)) if include_edge_cases else []
        todo += list(cases or [])
        for case in todo:
            report.edge_cases += 1
            runner.run(case, check)
        if max_examples > 0:
            _random_examples(cls, runner, check, report, max_examples, seed, shrink)
    finally:
        thread.close()


def _random_examples(cls, runner: _Runner, check: _Checker, report: PropertyReport,
                     max_examples: int, seed: int, shrink: bool) -> None:
    try:
        from hypothesis import HealthCheck, Phase, given, settings
        from hypothesis import seed as hypothesis_seed
    except ImportError:
        check("hypothesis is installed", False, "the random examples need hypothesis: pip "
              "install hypothesis (or vrbench[test]), or pass max_examples=0")
        return
    last: dict[str, Any] = {}
    phases = [Phase.explicit, Phase.reuse, Phase.generate] + ([Phase.shrink] if shrink else [])

    @hypothesis_seed(seed)
    @settings(max_examples=max_examples, deadline=None, database=None, phases=phases,
              suppress_health_check=list(HealthCheck), print_blob=False, derandomize=False)
    @given(case_strategy(cls))
    def example(case: PropertyCase) -> None:
        report.examples += 1
        local = _Checker(CheckReport(renderer=report.renderer))
        try:
            runner.run(case, local)
        except _Stop:  # a time-out: report it as it is, no shrinking (the thread is stuck)
            local.finish()
            for f in local.report.failures:
                check(f.check, False, f.message, case.describe())
            return
        local.finish()
        for name in local.report.passed:
            check(name, True)
        if local.report.failures:
            last["case"], last["failures"] = case, local.report.failures
            raise _CaseFailed(case.describe())

    try:
        example()
    except _Stop:
        pass
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - hypothesis' Flaky and ExceptionGroups too
        if "failures" not in last:
            check("the random examples run", False, _describe_exception(exc))
            return
    if "failures" in last:
        ctx = f"{'minimal ' if shrink else ''}{last['case'].describe()}"
        for f in last["failures"]:
            check(f.check, False, f.message, ctx)
