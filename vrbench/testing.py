"""The conformance kit: check that a renderer plugin honours the :class:`~vrbench.renderer.Renderer`
contract, on a tiny procedural volume, in a few seconds.

>>> from vrbench.testing import check_renderer
>>> report = check_renderer("mip")  # doctest: +SKIP  (raises AssertionError on any failure)

:func:`check_renderer` runs every check and then raises one :class:`AssertionError` that lists
every failed check with what was expected, what came back and in which frame, so a plugin
author sees all problems at once. The same scenes are available as pytest fixtures from
:mod:`vrbench.pytest_plugin` (``vrbench_sphere_volume``, ``vrbench_unshaded_scenario``, ...).

Property checks (random scenes with hypothesis, and edge cases: 1x1x1 volumes, views on an axis
and at 45 degrees, up parallel to the view, all-opaque transfer functions, magnification 64,
1x1 and 2048x2048 images, ...) are :func:`check_renderer_properties`, described in
:mod:`vrbench.conformance_properties`.

What is checked
    Contract: a ``Renderer`` subclass with a ``name``; ``traits`` a valid
    :class:`~vrbench.renderer.RendererTraits`; ``capabilities`` a
    :class:`~vrbench.capabilities.Capabilities` (a reference renderer also a positive
    ``reference_tolerance``); ``Params`` a
    :class:`~vrbench.renderer.RendererParams` model whose defaults build and that rejects unknown
    parameters. Frames, on a 24^3 :func:`~vrbench.datasets.procedural.sphere_shell` with an
    unshaded and a Phong + headlight scene, from axis and oblique views, at a non-square size
    (20x16): a :class:`~vrbench.renderer.RenderOutput` whose image is float32 ``(H, W, 4)``,
    finite, with alpha in [0, 1], premultiplied (``rgb <= alpha``) in the unshaded scene, and
    counters a ``dict`` of ``str`` to finite numbers; an all-transparent transfer function gives
    alpha ~0 everywhere; an opaque one gives alpha > 0.5 at the centre; the corner pixels of an
    orthographic magnification-1 view are empty (the shell does not reach them); rendering the
    same frame twice gives identical bits, also after rendering another view in between (render
    must not change the prepared state); preparing twice gives the same frame; neither prepare
    nor render modifies the volume (its data is read-only: a write fails at once). Every
    ``prepare`` and ``render`` call runs on one helper thread (the same for all calls) with a
    time limit (``timeout_s``): a call past it fails the check "finishes within the time limit"
    and ends the checks (the stuck thread is left behind as a daemon; run the kit in a
    subprocess to reclaim it). The Phong
    scene is rendered only when the capabilities declare Phong, and must then differ from the
    unshaded one.
Front and back
    A closed 32x26x18 box (spacing 1, 1, 1.5) of six opaque slabs, one colour per face, with
    every face showing a strip of one neighbour along each image axis
    (:func:`front_back_volume`), rendered unshaded from +-x, +-y, +-z and an oblique view at
    72x56: at least 95 % of the pixels whose colour is certain (away from the face borders,
    :func:`front_back_expectation`) must show the colour of the face towards the camera, in the
    place the camera puts it, or stay empty where the rays miss the box. A failure names the
    likely mistake when the image matches it instead: the far side (compositing in the wrong
    depth order), a left-right or top-bottom mirror image. Renderers whose
    ``traits.algorithm`` names an intensity projection (MIP, MinIP) are exempt: their images
    do not depend on depth order.
"""

from __future__ import annotations

import math
import queue
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from vrbench.camera import Camera
from vrbench.capabilities import Capabilities
from vrbench.counters import renderer_prefix, unknown_counters
from vrbench.renderer import Renderer, RendererParams, RendererTraits, RenderOutput
from vrbench.scenario import Scenario, scenario_from_dict
from vrbench.volume import Volume, volume_write_error

if TYPE_CHECKING:
    from vrbench.plugins import RendererRegistry

__all__ = [
    "CHECK_SIZE",
    "CHECK_VIEWS",
    "FRONT_BACK_FACES",
    "FRONT_BACK_VIEWS",
    "CheckFailure",
    "CheckReport",
    "FrontBackExpectation",
    "check_renderer",
    "check_renderer_properties",
    "front_back_expectation",
    "front_back_labels",
    "front_back_scenario",
    "front_back_volume",
    "installed_renderer_names",
    "make_camera",
    "opaque_scenario",
    "shaded_scenario",
    "sphere_volume",
    "transparent_scenario",
    "unshaded_scenario",
]

#: Image size (width, height) of the checks: non-square, so a swapped width/height shows.
CHECK_SIZE = (20, 16)
#: View directions of the checks: two axis views (one parallel to the default up vector, which
#: exercises the camera's up-vector fallback) and an oblique one.
CHECK_VIEWS: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "oblique": (0.48, -0.64, 0.6),
}
#: Tolerance of the range checks (alpha in [0, 1], rgb >= 0): renderers with fixed-point
#: arithmetic (the peers) round.
RANGE_TOLERANCE = 2e-3
#: Tolerance of ``rgb <= alpha``: two 8-bit steps, since 8-bit renderers (VolPack) quantise colour
#: and alpha separately. Straight (non-premultiplied) colour exceeds alpha by far more.
PREMULTIPLIED_TOLERANCE = 2.0 / 255.0
#: Largest alpha (and rgb) allowed for "empty" pixels and the all-transparent transfer function.
EMPTY_TOLERANCE = 1e-4
#: Default time limit (seconds) of one ``prepare`` or ``render`` call of the kit, first-use
#: compilation included.
CHECK_TIMEOUT_S = 300.0
SPHERE_RESOLUTION = 24


# -- the scenes ---------------------------------------------------------------------------------
def sphere_volume(resolution: int = SPHERE_RESOLUTION) -> Volume:
    """The checks' volume: :func:`~vrbench.datasets.procedural.sphere_shell`, values in [0, 1]."""
    from vrbench.datasets.procedural import sphere_shell

    return sphere_shell(resolution=resolution)


