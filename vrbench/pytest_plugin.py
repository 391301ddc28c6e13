"""vrbench's pytest plugin: fixtures for testing renderer plugins (entry point ``pytest11``).

pytest loads this module in every run of every project in an environment where vrbench is
installed, so importing it is light: it imports nothing but pytest, and the conformance kit
(:mod:`vrbench.testing`, numpy, pydantic) only when a fixture is used. Disable it with
``pytest -p no:vrbench``.

Fixtures
--------
vrbench_sphere_volume
    The conformance kit's 24^3 :func:`~vrbench.datasets.procedural.sphere_shell` volume.
vrbench_unshaded_scenario, vrbench_shaded_scenario
    Its unshaded scene and the Phong + headlight scene.
vrbench_camera
    A factory ``vrbench_camera(view=(1, 0, 0), volume=None, *, magnification=1.0,
    projection="orthographic", fov_deg=None, up=(0, 0, 1))`` returning a
    :class:`~vrbench.camera.Camera` looking at ``volume`` (default: the sphere volume).
vrbench_check_renderer
    :func:`vrbench.testing.check_renderer`; a renderer whose ``unavailable_reason()`` is not
    ``None`` makes the test skip with that reason instead of failing.
vrbench_check_renderer_properties
    :func:`vrbench.testing.check_renderer_properties` (random scenes and edge cases), skipping
    an unavailable renderer the same way.
vrbench_renderer_name
    A test that takes this argument runs once per installed renderer plugin (built-in and
    third-party), with its name.

Examples
--------
>>> def test_my_renderer(vrbench_check_renderer):  # doctest: +SKIP
...     vrbench_check_renderer("mip")
>>> def test_every_renderer(vrbench_check_renderer_properties, vrbench_renderer_name):
...     vrbench_check_renderer_properties(vrbench_renderer_name, max_examples=10)  # doctest: +SKIP
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def vrbench_sphere_volume():
    """The conformance kit's small sphere-shell volume (shared by the session; do not modify)."""
    from vrbench.testing import sphere_volume

    return sphere_volume()


@pytest.fixture(scope="session")
def vrbench_unshaded_scenario():
    """An unshaded (emission-absorption) scene of the sphere shell with a two-colour TF."""
    from vrbench.testing import unshaded_scenario

    return unshaded_scenario()


@pytest.fixture(scope="session")
def vrbench_shaded_scenario():
    """The same scene with Phong shading and one headlight."""
    from vrbench.testing import shaded_scenario

    return shaded_scenario()


@pytest.fixture
def vrbench_camera(vrbench_sphere_volume):
    """Factory of cameras looking at a volume (default: ``vrbench_sphere_volume``)."""
    from vrbench.testing import make_camera

    def factory(view=(1.0, 0.0, 0.0), volume=None, **kwargs):
        return make_camera(view, volume if volume is not None else vrbench_sphere_volume,
                           **kwargs)

    return factory


@pytest.fixture
def vrbench_check_renderer():
    """:func:`vrbench.testing.check_renderer`, skipping the test when the renderer is
    unavailable here (its ``unavailable_reason()`` says why)."""
    from vrbench.testing import check_renderer

    def check(renderer, **kwargs):
        kwargs.setdefault("allow_unavailable", True)
        report = check_renderer(renderer, **kwargs)
        if report.skipped:
            pytest.skip(f"renderer {report.renderer!r}: {report.skipped}")
        return report

    return check


@pytest.fixture
def vrbench_check_renderer_properties():
    """:func:`vrbench.testing.check_renderer_properties`, skipping the test when the renderer
    is unavailable here (its ``unavailable_reason()`` says why)."""
    from vrbench.testing import check_renderer_properties

    def check(renderer, **kwargs):
        kwargs.setdefault("allow_unavailable", True)
        report = check_renderer_properties(renderer, **kwargs)
        if report.skipped:
            pytest.skip(f"renderer {report.renderer!r}: {report.skipped}")
        return report

    return check


def pytest_generate_tests(metafunc):
    """Parametrise ``vrbench_renderer_name`` over every installed renderer plugin."""
    if "vrbench_renderer_name" in metafunc.fixturenames:
        from vrbench.testing import installed_renderer_names

        names = installed_renderer_names()
        metafunc.parametrize("vrbench_renderer_name", names, ids=names)
