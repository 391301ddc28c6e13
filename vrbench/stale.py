"""Rows of an earlier run that the sweep no longer resolves to (for ``vrbench run --resume``).

A results row records its renderer's parameters as resolved when it ran, defaults included.
When a plugin's defaults change between the start of a run and its resume, the sweep resolves
to new parameter points: the old rows no longer match any planned case, and a resume that kept
them would mix two configurations of one renderer in one table. Likewise when the renderer's
distribution has another version than the run's manifest recorded. :func:`find_stale_rows`
finds such rows and says, per renderer, what changed; the runner refuses to resume, or with
``rerun_changed`` drops those rows and runs their cases again.

A renderer's code can change with neither (an editable install keeps its version): the
manifest therefore also records, per renderer, a digest of the source it runs
(:func:`renderer_code`, the same closure of modules the reference cache keys on), and a
resume whose digest differs is judged like a version change.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from vrbench.results import RAN_STATUSES


@dataclass
class StaleRows:
    """What :func:`find_stale_rows` found: a mask over the rows and the changes per renderer."""

    mask: pd.Series  #: True for a row to drop (its renderer's configuration changed)
    changes: dict[str, list[str]] = field(default_factory=dict)  #: renderer -> what changed
    ran: int = 0  #: how many of the masked rows had run (``ok`` or ``failed``)

    def __bool__(self) -> bool:
        return bool(self.mask.any())

    def describe(self) -> str:
        """One line per renderer: its changes."""
        return "; ".join(f"{name}: {', '.join(what)}" for name, what in self.changes.items())


def _value_sets(params_json: set[str]) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for p in params_json:
        for k, v in json.loads(p).items():
            out.setdefault(k, set()).add(json.dumps(v, sort_keys=True))
    return out


def _param_changes(old: set[str], new: set[str]) -> list[str]:
    """Which parameters differ between two sets of resolved parameter points."""
    before, now = _value_sets(old), _value_sets(new)
    out = []
    for k in sorted(set(before) | set(now)):
        if k not in now:
            out.append(f"parameter {k} is gone (was {', '.join(sorted(before[k]))})")
        elif k not in before:
            out.append(f"new parameter {k} = {', '.join(sorted(now[k]))}")
        elif before[k] != now[k]:
            was = sorted(before[k] - now[k]) or sorted(before[k])
            is_now = sorted(now[k] - before[k]) or sorted(now[k])
            out.append(f"{k} {', '.join(was)} -> {', '.join(is_now)}")
    return out or ["its resolved parameters differ"]


def _distribution(registry, name: str) -> tuple[str | None, str | None]:
    try:
        record = registry.record(name)
    except Exception:  # not installed, or colliding: planning reports it
        return None, None
    return record.distribution, record.version


def renderer_code(registry, names) -> dict[str, str]:
    """Per renderer of ``names``: a short sha256 of
    :func:`vrbench.reference_cache.renderer_version` (its declared version and the source of
    every module of vrbench and of its own package that its module can load). Renderers that
    cannot be loaded here are left out (planning reports them)."""
    from vrbench.reference_cache import renderer_version

    out = {}
    for name in dict.fromkeys(names):
        try:
            cls = registry.get(name)
            version = renderer_version(cls)
        except Exception:  # not installed, broken or colliding: not judged by code
            continue
        out[str(name)] = hashlib.sha256(version.encode()).hexdigest()[:16]
    return out


def find_stale_rows(rows: pd.DataFrame, plan, previous: dict[str, Any],
                    registry) -> StaleRows:
    """The rows of ``rows`` (an earlier run's table) whose renderer's resolved parameters,
    distribution version or code no longer match what ``plan`` resolves to.

    A row is stale when its renderer is in the plan (and installed here) and either its
    ``params`` are none of the renderer's planned parameter points, or the renderer's
    distribution version differs from the one in ``previous["packages"]`` (the earlier run's
    manifest; rows of a run that recorded none are not judged by version), or its code
    digest (:func:`renderer_code`) differs from ``previous["renderer_code"]`` (likewise).
    """
    mask = pd.Series(False, index=rows.index)
    found = StaleRows(mask)
    if not len(rows):
        return found
    planned: dict[str, set[str]] = {}
    for g in plan.groups:
        if g.unavailable is None:
            planned.setdefault(g.renderer, set()).add(g.params_json)
    packages = previous.get("packages") or {}
    old_code = previous.get("renderer_code") or {}
    code = renderer_code(registry, [n for n in rows["renderer"].unique() if n in old_code])
    for name, sub in rows.groupby("renderer", sort=False):
        if name not in planned:
            continue
        what: list[str] = []
        bad_params = ~sub["params"].astype(str).isin(planned[name])
        if bad_params.any():
            what += _param_changes(set(sub.loc[bad_params, "params"].astype(str)),
                                   planned[name])
        # a changed version or code makes every row of the renderer stale
        dist, version = _distribution(registry, str(name))
        old_version = packages.get(dist) if dist else None
        whole = None
        if dist and dist in packages and old_version != version:
            whole = f"distribution {dist} {old_version} -> {version}"
        elif name in old_code and name in code and old_code[name] != code[name]:
            whole = f"its code changed (source digest {old_code[name]} -> {code[name]})"
        if whole:
            what.append(whole)
        bad = pd.Series(True, index=sub.index) if whole else bad_params
        if bad.any():
            mask.loc[bad[bad].index] = True
            found.changes[str(name)] = what
    found.ran = int(rows.loc[mask, "status"].isin(RAN_STATUSES).sum()) \
        if "status" in rows.columns else int(mask.sum())
    return found
