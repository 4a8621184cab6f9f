"""The machinery of experiment configurations: typed data, one docstring per field.

Every study's config is a frozen dataclass in its own module (:mod:`experiments.studies`);
this module builds them from plain data (:func:`from_dict`, :func:`load_toml`), checks values
(:func:`check_value`, :func:`check_bounds`, :func:`check_plugin`) and parses values written as
text (:func:`parse_value`, the one parser of the command line, sweeps and tuning spaces).
Fields are documented by the string literal that follows them; :func:`field_docs` reads those
strings so that the CLI's help and the validation messages come from the same place.
"""

from __future__ import annotations

import ast
import dataclasses
import difflib
import functools
import hashlib
import inspect
import json
import math
import textwrap
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

from advice.validation import check_names

__all__ = [
    "ConfigError",
    "ConfigTypeError",
    "SIZE_BOUNDS",
    "check_bounds",
    "check_methods",
    "check_plugin",
    "plugin_params",
    "registered",
    "check_value",
    "config_hash",
    "describe_type",
    "field_docs",
    "from_dict",
    "load_toml",
    "parse_value",
    "read_toml",
]

def _registry(kind: str):
    from advice import combinations, ensemble_rules, methods, potentials, signals

    return {"method": methods, "signal": signals, "potential": potentials,
            "combination rule": combinations, "ensemble rule": ensemble_rules}[kind]


def registered(value, kind: str) -> bool:
    """Whether ``value`` is the id of a registered plugin of ``kind`` (method, signal,
    potential, combination rule, ensemble rule); reads installed packages' entry points only
    for an id not registered in code."""
    return _registered(_registry(kind), value)


def _param_value(text: str):
    """A plugin parameter's value as written: a number, true/false, or text; ``;`` joins a
    list's items."""
    if ";" in text:
        return [_param_value(t) for t in text.split(";")]
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def plugin_params(name: str, items, kinds: tuple[str, ...]) -> dict[str, dict[str, Any]]:
    """``ID:KEY=VALUE`` items (``--method-params pies:phi_epsilon=0.05``) as
    ``{id: {key: value}}``, each id a registered plugin of one of ``kinds`` that accepts its
    parameters (it is made with them once, here).

    Raises:
        ValueError: naming the field and the item: not ``ID:KEY=VALUE``, an unknown id (with
            the closest registered one), or parameters the plugin refuses.
    """
    out: dict[str, dict[str, Any]] = {}
    for item in tuple(items):
        id, sep, rest = str(item).rpartition(":")
        key, eq, text = rest.partition("=")
        if not (isinstance(item, str) and sep and eq and id and key.strip()):
            raise ValueError(f"{name}: bad item {item!r}; write ID:KEY=VALUE (e.g. "
                             "pies:phi_epsilon=0.05; a list's items joined by ';')")
        out.setdefault(id, {})[key.strip()] = _param_value(text)
    for id, params in out.items():
        kind = next((k for k in kinds if registered(id, k)), None)
        if kind is None:
            known = sorted({i for k in kinds for i in _registry(k).ids()})
            close = difflib.get_close_matches(id, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{name}: unknown {' or '.join(kinds)} {id!r}{hint}; registered: "
                             f"{', '.join(known)}")
        try:
            _registry(kind).make(id, **params)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name}: {kind} {id!r} refuses {params!r}: {exc}") from None
    return out


def check_plugin(name: str, value, kind: str) -> str:
    """``value`` as the id of a registered plugin of ``kind`` (method, signal, potential).

    Raises:
        ValueError: naming the field, the unknown id, the closest known and the known ids.
    """
    registry = _registry(kind)
    if not _registered(registry, value):
        known = registry.ids()
        close = difflib.get_close_matches(str(value), known, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"{name}: unknown {kind} {value!r}{hint}; registered: {', '.join(known)}")
    return value


def _registered(registry, value) -> bool:
    """Whether ``value`` is a registered id; installed packages' entry points are read only for
    an id not registered yet (so making a default config imports no plugin)."""
    from advice import RegistryError

    if not isinstance(value, str):
        return False
    if value in registry:
        return True
    try:
        registry.spec(value)
    except RegistryError:
        return False
    return True


