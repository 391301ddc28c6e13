"""Renderer plugin discovery: entry points in the group ``vrbench.renderers``.

Every renderer, built-in or third-party, comes through the same door: an entry point
``name = "package.module:Class"`` in the group :data:`ENTRY_POINT_GROUP`. The registry reads
that metadata only; a renderer's module is imported the first time :meth:`RendererRegistry.get`
asks for it, so listing renderers (``vrbench plugins``) imports no plugin code and no numba.

Discovery never raises: each entry point becomes a :class:`PluginRecord` that carries its
problem (if any) as data, like napari npe2's ``(manifest, distribution, error)`` records.
Problems surface as typed errors only when a renderer is asked for:

* :class:`UnknownRendererError` -- no plugin of that name ("Did you mean ...?").
* :class:`PluginLoadError` -- the plugin's module failed to import, or it is not a proper
  :class:`~vrbench.renderer.Renderer`; the other plugins keep working.
* :class:`PluginCollisionError` -- two distributions claim one name; both are named.
  Identical duplicates from one distribution (as editable installs can produce) are merged.

Examples
--------
>>> from vrbench.plugins import default_renderer_registry
>>> registry = default_renderer_registry()
>>> registry.names()  # doctest: +SKIP
['raycast', 'reference', 'volpack', 'vtk-fixedpoint']
>>> Raycast = registry.get("raycast")  # doctest: +SKIP
"""

from __future__ import annotations

import difflib
import functools
import importlib
import importlib.metadata as md
import os
import traceback
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from vrbench.renderer import Renderer

ENTRY_POINT_GROUP = "vrbench.renderers"
UNKNOWN_DISTRIBUTION = "<unknown distribution>"

__all__ = [
    "ENTRY_POINT_GROUP",
    "PluginCollisionError",
    "PluginError",
    "PluginLoadError",
    "PluginRecord",
    "RendererRegistry",
    "UnknownRendererError",
    "default_renderer_registry",
    "describe_params",
    "discover_entry_points",
]


# -- errors -------------------------------------------------------------------------------------
class PluginError(Exception):
    """Base class of every renderer-plugin problem; the message says what to do."""


class UnknownRendererError(PluginError, LookupError):
    """No installed plugin has the requested renderer name."""

    def __init__(self, name: str, known: Iterable[str]):
        self.name = name
        self.known = sorted(known)
        close = difflib.get_close_matches(name, self.known, n=3, cutoff=0.5)
        parts = [f"no renderer named {name!r}."]
        if close:
            parts.append("Did you mean " + " or ".join(repr(c) for c in close) + "?")
        if self.known:
            parts.append("Installed renderers: " + ", ".join(self.known) + ".")
        else:
            parts.append("No renderer plugins are installed (is vrbench installed, e.g. "
                         "`pip install -e .`?).")
        parts.append("Run `vrbench plugins` to list renderers with their status.")
        super().__init__(" ".join(parts))


class PluginLoadError(PluginError):
    """A plugin's module failed to import, or its object is not a valid renderer class."""

    def __init__(self, record: PluginRecord, problem: str):
        self.record = record
        self.problem = problem
        super().__init__(
            f"renderer plugin {record.name!r} ({record.value}) from distribution "
            f"{record.label} failed to load: {problem}. Fix or reinstall that distribution, or "
            f"uninstall it (`pip uninstall {record.distribution}`); the other renderers keep "
            f"working. `vrbench plugins` shows every plugin's status.")


class PluginCollisionError(PluginError):
    """Two or more distributions register a renderer under the same name."""

    def __init__(self, name: str, records: Iterable[PluginRecord]):
        self.name = name
        self.records = tuple(records)
        claims = "; ".join(f"{r.label} -> {r.value}" for r in self.records)
        dists = sorted({r.distribution for r in self.records})
        super().__init__(
            f"renderer name {name!r} is registered by more than one plugin: {claims}. "
            f"Uninstall all but one of the distributions ("
            + " or ".join(f"`pip uninstall {d}`" for d in dists)
            + f"), or rename the entry point in one distribution's "
            f"[project.entry-points.\"{ENTRY_POINT_GROUP}\"] table.")


