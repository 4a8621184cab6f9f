"""The command line: ``advice reproduce``, ``run``, ``sweep``, ``tune``, ``report``, ``plot``,
``list``, ``benchmark``.

The commands' options are :mod:`experiments.cli_options`'s."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path

from experiments.cli_options import (
    aggregate_options,
    fraction,
    positive_int,
    result_options,
    where_options,
)

__all__ = ["main"]


def _import_commands() -> None:
    """Import what the commands need (the studies, numba, pandas: about 2 s), called inside
    :func:`main`'s handling of Ctrl-C: this module itself imports only the standard library."""
    global FORMATS, RESULTS, from_dict, load_toml, read_toml, result_spec, run_result
    from experiments.config import from_dict, load_toml, read_toml
    from experiments.plots import FORMATS
    from experiments.results import RESULTS, result_spec, run_result


def _config_from_args(args):
    """The config of ``args.result``: its TOML (``--config`` or the shipped one), then options."""
    spec = result_spec(args.result)
    overrides = {f.name: getattr(args, f.name, None) for f in dataclasses.fields(spec.config)}
    preset = getattr(args, "preset", None)
    if preset is not None and args.config:
        raise ValueError(f"preset: give --preset or --config, not both (got --preset "
                         f"{preset} and --config {args.config})")
    path = args.config or spec.config_path(preset)
    return load_toml(spec.config, path, **overrides)


def _where(args) -> dict:
    """``workers``, ``backend`` and ``address`` as given (unset ones left out)."""
    out = {"backend": args.backend, "address": args.address}
    if getattr(args, "workers", None) is not None:
        out["workers"] = args.workers
    return out


def _reproduce(args) -> int:
    config = _config_from_args(args)
    out = args.out or f"results/{args.result}"
    run_result(args.result, config, out=out, progress=None if not args.quiet else False,
               **_where(args))
    _print_outputs(Path(out))
    return 0


def _print_outputs(out: Path) -> None:
    """Print the run's markdown summary, and list the files it wrote."""
    summary = next((out / n for n in ("summary.md", "sensitivity.md", "tune.md", "report.md")
                    if (out / n).exists()), None)
    if summary is not None:
        print(summary.read_text())
    written = sorted(p.name for p in out.iterdir() if p.is_file() and p.name != "manifest.json")
    print(f"Results written to {out}/ ({', '.join(written)}; records in records/).")


def _sweep(args) -> int:
    from experiments.sweep import run_sweep

    if not args.grid:
        raise ValueError("sweep: give at least one --grid FIELD=V1,V2,... (like gamma=0.4,0.8)")
    out = args.out or f"results/sweep-{args.result}"
    run_sweep(args.result, list(args.grid), base=_config_from_args(args), out=out,
              progress=None if not args.quiet else False, **_where(args))
    _print_outputs(Path(out))
    return 0


def _tune(args) -> int:
    from experiments.tune import tune

    if not args.space:
        raise ValueError("tune: give at least one --space FIELD=LOW:HIGH[:log] or FIELD=A,B,... "
                         "(like alpha=0.01:0.5:log)")
    if not args.objective:
        raise ValueError("tune: give --objective, like overall:dynamic-pb-vf, "
                         "gap:final:dynamic-pb-vf,base or margin:overall:dynamic-pb-vf")
    out = args.out or f"results/tune-{args.result}"
    tune(args.result, list(args.space), args.objective, args.trials,
         base=_config_from_args(args), out=out, direction=args.direction, value=args.value,
         confirm_runs=args.confirm_runs, confirm_seed=args.confirm_seed,
         sampler_seed=args.sampler_seed, progress=None if not args.quiet else False,
         **_where(args))
    _print_outputs(Path(out))
    return 0


