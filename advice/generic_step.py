"""The generic tier: one learning step compiled once per machine, given the plugins' kernels
at run time.

The specialised step (:mod:`advice.step_cache`) inlines every kernel of a set of plugins into
one function: fastest per step, but every new set costs a compilation of the whole step
(~10-20 s of CPU). This step is the other tier. Its loop is :mod:`advice.kernels`' own
(``run_episodes``, ``act_batch``, ``learn_batch``), compiled *once per machine* with numba's
cache, and it calls the plugins' kernels through numba's first-class function types: each
kernel is compiled on its own, with the explicit signature of its role (:data:`ROLES`), as a
small cached function. A set of plugins never seen before then pays only for compiling its own
small kernels, and a kernel seen before (in any set) is loaded from the cache.

The loop finds the advisors' kernels in the advisors' table: :class:`GenericTable` is the
:class:`advice.protocol.AdvisorTable` with a :class:`PluginKernels` of tuples of first-class
functions, one entry per advisor, padded to :data:`MAX_ADVISORS` so that one compiled loop
serves any number of advisors up to it (more use the specialised step). Calls through a
function pointer are not inlined, so this tier is slower per step (``advice benchmark`` prints
both); the results are the same, bit for bit: the same kernels do the same floating-point
operations in the same order (numba compiles without fast-math, so no operation is fused or
reordered across the call boundary), and the combination rule's weights multiply by the
weight as the general specialised step does (w × x = x exactly when w = 1).

What is cached, and under which name (in :func:`advice.step_cache.cache_dir`):

* ``advice_generic_<hash>.py``: the loop's entry points, named after the library's source and
  the compiler's versions (:func:`advice.step_cache.library_fingerprint`), one numba cache
  entry per entry point (the environments' and features' parameters are float64 vectors, so
  one compilation serves them all);
* ``advice_fn_<hash>.py``: one kernel in one role, named after the kernel's fingerprint
  (:func:`advice.step_cache.kernel_fingerprint`: its source and everything it reaches), the
  role's signature and the library's fingerprint, so an edited kernel compiles anew and an
  unchanged one is loaded.
"""

from __future__ import annotations

import hashlib
import inspect
import threading
import warnings
from typing import Any, NamedTuple

import numpy as np
from numba import typeof, types
from numba.core.errors import NumbaExperimentalFeatureWarning

from advice import step_cache
from advice.protocol import AdvisorTable, AdvisorView, Context, Transition

__all__ = [
    "MAX_ADVISORS", "ROLES", "PluginKernels", "GenericTable", "GenericStep", "first_class",
    "generic_module", "role_signature", "supports",
]

FORMAT = "advice-generic-v1"  # bump when the generated sources' shape changes
LOOP_PREFIX = "advice_generic_"
FN_PREFIX = "advice_fn_"
MAX_ADVISORS = 8  #: Advisors one generic step serves (its kernel tuples are padded to this).

# numba warns that first-class functions are experimental on every use; they are what this
# tier is built on, and its tests pin their results to the specialised step's.
warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning)


class PluginKernels(NamedTuple):
    """The plugins' kernels as first-class functions, one entry per advisor (padded)."""

    bias: tuple  #: Each advisor's method ``bias`` kernel.
    learn: tuple  #: Each advisor's method ``learn`` kernel.
    shaping: tuple  #: Each advisor's method ``shaping`` kernel.
    signal: tuple  #: Each advisor's signal kernel.
    potential: tuple  #: Each advisor's potential kernel.
    rule_shaping: Any  #: The combination rule's ``shaping`` kernel.
    rule_bias: Any  #: The combination rule's ``bias`` kernel.


class GenericTable(NamedTuple):
    """:class:`advice.protocol.AdvisorTable`'s fields, the kernels and the diagnostics flag."""

    c: np.ndarray
    beta: np.ndarray
    gamma_phi: np.ndarray
    lam: np.ndarray
    learns_phi: np.ndarray
    params: tuple
    signal_params: tuple
    potential_params: tuple
    weight_kind: np.ndarray
    weight_params: np.ndarray
    rule_params: np.ndarray
    kernels: PluginKernels  #: The plugins' first-class kernels.
    diagnostics: bool  #: Count the advisors' preferences (``kernels.count_follow``).


# -- the roles' signatures ---------------------------------------------------------------------
_F1 = types.float64[::1]
_I1 = types.int64[::1]
_U1 = types.uint64[::1]
_F2 = types.float64[:, ::1]