def check_methods(name: str, values) -> tuple[str, ...]:
    """``values`` as distinct ids of registered shaping methods, at least one."""
    from advice import methods

    values = tuple(values)
    if values and all(_registered(methods, v) for v in values):
        return check_names(name, values, dict.fromkeys(values), "variant")
    return check_names(name, values, methods.ids(), "variant")


class ConfigError(ValueError):
    """A configuration value or key that is not allowed; the message names the field."""


class ConfigTypeError(ConfigError, TypeError):
    """A configuration value of the wrong type (e.g. text where a number belongs)."""


#: Upper bounds of the size fields of every config, by field name (a field a config does not
#: have is not checked). They are far above any study's needs and stop a mistyped size
#: (``runs = 99999999999999999999``) before it reaches numpy's seeding or an allocation; what a
#: combination of sizes needs is checked against the machine's memory by
#: :func:`experiments.resources.check_memory`.
SIZE_BOUNDS = {
    "runs": 100_000,
    **dict.fromkeys(("episodes", "grid_episodes", "cp_episodes", "warmup_episodes",
                     "measure_episodes", "xi_episodes", "switch_off_after", "cw_episodes",
                     "dk_episodes", "mc_episodes", "pu_episodes"), 10_000_000),
    **dict.fromkeys(("max_steps", "grid_max_steps", "cp_max_steps", "cw_max_steps",
                     "mc_max_steps", "pu_max_steps"), 1_000_000_000),
    "dk_size": 16,  # DoorKey's largest registered room (319,680 states at 8 x 8 already)
    "grm_delay": 10_000,
    **dict.fromkeys(("size", "grid_size", "pu_size"), 10_000),
    "pu_predators": 8,  # the joint loop's most agents
    "bootstrap_reps": 1_000_000,
    "n_agents": 1_024,
    "n_tilings": 1_024,
    "tiles_per_dim": 1_024,
    "hash_size": 2**31 - 1,
    "seed": 2**64 - 1,
}


def check_bounds(config) -> None:
    """Refuse a size field of ``config`` above its :data:`SIZE_BOUNDS` bound.

    Called at the end of every config's ``__post_init__`` (after the type and lower-bound
    checks), so a config that exists is one whose sizes are bounded.

    Raises:
        ConfigError: naming the class, the field, the bound and the value given.
    """
    where = type(config).__name__
    for f in dataclasses.fields(config):
        bound = SIZE_BOUNDS.get(f.name)
        value = getattr(config, f.name)
        if bound is None or isinstance(value, bool) or not isinstance(value, int):
            continue
        if value > bound:
            raise ConfigError(
                f"{where}: {f.name} must be at most {bound}; got {_show(value)} (the bounds "
                "of experiments.config.SIZE_BOUNDS stop a mistyped size before any work)"
            )


def field_docs(cls) -> dict[str, str]:
    """The docstring under each field of dataclass ``cls`` (its module's source parsed once
    for all its classes: the command line asks this of every study's config)."""
    classes = _class_bodies(inspect.getsourcefile(cls))
    body = classes.get(cls.__qualname__)
    if body is None:  # not a top-level class of its file: parse its own source
        body = ast.parse(textwrap.dedent(inspect.getsource(cls))).body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            docs[node.target.id] = nxt.value.value.strip()
    return docs


@functools.cache
def _class_bodies(path: str) -> dict[str, list]:
    """The bodies of the top-level classes of the Python file ``path``, by name."""
    tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    return {node.name: node.body for node in tree.body if isinstance(node, ast.ClassDef)}


def _show(value) -> str:
    """A short repr of a (possibly huge) value for an error message."""
    try:
        text = repr(value)
    except ValueError:  # e.g. an int of more digits than Python converts to text
        text = f"<{type(value).__name__} too large to show>"
    return text if len(text) <= 80 else text[:77] + "..."


def describe_type(hint, items: str = ",") -> str:
    """What a value of type ``hint`` is, for messages (``"an integer"``, ``"numbers joined
    by ','"``); ``items`` is what joins a tuple's items where it is written as text."""
    if get_origin(hint) is tuple:
        args = get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"{_PLURALS.get(args[0], 'pairs x:y')} joined by {items!r}"
        return " and ".join(describe_type(a) for a in args) + " joined by ':'"
    return _SINGULARS.get(hint, str(hint))