# -- records ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PluginRecord:
    """One discovered entry point, read from metadata only (nothing imported).

    Attributes
    ----------
    name : str
        The renderer name (the entry point's name).
    value : str
        Where the class lives, ``"package.module:Class"``.
    distribution : str
        Name of the installed distribution that declares it.
    version : str or None
        That distribution's version.
    error : str or None
        A problem found without importing (a name collision, a malformed value); ``None`` if
        the metadata is fine. Import problems are reported by :meth:`RendererRegistry.get`
        and :meth:`RendererRegistry.describe`.
    """

    name: str
    value: str
    distribution: str = UNKNOWN_DISTRIBUTION
    version: str | None = None
    error: str | None = None

    @property
    def label(self) -> str:
        """``"distribution version"`` for messages."""
        return f"{self.distribution} {self.version}" if self.version else self.distribution

    @property
    def module(self) -> str:
        """The module part of :attr:`value`."""
        return self.value.partition(":")[0].strip()

    @property
    def attr(self) -> str:
        """The attribute part of :attr:`value` (may be dotted)."""
        return self.value.partition(":")[2].strip()


def _record_from_entry_point(ep: Any) -> PluginRecord:
    dist = getattr(ep, "dist", None)
    dist_name, version = UNKNOWN_DISTRIBUTION, None
    if dist is not None:
        try:
            dist_name = dist.metadata["Name"] or getattr(dist, "name", None) or dist_name
            version = dist.version
        except Exception:  # broken METADATA must not break discovery
            pass
    value = str(ep.value).strip()
    error = None
    module, sep, attr = value.partition(":")
    if not sep or not module.strip() or not attr.strip():
        error = (f"entry point value {value!r} is not of the form 'package.module:Class'; fix "
                 f"the [project.entry-points.\"{ENTRY_POINT_GROUP}\"] table of {dist_name}")
    return PluginRecord(name=str(ep.name), value=value, distribution=dist_name, version=version,
                        error=error)


def discover_entry_points(paths: Iterable[str | os.PathLike] | None = None) -> list[Any]:
    """Entry points of the group :data:`ENTRY_POINT_GROUP`.

    Parameters
    ----------
    paths : iterable of path-like, optional
        Search only these folders for ``*.dist-info`` / ``*.egg-info`` metadata (as
        ``sys.path`` entries). Default: the installed environment.

    Returns
    -------
    list of importlib.metadata.EntryPoint
        Unsorted; the registry merges duplicates and detects collisions.
    """
    if paths is None:
        return list(md.entry_points(group=ENTRY_POINT_GROUP))
    eps = []
    for dist in md.distributions(path=[os.fspath(p) for p in paths]):
        eps.extend(ep for ep in dist.entry_points if ep.group == ENTRY_POINT_GROUP)
    return eps


