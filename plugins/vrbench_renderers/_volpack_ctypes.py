"""ctypes bindings to VolPack 1.x (Lacroute's shear-warp library, Debian ``libvolpack1``).

Only the calls the ``volpack`` renderer uses are declared. The constants are copied from
``/usr/include/volpack.h`` (VolPack 1.0b3, header version 1.1). Importing this module loads the
shared library; :func:`find_library` only looks for it, so ``unavailable_reason`` stays cheap.

Conventions that matter to callers (read from VolPack's sources, ``vp_view.c``/``vp_shade.c``):

- matrices are ``double[4][4]``, row major, applied to column vectors (numpy's ``m @ v``);
- object coordinates are voxel indices, mapped by a fixed "prematrix" to
  ``(i - xlen / 2) / maxdim`` (voxel *i* sits at ``i``, the volume's centre at ``xlen / 2``);
- compositing puts the viewer at ``-z`` of the coordinates after the MODEL and VIEW matrices,
  i.e. it looks along ``+z`` -- contrary to the manual (``vpCurrentMatrix(3)``: "looking down the
  Z axis in the negative direction"). ``vpWindow``'s parallel matrix keeps the sign of z (the
  near plane, the smaller z, goes to clip z = -1), the viewport matrix in
  ``VPComputeViewTransform`` maps clip z = -1 to depth 1, and ``FactorAffineView`` composites
  the slices in the order of decreasing depth (``reverse_slice_order``; depth cueing also calls
  the largest depth the closest);
- the shade table, however, puts the viewpoint at ``+z``: ``vpShadeTable`` takes the view vector
  ``(0, 0, 1)`` in MODEL space. A caller whose MODEL matrix maps into a frame with ``+z``
  towards the viewer (as the shading wants) must therefore mirror z in VIEW (or PROJECT);
- the image's ``y`` grows upwards (the viewport matrix maps clip y = -1 to 0) and scanline 0 is
  the bottom of the image;
- ``vpSetLight(VP_DIRECTION)`` multiplies the direction by the *current* MODEL matrix; the shade
  table uses it as the unit vector from the surface *towards* the light (``n . l`` lights a
  normal facing it, the halfway vector is ``l + v``), although the manual (``vpSetLight(3)``)
  says it points from the light towards the object; and
  ``vpShadeTable`` maps the viewpoint ``(0, 0, 1)`` and the lights back through the inverse MODEL
  matrix only, so MODEL must be a pure rotation when the shade table is computed;
- shade-table entries and material coefficients are on a 0..255 scale;
- normal index 0 (and 1) is the zero normal: ambient light only.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from functools import lru_cache

SONAME = "libvolpack.so.1"

# -- constants from volpack.h ---------------------------------------------------------------
VP_OK = 0
VP_MIN_VOXEL_OPACITY = 1014
VP_MAX_RAY_OPACITY = 1043
VP_CLAMP_SHADE_TABLE = 1078
VP_CONCAT_MODE = 1038
VP_VIEW_AXIS = 1044
VP_INTERMEDIATE_WIDTH = 1045
VP_INTERMEDIATE_HEIGHT = 1046
VP_LIGHT_BOTH_SIDES = 1029
VP_LIGHT0 = 2000
VP_COLOR = 2100
VP_DIRECTION = 2101
VP_MATERIAL0 = 2200
VP_AMBIENT = 2300
VP_DIFFUSE = 2301
VP_SPECULAR = 2302
VP_SHINYNESS = 2303
VP_PARALLEL = 2400
VP_BOTH_SIDES = 3
VP_MODEL = 0
VP_VIEW = 1
VP_PROJECT = 2
VP_LUMINANCEA = 5002
VP_RGBA = 5004
VP_NORM_MAX = 7923
VP_MAX_LIGHTS = 6
#: ``vpSetLookupShader`` rejects ``num_materials >= VP_MAX_MATERIAL`` (6), so 5 is the limit.
MAX_MATERIALS = 5

_c_int = ctypes.c_int
_c_double = ctypes.c_double
_vp = ctypes.c_void_p
_ptr = ctypes.c_void_p


def find_library() -> str | None:
    """Name or path of the VolPack shared library, or ``None`` when it is not installed."""
    name = ctypes.util.find_library("volpack")
    if name:
        return name
    try:
        ctypes.CDLL(SONAME)
    except OSError:
        return None
    return SONAME


_SIGNATURES = {
    "vpCreateContext": (_vp, []),
    "vpDestroyContext": (None, [_vp]),
    "vpSetVolumeSize": (ctypes.c_uint, [_vp, _c_int, _c_int, _c_int]),
    "vpSetVoxelSize": (ctypes.c_uint, [_vp, _c_int, _c_int, _c_int, _c_int]),
    "vpSetVoxelField": (ctypes.c_uint, [_vp, _c_int, _c_int, _c_int, _c_int]),
    "vpSetRawVoxels": (ctypes.c_uint, [_vp, _ptr, _c_int, _c_int, _c_int, _c_int]),
    "vpSetClassifierTable": (ctypes.c_uint, [_vp, _c_int, _c_int, _ptr, _c_int]),
    "vpClassifyVolume": (ctypes.c_uint, [_vp]),
    "vpSetLookupShader": (ctypes.c_uint, [_vp, _c_int, _c_int, _c_int, _ptr, _c_int, _c_int,
                                          _ptr, _c_int]),
    "vpSetMaterial": (ctypes.c_uint, [_vp, _c_int, _c_int, _c_int, _c_double, _c_double,
                                      _c_double]),
    "vpSetLight": (ctypes.c_uint, [_vp, _c_int, _c_int, _c_double, _c_double, _c_double]),
    "vpNormalIndex": (_c_int, [_c_double, _c_double, _c_double]),
    "vpShadeTable": (ctypes.c_uint, [_vp]),
    "vpCurrentMatrix": (ctypes.c_uint, [_vp, _c_int]),
    "vpIdentityMatrix": (ctypes.c_uint, [_vp]),
    "vpSetMatrix": (ctypes.c_uint, [_vp, _ptr]),
    "vpWindow": (ctypes.c_uint, [_vp, _c_int, _c_double, _c_double, _c_double, _c_double,
                                 _c_double, _c_double]),
    "vpSetImage": (ctypes.c_uint, [_vp, _ptr, _c_int, _c_int, _c_int, _c_int]),
    "vpEnable": (ctypes.c_uint, [_vp, _c_int, _c_int]),
    "vpSeti": (ctypes.c_uint, [_vp, _c_int, _c_int]),
    "vpSetd": (ctypes.c_uint, [_vp, _c_int, _c_double]),
    "vpGeti": (ctypes.c_uint, [_vp, _c_int, ctypes.POINTER(_c_int)]),
    "vpRenderClassifiedVolume": (ctypes.c_uint, [_vp]),
    "vpGetError": (ctypes.c_uint, [_vp]),
    "vpGetErrorString": (ctypes.c_char_p, [ctypes.c_uint]),
    "vpRamp": (ctypes.c_uint, [_ptr, _c_int, _c_int, _ptr, _ptr]),
}


class VolPackError(RuntimeError):
    """A VolPack call returned an error code."""


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """Load libvolpack and declare the signatures (cached)."""
    name = find_library()
    if name is None:
        raise OSError("VolPack (libvolpack.so.1) is not installed: apt-get install libvolpack1")
    lib = ctypes.CDLL(name)
    for fname, (restype, argtypes) in _SIGNATURES.items():
        fn = getattr(lib, fname)
        fn.restype = restype
        fn.argtypes = argtypes
    return lib


def check(code: int, call: str) -> None:
    """Raise :class:`VolPackError` naming the call when ``code`` is not ``VP_OK``."""
    if code != VP_OK:
        msg = library().vpGetErrorString(code)
        text = msg.decode() if msg else f"error {code}"
        raise VolPackError(f"VolPack {call} failed: {text} (code {code})")


class Context:
    """A VolPack rendering context (``vpContext *``) that frees itself.

    Calls go through :meth:`call`, which checks the result code.
    """

    def __init__(self):
        self.lib = library()
        self.handle = self.lib.vpCreateContext()
        if not self.handle:
            raise VolPackError("vpCreateContext returned NULL")
        self._keep = []  # buffers VolPack points into must outlive the context

    def call(self, fname: str, *args) -> int:
        """Call ``fname(context, *args)`` and check a ``vpResult`` return code."""
        code = getattr(self.lib, fname)(self.handle, *args)
        check(code, fname)
        return code

    def keep(self, obj) -> None:
        """Hold a reference to a buffer VolPack keeps a pointer to."""
        self._keep.append(obj)

    def geti(self, option: int) -> int:
        """``vpGeti``: read an integer state value."""
        value = _c_int()
        check(self.lib.vpGeti(self.handle, option, ctypes.byref(value)), "vpGeti")
        return value.value

    def close(self) -> None:
        """Destroy the context (idempotent)."""
        if getattr(self, "handle", None):
            self.lib.vpDestroyContext(self.handle)
            self.handle = None
            self._keep.clear()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - never raise from a finaliser
            pass