def _protocol_types():
    """numba types of the named tuples the step builds and passes to the method kernels."""
    f1, f2, i1 = np.zeros(1), np.zeros((1, 1)), np.zeros(1, dtype=np.int64)
    ctx = typeof(Context(0.0, 0.0, True, 0.0, 0, np.zeros(4, dtype=np.uint64), 0.0))
    view = typeof(AdvisorView(0.0, 0.0, 0.0, 0.0, f1, f1, f1, f2, f2, f2, i1, i1, f1))
    step = typeof(Transition(f1, 0, f1, 0, True, i1, i1))
    return ctx, view, step


_CTX, _VIEW, _STEP = _protocol_types()
_SIGNAL = types.float64(_F1, types.int64, _F1, _F1)
_POTENTIAL = types.float64(_F1, _F1)
_SIGNAL_FN, _POTENTIAL_FN = types.FunctionType(_SIGNAL), types.FunctionType(_POTENTIAL)

#: The signature of each role a kernel plays in the step (``kernel(*args) -> result``).
ROLES = {
    "signal": _SIGNAL,  # R†(s, a, s', params)
    "potential": _POTENTIAL,  # Φ(s, params)
    "bias": types.none(_F1, _I1, _CTX, _VIEW, _SIGNAL_FN, _POTENTIAL_FN, _F1),
    "learn": types.float64(_STEP, _CTX, _VIEW, _SIGNAL_FN, _POTENTIAL_FN),
    "shaping": types.float64(_STEP, types.float64, _CTX, _VIEW, _SIGNAL_FN, _POTENTIAL_FN),
    "rule_shaping": types.float64(types.float64, types.int64, types.float64, _F1),
    "rule_bias": types.float64(types.int64, _F1),
    "env_step": types.Tuple((types.float64, types.boolean))(_F1, types.int64, _F1, _U1),
    "env_reset": types.none(_F1, _F1, _U1),
    "feat_index": types.none(_F1, _F1, _I1),
    "feat_covers": types.boolean(_I1, types.int64),
}
_FN = {role: types.FunctionType(sig) for role, sig in ROLES.items()}


def role_signature(role: str):
    """The numba signature of a kernel in ``role`` (one of :data:`ROLES`)."""
    return ROLES[role]


# -- one kernel as a first-class function ------------------------------------------------------
_FIRST_CLASS: dict[tuple[int, str], tuple[Any, Any]] = {}
_LOCK = threading.RLock()


def first_class(kernel: Any, role: str) -> Any:
    """``kernel`` compiled on its own with the signature of ``role``, as a cached function.

    The compiled function is a generated one-line wrapper that calls ``kernel`` (inlined into
    it when the kernel is ``inline="always"``), kept in the step cache under a name hashed from
    the kernel's fingerprint, the role and the library: a kernel met before, by any process on
    this machine, is loaded, not compiled.
    """
    known = _FIRST_CLASS.get((id(kernel), role))
    if known is not None and known[0] is kernel:
        return known[1]
    sig = ROLES[role]
    digest = hashlib.sha256(f"{FORMAT}\n{role}\n{sig}\n".encode())
    digest.update(step_cache.library_fingerprint().encode())
    digest.update(step_cache.kernel_fingerprint(kernel).encode())
    key = digest.hexdigest()
    name = FN_PREFIX + key[:32]
    n = len(sig.args)
    args = ", ".join(f"a{k}" for k in range(n))
    func = getattr(kernel, "py_func", kernel)
    where = f"{getattr(func, '__module__', '?')}.{getattr(func, '__qualname__', '?')}"

    def source(cache: bool) -> str:
        return "\n".join([
            '"""Generated by potential-advice: one kernel as a first-class function (the',
            "generic step, advice.generic_step).",
            "",
            "Do not edit. The file is named after a hash of the kernel's source and of all it",
            "reaches, so a change to the kernel makes a new file.",
            "",
            f"key: {key}",
            f"kernel: {where}",
            f"role: {role}",
            '"""',
            "",
            "from numba import njit",
            "",
            "",
            f"@njit(signature, cache={cache})",
            f"def fn({args}):",
            f"    return kernel({args})",
            "",
        ])

    module = step_cache.load_module(name, source, {"kernel": kernel, "signature": sig},
                                    "compiling the kernel in memory")
    with _LOCK:
        _FIRST_CLASS[(id(kernel), role)] = (kernel, module.fn)
    return module.fn


# -- the generic loop ----------------------------------------------------------------------------
_ENTRIES = {
    # entry: (kernels it takes as arguments, in kernels.py's order; nogil)
    "run_episodes": (("env_step", "env_reset", "feat_index", "feat_covers"), True),
    "act_batch": (("feat_index", "feat_covers"), False),
    "learn_batch": (("feat_index", "feat_covers"), False),
}
_STEP_KERNELS = ("bias_of", "learn_of", "shaping_of", "combine_shaping", "combine_bias",
                 "follow_of")


