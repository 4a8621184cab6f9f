"""A tuning study's search space: config fields with a range or choices (``--space``).

See :mod:`experiments.tune` for the syntax. :func:`parse_space` checks every field, range and
choice against the config's types before anything runs; :func:`trial_point` turns Optuna's
parameters of a trial into the ``((field, value), ...)`` point a sweep runs.
"""

from __future__ import annotations

import typing
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from experiments.config import describe_type
from experiments.grids import grid_value, unknown_field

__all__ = ["Param", "describe_param", "parse_space", "trial_point"]


@dataclass(frozen=True)
class Param:
    """One parameter of a search space: a range or choices, and the config fields it sets."""

    name: str
    """Optuna's name of the parameter: the field, ``field[i]`` for an item, ``f1,f2`` for a tie."""
    fields: tuple[str, ...]
    """The config fields it sets."""
    kind: str
    """"float", "int" or "categorical"."""
    low: float | None = None
    """Lower end of a range."""
    high: float | None = None
    """Upper end of a range."""
    log: bool = False
    """Sample the range on a log scale."""
    choices: tuple[str, ...] = ()
    """The choices, as written on the command line (parsed by the field's type)."""
    item: int | None = None
    """The item of a tuple field this parameter sets (None: the whole field)."""

    def distribution(self):
        """The parameter's Optuna distribution."""
        import optuna

        if self.kind == "float":
            return optuna.distributions.FloatDistribution(self.low, self.high, log=self.log)
        if self.kind == "int":
            return optuna.distributions.IntDistribution(int(self.low), int(self.high),
                                                        log=self.log)
        return optuna.distributions.CategoricalDistribution(self.choices)


def _item_type(hint):
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        return args[0] if len(args) == 2 and args[1] is Ellipsis else None
    return None


def _range_kind(field: str, hint) -> str | None:
    """"float" or "int" if ``field`` of type ``hint`` takes a range, else None."""
    base = _item_type(hint) if _item_type(hint) is not None else hint
    if base is bool:
        return None
    return {float: "float", int: "int"}.get(base)


def parse_space(cls, specs: Sequence[str], base=None, result: str | None = None) -> tuple:
    """Parse ``--space`` specs into :class:`Param` s (see the module's docstring).

    Args:
        cls: The config dataclass.
        specs: ``"FIELD=LOW:HIGH[:log]"``, ``"FIELD=A,B"`` or ``"F1,F2=LOW:HIGH"`` each.
        base: The base configuration (for the length of a tuple field given a range).
        result: The result's name, for error messages.

    Raises:
        ValueError: An unknown field (naming the closest), a field given twice, a bad range
            (LOW not below HIGH, log with LOW <= 0, a value not of the field's type) or choice.
    """
    hints = typing.get_type_hints(cls)
    if isinstance(specs, str):
        specs = [specs]
    if not specs:
        raise ValueError("space: give at least one --space FIELD=LOW:HIGH[:log] or "
                         "FIELD=A,B,... (like alpha=0.01:0.5:log)")
    params, seen = [], set()
    for spec in specs:
        left, sep, right = str(spec).partition("=")
        fields = [f.strip().replace("-", "_") for f in left.split(",")]
        if not sep or not all(fields) or not right.strip():
            raise ValueError(f"space: expected FIELD=LOW:HIGH[:log] or FIELD=A,B,... (like "
                             f"alpha=0.01:0.5:log); got {spec!r}")
        for f in fields:
            if f not in hints:
                raise ValueError(str(unknown_field(cls, f, result)).replace("grid:", "space:", 1))
            if f in seen:
                raise ValueError(f"space: field {f!r} is given twice; give it once")
            seen.add(f)
        parts = [p.strip() for p in right.split(":")]
        is_range = len(parts) in (2, 3) and (len(parts) == 2 or parts[2] == "log")
        if is_range:
            params += _range_params(hints, fields, parts, base, spec)
        else:
            choices = [c.strip() for c in right.split(",")]
            if not all(choices):
                raise ValueError(f"space: {left.strip()}: an empty choice in {spec!r}")
            if len(set(choices)) != len(choices):
                raise ValueError(f"space: {left.strip()}: a choice is given twice in {spec!r}")
            for f in fields:
                for c in choices:
                    grid_value(f, hints[f], c)  # raises naming the field and what is allowed
            params.append(Param(name=",".join(fields), fields=tuple(fields),
                                kind="categorical", choices=tuple(choices)))
    return tuple(params)


def _range_params(hints, fields, parts, base, spec) -> list[Param]:
    name = ",".join(fields)
    kinds = {f: _range_kind(f, hints[f]) for f in fields}
    bad = [f for f, k in kinds.items() if k is None]
    if bad:
        raise ValueError(f"space: {bad[0]} takes no range (it is "
                         f"{describe_type(hints[bad[0]], '+')}); give its choices instead, like "
                         f"{bad[0]}=A,B")
    kind = "int" if all(k == "int" for k in kinds.values()) else "float"
    if kind == "float" and "int" in kinds.values():
        raise ValueError(f"space: {name}: a range cannot set integer and float fields at once")
    item_type = int if kind == "int" else float
    try:
        low, high = (grid_value(fields[0], item_type, p) for p in parts[:2])
    except ValueError:
        what = "integers" if kind == "int" else "numbers"
        raise ValueError(f"space: {name}: bad range {':'.join(parts[:2])!r} in {spec!r}; "
                         f"allowed: LOW:HIGH[:log], two {what}") from None
    log = len(parts) == 3
    if not low < high:
        raise ValueError(f"space: {name}: LOW must be below HIGH; got {parts[0]}:{parts[1]}")
    if log and low <= 0:
        raise ValueError(f"space: {name}: a log range needs LOW > 0; got {parts[0]}")
    only = fields[0]
    if len(fields) == 1 and _item_type(hints[only]) is not None:
        length = len(getattr(base, only)) if base is not None else 1
        return [Param(name=f"{only}[{i}]", fields=(only,), kind=kind, low=low, high=high,
                      log=log, item=i) for i in range(length)]
    return [Param(name=name, fields=tuple(fields), kind=kind, low=low, high=high, log=log)]


def trial_point(config_cls, base, space: Sequence[Param], params: dict) -> tuple:
    """The ``((field, value), ...)`` point of a trial's parameters, fields in space order."""
    hints = typing.get_type_hints(config_cls)
    values: dict[str, Any] = {}
    for p in space:
        raw = params[p.name]
        for f in p.fields:
            hint = hints[f]
            if p.kind == "categorical":
                values[f] = grid_value(f, hint, raw)
            elif p.item is not None:
                items = list(values.get(f, getattr(base, f)))
                items[p.item] = grid_value(f, _item_type(hint), raw)
                values[f] = tuple(items)
            elif _item_type(hint) is not None:
                values[f] = tuple(grid_value(f, _item_type(hint), raw)
                                  for _ in getattr(base, f))
            else:
                values[f] = grid_value(f, hint, raw)
    return tuple(values.items())


def _show(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def describe_param(p: Param) -> str:
    where = ",".join(p.fields) if p.item is None else f"item {p.item} of {p.fields[0]}"
    if p.kind == "categorical":
        return f"{p.name} in {{{', '.join(p.choices)}}}"
    scale = " (log)" if p.log else ""
    name = p.name if p.name == where else f"{p.name} ({where})"
    return f"{name} in [{_show(p.low)}, {_show(p.high)}]{scale}"