def _run(args) -> int:
    """Run a TOML file: its ``result`` key names the result; a ``[grid]`` table makes a sweep."""
    from experiments.sweep import run_sweep

    path = Path(args.file)
    if not path.is_file():
        raise ValueError(f"run: no such config file {str(path)!r}")
    data = read_toml(path, "run")
    result = data.pop("result", None)
    if args.result and result and args.result != result:
        raise ValueError(f"run: {path.name} names result {result!r} but --result is "
                         f"{args.result!r}; give one")
    result = args.result or result
    if not result:
        raise ValueError(f"run: {path.name} names no result; add a top-level line like "
                         f"result = \"table-1\" or pass --result (known: {', '.join(RESULTS)})")
    cls = result_spec(result).config
    grid = data.pop("grid", None)
    if grid is not None and not isinstance(grid, dict):
        raise ValueError(f"run: grid must be a table of field = [values]; got {grid!r}")
    config = from_dict(cls, data)  # as reproduce --config: fields not given take defaults
    out = args.out or f"results/{path.stem}"
    progress = None if not args.quiet else False
    if grid is not None:
        run_sweep(result, grid, base=config, out=out, progress=progress, **_where(args))
        print((Path(out) / "report.md").read_text())
    else:
        run_result(result, config, out=out, progress=progress, **_where(args))
        summary = Path(out) / "summary.md"
        if summary.exists():
            print(summary.read_text())
    print(f"Results written to {out}/.")
    return 0


def _on_invalid(args) -> str:
    return "skip" if args.skip_invalid else "raise"


def _variants(args) -> list[str] | None:
    """``--variants A,B,...`` as a list of ids (None: every variant)."""
    if args.variants is None:
        return None
    return [v.strip() for v in args.variants.split(",") if v.strip()]


def _report(args) -> int:
    from experiments.report import report_results

    print(report_results(args.directory, out=args.out, value=args.value, score=args.score,
                         better=args.better, reps=args.reps, on_invalid=_on_invalid(args),
                         variants=_variants(args)))
    print(f"Report written to {args.out or args.directory}/ (report.md, report.tex, report.csv, "
          "report-tests.csv, report-aggregates.csv, report-improvement.csv, "
          "report-effects.csv, report-profiles.csv).")
    return 0


def _plot(args) -> int:
    from experiments.report import plot_results

    for path in plot_results(args.directory, out=args.out, value=args.value, logy=args.logy,
                             score=args.score, better=args.better, reps=args.reps,
                             on_invalid=_on_invalid(args), smooth=args.smooth,
                             confidence=args.confidence, fmt=args.format,
                             variants=_variants(args)):
        print(f"Figure written to {path}")
    return 0


def _list(args) -> int:
    import warnings

    from advice import combinations, ensemble_rules, learners, methods, potentials, signals

    registries = (signals, potentials, methods, combinations, ensemble_rules, learners)
    for registry in registries:
        print(f"{registry.kind}s:")
        with warnings.catch_warnings(record=True) as found:
            warnings.simplefilter("always")
            ids = registry.ids()
        ended = set(registry.exits().values())  # each gets the error line below instead
        for w in found:
            if str(w.message) not in ended:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        for id in ids:
            print(f"  {id:22s} {_plugin_line(registry, id)}")
    print("results:")
    for name in RESULTS:
        print(f"  {name}")
    exits = [text for registry in registries for text in registry.exits().values()]
    if exits:  # the others are listed above; these would have ended the host
        for text in exits:
            print(f"advice: error: {_one_line(text)}", file=sys.stderr)
        return 2
    return 0


def _first_line(obj) -> str:
    return ((getattr(obj, "__doc__", None) or "").strip().split("\n") or [""])[0].strip()


def _plugin_line(registry, id: str) -> str:
    """What ``advice list`` says of a plugin: its description; else the first line of its
    factory's or class's docstring, or of its kernel's; else its label."""
    from advice import CombinationRule, EnsembleRule, ShapingMethod

    factory = registry.spec(id).load()
    try:
        made = registry.make(id)
    except Exception:  # a plugin that needs parameters: its factory's words alone
        made = None
    protocol = (CombinationRule, EnsembleRule, ShapingMethod)
    candidates = [getattr(made, "description", None), getattr(factory, "description", None)]
    if not isinstance(factory, type) or not issubclass(factory, protocol):
        candidates.append(_first_line(factory))
    if made is not None and not isinstance(made, protocol):
        candidates.append(_first_line(type(made)))
    for kernel in ("select", "shaping", "kernel"):
        candidates.append(_first_line(getattr(made, kernel, None)))
    candidates.append(getattr(made, "label", None))
    return next((c for c in candidates if isinstance(c, str) and c.strip()), "")


