"""The paper's domain plugins (the grid world's, the cart-pole's, Behboudian et al.'s
counterexample's signals and potentials): where their ids come from.

The generic core holds no domain and names no environment. Each domain's plugins live beside
its environment, in the distribution's ``envs`` package, where they take the action numbers
and the state layout from the environment itself; the distribution declares them as entry
points of the registries' groups (``potential_advice.signals``, ``potential_advice.potentials``
in its ``pyproject.toml``), exactly as another package declares its plugins
(:mod:`advice.registry`). So ``import advice`` imports no environment, and an id is loaded when
it is first made, as Gymnasium loads its built-in environments.
"""

from __future__ import annotations

from importlib import metadata

__all__ = ["DISTRIBUTION", "declared"]

#: The distribution whose entry points bring the paper's domains.
DISTRIBUTION = "potential-advice"


def declared(group: str) -> dict[str, str]:
    """The ids and entry points (``"module:attr"``) :data:`DISTRIBUTION` declares in ``group``.

    Raises:
        metadata.PackageNotFoundError: The distribution is not installed (run
            ``pip install -e .`` in the source tree, so that its entry points are known).
    """
    eps = metadata.distribution(DISTRIBUTION).entry_points
    return {ep.name: ep.value for ep in eps if ep.group == group}