_SINGULARS = {bool: "true or false", int: "an integer", float: "a finite number",
              str: "a string"}
_PLURALS = {bool: "true/false values", int: "integers", float: "finite numbers",
            str: "names"}


def parse_value(name: str, hint, text: str, items: str = ","):
    """The value of field ``name`` (type ``hint``) written as ``text``: the one parser of
    values given as text, on the command line (``--field``), in a sweep's grid
    (``--grid field=...``) and a tuning space's choices (``--space field=A,B``).

    Numbers parse as Python reads them; booleans are ``true``/``false`` (also ``yes``/``no``,
    ``1``/``0``); a tuple's items are separated by ``items`` (``,`` on the command line, ``+``
    in a grid, whose values the commas separate), and a tuple of pairs writes each pair as
    ``x:y`` (``cells = 2:2,4:4``). What the value must satisfy beyond its type is the
    config's to check (:func:`from_dict`); values from TOML are typed already and only checked.

    Raises:
        ValueError: naming the field, the text and what is allowed.
    """

    def bad():
        return ValueError(f"{name}: bad value {text!r}; allowed: {describe_type(hint, items)}")

    if not isinstance(text, str):
        raise bad()
    if get_origin(hint) is tuple:
        args = get_args(hint)
        variable = len(args) == 2 and args[1] is Ellipsis
        inner = ":" if items != ":" else ","
        parts = [p.strip() for p in text.split(items)] if text.strip() else []
        if not parts or not all(parts):
            raise bad()
        types = [args[0]] * len(parts) if variable else list(args)
        if len(types) != len(parts):
            raise bad()
        try:
            return tuple(parse_value(name, t, p, inner) for t, p in zip(types, parts,
                                                                       strict=True))
        except ValueError:
            raise bad() from None
    value = text.strip()
    if hint is bool:
        if value.lower() in ("true", "yes", "1"):
            return True
        if value.lower() in ("false", "no", "0"):
            return False
        raise bad()
    if hint is int:
        try:
            return int(value)
        except ValueError:
            raise bad() from None
    if hint is float:
        try:
            number = float(value)
        except ValueError:
            raise bad() from None
        if not math.isfinite(number):
            raise bad()
        return number
    if hint is str:
        if not value:
            raise bad()
        return value
    raise ValueError(f"{name}: fields of type {hint} cannot be given as text")


