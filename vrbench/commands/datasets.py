"""``vrbench datasets``: list the registered datasets and their state; ``datasets fetch``.

Listing reads metadata and checks each file dataset in the data directory: ``verified`` (its
SHA-512 matches; digests are cached under the cache directory), ``MISMATCH``, ``present`` (no
checksum registered) or ``missing``. It imports no numba and loads no volume.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from vrbench import config
from vrbench.datasets.errors import DatasetError
from vrbench.datasets.registry import DatasetRegistry, DatasetSpec, default_dataset_registry


def _dims_text(spec: DatasetSpec) -> str:
    if spec.dims is not None:
        return "x".join(str(d) for d in spec.dims)
    if spec.params is not None and "resolution" in spec.params.model_fields:
        return f"n^3 (n={spec.params.model_fields['resolution'].default})"
    return "-"


def _paper_text(spec: DatasetSpec) -> str:
    if spec.in_paper:
        return spec.paper_name or "yes"
    if spec.stand_in_for:
        return f"(stands in for {spec.stand_in_for})"
    return "-"


def describe(spec: DatasetSpec, registry: DatasetRegistry, data_dir=None) -> dict[str, Any]:
    """One dataset as a JSON-friendly dict, with its state in the data directory."""
    from vrbench.plugins import describe_params

    path = registry.locate(spec.name, data_dir) if spec.kind == "file" else None
    return {
        "name": spec.name, "kind": spec.kind, "description": spec.description,
        "dims": list(spec.dims) if spec.dims else None,
        "dtype": spec.dtype if spec.kind == "file" else "float32",
        "endianness": spec.endianness if spec.kind == "file" else None,
        "spacing": list(spec.spacing), "in_paper": spec.in_paper, "paper_name": spec.paper_name,
        "stand_in_for": spec.stand_in_for, "file": spec.file, "sha512": spec.sha512,
        "url": spec.url, "source": spec.source, "notes": spec.notes or None,
        "status": registry.file_status(spec.name, data_dir),
        "path": str(path) if path else None,
        "params": describe_params(spec.params) if spec.params is not None else [],
    }


def format_text(rows: list[dict[str, Any]], folder, problems) -> str:
    """Aligned plain-text table of :func:`describe` rows, with a footer of hints."""
    head = ("NAME", "KIND", "DIMS", "DTYPE", "IN PAPER", "STATUS", "DESCRIPTION")
    table = [head]
    for r in rows:
        spec_dims = "x".join(map(str, r["dims"])) if r["dims"] else r["_dims"]
        status = {"mismatch": "MISMATCH"}.get(r["status"], r["status"])
        table.append((r["name"], r["kind"], spec_dims, r["dtype"] or "-", r["_paper"], status,
                      r["description"]))
    widths = [max(len(row[i]) for row in table) for i in range(len(head) - 1)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row[:-1], widths, strict=True)) + "  " + row[-1]
             for row in table]
    lines.append("")
    lines.append(f"data directory: {folder} (--data-dir or ${config.DATA_DIR_ENV})")
    missing = [r["name"] for r in rows if r["status"] == "missing"]
    if missing:
        lines.append(f"missing: {', '.join(missing)}; `vrbench datasets fetch NAME` downloads one "
                     "(or copy <file>.raw / <file>.raw.gz into the data directory)")
    bad = [r["name"] for r in rows if r["status"] in ("mismatch", "unreadable")]
    if bad:
        lines.append(f"checksum MISMATCH or unreadable: {', '.join(bad)}; delete the file and "
                     "fetch it again")
    lines.append("procedural datasets take params (see `vrbench datasets --json`); file datasets "
                 "are verified (SHA-512) on every load")
    for p in problems:
        lines.append(f"problem: {p}")
    return "\n".join(lines) + "\n"


def list_main(args, registry: DatasetRegistry | None = None) -> int:
    """Print the dataset table (or JSON with ``--json``)."""
    reg = registry if registry is not None else default_dataset_registry()
    data_dir = getattr(args, "data_dir", None)
    rows = [describe(s, reg, data_dir) for s in reg.specs()]
    if getattr(args, "json", False):
        out = {"data_dir": str(config.data_dir(data_dir)), "datasets": rows,
               "problems": [{"name": p.name, "distribution": p.distribution, "error": p.error}
                            for p in reg.problems]}
        sys.stdout.write(json.dumps(out, indent=2) + "\n")
        return 0
    for spec, row in zip(reg.specs(), rows, strict=True):
        row["_dims"] = _dims_text(spec)
        row["_paper"] = _paper_text(spec)
    sys.stdout.write(format_text(rows, config.data_dir(data_dir), reg.problems))
    return 0


def fetch_main(args, registry: DatasetRegistry | None = None) -> int:
    """Download one dataset (``vrbench datasets fetch NAME [--url URL] [--base-url BASE]``)."""
    from vrbench.datasets.fetch import fetch_dataset

    reg = registry if registry is not None else default_dataset_registry()
    tty = sys.stderr.isatty()

    def progress(done: int, total: int | None) -> None:
        if tty:
            of = f" of {total / 1e6:.1f}" if total else ""
            sys.stderr.write(f"\r  {done / 1e6:.1f}{of} MB")

    try:
        res = fetch_dataset(args.name, registry=reg, data_dir=getattr(args, "data_dir", None),
                            url=args.url, base_url=args.base_url, progress=progress)
    except DatasetError as exc:
        if tty:
            sys.stderr.write("\n")
        sys.stderr.write(f"vrbench datasets fetch: error: {exc}\n")
        return 2
    if tty and res.downloaded:
        sys.stderr.write("\n")
    if getattr(args, "json", False):
        sys.stdout.write(json.dumps({"name": res.name, "path": str(res.path), "url": res.url,
                                     "verified": res.verified, "downloaded": res.downloaded,
                                     "bytes": res.nbytes}) + "\n")
    elif res.downloaded:
        check = "SHA-512 verified" if res.verified else "NOT verified (no checksum registered)"
        sys.stdout.write(f"{res.name}: downloaded {res.nbytes} bytes from {res.url} to "
                         f"{res.path} ({check})\n")
    else:
        sys.stdout.write(f"{res.name}: already present and verified at {res.path}\n")
    return 0


def main(args) -> int:
    """Handler of ``vrbench datasets``: list, or ``fetch`` a dataset."""
    if getattr(args, "datasets_command", None) == "fetch":
        return fetch_main(args)
    return list_main(args)
