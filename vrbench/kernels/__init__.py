"""vrbench.kernels: numba building blocks for volume renderers (public API for plugin authors).

Importing this package imports numba (vrbench itself never does: ``import vrbench`` stays fast
and compiles nothing). Every kernel is ``@njit(cache=True)``: compiled on first call, then
loaded from numba's on-disk cache. Kernels take arrays, ints and floats only and compute in
the precision of their float arguments (:mod:`~vrbench.kernels.precision`): the same kernel
serves a float32 renderer and a float64 reference.

Modules, one concept each:

- :mod:`~vrbench.kernels.geometry`: ray against the voxel-centre box (:func:`ray_box`), the
  camera's pixel rays (:func:`pixel_ray`), projecting points and boxes to the image.
- :mod:`~vrbench.kernels.sampling`: the cell of a point, the trilinear value, the
  central-difference gradient (interpolated; one-sided at the grid's border).
- :mod:`~vrbench.kernels.transfer`: lookup-table classification, exact piecewise-linear
  transfer functions, opacity correction, transparent value ranges.
- :mod:`~vrbench.kernels.occupancy`: empty cells and bricks under the transfer function
  (min-max bricks, cell bit masks, block distances, the border bricks of the occupied space).
- :mod:`~vrbench.kernels.shading`: the paper's Phong model (eq. 9) for any number of lights.
- :mod:`~vrbench.kernels.compositing`: *over*, front to back and back to front; early
  termination.
- :mod:`~vrbench.kernels.film`: reconstruction filters from point samples to pixels.
- :mod:`~vrbench.kernels.bounds`: per-view, per-pixel depth bounds from occupied bricks.
- :mod:`~vrbench.kernels.scheduling`: dynamic scheduling of work items over the threads of a
  ``prange`` loop (numba's OpenMP layer schedules statically).

Calling pattern (correct and fast under the installed numba):

- Call the kernels as plain functions from your own ``@njit`` kernels. The per-sample
  building blocks that LLVM would otherwise leave as calls (:func:`sampling.trilinear`,
  :func:`sampling.central_gradient`, :func:`transfer.lookup`, :func:`shading.phong`,
  :func:`shading.power`) are declared ``inline="always"``, so numba copies them into the
  caller; the small ones LLVM inlines by itself. The raycaster's earlier note that helpers
  called from ``inline="always"`` functions rendered wrong images under numba 0.68 did not
  reproduce (``tests/test_kernels_calling.py`` keeps the attempt: a shared helper called from
  ``inline="always"`` functions inside a ``prange`` kernel gives the same bits as plain calls).
- Keep a ``prange`` loop down to one call per work item (a band of rows, a ray, a slab), the
  work itself in a plain function compiled with ``error_model="numpy"`` (what numba uses for
  a parallel loop's body: no zero-division checks in the hot loop). numba's parallel passes
  then analyse a one-line loop body instead of the whole marching loop, which is most of a
  large kernel's compile time. Pass the loop index as ``np.int64(q)``: inside the parallel
  loop it is unsigned, and an unsigned index would compile the callee a second time.
- numba's OpenMP layer schedules a ``prange`` loop statically, ``parallel_chunksize``
  included: for work items of uneven cost, or a machine with busy cores, run one iteration
  per thread and let the threads claim items (:mod:`~vrbench.kernels.scheduling`).
- numba's on-disk cache keys a kernel on its own source file only: a kernel that calls (or
  inlines) these building blocks is not recompiled when only ``vrbench.kernels`` changes.
  After upgrading vrbench, clear the cache (``NUMBA_CACHE_DIR`` or the ``__pycache__``
  folders next to your kernels).

For example::

    from numba import njit, prange
    from vrbench.kernels import compositing, sampling, transfer

    @njit(cache=True, error_model="numpy")
    def my_ray(r, data, lut, lo, scale, out):
        ...
        v = sampling.trilinear(data, i0, j0, k0, fx, fy, fz)
        a, sr, sg, sb = transfer.lookup(lut, v, lo, scale)
        cr, cg, cb, ca = compositing.over_front_to_back(cr, cg, cb, ca, sr, sg, sb, a)
        ...

    @njit(cache=True, parallel=True)
    def my_rays(data, lut, lo, scale, out):
        for r in prange(out.shape[0]):
            my_ray(np.int64(r), data, lut, lo, scale, out)
"""

from vrbench.kernels import (  # noqa: F401  (the public modules)
    bounds,
    compositing,
    film,
    geometry,
    occupancy,
    precision,
    sampling,
    scheduling,
    shading,
    transfer,
)

__all__ = ["bounds", "compositing", "film", "geometry", "occupancy", "precision", "sampling",
           "scheduling", "shading", "transfer"]