def _cache(args) -> int:
    from advice import compile_later, module_cache

    if args.action == "clear":
        removed = module_cache.clear()
        print(f"removed {removed} files from {module_cache.cache_dir()}")
        return 0
    info = module_cache.info()
    tiers = info["tiers"]
    print(f"step cache: {info['folder']}")
    print(f"{tiers['generic']} generic step{'s' * (tiers['generic'] != 1)}, "
          f"{tiers['kernel']} kernel{'s' * (tiers['kernel'] != 1)} for it, "
          f"{tiers['specialised']} specialised step{'s' * (tiers['specialised'] != 1)}; "
          f"{info['checks']} plugin probes passed; {info['files']} files, "
          f"{info['bytes'] / 1e6:.1f} MB")
    later = len(compile_later.pending())
    if later:
        print(f"{later} job file{'s' * (later != 1)} of specialised steps compiling for next "
              "time, in the background (advice.compile_later)")
    if info["numba_cache_dir"]:
        print(f"(NUMBA_CACHE_DIR={info['numba_cache_dir']}: numba's files are kept there)")
    for step in info["steps"]:
        print(f"  [{step['tier']}] {step['name']}  {step['compiled']} compiled files, "
              f"{step['bytes'] / 1e3:.0f} kB")
        for advisor in step["advisors"]:
            print(f"      {advisor}")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``advice`` command.

    Every error of the library is one line on standard error and exit 2; Ctrl-C, wherever it
    lands from the first import on, is one line and exit 130.
    """
    try:
        _import_commands()
        return _main(sys.argv[1:] if argv is None else list(argv))
    except KeyboardInterrupt:
        print("advice: interrupted; the records finished so far are kept (re-run the same "
              "command to resume)", file=sys.stderr)
        return 130


def _main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="advice",
        description="Potential-based advice (Harutyunyan et al. 2015): reproduce, run, sweep, "
        "tune, report, plot, list, cache, benchmark.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="reproduce a result of the paper")
    rep_sub = rep.add_subparsers(dest="result", required=True)
    for name, spec in RESULTS.items():
        p = rep_sub.add_parser(name, help=f"{spec.description} (config {spec.toml})")
        result_options(p, name, spec.config, f"results/{name}", "a TOML config file",
                        workers=spec.takes("workers"))
    rep.set_defaults(func=_reproduce)
    swp = sub.add_parser("sweep", help="sweep a result over a grid of config values")
    swp_sub = swp.add_subparsers(dest="result", required=True)
    for name, spec in RESULTS.items():
        p = swp_sub.add_parser(
            name, help=f"sweep {name} (config {spec.toml})",
            description=f"Sweep {name} over the Cartesian product of --grid values; the other "
            "options set the base configuration every point starts from.",
        )
        p.add_argument("--grid", action="append", metavar="FIELD=V1,V2,...", default=[],
                       help="a config field and its values (repeat for more fields; a tuple "
                       "value joins its items with '+', e.g. variants=base+static-pb,pies)")
        result_options(p, name, spec.config, f"results/sweep-{name}",
                        "the base TOML config file")
    swp.set_defaults(func=_sweep)
    tun = sub.add_parser("tune", help="tune config fields of a result with Optuna (resumable)")
    tun_sub = tun.add_subparsers(dest="result", required=True)
    for name, spec in RESULTS.items():
        p = tun_sub.add_parser(
            name, help=f"tune {name} (config {spec.toml})",
            description=f"Tune {name} with Optuna (TPE): each trial one record in the result "
            "directory, a killed study resumes; the best trial is confirmed on fresh seeds. The "
            "other options set the base configuration every trial starts from.",
        )
        p.add_argument("--space", action="append", metavar="FIELD=LOW:HIGH[:log]", default=[],
                       help="a field and its range (add :log for a log scale) or choices "
                       "FIELD=A,B,...; F1,F2=LOW:HIGH ties fields to one parameter (repeat)")
        p.add_argument("--objective", metavar="SPEC",
                       help="WINDOW:VARIANT (mean over runs of each run's mean over overall, "
                       "final, first-N or last-N episodes), gap:WINDOW:A,B (A minus B) or "
                       "margin:WINDOW:A (A minus the best other variant, worst group)")
        p.add_argument("--trials", type=int, default=20,
                       help="finished trials wanted in all (default 20; a resumed study runs "
                       "the rest)")
        p.add_argument("--direction", choices=["maximize", "minimize"], default=None,
                       help="default: maximize steps on the cart-pole, minimize on the grid")
        p.add_argument("--value", default="steps", help="the measure (default steps)")
        p.add_argument("--confirm-runs", type=int, default=50,
                       help="runs of the best trial's confirmation on fresh seeds (default 50; "
                       "0: none)")
        p.add_argument("--confirm-seed", type=int, default=None,
                       help="root seed of the confirmation (default: the base seed + 1)")
        p.add_argument("--sampler-seed", type=int, default=0, help="seed of the TPE sampler")
        result_options(p, name, spec.config, f"results/tune-{name}",
                        "the base TOML config file", quiet="no progress output")
    tun.set_defaults(func=_tune)
    run = sub.add_parser(
        "run", help="run a TOML config file (its result = \"...\" key names the result; a "
        "[grid] table of field = [values] makes it a sweep)",
    )
    run.add_argument("file", help="the TOML file")
    run.add_argument("--result", choices=list(RESULTS), default=None,
                     help="the result, if the file has no result key")
    run.add_argument("--out", help="output directory (default results/<file name>)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    where_options(run)
    run.set_defaults(func=_run)
    for command, func, what in (
        ("report", _report, "tables (markdown, LaTeX, CSV) with the statistical tests and "
         "aggregates (IQM, bootstrap intervals, probability of improvement, effect sizes)"),
        ("plot", _plot, "figures, PNG, PDF or SVG (learning curves; points compared; "
         "performance profiles, probability of improvement, per-run distribution)"),
    ):
        p = sub.add_parser(command, help=f"{what} from a result directory (any experiment's)")
        p.add_argument("directory", help="a result directory (holds manifest.json, records/)")
        p.add_argument("--out", help="where to write (default: the directory itself)")
        p.add_argument("--value", default="steps",
                       help="the measure: steps (default), return or shaping")
        p.add_argument("--skip-invalid", action="store_true",
                       help="leave out, with a warning, records that do not verify, are not "
                       "the directory's or are missing (default: refuse the directory)")
        p.add_argument("--variants", default=None, metavar="A,B,...",
                       help="only these variants, by the ids the records name them with "
                       "(default: all)")
        if command == "plot":
            p.add_argument("--logy", action="store_true", help="logarithmic value axes")
            p.add_argument("--smooth", type=positive_int("smooth"), default=10,
                           metavar="EPISODES",
                           help="running mean of each run's curve over this many episodes "
                           "(default 10, as the paper's Figure 1; 1: none)")
            p.add_argument("--confidence", type=fraction("confidence"), default=0.95,
                           metavar="LEVEL",
                           help="confidence level of the curves' bands and the intervals, in "
                           "(0, 1) (default 0.95)")
            p.add_argument("--format", choices=FORMATS, default="png",
                           help="the figures' file format (default png)")
        aggregate_options(p)
        p.set_defaults(func=func)
    lst = sub.add_parser("list", help="list the registered signals, potentials, methods, "
                         "combination rules and ensemble rules")
    lst.set_defaults(func=_list)
    cache = sub.add_parser(
        "cache", help="show (info) or empty (clear) the on-disk cache of compiled steps "
        "(ADVICE_CACHE_DIR moves it)",
    )
    cache.add_argument("action", choices=("info", "clear"))
    cache.set_defaults(func=_cache)
    sub.add_parser(
        "benchmark", add_help=False,
        help="agent-steps/s of the library vs a plain Python baseline (options: "
        "advice benchmark --help)",
    )
    try:
        from experiments.resources import check_environment

        check_environment()  # a bad ADVICE_THREADS is one line naming it, before any work
        if argv[:1] == ["benchmark"]:  # its options are the benchmark's own
            from experiments.benchmarks.cli import main as bench_main

            return bench_main(argv[1:]) or 0
        args = parser.parse_args(argv)
        if getattr(args, "wait", None) is not None:
            os.environ["ADVICE_LOCK_WAIT"] = str(args.wait)
            check_environment()
        return args.func(args)
    except MemoryError as exc:
        from experiments.resources import InsufficientMemoryError

        if isinstance(exc, InsufficientMemoryError):  # refused before any work: says why
            print(f"advice: error: {_one_line(exc)}", file=sys.stderr)
        else:
            print(f"advice: error: out of memory ({_one_line(exc)}); try fewer runs, "
                  "episodes or workers", file=sys.stderr)
        return 2
    except (ValueError, TypeError, RuntimeError, ImportError, OSError, OverflowError) as exc:
        print(f"advice: error: {_one_line(exc)}", file=sys.stderr)
        return 2


def _one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (its type's name if it has none)."""
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