def _scenario(name: str, classification: dict, *, shaded: bool = False) -> Scenario:
    raw: dict[str, Any] = {
        "name": f"conformance/{name}",
        "description": "vrbench conformance kit scene on a small sphere shell",
        "data": {"dataset": "sphere_shell", "params": {"resolution": SPHERE_RESOLUTION}},
        "classification": {"domain": [0.0, 1.0], "unit_distance": 1.0, **classification},
    }
    if shaded:
        raw["shading"] = {"model": "phong"}  # default lights: one headlight
    return scenario_from_dict(raw, source=f"vrbench.testing:{name}")


# A two-colour TF (colours <= 1) over the shell: empty inside, outside and at the corners.
_SHELL_TF = {
    "opacity": [[0.2, 0.0], [1.0, 0.6]],
    "color": [[0.0, 1.0, 0.6, 0.2], [1.0, 0.3, 0.7, 1.0]],
}


def unshaded_scenario() -> Scenario:
    """Emission-absorption only: a semi-transparent two-colour shell."""
    return _scenario("sphere_shell_unshaded", _SHELL_TF)


def shaded_scenario() -> Scenario:
    """The same shell with Phong shading (default coefficients) and one headlight."""
    return _scenario("sphere_shell_phong", _SHELL_TF, shaded=True)


def transparent_scenario() -> Scenario:
    """Opacity 0 for every value: every pixel must stay empty."""
    return _scenario("sphere_shell_transparent", {"opacity": [[0.0, 0.0], [1.0, 0.0]]})


def opaque_scenario() -> Scenario:
    """An opaque shell (opacity 1 from value 0.5 up): the centre pixel must be covered."""
    return _scenario("sphere_shell_opaque", {"opacity": [[0.2, 0.0], [0.5, 1.0]]})


def make_camera(view=(1.0, 0.0, 0.0), volume: Volume | None = None, *, magnification=1.0,
                projection="orthographic", fov_deg=None, up=(0.0, 0.0, 1.0)) -> Camera:
    """A :class:`~vrbench.camera.Camera` looking at ``volume`` (default: :func:`sphere_volume`)."""
    volume = volume if volume is not None else sphere_volume()
    return Camera.looking_at_volume(view, volume.shape, volume.spacing,
                                    magnification=magnification, projection=projection,
                                    fov_deg=fov_deg, up=up)


# -- the front/back check -----------------------------------------------------------------------
# A closed box of six opaque slabs, one colour per face, rendered from the six axis directions and
# an oblique one: every image must show the face that faces the camera, where the camera puts it.
# Each face also shows one strip of a neighbouring face per image axis (the slabs' shared edges
# are owned like a pinwheel), so a mirror image differs from the right one as well as an image of
# the far side does.

#: Grid (nx, ny, nz) and spacing of the front/back box: no two extents alike.
FRONT_BACK_DIMS = (32, 26, 18)
FRONT_BACK_SPACING = (1.0, 1.0, 1.5)
#: Thickness of each face's slab, in voxels (of that face's axis).
FRONT_BACK_SLAB = 7
#: Image size (width, height) and magnification of the front/back frames.
FRONT_BACK_SIZE = (72, 56)
FRONT_BACK_MAGNIFICATION = 1.4
#: Views of the front/back check: both directions of every axis, and an oblique one.
FRONT_BACK_VIEWS: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0),
    "oblique": (0.48, -0.64, 0.6),
}
#: The faces, their data values and the colours the transfer function gives them (five of them
#: on the colour TF's control points, so 5-knot renderers such as VolPack reproduce them
#: exactly; grey halfway between blue and yellow).
FRONT_BACK_FACES: dict[str, tuple[float, str, tuple[float, float, float]]] = {
    "+z": (0.2, "red", (1.0, 0.0, 0.0)),
    "-z": (0.4, "green", (0.0, 1.0, 0.0)),
    "+x": (0.6, "blue", (0.0, 0.0, 1.0)),
    "-y": (0.7, "grey", (0.5, 0.5, 0.5)),
    "-x": (0.8, "yellow", (1.0, 1.0, 0.0)),
    "+y": (1.0, "magenta", (1.0, 0.0, 1.0)),
}
#: Share of the judged pixels (see :func:`front_back_expectation`) that must show the right
#: colour (or stay empty where the rays miss the box).
FRONT_BACK_MIN_AGREEMENT = 0.95
#: Margin of the judged pixels: a pixel is judged only if every point within this many voxels
#: (of the largest spacing) plus pixels of its centre shows the same face.
FRONT_BACK_MARGIN_VOXELS = 0.75
FRONT_BACK_MARGIN_PIXELS = 1.0
#: A rendered pixel with alpha below this counts as empty; above it, as the palette colour
#: nearest to its un-premultiplied colour, if that is nearer than FRONT_BACK_COLOUR_DISTANCE.
FRONT_BACK_OPAQUE = 0.5
FRONT_BACK_COLOUR_DISTANCE = 0.3
_AXES = "xyz"


def _face_owner(faces: list[str]) -> str:
    """Which of the faces whose slabs overlap at a voxel owns it (edges: the pinwheel rule)."""
    def wins(a: str, b: str) -> bool:  # a and b on different axes
        first, second = sorted((a, b), key=lambda f: _AXES.index(f[1]))
        winner = second if first[0] == second[0] else first
        return winner == a

    score = {f: sum(wins(f, g) for g in faces if g != f) for f in faces}
    return max(faces, key=lambda f: (score[f], _AXES.index(f[1])))


