"""``vrbench plugins``: list renderer plugins with their status, traits, capabilities and
parameters.

Imports each plugin's renderer class (a light module) but none of its kernels, so it runs
without importing numba. A broken or colliding plugin is listed with its error and does not
stop the listing; the exit status is 0 unless ``--strict`` asks for 1 on any problem.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from vrbench.plugins import ENTRY_POINT_GROUP, RendererRegistry, default_renderer_registry

TRAIT_LABELS = (
    ("algorithm", "algorithm"),
    ("classification", "classification"),
    ("kernel", "kernel"),
    ("acceleration", "acceleration"),
    ("precision", "precision"),
    ("opacity_weighted", "opacity-weighted"),
    ("reference", "reference"),
)


def collect(registry: RendererRegistry | None = None) -> list[dict[str, Any]]:
    """:meth:`RendererRegistry.describe` of every plugin, sorted by name."""
    registry = registry or default_renderer_registry()
    return [registry.describe(name) for name in registry.names()]


def _trait_text(key: str, value: Any) -> str:
    if key == "classification":
        return f"{value}-classified"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return str(value)


def capability_lines(caps: dict[str, Any]) -> list[str]:
    """One ``name: value`` line per capability (lists comma-separated)."""
    out = []
    for key, value in caps.items():
        if isinstance(value, list | tuple):
            text = ", ".join(str(v) for v in value)
        elif value is None:
            text = "any number" if key == "max_lights" else "-"
        elif isinstance(value, bool):
            text = "yes" if value else "no"
        else:
            text = str(value)
        out.append(f"{key.replace('_', ' ') + ':':22}{text}")
    return out


def format_text(plugins: list[dict[str, Any]]) -> str:
    """Human-readable listing of :func:`collect`'s result."""
    if not plugins:
        return (f"No renderer plugins found in the entry-point group {ENTRY_POINT_GROUP!r}. "
                "Install vrbench (`pip install -e .`) or a plugin distribution.\n")
    lines = []
    for p in plugins:
        version = f" {p['version']}" if p.get("version") else ""
        lines.append(f"{p['name']}  [{p['status']}]  {p['distribution']}{version}  ({p['value']})")
        if p.get("summary"):
            lines.append(f"    {p['summary']}")
        if p["status"] == "collision":
            for c in p.get("claimants", []):
                v = f" {c['version']}" if c.get("version") else ""
                lines.append(f"    claimed by {c['distribution']}{v}: {c['value']}")
        if p.get("error"):
            lines.append(f"    error: {p['error']}")
        if p.get("hint"):
            lines.append(f"    unavailable: {p['hint']}")
        traits = p.get("traits")
        if traits:
            lines.append("    traits:")
            for key, label in TRAIT_LABELS:
                if key in traits:
                    lines.append(f"      {label + ':':18}{_trait_text(key, traits[key])}")
        caps = p.get("capabilities")
        if caps:
            lines.append("    capabilities:")
            lines.extend(f"      {line}" for line in capability_lines(caps))
        params = p.get("params")
        if params is not None:
            if not params:
                lines.append("    params: (none)")
            else:
                lines.append("    params:")
                for row in params:
                    default = "(required)" if row["required"] else f"= {row['default']!r}"
                    typ = f" [{row['type']}]" if row.get("type") else ""
                    desc = f"  {row['description']}" if row.get("description") else ""
                    lines.append(f"      {row['name']} {default}{typ}{desc}")
        lines.append("")
    counts: dict[str, int] = {}
    for p in plugins:
        counts[p["status"]] = counts.get(p["status"], 0) + 1
    lines.append(f"{len(plugins)} renderer plugin(s): "
                 + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
    return "\n".join(lines) + "\n"


def main(args) -> int:
    """Handler of ``vrbench plugins [--json] [--strict]``."""
    plugins = collect()
    if getattr(args, "json", False):
        json.dump({"group": ENTRY_POINT_GROUP, "plugins": plugins}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(format_text(plugins))
    problems = [p for p in plugins if p["status"] in ("broken", "collision")]
    if problems and getattr(args, "strict", False):
        print(f"vrbench plugins --strict: {len(problems)} plugin(s) broken or colliding: "
              + ", ".join(p["name"] for p in problems), file=sys.stderr)
        return 1
    return 0
