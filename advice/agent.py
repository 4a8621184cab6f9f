"""The learning agent: a batch of independent ε-greedy learners with advisors.

A :class:`SarsaAgent` is the one step's (:mod:`advice.step`) single member: one Q, learnt
with its learner (Sarsa(λ) by default), on the combined shaping of all its advisors. An
:class:`advice.EnsembleAgent` is the same agent with one member per advisor (:class:`Layout`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numba
import numpy as np
from numba.core.dispatcher import Dispatcher

from advice import generic_step, kernels, python_loop, step_cache, tiers
from advice.advisor import Advisor
from advice.batch_inputs import action_batch, flag_batch, reward_batch, state_batch
from advice.combinations import CombinationRule, combinations
from advice.errors import PluginError
from advice.features import FeatureKernel
from advice.learners import Learner, learners
from advice.plugin_checks import check_kernel, check_method, check_output, plugin_params
from advice.progress import progress_bar
from advice.protocol import AdvisorTable, Constants, MemberTable, Traces
from advice.rng import seed_streams
from advice.schedules import StepSize
from advice.step import Tables, own_greedy
from advice.step_cache import LearnerSlot, Slot, specialised_step
from advice.validation import (
    check_choice,
    check_int,
    check_number,
    threads_from_environment,
)
from advice.weights import Weight, as_weight, weight_at

__all__ = ["SarsaAgent", "EpisodeLog", "PluginError", "Layout", "learner_of"]


@dataclass(frozen=True)
class Layout:
    """How an agent's advisors are shared among its members (:class:`advice.protocol.
    MemberTable`): member m learns with ``learners[m]`` on the shaping of its advisors
    ``first[m]`` .. ``first[m + 1] - 1``, and ``select`` (an ensemble rule's kernel, with its
    float64 ``select_params``) chooses the action from the members' values.

    Attributes:
        first: M + 1 advisor indices, from 0 to the number of advisors.
        learners: One :class:`advice.learners.Learner` per member.
        select: The rule's kernel ``select(qs, q, idx, params, rng, scratch, share)``.
        select_params: Its parameters.
        member_counts: Count each member's opinions, followed choices and votes.
    """

    first: tuple
    learners: tuple
    select: object = own_greedy
    select_params: np.ndarray = field(default_factory=lambda: np.zeros(0))
    member_counts: bool = False

    @classmethod
    def single(cls, n_advisors: int, learner: Learner) -> Layout:
        """One member over all ``n_advisors`` advisors, acting greedily on its own values."""
        return cls(first=(0, n_advisors), learners=(learner,))


def learner_of(learner) -> Learner:
    """The :class:`advice.learners.Learner` named by ``learner`` (an id or a Learner).

    Raises:
        TypeError: ``learner`` is neither.
        advice.registry.RegistryError: an unknown id (the known ones listed).
    """
    if isinstance(learner, str):
        return learners.make(learner)
    if isinstance(learner, Learner):
        return learner
    raise TypeError(
        f"learner must be a learner id ({', '.join(learners.ids())}) or a Learner; got "
        f"{learner!r}"
    )


@dataclass
class EpisodeLog:
    """What each run did in each episode.

    Attributes:
        steps: Episode lengths, (runs, episodes) int64.
        returns: Undiscounted environment returns, (runs, episodes).
        shaping: Summed shaping reward w_i(e) F_i of each advisor, (runs, episodes, advisors).
        advisor_names: Names of the advisors, in the order of ``shaping``'s last axis.
        opinions: With the agent's ``diagnostics``: per advisor, the steps of the episode at
            which its bias preferred some actions over others, (runs, episodes, advisors);
            None without.
        followed: Of those steps, the ones at which the action taken was one it preferred
            most (same shape); None without diagnostics.
    """

    steps: np.ndarray
    returns: np.ndarray
    shaping: np.ndarray
    advisor_names: list[str] = field(default_factory=list)
    opinions: np.ndarray | None = None
    followed: np.ndarray | None = None

    def followed_share(self) -> np.ndarray | None:
        """followed / opinions per run, episode and advisor (NaN where it had no opinion)."""
        if self.opinions is None:
            return None
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.opinions > 0, self.followed / self.opinions, np.nan)

    def to_frame(self, per_advisor: bool | None = None, **labels):
        """A tidy pandas DataFrame: one row per run × episode, ``labels`` as constant columns.

        Columns ``run``, ``episode``, ``steps``, ``return``, ``shaping`` (summed over the
        advisors) and, per advisor, ``shaping/<name>`` (its shaping) and, with diagnostics,
        ``followed/<name>`` (the share of its opinions the agent followed, NaN without one).

        Args:
            per_advisor: Add the per-advisor columns. Default: when there are two advisors or
                more, or diagnostics (with one advisor ``shaping/<name>`` is ``shaping``).
            **labels: Constant columns put first (e.g. ``variant="dynamic"``).
        """
        import pandas as pd

        runs, episodes = self.steps.shape
        frame = pd.DataFrame(
            {
                "run": np.repeat(np.arange(runs), episodes),
                "episode": np.tile(np.arange(episodes), runs),
                "steps": self.steps.ravel(),
                "return": self.returns.ravel(),
                "shaping": self.shaping.sum(axis=2).ravel(),
            }
        )
        if per_advisor is None:
            per_advisor = self.shaping.shape[2] > 1 or self.opinions is not None
        if per_advisor:
            names = self.advisor_names or [f"advisor {i}" for i in range(self.shaping.shape[2])]
            for i, name in enumerate(names):
                frame[f"shaping/{name}"] = self.shaping[:, :, i].ravel()
            share = self.followed_share()
            if share is not None:
                for i, name in enumerate(names):
                    frame[f"followed/{name}"] = share[:, :, i].ravel()
        for key, value in labels.items():
            frame.insert(0, key, value)
        return frame


class SarsaAgent:
    """A batch of ``runs`` independent Sarsa learners, each with the same advisors.

    Q and each advisor's Φ are linear in the same features (the paper's "secondary value
    function ... with the same state representation"). See :mod:`advice.kernels` for the order
    of one learning step and the equations it implements.

    Args:
        n_actions: Number of discrete actions.
        features: The feature map (:func:`advice.features.one_hot`, tile coding, ...).
        advisors: Advisors whose shaping rewards and action biases the ``combination`` rule
            combines (by default they add up, each times its weight); may be empty.
        runs: Number of independent runs advanced together (≥ 1).
        gamma: Discount γ of the task, in [0, 1].
        epsilon: Exploration rate ε of ε-greedy selection, in [0, 1].
        epsilon_final: ε after ``epsilon_episodes`` episodes of a run (default: ``epsilon``).
        epsilon_episodes: Episodes over which ε falls linearly to ``epsilon_final`` (0: never).
        alpha: Q's step size schedule (:class:`advice.schedules.StepSize`) or a constant.
        divide_by_active: Divide α and β by the number of active features (one-hot: 1).
        q_init: Initial value of every Q weight.
        lam: λ of Q's eligibility traces, in [0, 1]; 0 is one-step Sarsa (the grid world).
        traces: ``"replacing"`` (default) or ``"accumulating"`` traces (Q's and Φ's).
        trace_threshold: A trace that decays below this is dropped (set to 0), which keeps
            traces sparse; 1e-4 by default.
        threads: Threads the compiled loop splits the runs over (default: the environment
            variable ``ADVICE_THREADS``, else all cores). Runs are independent with their own
            random streams, so results do not depend on it.
        seed: Root seed (int) or one ``numpy.random.SeedSequence`` per run.
        combination: How the advisors' shaping and biases combine: a rule id
            (``advice.combinations.ids()``: ``"sum"``, the default, or ``"weights"`` with
            ``combination_params={"weights": [...]}``) or a
            :class:`advice.CombinationRule`.
        combination_params: The rule's parameters when given by id.
        diagnostics: Count, per advisor and episode, how often its preferred action was taken
            (:class:`EpisodeLog` ``opinions``, ``followed``); costs a second pass over the
            biases at every step.
        jit: Which compiled step runs (:mod:`advice.tiers`): ``"generic"`` (compiled once per
            machine, the plugins' kernels passed at run time: a new set of plugins compiles
            only its own small kernels; slower per step), ``"specialised"`` (every kernel
            inlined: fastest per step, a new set compiles for ~10-20 s once per machine) or
            ``"auto"`` (the default, or the environment variable ``ADVICE_JIT``): the
            specialised step when it is already compiled, else the generic one, and on a long
            run the specialised step compiled in a background thread and swapped in between
            episodes. Every choice gives the same results, bit for bit.
    """

    def __init__(
        self,
        n_actions: int,
        features: FeatureKernel,
        advisors: Sequence[Advisor] = (),
        runs: int = 1,
        gamma: float = 0.99,
        epsilon: float = 0.1,
        epsilon_final: float | None = None,
        epsilon_episodes: int = 0,
        alpha: StepSize | float = StepSize(),
        divide_by_active: bool = True,
        q_init: float = 0.0,
        lam: float = 0.0,
        traces: str = "replacing",
        trace_threshold: float = 1e-4,
        threads: int | None = None,
        seed: int | Sequence[np.random.SeedSequence] = 0,
        combination: str | CombinationRule = "sum",
        combination_params: dict | None = None,
        diagnostics: bool = False,
        jit: str | None = None,
        learner: str | Learner = "sarsa",
        _layout: Layout | None = None,
    ):
        self.jit = tiers.jit_choice(jit)
        self.n_actions = check_int("n_actions", n_actions, low=1)
        self.runs = check_int("runs", runs, low=1)
        self.gamma = check_number("gamma", gamma, 0.0, 1.0)
        self.epsilon = check_number("epsilon", epsilon, 0.0, 1.0)
        self.epsilon_final = check_number(
            "epsilon_final", epsilon if epsilon_final is None else epsilon_final, 0.0, 1.0
        )
        self.epsilon_episodes = check_int("epsilon_episodes", epsilon_episodes, low=0)
        if not isinstance(alpha, StepSize):
            alpha = StepSize(initial=alpha, form="constant")
        self.step_size = alpha
        if not isinstance(features, FeatureKernel):
            raise TypeError(f"features must be a FeatureKernel; got {features!r}")
        self.features = features
        self.divide = bool(divide_by_active)
        if threads is None:
            threads = threads_from_environment(os.cpu_count() or 1)
        self.threads = min(self.runs, check_int("threads", threads, low=1))
        self.lam = check_number("lam", lam, 0.0, 1.0)
        self.traces = check_choice("traces", traces, ("replacing", "accumulating"))
        self.trace_threshold = check_number(
            "trace_threshold", trace_threshold, 0.0, 1.0, low_open=True
        )
        self.advisors = list(advisors)
        for k, adv in enumerate(self.advisors):
            if not isinstance(adv, Advisor):
                raise TypeError(f"advisors[{k}] must be an Advisor; got {adv!r}")
        if isinstance(combination, str):
            combination = combinations.make(combination, **(combination_params or {}))
        elif combination_params:
            raise ValueError(
                "combination_params: give them with a rule id, not with a CombinationRule "
                f"object; got {combination_params!r}"
            )
        if not isinstance(combination, CombinationRule):
            raise TypeError(
                f"combination must be a rule id ({', '.join(combinations.ids())}) or a "
                f"CombinationRule; got {combination!r}"
            )
        self.combination = combination
        self._combination_params = dict(combination_params or {})  # for save
        self.diagnostics = bool(diagnostics)
        not_a_seed = isinstance(seed, (bool, np.bool_, str, bytes))
        if not_a_seed or isinstance(seed, (int, np.integer)) and seed < 0:
            raise ValueError(f"seed must be an int ≥ 0 or one SeedSequence per run; got {seed!r}")
        if isinstance(seed, (int, np.integer)):
            seeds = np.random.SeedSequence(int(seed)).spawn(self.runs)
        else:
            try:
                seeds = list(seed)
            except TypeError:
                raise ValueError(f"seed must be an int ≥ 0 or one SeedSequence per run; got "
                                 f"{seed!r}") from None
            if len(seeds) != self.runs:
                raise ValueError(
                    f"seed: need one SeedSequence per run ({self.runs}); got {len(seeds)}"
                )
        self.rng = seed_streams(seeds)
        # The compiled step needs at least one advisor: pad with a no-op one.
        active = self.advisors or [Advisor("base")]
        for adv in active:
            adv.method.check(adv, self.gamma)
            check_kernel(adv.name, "signal", adv.signal.name, adv.signal.kernel)
            check_kernel(adv.name, "potential", adv.potential.name, adv.potential.kernel)
        layout = _layout or Layout.single(len(active), learner_of(learner))
        self.learner = layout.learners[0]
        self._learners = list(layout.learners)
        n_members = len(self._learners)
        shape = (self.runs, len(active), features.n_features, self.n_actions)
        # every member's Q (R, M, F, A); a plain agent's q is its one member's (R, F, A)
        self._weights = np.full((self.runs, n_members, features.n_features, self.n_actions),
                                float(q_init))
        self._aux = np.zeros_like(self._weights)  # the learners' secondary weights
        self.q = self._weights if _layout is not None else self._weights[:, 0]
        self.phi = np.zeros(shape)
        for k, adv in enumerate(active):
            self.phi[:, k] = adv.phi_init
        self.phi0 = self.phi.copy()  # Φ_0, the biased selection's potential (Eq. 18)
        self.alpha = np.full(self.runs, self.step_size.initial)
        self.alpha_t = np.zeros(self.runs, dtype=np.int64)
        self._adv = AdvisorTable(
            c=np.array([a.c for a in active], dtype=np.float64),
            beta=np.array([a.beta for a in active], dtype=np.float64),
            gamma_phi=np.array([a.nu * self.gamma for a in active], dtype=np.float64),  # νγ
            lam=np.array([a.lam for a in active], dtype=np.float64),
            learns_phi=np.array([a.method.learns_phi for a in active], dtype=np.bool_),
            params=tuple(
                plugin_params(a.name, f"method {a.method.id}", a.method.parameters(a))
                for a in active
            ),
            signal_params=tuple(plugin_params(a.name, a.signal.name, a.signal.params)
                                for a in active),
            potential_params=tuple(plugin_params(a.name, a.potential.name, a.potential.params)
                                   for a in active),
            weight_kind=np.zeros(len(active), dtype=np.int64),
            weight_params=np.zeros((len(active), 4)),
            rule_params=combination.params_for(len(active)),
        )
        self._slots = [
            Slot(a.method.bias, a.method.learn, a.method.shaping, a.signal.kernel,
                 a.potential.kernel, _slot_label(a))
            for a in active
        ]
        self._members = MemberTable(
            first=np.asarray(layout.first, dtype=np.int64),
            lam=np.full(n_members, self.lam),
            params=tuple(lr.params() for lr in self._learners),
            select_params=np.asarray(layout.select_params, dtype=np.float64),
        )
        self._select = layout.select
        self._lc = Constants(
            gamma=self.gamma, epsilon=self.epsilon, divide=self.divide, lam=self.lam,
            replacing=self.traces == "replacing", trace_threshold=self.trace_threshold,
            epsilon_final=self.epsilon_final, epsilon_episodes=float(self.epsilon_episodes),
            diagnostics=self.diagnostics, member_counts=layout.member_counts,
        )
        n_adv, n_flat = len(active), features.n_features * self.n_actions
        memory = max([1] + [a.method.memory for a in active])
        self._traces = Traces(
            q_trace=np.zeros_like(self._weights),
            q_list=np.zeros((self.runs, n_members, n_flat), dtype=np.int64),
            q_count=np.zeros((self.runs, n_members), dtype=np.int64),
            phi_trace=np.zeros_like(self.phi),
            phi_list=np.zeros((self.runs, n_adv, n_flat), dtype=np.int64),
            phi_count=np.zeros((self.runs, n_adv), dtype=np.int64),
            memory=np.zeros((self.runs, n_adv, memory)),  # the methods' memory (look-back)
            episode=np.zeros((self.runs, 1), dtype=np.int64),  # episodes each run finished
            weight=np.ones((self.runs, n_adv)),  # w_i(e) this episode, set at its start
            follow=np.zeros((self.runs, n_adv, 2)),  # the diagnostics' counts this episode
            member_follow=np.zeros((self.runs, n_members, 3)),  # opinions, followed, votes
            decisions=np.zeros((self.runs, 1)),  # the rule's greedy decisions this episode
            rule_state=np.zeros((self.runs, max(1, self.combination.state_size))),
        )
        for k, adv in enumerate(active):
            self._write_weight(k, adv.weight)
        self._active_advisors = active
        if self.jit == "generic" and not generic_step.supports(len(active)):
            raise ValueError(
                f"jit='generic': the generic step serves 1 to {generic_step.MAX_ADVISORS} "
                f"advisors; got {len(active)} (use jit='specialised' or 'auto')"
            )
        self._names = _distinct([a.name for a in active])
        for adv in self.advisors:
            adv._bind(self)
        self._checked: set[int] = set()
        self._idx = np.zeros((self.runs, features.n_active), dtype=np.int64)
        self._idx2 = np.zeros_like(self._idx)
        self.episodes_done = 0
        self._pool = None
        self._entries = {}
        self._python_steps = {}  # the Python API's step, by unit_weights
        self._generic_steps = {}  # the generic step, by environment kernels
        self._api_tier = None  # the tier act/learn started in
        self._promoted: set = set()  # environments whose specialised step auto compiled
        self.tier_log: list[tuple[int, str]] = []  # (episode, tier) where a tier took over

    @property
    def advisor_names(self) -> list[str]:
        """Names of the advisors, distinct (a repeated name gets ``#2``, ``#3``, ...; a padded
        no-op advisor is called ``base``)."""
        return list(self._names)

    # -- saving and loading ------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the agent to ``path`` (``.npz``: NumPy arrays and JSON, no pickled code).

        It holds what :meth:`load` needs to continue bit for bit: the constructor's arguments,
        the advisors by their plugin ids and parameters, Q, every Φ, the traces, the step
        sizes, the episode counter, every run's random stream and a fingerprint of every
        plugin kernel (:mod:`advice.persistence`).

        Raises:
            ValueError: an advisor's plugin was given as an object rather than by id, or a
                parameter is not plain data.
        """
        from advice.persistence import save_agent

        save_agent(self, path)

    @classmethod
    def load(cls, path, threads: int | None = None):
        """The agent :meth:`save` wrote to ``path``, ready to run on.

        Args:
            path: The saved ``.npz`` file.
            threads: Threads of the loaded agent (default: ``ADVICE_THREADS``, else all
                cores); results do not depend on it.

        Warns:
            advice.persistence.KernelChangedWarning: naming each plugin whose kernel changed
                since the save (the agent then runs the new one).
        """
        from advice.persistence import load_agent

        return load_agent(cls, path, threads)

    # -- weights -----------------------------------------------------------------------------
    def set_weight(self, advisor: int | str | Advisor, weight: float | Weight) -> None:
        """Set an advisor's weight on its shaping and bias, from the next step on.

        Call it between episodes (or steps); it changes the advisor's schedule in every run. A
        schedule's episodes count from each run's first episode, not from this call. Φ keeps
        learning whatever the weight. Same as setting ``advisor.weight``.

        Args:
            advisor: The advisor: its index in ``advisors``, its name (``advisor_names``) or the
                object.
            weight: A number (constant) or an :class:`advice.Weight` schedule.

        Raises:
            ValueError: no such advisor, or a weight that is not a finite number.
        """
        self.advisors[self._advisor_index(advisor)].weight = as_weight("weight", weight)

    def switch_off(self, advisor: int | str | Advisor) -> None:
        """Give an advisor weight 0 from the next step on: no shaping and no bias from it."""
        self.set_weight(advisor, 0.0)

    def weights(self, episode: int | None = None) -> np.ndarray:
        """Each advisor's weight w_i(e) in ``episode`` (default: each run's current one).

        Returns:
            (runs, advisors) when ``episode`` is None, else (advisors,).
        """
        kinds, params = self._adv.weight_kind, self._adv.weight_params
        if episode is not None:
            return np.array([weight_at(kinds[k], params[k], float(episode))
                             for k in range(len(kinds))])
        return np.array([[weight_at(kinds[k], params[k], float(e))
                          for k in range(len(kinds))] for e in self._traces.episode[:, 0]])

    def _advisor_index(self, advisor) -> int:
        if isinstance(advisor, Advisor):
            for k, a in enumerate(self.advisors):
                if a is advisor:
                    return k
            raise ValueError(f"advisor: {advisor.name!r} is not one of this agent's advisors")
        if isinstance(advisor, str):
            if advisor in self._names[:len(self.advisors)]:
                return self._names.index(advisor)
            raise ValueError(
                f"advisor: no advisor is called {advisor!r}; known: "
                f"{', '.join(self._names[:len(self.advisors)]) or '(none)'}"
            )
        if isinstance(advisor, (int, np.integer)) and not isinstance(advisor, bool):
            if 0 <= advisor < len(self.advisors):
                return int(advisor)
        raise ValueError(
            f"advisor must be an index in 0..{len(self.advisors) - 1}, a name or an Advisor of "
            f"this agent; got {advisor!r}"
        )

    def _write_weight(self, k: int, weight: Weight) -> None:
        kind, params = as_weight("weight", weight).encode()
        self._adv.weight_kind[k] = kind
        self._adv.weight_params[k] = params
        self._unit_weights = bool(np.all(self._adv.weight_kind == 0)
                                  and np.all(self._adv.weight_params[:, 0] == 1.0))
        for r, e in enumerate(self._traces.episode[:, 0]):
            self._traces.weight[r, k] = weight_at(kind, params, float(e))

    def _advisor_changed(self, advisor: Advisor) -> None:
        """An advisor's live field changed (``Advisor.__setattr__``): update its tables."""
        for k, a in enumerate(self.advisors):
            if a is advisor:
                self._adv.c[k] = a.c
                self._adv.beta[k] = a.beta
                self._adv.gamma_phi[k] = a.nu * self.gamma  # νγ
                self._adv.lam[k] = a.lam
                self._write_weight(k, a.weight)

    # -- checks ------------------------------------------------------------------------------
    def check_plugins(self, state: np.ndarray) -> None:
        """Call every plugin once on ``state`` and check what it returns.

        Signals and potentials must return one finite float. A method from outside the library
        is run once on a copy of its advisor's arrays: its kernels must return floats (``bias``
        nothing), finite, and its declared needs must match what they use.

        Raises:
            PluginError: naming the plugin whose output is of the wrong type, shape or not
                finite, or whose declarations its kernels contradict.
        """
        state = np.ascontiguousarray(state, dtype=np.float64)
        key = state.shape[0]
        if key in self._checked:
            return
        for k, adv in enumerate(self._active_advisors):  # the params the loop passes
            if adv.method.needs_signal:
                sig = adv.signal
                args = (state, 0, state, self._adv.signal_params[k])
                check_output(adv.name, "signal", sig.name, sig.kernel, args, state.shape)
            if adv.method.needs_potential:
                pot = adv.potential
                args = (state, self._adv.potential_params[k])
                check_output(adv.name, "potential", pot.name, pot.kernel, args, state.shape)
            check_method(self, k, state)
        self._checked.add(key)

    def _raise_status(self, status: np.ndarray, states=None, next_states=None) -> None:
        bad = np.flatnonzero(status)
        if bad.size == 0:
            return
        code = int(status[bad[0]])
        if code == kernels.NOT_COVERED:
            r = int(bad[0])
            state = None
            for batch in (states, next_states):
                if batch is not None:
                    idx = np.zeros(self.features.n_active, dtype=np.int64)
                    self.features.index(batch[r], self.features.params, idx)
                    if not self.features.covers(idx, self.features.n_features):
                        state = batch[r]
                        break
            raise ValueError(self._not_covered(r, state))
        if code == kernels.NONFINITE_Q:
            raise PluginError(f"run {bad[0]}: the TD error of Q became non-finite (diverged?)")
        adv = self._active_advisors[code - kernels.NONFINITE_ADVICE]
        m = adv.method
        sources = [f"signal {adv.signal.name}"] * m.needs_signal + [
            f"potential {adv.potential.name}"] * m.needs_potential
        what = " or ".join(sources + [f"method {m.id}"])
        raise PluginError(
            f"advisor {adv.name!r}: {what} returned a non-finite value (run {bad[0]})"
        )

    def specialised_step(self, env=None):
        """The generated module of the specialised step for these plugins
        (:mod:`advice.step_cache`).

        Args:
            env: An environment (or its ``EnvKernel``) for ``run_episodes``; None for the
                Python API's ``act_batch`` and ``learn_batch``.
        """
        if env is not None and hasattr(env, "kernel"):
            env = env.kernel()
        return self._specialised(env)

    @property
    def _rule(self):
        return (self.combination.shaping, self.combination.bias)

    def _step(self, ek=None, tier: str | None = None):
        """The compiled step for these plugins (and the environment ``ek``) in ``tier``
        (default: the one :meth:`_tier` picks): a :class:`advice.generic_step.GenericStep`
        or the generated specialised module; both have the same entry points."""
        if tier is None and ek is None:  # the Python API keeps the tier it started in
            tier = self._api_tier = self._api_tier or self._tier()
        if (tier or self._tier(ek)) == "generic":
            return self._generic(ek)
        return self._specialised(ek)

    def _tier(self, ek=None) -> str:
        """The tier a step starts in: ``jit``'s, or for ``auto`` the specialised step when it
        is compiled already (in this process or in the cache), else the generic one."""
        if self.jit == "specialised" or not self._generic_supported():
            return "specialised"
        if self.jit == "generic":
            return "generic"
        entry = "learn_batch" if ek is None else "run_episodes"
        return "specialised" if tiers.compiled(self._specialised(ek), entry) else "generic"

    def _generic_supported(self) -> bool:
        return generic_step.supports(len(self._slots))

    def _generic(self, ek=None):
        """The generic step (:mod:`advice.generic_step`) for these plugins and ``ek``."""
        key = None if ek is None else (ek.step, ek.reset)
        step = self._generic_steps.get(key)
        if step is None:
            step = self._generic_steps[key] = generic_step.GenericStep(
                self._slots, self.features.index, self.features.covers,
                None if ek is None else ek.step, None if ek is None else ek.reset,
                self._rule, self._adv, self.diagnostics, self._learner_slots, self._select,
                self._members,
            )
        return step

    def _specialised(self, ek=None):
        """The generated specialised step module for these plugins (and the environment ``ek``).

        While every advisor's weight is the constant 1 (the default), this is the step that
        leaves the weights out (``step_source.combine_source``); once one is not, the general
        one.
        """
        unit = self._unit_weights
        if ek is None and unit in self._python_steps:
            return self._python_steps[unit]
        step = specialised_step(
            self._slots, self.features.index, self.features.covers,
            None if ek is None else ek.step, None if ek is None else ek.reset,
            self._rule, self.diagnostics, unit, self._learner_slots, self._select,
        )
        if ek is None:
            self._python_steps[unit] = step
        return step

    @property
    def _learner_slots(self) -> list[LearnerSlot]:
        return [LearnerSlot(lr.target, lr.update) for lr in self._learners]

    # -- the compiled loop --------------------------------------------------------------------
    def run(self, env, n_episodes: int, progress: bool | None = None) -> EpisodeLog:
        """Run ``n_episodes`` more episodes of every run in the compiled loop.

        Args:
            env: An environment with a ``kernel()`` method (``envs``) or its ``EnvKernel``;
                or any Gymnasium env (a batch of one run), a list of one per run, or a vector
                env of one sub-env per run, run step by step through ``act``/``learn`` with
                the same bookkeeping (:mod:`advice.python_loop`).
            n_episodes: Episodes per run (≥ 1).
            progress: Show a progress bar (default: only on a terminal).

        Returns:
            The :class:`EpisodeLog` of these episodes.
        """
        n_episodes = check_int("n_episodes", n_episodes, low=1)
        if python_loop.drives(env):  # no compiled kernel: the Python API's loop
            outputs = self._episode_outputs(n_episodes)
            python_loop.run(self, env, outputs, self._traces, progress)
            return self._episode_log(outputs)
        ek = env.kernel() if hasattr(env, "kernel") else env
        if ek.n_actions != self.n_actions:
            raise ValueError(
                f"env {ek.name} has {ek.n_actions} actions, the agent {self.n_actions}"
            )
        if ek.state_dim != self.features.state_dim:
            raise ValueError(
                f"state dimension: env {ek.name} gives states of {ek.state_dim} variables, the "
                f"features {self.features.name} read {self.features.state_dim}"
            )
        start = np.zeros(ek.state_dim)
        ek.reset(start, ek.params, self.rng[0].copy())
        self.check_plugins(start)
        tier = self._tier(ek)
        step = self._step(ek, tier)
        self.tier_log.append((self.episodes_done, tier))
        outputs = self._episode_outputs(n_episodes)
        steps = outputs[0]
        status = np.zeros(self.runs, dtype=np.int64)
        every, form = self.step_size.codes
        bar = progress_bar(n_episodes, progress, f"{ek.name} x{self.runs} runs", "episode")
        ep, chunk, promotion = 0, 1, None
        try:
            # Episodes go to the compiled loop in chunks that grow while a call takes under
            # 0.1 s: the progress bar moves and Ctrl-C is heard, at little call overhead.
            while ep < n_episodes:
                if promotion is not None and promotion.ready(wait=self._wait_for_promotion):
                    special = promotion.result()
                    promotion = None
                    if special is not None:  # the specialised step takes over (advice.tiers)
                        step, tier = special, "specialised"
                        self.tier_log.append((self.episodes_done, tier))
                n = min(chunk, n_episodes - ep)
                began = time.perf_counter()
                self._run_blocks(step, ek, every, form, ep, n, outputs, status)
                self._raise_status(status)
                ep += n
                self.episodes_done += n
                if time.perf_counter() - began < 0.1:
                    chunk *= 2
                if bar is not None:
                    bar.update(n)
                    bar.set_postfix(steps=f"{steps[:, ep - 1].mean():.0f}")
                if tier == "generic" and promotion is None and ep > n and self._promote(ek):
                    # the work ahead at this chunk's speed (not the first chunk's: it may
                    # have waited for the generic step's own compilation)
                    ahead = (time.perf_counter() - began) / n * (n_episodes - ep)
                    if ahead > self.promote_after:
                        promotion = tiers.Promotion(
                            self._specialised(ek), "run_episodes",
                            self._block_args(ek, every, form, ep, 1, outputs, status, 0, 1),
                            self._entries,
                        )
                        self._promoted.add((ek.step, ek.reset))
        finally:
            if bar is not None:
                bar.close()
        return self._episode_log(outputs)

    #: Seconds of generic work ahead of a run above which ``jit="auto"`` compiles the
    #: specialised step in the background (:data:`advice.tiers.PROMOTE_AFTER`).
    promote_after = tiers.PROMOTE_AFTER
    #: Wait for a background compilation at the next chunk instead of going on (tests).
    _wait_for_promotion = False

    def _promote(self, ek) -> bool:
        """Whether ``auto`` may still compile the specialised step for ``ek`` (once per env)."""
        return self.jit == "auto" and (ek.step, ek.reset) not in self._promoted

    def _episode_outputs(self, n_episodes: int) -> kernels.Outputs:
        """The compiled loop's output arrays for ``n_episodes`` (:class:`advice.kernels.
        Outputs`)."""
        n_adv, n_members = len(self._active_advisors), self._weights.shape[1]
        counted = n_episodes if self._lc.member_counts else 1
        return kernels.Outputs(
            steps=np.zeros((self.runs, n_episodes), dtype=np.int64),
            returns=np.zeros((self.runs, n_episodes)),
            shaping=np.zeros((self.runs, n_episodes, n_adv)),
            follow=np.zeros((self.runs, n_episodes if self.diagnostics else 1, n_adv, 2)),
            member_follow=np.zeros((self.runs, counted, n_members, 3)),
            decisions=np.zeros((self.runs, counted)),
        )

    def _episode_log(self, outputs: kernels.Outputs) -> EpisodeLog:
        """The log of the episodes whose outputs (:meth:`_episode_outputs`) are filled."""
        steps, returns, shaping, follow = outputs[:4]
        if not self.diagnostics:
            return EpisodeLog(steps, returns, shaping, self.advisor_names)
        return EpisodeLog(steps, returns, shaping, self.advisor_names, follow[..., 0],
                          follow[..., 1])

    def _compiled(self, dispatcher, *args):
        """Call a compiled kernel, after the first call without numba's type resolution.

        Resolving the argument types costs ~0.2 ms a call, 30 times the call itself; an agent
        always passes the same types, so the compiled entry point found on the first call is
        kept.
        """
        if not isinstance(dispatcher, Dispatcher):  # a generic step: it keeps its entry points
            dispatcher(*args)
            return
        entry = self._entries.get(dispatcher)
        if entry is None:
            signature = tuple(numba.typeof(a) for a in args)
            with step_cache.compiling(dispatcher):  # compiled (or loaded), not yet run
                dispatcher.compile(signature)
            entry = self._entries[dispatcher] = dispatcher.overloads[signature].entry_point
        entry(*args)

    @property
    def _tables(self) -> Tables:
        return Tables(self._adv, self._members, self._lc)

    def _learning(self, status, lo=0, hi=None) -> kernels.Learning:
        """The runs ``lo:hi``'s :class:`advice.kernels.Learning` (views of the agent's arrays)."""
        part = slice(lo, hi)
        return kernels.Learning(
            self._weights[part], self._aux[part], self.phi[part], self.phi0[part],
            self.alpha[part], self.alpha_t[part], self.rng[part],
            Traces(*(t[part] for t in self._traces)), status[part],
        )

    def _block_args(self, ek, every, form, ep, n, outputs, status, lo, hi) -> tuple:
        """The arguments of ``run_episodes`` (after its kernels) for the runs ``lo:hi``."""
        task = kernels.Task(ek.params, self.features.params, int(ek.state_dim),
                            int(ek.max_steps), int(self.features.n_active))
        schedule = kernels.Decay(float(self.step_size.tau), int(every), int(form))
        out = kernels.Outputs(*(o[lo:hi] for o in outputs))
        return (self._tables, task, self._learning(status, lo, hi), schedule, int(ep), int(n),
                out)

    def _ready(self, entry) -> bool:
        """Whether the entry point ``entry`` is compiled (a generic step's, or kept here)."""
        if isinstance(entry, Dispatcher):
            return entry in self._entries
        return entry.__self__.ready(entry.__name__)

    def _run_blocks(self, step, ek, every, form, ep, n, outputs, status):
        """The compiled loop over the runs: all at once, or in blocks shared by the threads.

        Four blocks per thread keep the threads busy to the end of a chunk even when some runs'
        episodes last far longer than others', at little overhead per block.
        """
        n_blocks = 1 if self.threads == 1 else min(self.runs, 4 * self.threads)
        bounds = np.linspace(0, self.runs, n_blocks + 1).astype(int)

        def block(lo, hi):
            self._compiled(step.run_episodes,
                           *self._block_args(ek, every, form, ep, n, outputs, status, lo, hi))

        if self.threads == 1:
            block(0, self.runs)
            return
        if not self._ready(step.run_episodes):
            block(0, 1)  # compile and keep the entry point before the threads start
            bounds[0] = 1
            bounds = bounds[1:] if bounds[1] == 1 else bounds  # drop an emptied first block
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="advice")
        pairs = zip(bounds[:-1], bounds[1:], strict=True)
        futures = [self._pool.submit(block, lo, hi) for lo, hi in pairs]
        for future in futures:
            future.result()

    # -- the Python API, for any batch environment ----------------------------------------------
    def act(self, states, active=None) -> np.ndarray:
        """Actions of the runs in the first states of episodes, ``(runs, d) -> (runs,)``.

        Only runs whose ``active`` flag is set (default: all) draw an action; others get 0.
        Starts the episode of those runs: traces, methods' memory and counts start at 0.
        """
        states = self._states(states, "states")
        self.check_plugins(states[0])
        actions = np.zeros(self.runs, dtype=np.int64)
        status = np.zeros(self.runs, dtype=np.int64)
        self._compiled(
            self._step().act_batch, self._tables, self.features.params,
            self._learning(status), states, self._mask(active), self._idx, actions,
        )
        self._raise_status(status, states)
        return actions

    def learn(self, states, actions, rewards, next_states, terminated, active=None):
        """Learn from one transition of every run and return the next actions.

        Same step as the compiled loop (:func:`advice.step.transition`). Runs whose
        ``active`` flag is False are left untouched (their returned action is 0).

        Returns:
            ``(next_actions, shaping)``: (runs,) int64 and (runs, advisors) shaping rewards
            (each advisor's w_i(e) F_i; the rule combines them into the one Q learns on).
        """
        batch = kernels.Batch(*self._transitions(
            states, actions, rewards, next_states, terminated, active))
        return self._learn(batch, np.full(self.runs, -1, dtype=np.int64))

    def _learn(self, batch: kernels.Batch, next_actions: np.ndarray):
        """``learn_batch`` on ``batch``; ``next_actions`` the executed next actions (or −1
        where the agent chooses them). Returns ``(next_actions, shaping)``."""
        f_out = np.zeros((self.runs, len(self._active_advisors)))
        status = np.zeros(self.runs, dtype=np.int64)
        self._compiled(
            self._step().learn_batch, self._tables, self.features.params,
            self._learning(status), batch, self._idx, self._idx2, next_actions, f_out,
        )
        self._raise_status(status, batch.states, batch.next_states)
        next_actions[~batch.active] = 0
        return next_actions, f_out

    def end_episode(self, done) -> None:
        """Count the episode of the runs whose episode ended, and decay their α if per episode."""
        done = np.asarray(done, dtype=bool).reshape(self.runs)
        self._traces.episode[done, 0] += 1
        if self.step_size.every != "episode":
            return
        for r in np.flatnonzero(done):
            self.alpha[r] = kernels.decay(
                self.alpha[r], self.alpha_t[r], self.step_size.tau, self.step_size.codes[1]
            )
            self.alpha_t[r] += 1

    def q_values(self, states) -> np.ndarray:
        """Q(s, ·) of every run, ``(runs, d) -> (runs, A)``."""
        return self._values(self.q, states)

    def phi_values(self, states, advisor: int = 0) -> np.ndarray:
        """Φ_t(s, ·) of one advisor in every run, ``(runs, d) -> (runs, A)``."""
        return self._values(self.phi[:, advisor], states)

    def _values(self, w, states):
        states = self._states(states, "states")
        out = np.zeros((self.runs, self.n_actions))
        idx = np.zeros(self.features.n_active, dtype=np.int64)
        for r in range(self.runs):
            self.features.index(states[r], self.features.params, idx)
            if not self.features.covers(idx, self.features.n_features):
                raise ValueError(self._not_covered(r, states[r]))
            out[r] = w[r, idx].sum(axis=0)
        return out

    def _mask(self, active):
        if active is None:
            return np.ones(self.runs, dtype=np.bool_)
        return flag_batch("active", active, self.runs)

    def _transitions(self, states, actions, rewards, next_states, terminated, active):
        """A batch of transitions for ``learn``, checked and as the compiled step takes them."""
        states = self._states(states, "states")
        next_states = self._states(next_states, "next_states")
        actions = action_batch(actions, self.runs, self.n_actions)
        rewards = reward_batch(rewards, self.runs)
        terminated = flag_batch("terminated", terminated, self.runs)
        return states, actions, rewards, next_states, terminated, self._mask(active)

    def _states(self, states, name):
        return state_batch(name, states, self.runs, self.features.state_dim)

    def _not_covered(self, run: int, state=None) -> str:
        where = f"state {state.tolist()}" if state is not None else "a state of the environment"
        return (
            f"run {run}: {where} is outside what the features {self.features.name} cover "
            f"({self.features.n_features} features); give features that cover every state "
            "(a one-hot table's cells are whole numbers in [0, size))"
        )


def _distinct(names: list[str]) -> list[str]:
    """``names`` with repeats made distinct: the second ``x`` becomes ``x#2``, and so on."""
    given = set(names)
    seen: dict[str, int] = {}
    out: list[str] = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        candidate = name if seen[name] == 1 else f"{name}#{seen[name]}"
        while candidate in out or (candidate != name and candidate in given):
            seen[name] += 1
            candidate = f"{name}#{seen[name]}"
        out.append(candidate)
    return out


def _slot_label(advisor: Advisor) -> str:
    """What the generated step's docstring says of an advisor: its method and plugins."""
    m = advisor.method
    parts = [m.id]
    if m.needs_signal:
        parts.append(f"signal {advisor.signal.name}")
    if m.needs_potential:
        parts.append(f"potential {advisor.potential.name}")
    return ", ".join(parts)