def front_back_labels(dims=FRONT_BACK_DIMS, slab: int = FRONT_BACK_SLAB) -> np.ndarray:
    """Face index per voxel, int8 ``(nz, ny, nx)``: 0 inside the box, ``1 + k`` for the slab of
    the ``k``-th face of :data:`FRONT_BACK_FACES`.

    A voxel within ``slab`` voxels of a face belongs to its slab. Where two slabs overlap (an edge)
    the faces of the axes ``a < b`` (x < y < z) share it like a pinwheel: the ``b`` face owns it
    when both faces are on the same side (``+a/+b`` or ``-a/-b``), else the ``a`` face. So the
    ``+z`` face shows a strip of ``-x`` on its left and of ``-y`` at its bottom, and every face
    shows exactly one strip of a neighbour along each image axis.
    """
    nx, ny, nz = dims
    names = list(FRONT_BACK_FACES)
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    index = {"x": (i, nx), "y": (j, ny), "z": (k, nz)}
    member = {}
    for face in names:
        idx, n = index[face[1]]
        member[face] = idx >= n - slab if face[0] == "+" else idx < slab
    labels = np.zeros((nz, ny, nx), dtype=np.int8)
    stack = np.stack([member[f] for f in names])
    for combo in {tuple(np.flatnonzero(col)) for col in stack.reshape(len(names), -1).T}:
        if not combo:
            continue
        owner = _face_owner([names[c] for c in combo])
        where = np.all([stack[c] if c in combo else ~stack[c] for c in range(len(names))],
                       axis=0)
        labels[where] = 1 + names.index(owner)
    return labels


def front_back_volume() -> Volume:
    """The front/back box: each slab voxel holds its face's value, the inside 0."""
    values = np.array([0.0] + [v for v, _, _ in FRONT_BACK_FACES.values()], dtype=np.float32)
    data = values[front_back_labels()]
    return Volume(name="conformance/front_back_box", data=np.ascontiguousarray(data),
                  spacing=FRONT_BACK_SPACING, value_range=(0.0, 1.0),
                  metadata={"generator": "vrbench.testing.front_back_volume"})


def front_back_scenario() -> Scenario:
    """Unshaded; the inside (value 0) transparent, every face value opaque in its own colour."""
    knots = sorted((v, c) for v, _, c in FRONT_BACK_FACES.values() if v != 0.7)
    raw = {
        "name": "conformance/front_back_box",
        "description": "vrbench conformance kit: a box of six opaque coloured slabs (the kit "
                       "passes its own volume, vrbench.testing.front_back_volume; the dataset "
                       "named here is not loaded)",
        "data": {"dataset": "sphere_shell", "params": {"resolution": SPHERE_RESOLUTION}},
        "classification": {"domain": [0.0, 1.0], "unit_distance": 1.0,
                           "opacity": [[0.0, 0.0], [0.1, 0.0], [0.15, 1.0], [1.0, 1.0]],
                           "color": [[v, *c] for v, c in knots]},
    }
    return scenario_from_dict(raw, source="vrbench.testing:front_back_box")


def _box_hits(camera: Camera, width: int, height: int, shift: np.ndarray, labels: np.ndarray,
              spacing) -> tuple[np.ndarray, np.ndarray]:
    """Face labels (0: the ray misses) where orthographic pixel rays, moved by ``shift`` (world),
    enter and leave the voxel-centre box."""
    from vrbench.camera import world_to_index_transform

    o, d = camera.pixel_rays(width, height)
    scale, offset = world_to_index_transform(labels.shape, spacing)
    oi, di = (o + shift) * scale + offset, d * scale
    hi = np.array(labels.shape[::-1], dtype=np.float64) - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (0.0 - oi) / di, (hi - oi) / di
    parallel = di == 0
    inside = (oi >= 0) & (oi <= hi)
    t0 = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(ta, tb)).max(axis=-1)
    t1 = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(ta, tb)).min(axis=-1)
    hit = t1 > t0
    out = []
    for t in (t0, t1):
        p = oi + np.where(hit, t, 0.0)[..., None] * di
        q = np.clip(np.rint(p), 0, hi).astype(np.int64)
        out.append(np.where(hit, labels[q[..., 2], q[..., 1], q[..., 0]], 0))
    return out[0], out[1]


class FrontBackExpectation(NamedTuple):
    """What a camera sees of the front/back box, per pixel (arrays of shape ``(H, W)``).

    Attributes
    ----------
    front : ndarray
        Face label (see :func:`front_back_labels`; 0 = the ray misses the box) where the pixel's
        ray enters the box: the face the camera sees, the box being closed.
    back : ndarray
        Face label where the ray leaves the box: what a renderer compositing in the wrong
        order shows.
    judged : ndarray
        bool: every ray within the margin (:data:`FRONT_BACK_MARGIN_VOXELS` of the largest
        spacing plus :data:`FRONT_BACK_MARGIN_PIXELS`) of the pixel centre enters through the
        same face, so the pixel's colour is certain; only these pixels are judged.
    judged_back : ndarray
        bool: the same for ``back``.
    """

    front: np.ndarray
    back: np.ndarray
    judged: np.ndarray
    judged_back: np.ndarray


def front_back_expectation(camera: Camera, width: int, height: int) -> FrontBackExpectation:
    """What ``camera`` sees of :func:`front_back_volume` at ``width`` x ``height`` (orthographic
    cameras only)."""
    if camera.projection != "orthographic":
        raise ValueError("the front/back expectation is computed for orthographic cameras")
    labels = front_back_labels()
    spacing = FRONT_BACK_SPACING
    pixel = 2.0 * camera.half_extent / min(width, height)
    r = FRONT_BACK_MARGIN_VOXELS * max(spacing) + FRONT_BACK_MARGIN_PIXELS * pixel
    front, back = _box_hits(camera, width, height, np.zeros(3), labels, spacing)
    judged = np.ones(front.shape, dtype=bool)
    judged_back = judged.copy()
    for radius in (0.5 * r, r):
        for angle in np.arange(8) * (np.pi / 4):
            shift = radius * (np.cos(angle) * camera.right + np.sin(angle) * camera.up)
            f, b = _box_hits(camera, width, height, shift, labels, spacing)
            judged &= f == front
            judged_back &= b == back
    return FrontBackExpectation(front, back, judged, judged_back)


