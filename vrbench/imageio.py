"""Reading and writing images with OpenImageIO: EXR results with provenance, PNG previews.

EXR files hold what a renderer returned, unchanged: float32 RGBA (channels ``R, G, B, A``),
linear and premultiplied, as OpenEXR defines its pixels. Provenance travels in the header: each
metadata key becomes a string attribute ``vrbench:<key>`` (strings as they are, everything else
JSON-encoded), and a camera ``view_matrix`` is also written as the standard ``worldToCamera``
attribute.

``worldToCamera`` follows OpenEXR's conventions, not vrbench's: Imath matrices multiply row
vectors (``p_cam = p_world * M``), and the camera space is left-handed with ``+z`` the viewing
direction. vrbench's :meth:`vrbench.camera.Camera.view_matrix` multiplies column vectors and has
``+z`` towards the viewer, so the attribute holds ``(diag(1, 1, -1, 1) @ view_matrix).T``. The
original matrix is kept exactly in ``vrbench:view_matrix``.

PNG previews are 8-bit sRGB, composited over the scenario background: for looking at, not for
measuring.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

#: Prefix of the header attributes holding vrbench metadata.
ATTRIBUTE_PREFIX = "vrbench:"
#: Attribute listing (as a JSON list) the keys whose values were JSON-encoded, so that a string
#: value such as ``"12"`` reads back as a string, not as the number 12.
JSON_KEYS_ATTRIBUTE = "vrbench_io:json_keys"
CHANNEL_NAMES = ("R", "G", "B", "A")

_EXR_FLIP_Z = np.diag([1.0, 1.0, -1.0, 1.0])


class ImageIOError(OSError):
    """An image could not be written or read; the message names the file and the cause."""


def _oiio():
    import OpenImageIO as oiio

    return oiio


def _check_rgba(rgba, path) -> np.ndarray:
    a = np.asarray(rgba)
    if a.ndim != 3 or a.shape[2] != 4 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"cannot write {path}: image must have shape (height, width, 4), "
                         f"got {a.shape}")
    return a


def _encode(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    return json.dumps(value)


def _decode(text: str):
    try:
        return json.loads(text)
    except (json.JSONDecodeError, ValueError):
        return text


def _exr_world_to_camera(view_matrix) -> tuple[float, ...] | None:
    m = np.asarray(view_matrix, dtype=np.float64)
    if m.size != 16:
        return None
    m = _EXR_FLIP_Z @ m.reshape(4, 4)
    return tuple(float(x) for x in m.T.ravel())


def _write(path: Path, pixels: np.ndarray, spec) -> None:
    oiio = _oiio()
    out = oiio.ImageOutput.create(str(path))
    if out is None:
        raise ImageIOError(f"cannot write {path}: {oiio.geterror() or 'unknown file format'} "
                           "(use a .exr or .png file name)")
    try:
        if not out.open(str(path), spec):
            raise ImageIOError(f"cannot write {path}: {out.geterror()}")
        if not out.write_image(pixels):
            raise ImageIOError(f"cannot write {path}: {out.geterror()}")
    finally:
        out.close()


def write_exr(path: str | os.PathLike, rgba, metadata: Mapping | None = None) -> Path:
    """Write a float32 RGBA OpenEXR image with vrbench provenance in its header.

    Parameters
    ----------
    path : str or path-like
        Destination file name (``.exr``); its folder must exist.
    rgba : array_like
        ``(height, width, 4)`` linear premultiplied RGBA, stored as float32 (values unchanged).
    metadata : mapping, optional
        Provenance, e.g. scenario id, renderer, view, magnification, timings, camera. Each key
        becomes a string attribute ``vrbench:<key>``: strings as they are, other values
        JSON-encoded (they must be JSON-serialisable). A 16-element ``view_matrix`` (4x4 or
        flat, world to eye, column vectors) is also written as ``worldToCamera``.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    ImageIOError
        The file could not be written (unwritable folder, unknown extension); names the path.
    ValueError
        The image has the wrong shape or a metadata value is not JSON-serialisable.
    """
    oiio = _oiio()
    path = Path(path)
    a = np.ascontiguousarray(_check_rgba(rgba, path), dtype=np.float32)
    height, width = a.shape[:2]
    spec = oiio.ImageSpec(width, height, 4, oiio.FLOAT)
    spec.channelnames = CHANNEL_NAMES
    spec.alpha_channel = 3
    json_keys = []
    for key, value in (metadata or {}).items():
        if not isinstance(value, str):
            json_keys.append(str(key))
        try:
            text = _encode(value)
        except TypeError as exc:
            raise ValueError(f"cannot write {path}: metadata {key!r} is not JSON-serialisable "
                             f"({exc}); convert it to a string, number, list or dict") from exc
        spec.attribute(f"{ATTRIBUTE_PREFIX}{key}", text)
    spec.attribute(JSON_KEYS_ATTRIBUTE, json.dumps(json_keys))
    view = (metadata or {}).get("view_matrix")
    if view is not None:
        m = _exr_world_to_camera(view)
        if m is not None:
            spec.attribute("worldToCamera", oiio.TypeDesc("matrix"), m)
    _write(path, a, spec)
    return path


def write_png(path: str | os.PathLike, rgba, background: Sequence[float]) -> Path:
    """Write an 8-bit sRGB PNG preview, composited over the opaque background colour.

    Parameters
    ----------
    path : str or path-like
        Destination file name (``.png``); its folder must exist.
    rgba : array_like
        ``(height, width, 4)`` linear premultiplied RGBA.
    background : sequence of float
        Linear RGB background colour.

    Returns
    -------
    Path
        The path written.

    Raises
    ------
    ImageIOError
        The file could not be written; names the path.
    """
    from vrbench.metrics import composite_over, linear_to_srgb

    oiio = _oiio()
    path = Path(path)
    a = _check_rgba(rgba, path)
    srgb = linear_to_srgb(composite_over(a, background))
    pixels = np.ascontiguousarray(np.round(srgb * 255.0), dtype=np.uint8)
    height, width = pixels.shape[:2]
    spec = oiio.ImageSpec(width, height, 3, oiio.UINT8)
    spec.attribute("oiio:ColorSpace", "sRGB")
    _write(path, pixels, spec)
    return path


def read_exr(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Read an RGBA EXR written by :func:`write_exr`.

    Parameters
    ----------
    path : str or path-like
        The EXR file.

    Returns
    -------
    rgba : ndarray
        ``(height, width, 4)`` float32 premultiplied linear RGBA.
    metadata : dict
        The ``vrbench:`` attributes with the prefix removed: strings as written, other values
        JSON-decoded. (Files from other writers, without the list of JSON keys, get every value
        that parses as JSON decoded.)

    Raises
    ------
    ImageIOError
        The file is missing, unreadable, or not four-channel.
    """
    oiio = _oiio()
    path = Path(path)
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise ImageIOError(f"cannot read {path}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        if spec.nchannels != 4:
            raise ImageIOError(f"cannot read {path}: expected 4 channels (R, G, B, A), found "
                               f"{spec.nchannels} {tuple(spec.channelnames)}")
        pixels = inp.read_image(oiio.FLOAT)
        if pixels is None:
            raise ImageIOError(f"cannot read {path}: {inp.geterror()}")
        json_keys = spec.getattribute(JSON_KEYS_ATTRIBUTE)
        json_keys = set(json.loads(json_keys)) if isinstance(json_keys, str) else None
        metadata = {}
        for attr in spec.extra_attribs:
            if attr.name.startswith(ATTRIBUTE_PREFIX) and isinstance(attr.value, str):
                key = attr.name[len(ATTRIBUTE_PREFIX):]
                if json_keys is None or key in json_keys:
                    metadata[key] = _decode(attr.value)
                else:
                    metadata[key] = attr.value
    finally:
        inp.close()
    order = [list(spec.channelnames).index(c) if c in spec.channelnames else i
             for i, c in enumerate(CHANNEL_NAMES)]
    rgba = np.ascontiguousarray(np.asarray(pixels, dtype=np.float32)[..., order])
    return rgba, metadata
