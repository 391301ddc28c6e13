"""The reference images of one run: cache look-ups, rendering on a miss, preview files.

Each case is compared with the sweep's reference renderer's image of the same camera and
size, from :mod:`vrbench.reference_cache` when present there, else rendered (once per key) and
stored. The reference renderer is prepared once per scenario.

A timing-only plan (``Plan.reference_renderer`` None) has no references:
:meth:`RunReferences.get` raises :class:`ReferencesOff` with the plan's reason before looking
anything up, so the case is timed and its ``reference_error`` says why it has no error
metrics.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from vrbench.case_images import reference_image_stem, write_case_image
from vrbench.reference_cache import (
    REFERENCE_CACHE_VERSION,
    ReferenceCache,
    key_of_inputs,
    reference_key_inputs,
    renderer_version,
)
from vrbench.timing import timed
from vrbench.volume import volume_write_error


class ReferencesOff(RuntimeError):
    """The run is timing-only: it has no reference images (the message says why)."""


class RunReferences:
    """Reference images for the cases of one :class:`vrbench.planning.Plan`."""

    def __init__(self, plan, registry, cache: ReferenceCache, out: Path):
        self.plan, self.registry, self.cache, self.out = plan, registry, cache, out
        self._prepared: dict[Path, tuple[Any, Any]] = {}
        self.rendered = 0

    def get(self, group, volume, vol_id, case, camera) -> tuple[np.ndarray, str]:
        """``(image, cache key)`` of the reference of ``case`` seen by ``camera``.

        Raises whatever stops the reference: :class:`ReferencesOff` in a timing-only run, an
        unknown or broken renderer, one not installed here, a scene beyond its capabilities,
        or an error while rendering.
        """
        if self.plan.reference_renderer is None:
            raise ReferencesOff(getattr(self.plan, "reference_off", None)
                                or "this run has no reference renderer")
        from vrbench.measuring import check_output, colour_gain
        from vrbench.planning import renderer_unavailable, renderer_unsupported

        name, params = self.plan.reference_renderer, self.plan.reference_params
        cls = self.registry.get(name)
        inputs = reference_key_inputs(
            scenario=group.scenario, volume_id=vol_id, camera=camera.describe(),
            width=case.width, height=case.height, renderer=name, params=params,
            renderer_version=renderer_version(cls))
        key = key_of_inputs(inputs)
        hit = self.cache.get(key, shape=(case.height, case.width, 4))
        if hit is not None:
            return hit[0], key
        reason = renderer_unavailable(cls)
        if reason is not None:
            raise RuntimeError(f"reference renderer {name!r} is unavailable: {reason}")
        unsupported = renderer_unsupported(cls, group.scenario, volume.spacing)
        if unsupported:
            raise RuntimeError(f"reference renderer {name!r} cannot render this scene: "
                               + "; ".join(unsupported))
        if group.scenario_file not in self._prepared:
            self._prepared.clear()  # one scenario's preparation at a time
            ref = cls()
            try:
                state = ref.prepare(volume, group.scenario, cls.make_params(params))
            except Exception as exc:
                raise (volume_write_error(exc, name, "prepare") or exc) from exc
            self._prepared[group.scenario_file] = (ref, state)
        ref, prepared = self._prepared[group.scenario_file]
        output, seconds = timed(ref.render, prepared, camera, case.width, case.height)
        image = check_output(output, case.width, case.height, name, colour_gain(group.scenario))
        self.rendered += 1
        info = {"scenario": group.scenario.name, "renderer": name, "params": params,
                "view": case.view, "magnification": case.magnification,
                "width": case.width, "height": case.height, "render_s": seconds,
                "camera": camera.describe(), "cache_version": REFERENCE_CACHE_VERSION}
        self.cache.put(key, image, info, key_inputs=inputs)
        stem = reference_image_stem(group.scenario.name, name, params, case,
                                    named=getattr(self.plan, "reference_named", None))
        write_case_image(self.out, stem, image,
                         dict(info, view_matrix=camera.view_matrix().ravel().tolist(),
                              reference=True), group.scenario.background)
        return image, key