def _classify_pixels(image: np.ndarray) -> np.ndarray:
    """Face label each rendered pixel shows: 0 empty, ``1 + k`` a face colour, -1 unclear."""
    img = np.nan_to_num(np.asarray(image, dtype=np.float64))
    a = img[..., 3]
    colour = img[..., :3] / np.maximum(a, 1e-6)[..., None]
    palette = np.array([c for _, _, c in FRONT_BACK_FACES.values()])
    dist = np.linalg.norm(colour[..., None, :] - palette, axis=-1)
    nearest = 1 + np.argmin(dist, axis=-1)
    shown = np.where(dist.min(axis=-1) <= FRONT_BACK_COLOUR_DISTANCE, nearest, -1)
    return np.where(a < FRONT_BACK_OPAQUE, 0, shown)


def _label_name(label: int) -> str:
    if label == 0:
        return "nothing (empty)"
    if label < 0:
        return "no face colour"
    face = list(FRONT_BACK_FACES)[label - 1]
    return f"{FRONT_BACK_FACES[face][1]} (the {face} face)"


_DEPTH_REVERSED = "the box seen from the far side (depth order reversed)"
_MIRRORED_LR = "the right image mirrored left-right"
_MIRRORED_TB = "the right image mirrored top-bottom"
_ROTATED = "the right image rotated by 180 degrees"
_FRONT_BACK_HINTS = {
    _DEPTH_REVERSED: "composite front to back starting at the eye, which sits at "
                     "+view_direction (vrbench.camera: the camera looks along forward = "
                     "-view_direction)",
    _MIRRORED_LR: "column 0 is the left of the image and right = forward x up (vrbench.camera)",
    _MIRRORED_TB: "row 0 is the top of the image and up = right x forward (vrbench.camera)",
    _ROTATED: "both image axes are reversed (vrbench.camera: image, camera frame)",
}


def _judge_front_back(image: np.ndarray, camera: Camera, view: str) -> tuple[bool, str]:
    """Compare one frame with what the camera sees; ``(ok, message)``."""
    height, width = image.shape[:2]
    front, back, decided, decided_back = front_back_expectation(camera, width, height)
    shown = _classify_pixels(image)
    n = int(decided.sum())
    agree = float((shown == front)[decided].mean()) if n else 0.0
    if agree >= FRONT_BACK_MIN_AGREEMENT:
        return True, ""
    wrong = decided & (shown != front)
    rows, cols = np.nonzero(wrong)
    centre = np.argmin((rows - height / 2) ** 2 + (cols - width / 2) ** 2)
    r, c = int(rows[centre]), int(cols[centre])
    msg = (f"view {view}: {100 * (1 - agree):.0f} % of {n} judged pixels show the wrong face "
           f"(at least {100 * FRONT_BACK_MIN_AGREEMENT:.0f} % must be right); e.g. pixel (row "
           f"{r}, col {c}) shows {_label_name(shown[r, c])}, expected "
           f"{_label_name(front[r, c])}")
    alternatives = {
        _DEPTH_REVERSED: (back, decided & decided_back),
        _MIRRORED_LR: (front[:, ::-1], decided & decided[:, ::-1]),
        _MIRRORED_TB: (front[::-1], decided & decided[::-1]),
        _ROTATED: (front[::-1, ::-1], decided & decided[::-1, ::-1]),
    }
    best, best_agree = None, agree
    for name, (want, mask) in alternatives.items():
        if mask.sum() and not np.array_equal(want[mask], front[mask]):
            a = float((shown == want)[mask].mean())
            if a > best_agree:
                best, best_agree = name, a
    if best is not None and best_agree >= 0.8:
        msg += (f"; the image matches {best} ({100 * best_agree:.0f} % of the judged "
                f"pixels): {_FRONT_BACK_HINTS[best]}")
    return False, msg


def _is_order_independent(cls: type[Renderer]) -> bool:
    """Intensity projections (MIP, MinIP) do not depend on depth order: no front/back check."""
    algorithm = str(getattr(getattr(cls, "traits", None), "algorithm", "")).lower()
    return "intensity projection" in algorithm


def _check_front_back(cls: type[Renderer], instance: Renderer, params: RendererParams,
                      check: _Checker, report: CheckReport, calls) -> None:
    """The front/back check: each view shows the face towards the camera, in its place;
    ``calls(fn, *args)`` runs prepare and render under the time limit."""
    if _is_order_independent(cls):
        return
    volume = front_back_volume()
    width, height = FRONT_BACK_SIZE
    try:
        prepared = calls(instance.prepare, volume, front_back_scenario(), params)
    except _TimedOut as exc:
        check("finishes within the time limit", False, f"{exc} (a hang or an endless loop)",
              "front/back box")
        raise
    except BaseException as exc:  # noqa: BLE001 - SystemExit of a plugin included
        check("prepare runs", False, f"prepare() raised {_describe_exception(exc)}",
              "front/back box")
        return
    for view, direction in FRONT_BACK_VIEWS.items():
        camera = Camera.looking_at_volume(direction, volume.shape, volume.spacing,
                                          magnification=FRONT_BACK_MAGNIFICATION)
        ctx = f"front/back box, view {view}, {width}x{height}"
        out = _render(instance, prepared, camera, width, height, ctx, check, report, calls)
        image = getattr(out, "image", None)
        if not isinstance(image, np.ndarray) or image.shape != (height, width, 4):
            continue  # the frame checks of the other scenes report what is wrong with it
        ok, msg = _judge_front_back(image, camera, view)
        check("each view shows the face towards the camera, in its place", ok, msg, ctx)


# -- the report ---------------------------------------------------------------------------------
@dataclass
class CheckFailure:
    """One failed check, possibly seen in several frames."""

    check: str
    message: str
    contexts: list[str] = field(default_factory=list)

    def __str__(self) -> str:
        where = ""
        if self.contexts:
            where = f" [in {self.contexts[0]}"
            if len(self.contexts) > 1:
                where += f" and {len(self.contexts) - 1} more frame(s)"
            where += "]"
        return f"{self.check}: {self.message}{where}"