# -- the registry -------------------------------------------------------------------------------
class RendererRegistry:
    """The renderer plugins of one environment, discovered lazily.

    Parameters
    ----------
    entry_points : iterable of importlib.metadata.EntryPoint, optional
        The entry points to use (tests inject their own); default: discover
        :data:`ENTRY_POINT_GROUP` in the installed environment on first use.

    Notes
    -----
    :meth:`names`, :meth:`records` and :meth:`record` read metadata only. :meth:`get` imports a
    plugin's module on first use and caches the class (or the failure).
    """

    def __init__(self, entry_points: Iterable[Any] | None = None):
        self._given = None if entry_points is None else list(entry_points)
        self._by_name: dict[str, list[PluginRecord]] | None = None
        self._classes: dict[str, type[Renderer]] = {}
        self._failures: dict[str, PluginLoadError] = {}

    @classmethod
    def from_paths(cls, paths: Iterable[str | os.PathLike]) -> RendererRegistry:
        """A registry of the distributions whose metadata lies in ``paths`` only."""
        return cls(discover_entry_points(paths))

    # -- metadata ---------------------------------------------------------------------------
    def _index(self) -> dict[str, list[PluginRecord]]:
        if self._by_name is None:
            eps = discover_entry_points() if self._given is None else self._given
            by_name: dict[str, list[PluginRecord]] = {}
            for ep in eps:
                rec = _record_from_entry_point(ep)
                claims = by_name.setdefault(rec.name, [])
                # identical duplicates (same distribution and target) are one plugin
                if not any(c.value == rec.value and c.distribution == rec.distribution
                           for c in claims):
                    claims.append(rec)
            for name, claims in by_name.items():
                if len(claims) > 1:
                    message = str(PluginCollisionError(name, claims))
                    by_name[name] = [PluginRecord(c.name, c.value, c.distribution, c.version,
                                                  message) for c in claims]
            self._by_name = dict(sorted(by_name.items()))
        return self._by_name

    def names(self) -> list[str]:
        """Sorted renderer names, including broken and colliding ones (imports nothing)."""
        return list(self._index())

    def records(self) -> list[PluginRecord]:
        """Every discovered entry point, sorted by name (a collision gives several records)."""
        return [r for claims in self._index().values() for r in claims]

    def record(self, name: str) -> PluginRecord:
        """The single record of ``name``.

        Raises
        ------
        UnknownRendererError
            No plugin has this name.
        PluginCollisionError
            Several distributions claim it.
        """
        claims = self._index().get(name)
        if not claims:
            raise UnknownRendererError(name, self.names())
        if len(claims) > 1:
            raise PluginCollisionError(name, claims)
        return claims[0]

    def __contains__(self, name: object) -> bool:
        return name in self._index()

    def __len__(self) -> int:
        return len(self._index())

    def __repr__(self) -> str:
        return f"RendererRegistry({self.names()!r})"

    # -- loading ----------------------------------------------------------------------------
    def get(self, name: str) -> type[Renderer]:
        """The renderer class registered as ``name``, imported on first use and cached.

        Raises
        ------
        UnknownRendererError
            No plugin has this name; the message suggests close names.
        PluginCollisionError
            Several distributions claim the name.
        PluginLoadError
            The module failed to import, the attribute is missing, it is not a subclass of
            :class:`vrbench.renderer.Renderer`, or its ``name`` differs from the entry point's.
        """
        if name in self._classes:
            return self._classes[name]
        if name in self._failures:
            raise self._failures[name]
        rec = self.record(name)
        try:
            cls = self._load(rec)
        except PluginLoadError as exc:
            self._failures[name] = exc
            raise
        self._classes[name] = cls
        return cls

    @staticmethod
    def _load(rec: PluginRecord) -> type[Renderer]:
        from vrbench.renderer import Renderer

        if rec.error is not None:
            raise PluginLoadError(rec, rec.error)
        try:
            obj: Any = importlib.import_module(rec.module)
        except BaseException as exc:  # noqa: B036 - a plugin may even call sys.exit on import
            if isinstance(exc, KeyboardInterrupt):
                raise
            frames = [f for f in traceback.extract_tb(exc.__traceback__)
                      if not f.filename.startswith("<frozen") and f.filename != __file__
                      and os.path.dirname(f.filename) != os.path.dirname(importlib.__file__)]
            at = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
            raise PluginLoadError(
                rec, f"importing module {rec.module!r} raised "
                f"{type(exc).__name__}: {exc}{at}") from exc
        try:
            for part in rec.attr.split("."):
                obj = getattr(obj, part)
        except AttributeError:
            raise PluginLoadError(
                rec, f"module {rec.module!r} has no attribute {rec.attr!r}") from None
        if not (isinstance(obj, type) and issubclass(obj, Renderer)):
            raise PluginLoadError(
                rec, f"{rec.value} is {obj!r}, not a subclass of vrbench.renderer.Renderer")
        own = getattr(obj, "name", None)
        if own != rec.name:
            raise PluginLoadError(
                rec, f"class {obj.__qualname__} has name = {own!r} but is registered as "
                f"{rec.name!r}; make the class attribute `name` and the entry-point name agree")
        return obj

    def status(self, name: str) -> str:
        """``"ok"``, ``"unavailable"``, ``"broken"`` or ``"collision"`` (never raises for a
        known name; imports the plugin's module)."""
        return self.describe(name)["status"]

    def describe(self, name: str) -> dict[str, Any]:
        """Everything ``vrbench plugins`` shows about one renderer, JSON-friendly.

        Imports the plugin's module (not its kernels). Problems are reported in the result,
        not raised, except for an unknown name.

        Returns
        -------
        dict
            ``name``, ``value``, ``distribution``, ``version``, ``status`` (``"ok"``,
            ``"unavailable"``, ``"broken"`` or ``"collision"``), ``error`` (why broken or
            colliding), ``hint`` (``Renderer.unavailable_reason()`` when unavailable),
            ``summary``, ``traits`` (dict), ``capabilities`` (dict of
            :class:`vrbench.capabilities.Capabilities`), ``params`` (list of ``{name, type, default,
            required, description}``) and ``params_schema`` (the params model's JSON schema,
            defaults included). Fields that need the class are ``None`` when it did not load.

        Raises
        ------
        UnknownRendererError
            No plugin has this name.
        """
        claims = self._index().get(name)
        if not claims:
            raise UnknownRendererError(name, self.names())
        first = claims[0]
        info: dict[str, Any] = {
            "name": name, "value": first.value, "distribution": first.distribution,
            "version": first.version, "status": "ok", "error": None, "hint": None,
            "summary": None, "traits": None, "capabilities": None, "params": None,
            "params_schema": None,
        }
        if len(claims) > 1:
            info.update(status="collision", error=str(PluginCollisionError(name, claims)),
                        claimants=[{"distribution": c.distribution, "version": c.version,
                                    "value": c.value} for c in claims])
            return info
        try:
            cls = self.get(name)
        except PluginLoadError as exc:
            info.update(status="broken", error=str(exc))
            return info
        problems = []
        info["summary"] = str(getattr(cls, "summary", "") or "")
        try:
            info["traits"] = cls.traits.model_dump(mode="json")
        except Exception as exc:
            problems.append(f"traits are not a RendererTraits model ({type(exc).__name__}: {exc})")
        from vrbench.capabilities import Capabilities

        caps = getattr(cls, "capabilities", None)
        if isinstance(caps, Capabilities):
            info["capabilities"] = {k: sorted(v) if isinstance(v, list) else v
                                    for k, v in caps.model_dump(mode="json").items()}
        else:
            problems.append(f"capabilities are not a Capabilities model (got {caps!r})")
        try:
            info["params_schema"] = cls.Params.model_json_schema()
            info["params"] = describe_params(cls.Params)
        except Exception as exc:
            problems.append(f"Params is not a RendererParams model ({type(exc).__name__}: {exc})")
        if problems:
            info.update(status="broken", error=f"renderer plugin {name!r} from {first.label}: "
                        + "; ".join(problems) + ". Fix the renderer class (run "
                        f"vrbench.testing.check_renderer({name!r}) for every contract check).")
            return info
        try:
            reason = cls.unavailable_reason()
        except Exception as exc:  # the contract says it must not raise; report, don't crash
            reason = f"unavailable_reason() raised {type(exc).__name__}: {exc}"
        if reason is not None:
            info.update(status="unavailable", hint=str(reason))
        return info


def describe_params(params_model: type) -> list[dict[str, Any]]:
    """One row per parameter of a pydantic params model: name, type, default, description."""
    from pydantic_core import PydanticUndefined

    rows = []
    schema_props = params_model.model_json_schema().get("properties", {})
    for fname, finfo in params_model.model_fields.items():
        required = finfo.is_required()
        default = None if required or finfo.default is PydanticUndefined else finfo.default
        if not required and finfo.default_factory is not None:
            default = finfo.default_factory()
        prop = schema_props.get(finfo.alias or fname, {})
        typ = prop.get("type")
        if typ is None and "anyOf" in prop:
            typ = " | ".join(str(p.get("type", p.get("const", "?"))) for p in prop["anyOf"])
        if typ is None and "enum" in prop:
            typ = " | ".join(repr(v) for v in prop["enum"])
        rows.append({"name": fname, "type": typ, "default": _jsonable(default),
                     "required": required, "description": finfo.description or ""})
    return rows


def _jsonable(value: Any) -> Any:
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    return str(value)


@functools.lru_cache(maxsize=1)
def default_renderer_registry() -> RendererRegistry:
    """The process-wide registry of the installed environment (created once, on first use)."""
    return RendererRegistry()
