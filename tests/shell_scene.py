"""A tiny translucent sphere-shell scenario (16³) that the run, report and image-folder tests
write beside their small sweeps."""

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
