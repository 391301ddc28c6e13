"""A tiny translucent sphere-shell scenario (16³) that the run, report and image-folder tests
write beside their small sweeps, and the two-view raycast sweep over it they share."""

SCENARIO = """\
schema_version = 1
name = "test/shell"
[data]
dataset = "sphere_shell"
params = { resolution = 16 }
[classification]
domain = [0.0, 1.0]
opacity = [[0.1, 0.0], [1.0, 0.3]]
color = [[0.0, 0.2, 0.5, 1.0], [1.0, 1.0, 0.8, 0.2]]
"""

REFERENCE = '[reference]\nrenderer = "raycast"\nparams = { step = 0.25 }'


def shell_sweep(name: str, *, magnifications=(1.0,), image_sizes=(16, 24),
                reference: str = REFERENCE) -> str:
    """A sweep of ``shell.toml`` with raycast at steps 1 and 0.5 over two views (one off-axis,
    one on the z axis); ``reference`` is the sweep's reference table (or ``reference = false``)."""
    return f"""\
schema_version = 1
name = "{name}"
scenarios = ["shell.toml"]
magnifications = {list(map(float, magnifications))}
image_sizes = {list(image_sizes)}
repeats = 1
{reference}
[[renderers]]
name = "raycast"
params = {{ step = [1.0, 0.5] }}
[[views]]
name = "a"
direction = [0.835039249301617, 0.538910542058809, -0.110837176902298]
[[views]]
name = "b"
direction = [0.0, 0.0, 1.0]
"""