def _loop_source(key: str, cache: bool) -> str:
    from advice import kernels

    lines = [
        *step_cache.header_source(f"the generic learning step ({FORMAT})", key, [],
                                  "from advice import kernels"),
        "# The plugins' kernels are first-class functions in the advisors' table",
        "# (advice.generic_step.GenericTable): one compiled step for every set of plugins.",
        "",
        "",
        '@njit(inline="always")',
        "def bias_of(table, i, state, idx, ctx, adv, qs):",
        "    k = table.kernels",
        "    k.bias[i](state, idx, ctx, adv, k.signal[i], k.potential[i], qs)",
        "",
        "",
        '@njit(inline="always")',
        "def learn_of(table, i, tr, ctx, adv):",
        "    k = table.kernels",
        "    return k.learn[i](tr, ctx, adv, k.signal[i], k.potential[i])",
        "",
        "",
        '@njit(inline="always")',
        "def shaping_of(table, i, tr, phi_before, ctx, adv):",
        "    k = table.kernels",
        "    return k.shaping[i](tr, phi_before, ctx, adv, k.signal[i], k.potential[i])",
        "",
        "",
        '@njit(inline="always")',
        "def combine_bias(table, w, i):",
        "    return w * table.kernels.rule_bias(i, table.rule_params)  # k_i = w_i(e) θ_i",
        "",
        "",
        '@njit(inline="always")',
        "def combine_shaping(table, total, i, w, f):",
        "    f_i = w * f  # f_i = w_i(e) F_i",
        "    return f_i, table.kernels.rule_shaping(total, i, f_i, table.rule_params)",
        "",
        "",
        '@njit(inline="always")',
        "def follow_of(bias_of, state, idx, phi, phi0, adv, tr, ctx, action, qb):",
        "    if adv.diagnostics:  # the per-advisor counts, only with diagnostics",
        "        kernels.count_follow(bias_of, state, idx, phi, phi0, adv, tr, ctx, action, qb)",
        "",
    ]
    for entry, (given, nogil) in _ENTRIES.items():
        params = list(inspect.signature(getattr(kernels, entry).py_func).parameters)
        kernel_params = [p for p in params if p in given or p in _STEP_KERNELS]
        expected = list(given) + [p for p in params if p in _STEP_KERNELS]
        if params[:len(kernel_params)] != kernel_params or sorted(kernel_params) != sorted(
                expected):
            raise RuntimeError(
                f"advice.kernels.{entry}'s parameters {params[:len(expected)]} are not the "
                f"kernels the generic step passes ({expected})"
            )
        rest = params[len(kernel_params):]
        options = f"cache={cache}, nogil=True" if nogil else f"cache={cache}"
        lines += [
            "",
            f"@njit({options})",
            f"def {entry}({', '.join(list(given) + rest)}):",
            f"    kernels.{entry}(",
            f"        {', '.join(kernel_params)},",
            f"        {', '.join(rest)},",
            "    )",
            "",
        ]
    return "\n".join(lines)


def generic_module():
    """The generated module of the generic step's entry points (loaded once per process)."""
    key = hashlib.sha256(f"{FORMAT}\n{step_cache.library_fingerprint()}".encode()).hexdigest()
    return step_cache.load_module(
        LOOP_PREFIX + key[:32], lambda cache: _loop_source(key, cache), {},
        "compiling the generic step in memory",
    )


def supports(n_advisors: int) -> bool:
    """Whether the generic step serves an agent with ``n_advisors`` advisors."""
    return 1 <= n_advisors <= MAX_ADVISORS


def _padded(values: tuple | list, n: int = MAX_ADVISORS) -> tuple:
    """``values`` with its last entry repeated up to ``n`` entries (never read past len)."""
    values = tuple(values)
    return values + (values[-1],) * (n - len(values))


class _Address:
    """A first-class function value for numba: its address, resolved once.

    numba would otherwise look a dispatcher's address up on every call from Python (once per
    kernel, 40-odd per call of the step); this keeps the dispatcher alive and hands numba the
    address (``numba.core.types.WrapperAddressProtocol``).
    """

    __slots__ = ("dispatcher", "sig", "address")

    def __init__(self, dispatcher, sig):
        from numba.experimental.function_type import _get_wrapper_address

        self.dispatcher = dispatcher
        self.sig = sig
        self.address = _get_wrapper_address(dispatcher, sig)

    def __wrapper_address__(self) -> int:
        return self.address

    def signature(self):
        return self.sig