def check_value(where: str, name: str, hint, value, empty_ok: bool = False):
    """``value`` as field ``name`` of type ``hint`` holds it, or ConfigError naming the field.

    The check of typed values (TOML's, or :func:`parse_value`'s): an int where a float belongs
    becomes a float, a list a tuple; anything of another type is refused. A list field must
    hold at least one value unless ``empty_ok`` (its default is empty).
    """
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigTypeError(f"{where}: {name} must be true or false; got {_show(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigTypeError(f"{where}: {name} must be an integer; got {_show(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigTypeError(f"{where}: {name} must be a number; got {_show(value)}")
        try:
            value = float(value)
        except OverflowError:
            raise ConfigError(
                f"{where}: {name} must be a finite number; got {_show(value)} (too large)"
            ) from None
        if not math.isfinite(value):
            raise ConfigError(f"{where}: {name} must be a finite number; got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigTypeError(f"{where}: {name} must be text; got {_show(value)}")
        return value
    if get_origin(hint) is tuple:
        args = get_args(hint)
        variable = len(args) == 2 and args[1] is Ellipsis
        item = args[0] if variable else None
        kind = (
            {str: "names", float: "numbers", int: "integers"}.get(item, "lists")
            if variable else f"{len(args)} values"
        )
        if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
            raise ConfigTypeError(
                f"{where}: {name} must be a list of {kind}; got {_show(value)}"
            )
        if variable and not value and not empty_ok:
            raise ConfigError(f"{where}: {name} must hold at least one value; got an empty list")
        if not variable and len(value) != len(args):
            raise ConfigError(
                f"{where}: {name} must be a list of {kind}; got {len(value)}: {_show(value)}"
            )
        items = [item] * len(value) if variable else args
        out = tuple(
            check_value(where, f"{name}[{i}]", t, v)
            for i, (t, v) in enumerate(zip(items, value, strict=True))
        )
        if item is str:
            repeated = sorted({v for v in out if out.count(v) > 1})
            if repeated:
                raise ConfigError(
                    f"{where}: {name} must be distinct; repeated: {', '.join(repeated)}"
                )
        return out
    return value


def from_dict(cls, data: dict[str, Any]):
    """Build config ``cls`` from plain data (TOML, JSON, CLI options).

    Every problem ends in a :class:`ConfigError` (a ``ValueError``; :class:`ConfigTypeError`,
    also a ``TypeError``, for values of the wrong type) whose message names the class and the
    field, the value given and what is allowed; unknown keys are named with the closest known.
    A field whose metadata has a ``"table"`` converter also takes a table (TOML's
    ``[field.name]`` tables), which the converter turns into the field's value.
    """
    where = cls.__name__
    if not isinstance(data, Mapping):
        raise ConfigTypeError(
            f"{where}: a config must be a table of field = value; got {_show(data)}"
        )
    names = [f.name for f in dataclasses.fields(cls)]
    for key in data:
        if key not in names:
            close = difflib.get_close_matches(str(key), names, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(
                f"{where}: unknown field {_show(key)}{hint} Known: {', '.join(names)}"
            )
    hints = get_type_hints(cls)
    empty = {f.name for f in dataclasses.fields(cls) if f.default == ()}
    tables = {f.name: f.metadata["table"] for f in dataclasses.fields(cls)
              if "table" in f.metadata}
    values = {key: check_value(where, key, hints[key], _from_table(where, key, tables, value),
                               key in empty)
              for key, value in data.items()}
    try:
        return cls(**values)
    except ConfigError:
        raise
    except TypeError as exc:
        raise ConfigTypeError(f"{where}: {exc}") from exc
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def _from_table(where: str, name: str, tables: Mapping, value):
    """``value`` of field ``name``; a TOML table given for a field whose metadata names a
    ``"table"`` converter (``field(metadata={"table": f})``) becomes ``f(value)``, the value
    the field holds (a table per agent as "AGENT:KEY=VALUE" items, say)."""
    if name not in tables or not isinstance(value, Mapping):
        return value
    try:
        return tables[name](value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def read_toml(path: str | Path, where: str = "config") -> dict:
    """The table of a TOML file; a file that is not valid UTF-8 TOML is a ConfigError naming it.

    Args:
        path: The file.
        where: What reads it, to begin the message with (a config class's name, say).

    Raises:
        ConfigError: The file is not valid TOML, or not UTF-8.
        OSError: The file cannot be opened (its message names it).
    """
    with open(path, "rb") as fh:
        try:
            return tomllib.load(fh)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{where}: {path} is not valid TOML: {exc}") from None


def load_toml(cls, path: str | Path, **overrides):
    """Load config ``cls`` from a TOML file, then apply ``overrides``."""
    data = read_toml(path, cls.__name__)
    data.update({k: v for k, v in overrides.items() if v is not None})
    return from_dict(cls, data)


def config_hash(config, experiment: str | None = None) -> str:
    """A short, stable hash of a config's values, and of the experiment's name if given.

    Result directories hash the experiment with its config (``experiment`` given), so two
    results of one config class (``table-1`` and ``gamma-sweep``) never share a hash, and a
    manifest's hash can be recomputed from what it holds (its ``experiment`` and ``config``).

    Args:
        config: A config dataclass, or its values as a manifest holds them (a dict of plain
            JSON values; tuples as lists hash the same).
        experiment: The experiment's (result's) name; None hashes the config alone (the hash
            of result directories written before the name was covered).

    Returns:
        16 hexadecimal digits of a sha256.
    """
    values = config if isinstance(config, Mapping) else dataclasses.asdict(config)
    data = values if experiment is None else {"experiment": experiment, "config": values}
    payload = json.dumps(data, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]
