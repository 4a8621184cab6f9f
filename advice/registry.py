"""Named plugin registries, shaped like Gymnasium's: ``register``, ``make``, ``spec``, listing.

Each kind of plugin (advice signals, state potentials, shaping methods) has one
:class:`Registry`. A plugin is registered under an id with an entry point (the class or
factory, or a ``"module:attr"`` string imported on first use) and default parameters;
``make(id, **overrides)`` builds it.

Plugins of other installed packages are declared as entry points in the registry's group
(``potential_advice.signals``, ``potential_advice.potentials``, ``potential_advice.methods``)
and found with :func:`importlib.metadata.entry_points`, never when :mod:`advice` is imported:

* an id the registry does not know makes it read the group again (a scan costs about 2 ms, and
  only unknown ids pay it), so a package installed while the process runs is found the first
  time one of its ids is asked for; its module is imported when the plugin is first made;
* :meth:`Registry.ids` (listing) reads the group too and imports each plugin module once, to
  list only what can be made;
* :meth:`Registry.refresh` forgets earlier failures and re-reads the group, after invalidating
  the import system's caches (for a package installed or fixed while the process runs).

A broken plugin (its module raises on import, its attribute is missing or not callable, or its
id is already taken) is reported with its package and entry point, ``name = value``, and the
underlying exception: as a :class:`PluginWarning` when found while listing, in the
:class:`RegistryError` when its id is asked for. The other plugins of the group still load.
"""

from __future__ import annotations

import difflib
import importlib
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from types import MappingProxyType
from typing import Any

from advice.errors import PluginError

__all__ = ["PluginExitError", "PluginSpec", "PluginWarning", "Registry", "RegistryError"]


