"""Start-up: what a user waits for, whole fresh processes timed from the outside, cold and warm.

*Cold* means empty step and numba caches (``ADVICE_CACHE_DIR`` and ``NUMBA_CACHE_DIR`` point
at new empty folders, for both programs): a fresh machine. *Warm* runs the same command again
with those folders as the cold run left them. Timed side by side in one run:

* ``advice reproduce figure-1a`` (4 variants x 50 runs x 100 episodes, its records, tables,
  tests and figure) on its default tier (``ADVICE_JIT=auto``), cold then warm (after waiting
  for the specialised steps the cold run left compiling, detached, for next time), and warm with
  ``ADVICE_JIT=specialised`` (the specialised steps compiled once, then loaded);
* the same learning as a plain one-file numba program with ``cache=True``
  (:mod:`experiments.benchmarks.startup_baseline`), cold then warm;
* a never-seen signal written in a fresh process (the README's ``my/up-v0`` with
  ``dynamic-pb-vf``, 20 runs x 50 episodes on the 20 x 20 grid, the library's own code
  warm): its first ``agent.run``, and the first ``agent.run`` after editing the kernel's body
  in the same session (:mod:`experiments.benchmarks.new_plugin`).

The targets (issue "tiered compilation"): the cold reproduction within 2x the cold plain
program, the warm one within 1.5x the warm plain program, the new signal's first run within
3 s and within 1 s after an edit.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from advice import compile_later

__all__ = ["time_command", "measure_startup", "report", "TARGET_RATIO", "COLD_RATIO",
           "NEW_SIGNAL_SECONDS", "EDITED_SIGNAL_SECONDS"]

TARGET_RATIO = 1.5  #: warm reproduction / warm plain program
COLD_RATIO = 2.0  #: cold reproduction / cold plain program
NEW_SIGNAL_SECONDS = 3.0  #: a never-seen signal's first run
EDITED_SIGNAL_SECONDS = 1.0  #: the first run after editing its kernel


def time_command(argv: list[str], env: dict | None = None) -> float:
    """Wall seconds of one fresh process running ``argv`` (its output discarded).

    Raises:
        RuntimeError: The command failed (its last lines of stderr are in the message).
    """
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed: {done.stderr[-2000:]}")
    return seconds


def _caches(root: Path, name: str, **extra) -> dict:
    """The environment of a process whose step and numba caches are ``root/name``'s."""
    env = dict(os.environ, **extra)
    env["ADVICE_CACHE_DIR"] = str(root / name / "advice")
    env["NUMBA_CACHE_DIR"] = str(root / name / "numba")
    return env


def measure_startup(repeats: int = 3) -> dict:
    """Time the reproduction, the plain program and a new plugin in fresh processes.

    Args:
        repeats: Warm runs of each; the fastest is kept (the machine's other load only ever
            slows a run down).

    Returns:
        Seconds: ``reproduce_cold``, ``compiled_later`` (the wait, after the cold run, for
        the specialised steps it left compiling for next time: :mod:`advice.compile_later`),
        ``reproduce_warm``, ``specialised_warm`` (the warm
        reproduction with ``ADVICE_JIT=specialised``, its steps compiled by a first run),
        ``baseline_cold``, ``baseline_warm``, ``tiny_warm``, ``new_signal``, ``edited_signal``;
        and ``ratio`` (reproduce_warm / baseline_warm), ``cold_ratio`` (reproduce_cold /
        baseline_cold).
    """
    python = sys.executable
    with tempfile.TemporaryDirectory(prefix="advice-startup-") as tmp:
        root = Path(tmp)
        out = root / "out"
        reproduce = [python, "-m", "experiments", "reproduce", "figure-1a", "--quiet"]
        baseline = [python, "-m", "experiments.benchmarks.startup_baseline"]
        tiny = reproduce + ["--runs", "1", "--episodes", "1"]
        lib, plain_env = _caches(root, "library"), _caches(root, "baseline")
        special = _caches(root, "library", ADVICE_JIT="specialised")
        result = {"reproduce_cold": time_command(reproduce + ["--out", str(out / "cold")], lib)}
        began = time.perf_counter()  # what the cold run left compiling for next time
        compile_later.wait(Path(lib["ADVICE_CACHE_DIR"]))
        result["compiled_later"] = time.perf_counter() - began
        result["baseline_cold"] = time_command(baseline, plain_env)
        warm = [time_command(reproduce + ["--out", str(out / f"warm{k}")], lib)
                for k in range(repeats)]
        plain = [time_command(baseline, plain_env) for _ in range(repeats)]
        tinies = [time_command(tiny + ["--out", str(out / f"tiny{k}")], lib)
                  for k in range(repeats)]
        time_command(reproduce + ["--out", str(out / "special0")], special)  # compiles them
        specials = [time_command(reproduce + ["--out", str(out / f"special{k + 1}")], special)
                    for k in range(repeats)]
        plugin = _new_plugin(python, lib)
    result.update(reproduce_warm=min(warm), baseline_warm=min(plain), tiny_warm=min(tinies),
                  specialised_warm=min(specials), **plugin)
    result["ratio"] = result["reproduce_warm"] / result["baseline_warm"]
    result["cold_ratio"] = result["reproduce_cold"] / result["baseline_cold"]
    return result


def _new_plugin(python: str, env: dict) -> dict:
    """``new_signal`` and ``edited_signal`` seconds (:mod:`experiments.benchmarks.new_plugin`)."""
    done = subprocess.run([python, "-m", "experiments.benchmarks.new_plugin"],
                          capture_output=True, text=True, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"the new-plugin benchmark failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def report(result: dict) -> str:
    """The figures of :func:`measure_startup` as lines of text, with the verdicts."""

    def verdict(ok: bool) -> str:
        return "meets" if ok else "misses"

    return "\n".join([
        "Start-up, whole fresh processes (cold: empty step and numba caches; warm: fastest of "
        "the repeats):",
        f"  advice reproduce figure-1a          {result['reproduce_cold']:6.1f} s cold  "
        f"{result['reproduce_warm']:6.1f} s warm",
        f"  then, detached, its specialised steps for next time: {result['compiled_later']:5.1f} s "
        "(advice.compile_later)",
        f"  the same, ADVICE_JIT=specialised                  "
        f"{result['specialised_warm']:6.1f} s warm",
        f"  plain one-file numba, cache=True    {result['baseline_cold']:6.1f} s cold  "
        f"{result['baseline_warm']:6.1f} s warm",
        f"  advice reproduce figure-1a --runs 1 --episodes 1  {result['tiny_warm']:6.1f} s warm",
        f"  a never-seen signal, first agent.run             {result['new_signal']:6.2f} s "
        f"({verdict(result['new_signal'] <= NEW_SIGNAL_SECONDS)} <= {NEW_SIGNAL_SECONDS} s)",
        f"  the same after editing its kernel                {result['edited_signal']:6.2f} s "
        f"({verdict(result['edited_signal'] <= EDITED_SIGNAL_SECONDS)} "
        f"<= {EDITED_SIGNAL_SECONDS} s)",
        f"  cold ratio {result['cold_ratio']:.2f} -> {verdict(result['cold_ratio'] <= COLD_RATIO)}"
        f" the <= {COLD_RATIO}x target; warm ratio {result['ratio']:.2f} -> "
        f"{verdict(result['ratio'] <= TARGET_RATIO)} the <= {TARGET_RATIO}x target.",
    ])