types.WrapperAddressProtocol.register(_Address)


def _value(kernel: Any, role: str) -> _Address:
    return _Address(first_class(kernel, role), ROLES[role])


class GenericStep:
    """The generic step bound to one agent's plugins: ``run_episodes``, ``act_batch`` and
    ``learn_batch`` with the arguments of the specialised step's entry points (those of
    :mod:`advice.kernels`' functions after their kernels), the agent's advisors' table among
    them.

    Args:
        slots: One :class:`advice.step_cache.Slot` per advisor (1 to :data:`MAX_ADVISORS`).
        feat_index, feat_covers: The feature map's kernels.
        env_step, env_reset: The environment's kernels (None: no ``run_episodes``).
        rule: The combination rule's ``(shaping, bias)`` kernels.
        table: The agent's :class:`advice.protocol.AdvisorTable` (its arrays are shared, so
            a change of c, β or a weight reaches the step).
        diagnostics: Count the advisors' preferences.
    """

    tier = "generic"

    def __init__(self, slots, feat_index, feat_covers, env_step, env_reset, rule, table,
                 diagnostics: bool):
        if not supports(len(slots)):
            raise ValueError(
                f"the generic step serves 1 to {MAX_ADVISORS} advisors; got {len(slots)} "
                "(use the specialised step: jit='specialised')"
            )
        kernels = PluginKernels(
            bias=_padded([_value(s.bias, "bias") for s in slots]),
            learn=_padded([_value(s.learn, "learn") for s in slots]),
            shaping=_padded([_value(s.shaping, "shaping") for s in slots]),
            signal=_padded([_value(s.signal, "signal") for s in slots]),
            potential=_padded([_value(s.potential, "potential") for s in slots]),
            rule_shaping=_value(rule[0], "rule_shaping"),
            rule_bias=_value(rule[1], "rule_bias"),
        )
        fields = table._asdict()
        for name in ("params", "signal_params", "potential_params"):
            fields[name] = _padded(fields[name])
        self.table = GenericTable(**fields, kernels=kernels, diagnostics=bool(diagnostics))
        self._table_type = _table_type(self.table)
        self._given = {
            "feat_index": _value(feat_index, "feat_index"),
            "feat_covers": _value(feat_covers, "feat_covers"),
        }
        if env_step is not None:
            self._given["env_step"] = _value(env_step, "env_step")
            self._given["env_reset"] = _value(env_reset, "env_reset")
        self._module = generic_module()
        self._entries: dict[str, Any] = {}

    def _call(self, entry: str, args: tuple) -> None:
        from advice import kernels

        given, _ = _ENTRIES[entry]
        params = [p for p in inspect.signature(getattr(kernels, entry).py_func).parameters
                  if p not in given and p not in _STEP_KERNELS]
        at = params.index("adv")
        args = args[:at] + (self.table,) + args[at + 1:]
        full = tuple(self._given[g] for g in given) + args
        point = self._entries.get(entry)
        if point is None:
            sig = tuple(_FN[g] for g in given) + tuple(
                self._table_type if k == at else typeof(a) for k, a in enumerate(args))
            dispatcher = getattr(self._module, entry)
            with _LOCK:
                dispatcher.compile(sig)
            point = self._entries[entry] = dispatcher.overloads[sig].entry_point
        point(*full)

    def ready(self, entry: str) -> bool:
        """Whether ``entry`` is compiled for this step's arguments."""
        return entry in self._entries

    def run_episodes(self, *args) -> None:
        """:func:`advice.kernels.run_episodes` through the generic step."""
        self._call("run_episodes", args)

    def act_batch(self, *args) -> None:
        """:func:`advice.kernels.act_batch` through the generic step."""
        self._call("act_batch", args)

    def learn_batch(self, *args) -> None:
        """:func:`advice.kernels.learn_batch` through the generic step."""
        self._call("learn_batch", args)


def _table_type(table: GenericTable):
    """The numba type of a :class:`GenericTable` (its kernels typed as first-class functions)."""
    kernels = table.kernels
    kernel_types = [types.UniTuple(_FN[role], MAX_ADVISORS)
                    for role in ("bias", "learn", "shaping", "signal", "potential")]
    kernel_types += [_FN["rule_shaping"], _FN["rule_bias"]]
    kernels_type = types.NamedTuple(kernel_types, type(kernels))
    fields = [typeof(getattr(table, name)) for name in AdvisorTable._fields]
    return types.NamedTuple(fields + [kernels_type, types.boolean], GenericTable)