@dataclass
class CheckReport:
    """Result of :func:`check_renderer`.

    Attributes
    ----------
    renderer : str
        The renderer's name.
    passed : list of str
        Checks that passed (each check is counted once, over all frames).
    failures : list of CheckFailure
        Checks that failed.
    skipped : str or None
        Why the frame checks did not run (the renderer is unavailable here), else ``None``.
    frames : int
        Frames rendered.
    seconds : float
        Wall time of the whole check (including any first-use compilation).
    """

    renderer: str
    passed: list[str] = field(default_factory=list)
    failures: list[CheckFailure] = field(default_factory=list)
    skipped: str | None = None
    frames: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when no check failed."""
        return not self.failures

    def summary(self) -> str:
        """Multi-line text: the verdict, then every failure."""
        head = (f"renderer {self.renderer!r}: {len(self.failures)} check(s) failed, "
                f"{len(self.passed)} passed, {self.frames} frame(s) in {self.seconds:.2f} s")
        if self.skipped:
            head += f"; frame checks skipped: {self.skipped}"
        return "\n".join([head] + [f"  - {f}" for f in self.failures])

    __str__ = summary


class _Checker:
    """Collects check outcomes; a check fails if it failed in any frame."""

    def __init__(self, report: CheckReport):
        self.report = report
        self._failed: dict[tuple[str, str], CheckFailure] = {}
        self._seen: list[str] = []

    def __call__(self, check: str, ok: bool, message: Callable[[], str] | str = "",
                 context: str | None = None) -> bool:
        if check not in self._seen:
            self._seen.append(check)
        if not ok:
            msg = message() if callable(message) else message
            key = (check, msg)
            if key not in self._failed:
                self._failed[key] = CheckFailure(check, msg)
            if context:
                self._failed[key].contexts.append(context)
        return ok

    def finish(self) -> None:
        failed = {f.check for f in self._failed.values()}
        self.report.failures = list(self._failed.values())
        self.report.passed = [c for c in self._seen if c not in failed]


def _describe_exception(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    at = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
    return f"{type(exc).__name__}: {exc}{at}"


class _TimedOut(Exception):
    """A prepare or render call of the kit ran past its time limit; the checks end."""


#: What a kit call that raised returns (``None`` is a renderer's own, wrong, return value).
_RAISED = object()


class _CallThread:
    """One daemon thread that runs every prepare and render call of a check, in order.

    The same thread for all calls: renderers with thread-bound state (an OpenGL context, as
    VTK's) render alike every time. :meth:`call` waits at most ``timeout_s`` per call.
    """

    def __init__(self):
        self._todo: queue.Queue = queue.Queue()
        self._thread = threading.Thread(target=self._loop, name="vrbench-conformance-calls",
                                        daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            item = self._todo.get()
            if item is None:
                return
            fn, args, box, done = item
            try:
                box["value"] = fn(*args)
            except BaseException as exc:  # noqa: BLE001 - SystemExit of a plugin included
                box["error"] = exc
            done.set()

    def call(self, timeout_s: float, fn, *args) -> Any:
        """``fn(*args)`` on the thread; its result, or re-raises its exception; raises
        :class:`_TimedOut` when it has not returned after ``timeout_s`` seconds."""
        box: dict[str, Any] = {}
        done = threading.Event()
        self._todo.put((fn, args, box, done))
        if not done.wait(timeout_s):
            raise _TimedOut(f"{getattr(fn, '__name__', 'call')}() did not return within "
                            f"{timeout_s:g} s")
        if "error" in box:
            raise box["error"]
        return box["value"]

    def close(self) -> None:
        """Let the thread end once it is idle (a stuck call keeps it, as a daemon)."""
        self._todo.put(None)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


# -- the checks ---------------------------------------------------------------------------------
def _resolve(renderer, registry, check: _Checker) -> type[Renderer] | None:
    if isinstance(renderer, str):
        from vrbench.plugins import PluginError, default_renderer_registry

        registry = registry if registry is not None else default_renderer_registry()
        try:
            return registry.get(renderer)
        except PluginError as exc:
            check("loads from the registry", False, str(exc))
            return None
    ok = isinstance(renderer, type) and issubclass(renderer, Renderer)
    check("is a Renderer subclass", ok,
          lambda: f"got {renderer!r}; pass a subclass of vrbench.renderer.Renderer or the name "
          "of an installed plugin")
    return renderer if ok else None


def _unsupported(cls, scenario) -> list[str] | None:
    """``cls.unsupported_reasons(scenario)``, a raising check being its own reason."""
    try:
        return cls.unsupported_reasons(scenario)
    except Exception as exc:
        return [f"unsupported_reasons() raised {_describe_exception(exc)}"]


def _check_contract(cls: type[Renderer], params: dict | None,
                    check: _Checker) -> RendererParams | None:
    name = getattr(cls, "name", None)
    check("has a name", isinstance(name, str) and bool(name.strip()),
          lambda: f"class attribute `name` must be a non-empty string, got {name!r}")
    check("has a summary", isinstance(getattr(cls, "summary", None), str),
          lambda: f"class attribute `summary` must be a string, got {cls.summary!r}")
    abstract = sorted(getattr(cls, "__abstractmethods__", ()))
    check("implements prepare and render", not abstract,
          lambda: f"abstract methods not implemented: {', '.join(abstract)}")

    traits = getattr(cls, "traits", None)
    if check("traits are a RendererTraits", isinstance(traits, RendererTraits),
             lambda: f"class attribute `traits` must be a vrbench.renderer.RendererTraits, got "
             f"{type(traits).__name__} {traits!r}"):
        try:
            RendererTraits.model_validate(traits.model_dump())
            check("traits validate", True)
        except Exception as exc:
            check("traits validate", False, f"traits do not validate: {exc}")

    caps = getattr(cls, "capabilities", None)
    check("capabilities are a Capabilities model", isinstance(caps, Capabilities),
          lambda: "class attribute `capabilities` must be a vrbench.capabilities.Capabilities, "
          f"got {type(caps).__name__} {caps!r}")
    if getattr(traits, "reference", False):
        tol = getattr(cls, "reference_tolerance", None)
        check("a reference renderer declares its tolerance",
              isinstance(tol, int | float) and math.isfinite(tol) and tol > 0,
              lambda: f"traits.reference is True but reference_tolerance is {tol!r}; set it to "
              "the RMSE below which its images are converged (the run manifest records it)")

    P = getattr(cls, "Params", None)
    if not check("Params is a RendererParams model",
                 isinstance(P, type) and issubclass(P, RendererParams),
                 lambda: f"class attribute `Params` must subclass vrbench.renderer.RendererParams,"
                 f" got {P!r}"):
        return None
    check("Params forbid unknown fields", P.model_config.get("extra") == "forbid",
          lambda: f"{P.__name__}.model_config has extra={P.model_config.get('extra')!r}; keep "
          "RendererParams' extra='forbid' so misspelled parameters are rejected")
    missing = [n for n, f in P.model_fields.items() if f.is_required()]
    check("every parameter has a default", not missing,
          lambda: f"parameters without a default: {', '.join(missing)} (the runner builds "
          "Params() with no arguments)")
    undocumented = [n for n, f in P.model_fields.items() if not f.description]
    check("every parameter has a description", not undocumented,
          lambda: f"parameters without Field(description=...): {', '.join(undocumented)} "
          "(`vrbench plugins` shows it)")
    try:
        P.model_json_schema()
        check("Params JSON schema builds", True)
    except Exception as exc:
        check("Params JSON schema builds", False, _describe_exception(exc))
    try:
        cls.make_params({})
        check("params defaults build", True)
    except Exception as exc:
        check("params defaults build", False,
              f"make_params({{}}) raised {_describe_exception(exc)}")
    bogus = "vrbench_conformance_no_such_parameter"
    try:
        cls.make_params({bogus: 1})
        check("unknown params rejected", False,
              f"make_params({{{bogus!r}: 1}}) was accepted; unknown parameters must raise")
    except Exception:
        check("unknown params rejected", True)
    try:
        return cls.make_params(params)
    except Exception as exc:
        check("given params build", False,
              f"make_params({params!r}) raised {_describe_exception(exc)}")
        return None


def _check_frame(out: Any, width: int, height: int, *, premultiplied: bool, ctx: str,
                 check: _Checker, renderer_name: str = "") -> np.ndarray | None:
    """Generic checks of one frame; returns the image when it is usable for further checks."""
    if not check("render returns a RenderOutput", isinstance(out, RenderOutput),
                 lambda: f"render() returned {type(out).__name__}, expected "
                 "vrbench.renderer.RenderOutput(image, counters)", ctx):
        return None
    counters = out.counters
    bad = None
    if not isinstance(counters, dict):
        bad = f"counters is a {type(counters).__name__}, expected a dict"
    else:
        for k, v in counters.items():
            if not isinstance(k, str):
                bad = f"counter key {k!r} is a {type(k).__name__}, expected str"
                break
            if (isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating)
                    or not math.isfinite(float(v))):
                bad = f"counter {k!r} = {v!r} ({type(v).__name__}) is not a finite number"
                break
    check("counters are a dict of str -> number", bad is None, lambda: bad, ctx)
    if bad is None and isinstance(counters, dict):
        unknown = unknown_counters(renderer_name, counters)
        check("counters are standard or carry the renderer's prefix", not unknown,
              lambda: f"counters {unknown} are not in vrbench.counters.STANDARD_COUNTERS; "
              f"name renderer-specific ones {renderer_prefix(renderer_name)}<name>", ctx)

    img = out.image
    if not check("image is an ndarray", isinstance(img, np.ndarray),
                 lambda: f"image is a {type(img).__name__}", ctx):
        return None
    check("image is float32", img.dtype == np.float32,
          lambda: f"image dtype is {img.dtype}, expected float32", ctx)
    if not check("image shape is (height, width, 4)", img.shape == (height, width, 4),
                 lambda: f"image shape {img.shape}, expected {(height, width, 4)} for "
                 f"width={width}, height={height}", ctx):
        return None
    if not np.issubdtype(img.dtype, np.floating) and not np.issubdtype(img.dtype, np.integer):
        return None
    img = img.astype(np.float64)
    finite = np.isfinite(img)
    if not check("image is finite", bool(finite.all()),
                 lambda: f"{int((~finite).sum())} NaN or infinite value(s)", ctx):
        img = np.where(finite, img, 0.0)
    a = img[..., 3]
    check("alpha in [0, 1]",
          bool(a.min() >= -RANGE_TOLERANCE and a.max() <= 1 + RANGE_TOLERANCE),
          lambda: f"alpha spans [{_fmt(a.min())}, {_fmt(a.max())}]", ctx)
    rgb = img[..., :3]
    check("rgb non-negative", bool(rgb.min() >= -RANGE_TOLERANCE),
          lambda: f"smallest colour value {_fmt(rgb.min())}", ctx)
    if premultiplied:
        excess = rgb - a[..., None]
        check("premultiplied (rgb <= alpha)", bool(excess.max() <= PREMULTIPLIED_TOLERANCE),
              f"rgb exceeds alpha by up to {_fmt(excess.max())} with transfer-function "
              "colours <= 1 and no shading; return premultiplied colour (C += (1-A)*a*c), "
              "not straight colour", ctx)
    return img


def _failed_call(what: str, exc: BaseException, renderer: str, ctx: str,
                 check: _Checker) -> None:
    """Record why a prepare or render call failed (a volume write under its own check)."""
    wrote = volume_write_error(exc, renderer, what) if isinstance(exc, Exception) else None
    if wrote is not None:
        check("the volume is not modified", False, str(wrote), ctx)
    check(f"{what} runs", False, f"{what}() raised {_describe_exception(exc)}", ctx)


def _render(renderer: Renderer, prepared: Any, camera: Camera, width: int, height: int,
            ctx: str, check: _Checker, report: CheckReport, calls) -> Any:
    """The renderer's return value (``None`` included), or ``_RAISED`` when it raised;
    ``calls(fn, *args)`` runs it under the time limit."""
    try:
        out = calls(renderer.render, prepared, camera, width, height)
    except _TimedOut as exc:
        check("finishes within the time limit", False, f"{exc} (a hang or an endless loop)",
              ctx)
        raise
    except BaseException as exc:  # noqa: BLE001 - SystemExit of a plugin included
        _failed_call("render", exc, report.renderer, ctx, check)
        return _RAISED
    report.frames += 1
    check("render runs", True)
    return out


def _same_bits(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    return (a is not None and b is not None and a.shape == b.shape and a.dtype == b.dtype
            and a.tobytes() == b.tobytes())


def _corners(img: np.ndarray) -> np.ndarray:
    return img[[0, 0, -1, -1], [0, -1, 0, -1]]


def check_renderer(renderer: str | type[Renderer], *, params: dict | None = None,
                   registry: RendererRegistry | None = None, allow_unavailable: bool = False,
                   views: Iterable[str] | None = None,
                   timeout_s: float = CHECK_TIMEOUT_S) -> CheckReport:
    """Check a renderer against the :class:`~vrbench.renderer.Renderer` contract.

    Parameters
    ----------
    renderer : str or type[Renderer]
        A registered plugin name (looked up in ``registry``) or the class itself.
    params : dict, optional
        Parameter values to render with (validated by ``make_params``); default: the defaults.
    registry : RendererRegistry, optional
        Where to look a name up; default :func:`vrbench.plugins.default_renderer_registry`.
    allow_unavailable : bool
        When the renderer reports :meth:`~vrbench.renderer.Renderer.unavailable_reason`, skip
        the frame checks (``report.skipped`` says why) instead of failing.
    views : iterable of str, optional
        Subset of :data:`CHECK_VIEWS` to render (default: all). The front/back check always
        renders all of :data:`FRONT_BACK_VIEWS`.
    timeout_s : float
        Time limit of each ``prepare`` and ``render`` call (default :data:`CHECK_TIMEOUT_S`);
        a call past it fails "finishes within the time limit" and ends the checks.

    Returns
    -------
    CheckReport
        Passed checks, frame count and time (only returned when nothing failed).

    Raises
    ------
    AssertionError
        If any check failed; the message lists every failed check and the frame it failed in.
    """
    t0 = time.perf_counter()
    label = renderer if isinstance(renderer, str) else getattr(renderer, "name", repr(renderer))
    report = CheckReport(renderer=str(label))
    check = _Checker(report)
    try:
        _run_checks(renderer, params, registry, allow_unavailable, views, check, report,
                    timeout_s)
    except _TimedOut:
        pass  # recorded as a failed check; the remaining checks cannot run
    finally:
        check.finish()
        report.seconds = time.perf_counter() - t0
    if report.failures:
        raise AssertionError(report.summary())
    return report


def _available_instance(cls: type[Renderer], allow_unavailable: bool, check: _Checker,
                        report: CheckReport, skipped_what: str) -> Renderer | None:
    """An instance of ``cls`` when it is available here and constructs with no arguments.

    Otherwise ``None``, with the failed check recorded (an unavailable renderer sets
    ``report.skipped`` and fails only when ``allow_unavailable`` is false).
    """
    try:
        reason = cls.unavailable_reason()
    except Exception as exc:
        check("unavailable_reason() does not raise", False, _describe_exception(exc))
        return None
    if reason is not None:
        report.skipped = f"unavailable here: {reason}"
        check("available here", allow_unavailable,
              f"unavailable_reason() says: {reason} (install what it names, or pass "
              f"allow_unavailable=True to skip {skipped_what})")
        return None
    try:
        return cls()
    except Exception as exc:
        check("constructs with no arguments", False, _describe_exception(exc))
        return None


def _run_checks(renderer, params, registry, allow_unavailable, views, check: _Checker,
                report: CheckReport, timeout_s: float) -> None:
    cls = _resolve(renderer, registry, check)
    if cls is None:
        return
    report.renderer = str(getattr(cls, "name", report.renderer))
    p = _check_contract(cls, params, check)
    if p is None:
        return
    instance = _available_instance(cls, allow_unavailable, check, report, "the frame checks")
    if instance is None:
        return

    volume = sphere_volume()
    data_before = volume.data.copy()
    thread = _CallThread()

    def calls(fn, *args):
        return thread.call(timeout_s, fn, *args)

    try:
        _frame_checks(cls, instance, p, volume, data_before, views, check, report, calls)
    finally:
        thread.close()


def _frame_checks(cls, instance, p, volume, data_before, views, check: _Checker,
                  report: CheckReport, calls) -> None:
    width, height = CHECK_SIZE
    view_names = list(views) if views is not None else list(CHECK_VIEWS)
    cameras = {v: make_camera(CHECK_VIEWS[v], volume) for v in view_names}

    def prepare(scenario: Scenario, ctx: str):
        try:
            prepared = calls(instance.prepare, volume, scenario, p)
        except _TimedOut as exc:
            check("finishes within the time limit", False, f"{exc} (a hang or an endless "
                  "loop)", ctx)
            raise
        except BaseException as exc:  # noqa: BLE001 - SystemExit of a plugin included
            _failed_call("prepare", exc, report.renderer, ctx, check)
            return None, False
        check("prepare runs", True)
        return prepared, True

    def frames(scenario: Scenario, tag: str, *, premultiplied: bool):
        prepared, ok = prepare(scenario, tag)
        images: dict[str, np.ndarray | None] = {}
        if not ok:
            return prepared, images
        for v, cam in cameras.items():
            ctx = f"{tag} scene, view {v}, {width}x{height}"
            out = _render(instance, prepared, cam, width, height, ctx, check, report, calls)
            if out is _RAISED:
                continue
            img = _check_frame(out, width, height, premultiplied=premultiplied, ctx=ctx,
                               check=check, renderer_name=report.renderer)
            images[v] = None if img is None else np.array(out.image, copy=True)
            if img is not None:
                corner = _corners(img)
                check("corners of an orthographic magnification-1 view are empty",
                      bool(np.abs(corner).max() <= EMPTY_TOLERANCE),
                      lambda c=corner: f"corner pixels (RGBA) {np.round(c, 4).tolist()}; the "
                      "sphere shell does not reach the image corners (check the camera "
                      "conventions in vrbench.camera: magnification, voxel centres, image "
                      "axes)", ctx)
        return prepared, images

    # 1. the unshaded scene: generic checks, something visible, determinism, no state change
    unshaded = unshaded_scenario()
    check("declares support for the kit's unshaded orthographic scene",
          not _unsupported(cls, unshaded),
          lambda: f"unsupported_reasons() says: {_unsupported(cls, unshaded)}")
    prepared, images = frames(unshaded, "unshaded", premultiplied=True)
    unshaded_images = dict(images)
    for v, img in images.items():
        if img is not None and img.shape == (height, width, 4):
            alpha = np.nan_to_num(img[..., 3].astype(np.float64))
            check("the shell is visible", bool(alpha.max() > 0.05),
                  lambda a=alpha: f"largest alpha {_fmt(a.max())}; a semi-transparent sphere "
                  "shell should cover the image centre", f"unshaded scene, view {v}")
    first = view_names[0]
    if images.get(first) is not None:
        ctx = f"unshaded scene, view {first}"
        again = _render(instance, prepared, cameras[first], width, height, ctx, check, report,
                        calls)
        check("same inputs give identical bits",
              again is not None and _same_bits(images[first], getattr(again, "image", None)),
              "rendering the same prepared scene and camera twice gave different images "
              "(uninitialised memory? a race in a parallel loop?)", ctx)
        if len(view_names) > 1:
            other = view_names[-1]
            _render(instance, prepared, cameras[other], width, height, ctx, check, report,
                    calls)
            after = _render(instance, prepared, cameras[first], width, height, ctx, check,
                            report, calls)
            check("render leaves the prepared state unchanged",
                  after is not None and _same_bits(images[first], getattr(after, "image", None)),
                  f"view {first} rendered differently after rendering view {other} with the "
                  "same prepared state; render() must not modify what prepare() returned", ctx)
        prepared2, ok = prepare(unshaded, "unshaded (prepared again)")
        if ok:
            out2 = _render(instance, prepared2, cameras[first], width, height, ctx, check,
                           report, calls)
            check("preparing twice gives the same frame",
                  out2 is not None and _same_bits(images[first], getattr(out2, "image", None)),
                  "prepare() on the same volume, scenario and params gave a state that renders "
                  "a different image", ctx)
        del prepared2
    del prepared

    # 2. the shaded scene (Phong + headlight): generic checks (shaded colours may exceed alpha),
    # when the renderer declares Phong; then shading must change the image (capabilities that
    # mean what they say)
    shaded = shaded_scenario()
    if not _unsupported(cls, shaded):
        _, shaded_images = frames(shaded, "shaded", premultiplied=False)
        pairs = [(shaded_images[v], unshaded_images[v]) for v in shaded_images
                 if shaded_images[v] is not None and unshaded_images.get(v) is not None]
        if pairs:
            check("declared Phong shading changes the image",
                  not all(a.shape == b.shape and np.array_equal(a, b) for a, b in pairs),
                  "the Phong scene rendered exactly like the unshaded one; a renderer that "
                  "ignores shading declares Capabilities(shading_models={'none'})")

    # 3. all-transparent transfer function: nothing at all
    _, images = frames(transparent_scenario(), "transparent-TF", premultiplied=True)
    for v, img in images.items():
        if img is not None and img.shape == (height, width, 4):
            m = float(np.nan_to_num(np.abs(img.astype(np.float64))).max())
            check("an all-transparent TF gives an empty image", m <= EMPTY_TOLERANCE,
                  lambda m=m: f"largest |RGBA| {_fmt(m)} with opacity 0 for every value",
                  f"transparent-TF scene, view {v}")

    # 4. opaque shell: the centre is covered
    _, images = frames(opaque_scenario(), "opaque-TF", premultiplied=True)
    for v, img in images.items():
        if img is not None and img.shape == (height, width, 4):
            centre = float(np.nan_to_num(img[height // 2, width // 2, 3]))
            check("an opaque TF covers the centre pixel", centre > 0.5,
                  lambda c=centre: f"alpha at the centre pixel (row {height // 2}, col "
                  f"{width // 2}) is {_fmt(c)}, expected > 0.5 for an opaque shell",
                  f"opaque-TF scene, view {v}")

    check("the volume is not modified", bool(np.array_equal(volume.data, data_before)),
          "prepare() or render() wrote into volume.data; copy before changing it")

    # 5. the front/back box: every view shows the face towards the camera, where it belongs
    _check_front_back(cls, instance, p, check, report, calls)


# -- property checks (vrbench.conformance_properties) -------------------------------------------
def check_renderer_properties(renderer: str | type[Renderer], **kwargs) -> Any:
    """Property checks of a renderer on random scenes (hypothesis) and named edge cases; see
    :func:`vrbench.conformance_properties.check_renderer_properties` for the keyword arguments
    (``max_examples``, ``seed``, ``params``, ``large_images``, ...).

    Returns a :class:`~vrbench.conformance_properties.PropertyReport`; raises
    :class:`AssertionError` listing every failed check with the scene it failed in.
    """
    from vrbench.conformance_properties import check_renderer_properties as run

    return run(renderer, **kwargs)


def installed_renderer_names(registry: RendererRegistry | None = None) -> list[str]:
    """Names of every installed renderer plugin (built-in and third-party), for
    ``pytest.mark.parametrize``; loads no plugin code."""
    from vrbench.plugins import default_renderer_registry

    return (registry if registry is not None else default_renderer_registry()).names()