class RegistryError(KeyError, ValueError):
    """An id that is unknown, registered twice, or whose entry point cannot be loaded."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class PluginExitError(RegistryError, PluginError):
    """A plugin's module raised ``SystemExit`` on import (``sys.exit()``): the plugin is
    broken, its host goes on."""


class PluginWarning(UserWarning):
    """An installed package declares a plugin that cannot be loaded; the others still load."""


@dataclass(frozen=True)
class PluginSpec:
    """What a registry knows of one plugin.

    Attributes:
        id: The plugin's id, e.g. ``"grid/right-down-v0"``.
        entry_point: The class or factory, or ``"module:attr"`` to import on first use.
        kwargs: Default parameters, overridden by those given to ``make``.
        source: Where it came from: ``"builtin"`` or the distribution (package) that declared it.
        group: The entry-point group it was declared in; None if registered in code.
    """

    id: str
    entry_point: Callable[..., Any] | str
    kwargs: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    source: str = "builtin"
    group: str | None = None

    def describe(self) -> str:
        """Where the plugin comes from, for messages: its package and entry point."""
        if self.group is None:
            return f"plugin {self.id!r} ({self.source})"
        return (
            f"plugin {self.id!r} of package {self.source!r}, "
            f"entry point '{self.id} = {self.entry_point}' (group {self.group})"
        )

    def load(self) -> Callable[..., Any]:
        """Resolve the entry point to a callable.

        Raises:
            RegistryError: The module cannot be imported, the attribute is missing or is not
                callable; the message names the plugin, its package and entry point, and the
                underlying exception.
        """
        if callable(self.entry_point):
            return self.entry_point
        module_name, _, attr = str(self.entry_point).partition(":")
        try:
            obj = importlib.import_module(module_name.strip())
            for part in attr.strip().split(".") if attr.strip() else []:
                obj = getattr(obj, part)
        except SystemExit as exc:  # a plugin must not end its host
            raise PluginExitError(
                f"{self.describe()}: its module called sys.exit({exc.code!r}) while being "
                "imported: a plugin must not end the process; fix or uninstall its package"
            ) from None
        except Exception as exc:  # noqa: BLE001 - any import failure is the plugin's
            what = (
                "cannot be loaded"
                if self.group
                else f"cannot load entry point {self.entry_point!r}"
            )
            raise RegistryError(f"{self.describe()}: {what}: {type(exc).__name__}: {exc}") from exc
        if not callable(obj):
            raise RegistryError(
                f"{self.describe()}: entry point {self.entry_point!r} is not callable "
                f"(got {type(obj).__name__}); point it at a class or factory as 'module:attr'"
            )
        return obj


class Registry:
    """A registry of one kind of plugin.

    Args:
        kind: What it holds, for messages (e.g. ``"advice signal"``).
        group: The entry-point group other packages declare plugins in.
    """

    def __init__(self, kind: str, group: str):
        self.kind = kind
        self.group = group
        self._specs: dict[str, PluginSpec] = {}
        self._checked: set[str] = set()  # entry-point plugins that have loaded once
        self._broken: dict[str, str] = {}  # id -> why its entry point cannot be used
        self._exits: set[str] = set()  # ids whose module raised SystemExit on import

    def register(
        self,
        id: str,
        entry_point: Callable[..., Any] | str | None = None,
        *,
        source: str = "builtin",
        **kwargs: Any,
    ):
        """Register a plugin; usable as ``register(id, entry_point, **defaults)`` or a decorator.

        Raises:
            RegistryError: ``id`` is already registered.
        """
        if not isinstance(id, str) or not id:
            raise RegistryError(f"{self.kind} id must be a non-empty string; got {id!r}")

        def add(target):
            if id in self._specs:
                raise RegistryError(
                    f"{self.kind} {id!r} is already registered "
                    f"(by {self._specs[id].source}); pick another id or unregister it first"
                )
            self._specs[id] = PluginSpec(id, target, MappingProxyType(dict(kwargs)), source)
            self._broken.pop(id, None)
            self._exits.discard(id)
            return target

        if entry_point is None:
            return add
        add(entry_point)
        return None

    def unregister(self, id: str) -> None:
        """Remove a plugin (mainly for tests and notebooks)."""
        self._specs.pop(id, None)
        self._checked.discard(id)

    def spec(self, id: str) -> PluginSpec:
        """The spec of ``id``, reading installed packages' entry points again if it is unknown.

        Raises:
            RegistryError: unknown id (the message lists close matches, the known ids and the
                plugins that failed to load), or a plugin whose entry point is broken.
        """
        if id not in self._specs:
            self._scan()
        if id in self._broken:
            raise (PluginExitError if id in self._exits else RegistryError)(self._broken[id])
        if id not in self._specs:
            known = sorted(self._specs)
            close = difflib.get_close_matches(str(id), known, n=3)
            hint = f" Did you mean {', '.join(map(repr, close))}?" if close else ""
            broken = (
                " Plugins that failed to load: "
                + "; ".join(v for _, v in sorted(self._broken.items()))
                if self._broken
                else ""
            )
            raise RegistryError(
                f"unknown {self.kind} {id!r}.{hint} Known: {', '.join(known) or '(none)'}.{broken}"
            )
        return self._specs[id]

    def make(self, id: str, **overrides: Any) -> Any:
        """Build plugin ``id`` with its defaults updated by ``overrides``.

        Raises:
            RegistryError: As :meth:`spec`, or the plugin's entry point cannot be loaded.
            TypeError: The parameters do not fit the plugin's signature.
        """
        spec = self.spec(id)
        factory = self._load(spec)
        params = {**spec.kwargs, **overrides}
        try:
            return factory(**params)
        except TypeError as exc:
            raise TypeError(f"{self.kind} {id!r}: bad parameters {params!r}: {exc}") from exc

    def ids(self) -> list[str]:
        """The ids that can be made, sorted: those registered in code and the loadable plugins
        of installed packages (each plugin module is imported once, here).

        Broken entry points are left out with a :class:`PluginWarning` (see :meth:`broken`).
        """
        self._scan()
        for id in [i for i, s in self._specs.items() if s.group and i not in self._checked]:
            try:
                self._load(self._specs[id])
            except RegistryError as exc:
                warnings.warn(str(exc), PluginWarning, stacklevel=2)
        return sorted(self._specs)

    def broken(self) -> dict[str, str]:
        """The plugins found broken so far: id -> what is wrong (package, entry point, error)."""
        return dict(self._broken)

    def exits(self) -> dict[str, str]:
        """The plugins found so far whose module tried to end the process on import
        (:class:`PluginExitError`): id -> what it did."""
        return {id: self._broken[id] for id in self._exits if id in self._broken}

    def refresh(self) -> None:
        """Read the entry points again from scratch.

        Forgets the entry-point plugins found so far and their failures, invalidates the
        import system's caches (:func:`importlib.invalidate_caches`) and re-reads the group, so
        that a package installed, removed or fixed while the process runs is seen. Plugins
        registered in code are kept; objects made earlier are not touched. A plugin module
        that was already imported is not imported again (Python keeps it in ``sys.modules``):
        after fixing one that imported but lacked its attribute, restart the process or
        ``importlib.reload`` the module.
        """
        for id in [i for i, s in self._specs.items() if s.group is not None]:
            self.unregister(id)
        self._broken.clear()
        self._exits.clear()
        importlib.invalidate_caches()
        self._scan()

    def __contains__(self, id: object) -> bool:
        return id in self._specs

    def __iter__(self) -> Iterator[str]:
        return iter(self.ids())

    def _load(self, spec: PluginSpec) -> Callable[..., Any]:
        """Load ``spec``; an entry-point plugin that fails is unregistered and remembered."""
        try:
            obj = spec.load()
        except RegistryError as exc:
            if spec.group is not None:
                self.unregister(spec.id)
                self._broken[spec.id] = f"{self.kind} {exc}"
                if isinstance(exc, PluginExitError):
                    self._exits.add(spec.id)
                    raise PluginExitError(self._broken[spec.id]) from None
                raise RegistryError(self._broken[spec.id]) from exc.__cause__
            raise
        self._checked.add(spec.id)
        return obj

    def _scan(self) -> None:
        """Register the entry points of ``self.group`` not seen yet."""
        for ep in entry_points(group=self.group):
            if ep.name in self._broken:
                continue
            package = ep.dist.name if ep.dist is not None else "(unknown package)"
            spec = PluginSpec(ep.name, ep.value, MappingProxyType({}), package, self.group)
            known = self._specs.get(ep.name)
            if known is None:
                self._specs[ep.name] = spec
            elif (known.source, known.entry_point) != (package, ep.value):
                key = f"{ep.name} from {package}"
                if key not in self._broken:
                    self._broken[key] = (
                        f"{self.kind} {spec.describe()} is ignored: the id is already "
                        f"registered by {known.source}; rename the entry point"
                    )
                    warnings.warn(self._broken[key], PluginWarning, stacklevel=3)
