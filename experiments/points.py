"""Directories whose records are the points of another result: sweeps and tuning studies.

A sweep (:mod:`experiments.sweep`) and a tuning study (:mod:`experiments.tune`) run another
result at many points of its config, one record per point or trial. The generic reports
(:mod:`experiments.report`) read such a directory through its :class:`PointKind`, found by the
manifest's ``experiment`` (:func:`point_kind`): the result it runs, the fields that make a
point, the configs of its points, its heading and title. The reports so name neither kind.
"""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

from experiments.config import parse_value
from experiments.grids import SWEPT_SUFFIX, grid_points, make_grid, point_columns, point_config

__all__ = ["KINDS", "SWEEP", "TUNE", "PointKind", "paired_points", "point_kind"]


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _fmt_grid(value) -> str:
    if isinstance(value, list):
        return "+".join(map(_fmt_grid, value))
    if isinstance(value, bool):
        return "true" if value else "false"
    return _fmt(value)


class PointKind:
    """How the reports read a directory of another result's points (a manifest's config).

    Attributes:
        experiment: The manifest's ``experiment`` of such directories.
        item: What one point is called in the reports' words ("point", "trial").
    """

    experiment = ""
    item = "point"

    def result(self, config: dict) -> str | None:
        """The name of the result whose points these are."""
        return config.get("result")

    def fields(self, config: dict, path) -> list[str]:
        """The config fields that make a point, in order."""
        raise NotImplementedError

    def groups(self, columns, config: dict, path) -> list[str]:
        """The record columns whose values tell the points apart."""
        return point_columns(columns, self.fields(config, path))

    def configs(self, spec, base, config: dict, frame) -> list:
        """The configs of the points (``frame``: the records, where they say the points)."""
        raise NotImplementedError

    def heading(self, config: dict, value: str, path) -> list[str]:
        """The report's first lines (markdown)."""
        raise NotImplementedError

    def title(self, config: dict) -> str:
        """The figures' name of the directory."""
        raise NotImplementedError


class _Sweep(PointKind):
    experiment = "sweep"
    item = "point"

    def fields(self, config, path):
        return [f for f, _ in self._grid(config, path)]

    def _grid(self, config, path) -> list:
        """The grid as ``[[field, values], ...]``; ValueError if the manifest has none."""
        grid = config.get("grid") if isinstance(config, dict) else None
        if (not isinstance(grid, list) or not grid or not isinstance(config.get("base"), dict)
                or not all(isinstance(g, list) and len(g) == 2 and isinstance(g[0], str)
                           and isinstance(g[1], list) for g in grid)):
            raise ValueError(
                f"{Path(path) / 'manifest.json'} says experiment {self.experiment!r} but its "
                "config has no grid of [field, values] pairs and base configuration, so its "
                "points cannot be told apart; re-run the sweep into a new directory"
            )
        return grid

    def configs(self, spec, base, config, frame):
        grid = make_grid(spec.config, [(f, vs) for f, vs in config["grid"]], spec.name)
        return [point_config(base, point) for point in grid_points(grid)] or [base]

    def heading(self, config, value, path):
        fields = self.fields(config, path)
        return [f"# Sweep of {config['result']} over {', '.join(fields)}: {value} per episode",
                "", "Grid: " + "; ".join(f"{f} = {', '.join(map(_fmt_grid, vs))}"
                                         for f, vs in config["grid"]), "",
                "Base configuration: " + ", ".join(
                    f"{k} = {v}" for k, v in config["base"].items()), ""]

    def title(self, config):
        return f"Sweep of {config.get('result')}"


class _Tune(PointKind):
    experiment = "tune"
    item = "trial"

    def fields(self, config, path):
        return list(dict.fromkeys(f for p in config.get("space", ()) for f in p["fields"]))

    def groups(self, columns, config, path):
        return ["trial", *super().groups(columns, config, path)]  # trials may share values

    def configs(self, spec, base, config, frame):
        fields = self.fields(config, None)
        if frame is None or not fields:
            return [base]
        columns = point_columns(frame.columns, fields)
        if not set(columns) <= set(frame.columns):
            return [base]
        hints = typing.get_type_hints(spec.config)
        configs = [base]
        for row in frame[columns].drop_duplicates().itertuples(index=False, name=None):
            values = {}
            for f, v in zip(fields, row, strict=True):
                v = v.item() if hasattr(v, "item") else v
                values[f] = parse_value(f, hints[f], v, items="+") if isinstance(v, str) and \
                    hints[f] is not str else v
            try:
                configs.append(dataclasses.replace(base, **values))
            except (ValueError, TypeError):
                continue
        return configs

    def heading(self, config, value, path):
        names = [p["name"] for p in config["space"]]
        return [f"# Tuning study of {config['result']} over {', '.join(names)}: {value} per "
                "episode, per trial", ""]

    def title(self, config):
        return f"Tuning of {config.get('result')}"


#: A sweep's directories.
SWEEP = _Sweep()
#: A tuning study's directories.
TUNE = _Tune()
#: Every kind, by its manifests' ``experiment``.
KINDS = {kind.experiment: kind for kind in (SWEEP, TUNE)}


def point_kind(experiment: str | None) -> PointKind | None:
    """The kind of a directory whose manifest says ``experiment``; None: a result's own."""
    return KINDS.get(experiment)


def paired_points(fields) -> bool:
    """Whether the points share their runs' seeds (so tests across them may pair runs)."""
    return not {"seed", "runs"} & {str(f).removesuffix(SWEPT_SUFFIX) for f in fields}
