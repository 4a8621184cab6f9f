"""The paper's cart-pole (Harutyunyan et al. 2015, "Cart-Pole"), and its vectorised twin."""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numba import njit

from advice.rng import uniform
from envs.checks import count, positive, real
from envs.kernel import EnvKernel
from envs.kernel_env import KernelEnv, KernelVectorEnv

__all__ = [
    "CartPoleEnv",
    "CartPoleVectorEnv",
    "cart_pole_reset",
    "cart_pole_step",
    "PUSH_LEFT",
    "PUSH_RIGHT",
    "INTEGRATORS",
    "VARIABLES",
    "X",
    "X_DOT",
    "XI",
    "XI_DOT",
    "make_params",
    "observation_space",
    "render_track",
    "start_state",
]

PUSH_LEFT, PUSH_RIGHT = 0, 1
#: The state variables, in the order of the state vector (and the observation).
VARIABLES = ("x", "x_dot", "xi", "xi_dot")
#: Index of each state variable: cart position, its velocity, pole angle, its velocity.
X, X_DOT, XI, XI_DOT = 0, 1, 2, 3
INTEGRATORS = ("euler", "semi-implicit")

#: Layout of the float64 ``params`` vector shared by both kernels (and by
#: :mod:`envs.multi_cart_pole`'s): the index of each constant.
GRAVITY, MASS_CART, MASS_POLE, HALF_LENGTH, FORCE, TAU = 0, 1, 2, 3, 4, 5
INTEGRATOR, ANGLE_LIMIT, HALF_WIDTH, DROP_PENALTY = 6, 7, 8, 9
N_PARAMS = 10
START_NOISE = 10  # the learning loop's params (EnvKernel.params) append the start noise


@njit(cache=True)
def cart_pole_reset(state, params):
    """Write the deterministic start state: cart at rest in the middle, pole upright."""
    state[0] = 0.0
    state[1] = 0.0
    state[2] = 0.0
    state[3] = 0.0


@njit(cache=True)
def cart_pole_step(state, action, params):
    """Apply one push for ``tau`` seconds; see :class:`CartPoleEnv` for the model.

    ``state`` = (x, x_dot, xi, xi_dot), advanced in place. ``params`` = (gravity, mass_cart,
    mass_pole, half_length, force, tau, integrator (0 Euler, 1 semi-implicit), angle_limit,
    half_width, drop_penalty). Returns (reward, terminated).
    """
    gravity = params[GRAVITY]
    mass_pole = params[MASS_POLE]
    half_length = params[HALF_LENGTH]
    tau = params[TAU]
    total_mass = params[MASS_CART] + mass_pole
    polemass_length = mass_pole * half_length
    force = params[FORCE] if action == PUSH_RIGHT else -params[FORCE]
    x, x_dot, xi, xi_dot = state[0], state[1], state[2], state[3]

    # Frictionless equations of Barto, Sutton & Anderson (1983) as corrected by Florian (2007),
    # the same as Gymnasium's CartPole.
    cos_xi = math.cos(xi)
    sin_xi = math.sin(xi)
    temp = (force + polemass_length * xi_dot * xi_dot * sin_xi) / total_mass
    xi_acc = (gravity * sin_xi - cos_xi * temp) / (
        half_length * (4.0 / 3.0 - mass_pole * cos_xi * cos_xi / total_mass)
    )
    x_acc = temp - polemass_length * xi_acc * cos_xi / total_mass

    if params[INTEGRATOR] == 0.0:  # explicit Euler: positions move with the old velocities
        x = x + tau * x_dot
        x_dot = x_dot + tau * x_acc
        xi = xi + tau * xi_dot
        xi_dot = xi_dot + tau * xi_acc
    else:  # semi-implicit Euler: positions move with the new velocities
        x_dot = x_dot + tau * x_acc
        x = x + tau * x_dot
        xi_dot = xi_dot + tau * xi_acc
        xi = xi + tau * xi_dot

    # Soft sides: the cart stops at the side of the track instead of crashing.
    half_width = params[HALF_WIDTH]
    if x > half_width:
        x = half_width
        x_dot = 0.0
    elif x < -half_width:
        x = -half_width
        x_dot = 0.0

    state[0] = x
    state[1] = x_dot
    state[2] = xi
    state[3] = xi_dot
    if abs(xi) > params[ANGLE_LIMIT]:
        return -params[DROP_PENALTY], True
    return 0.0, False


@njit(cache=True, inline="always")
def cart_pole_loop_reset(state, params, rng):
    """The learning loop's start: :func:`cart_pole_reset`, then, if ``params[START_NOISE]``
    = σ > 0, each component plus a uniform draw from [−σ, σ) of the run's stream ``rng``."""
    cart_pole_reset(state, params)
    noise = params[START_NOISE]
    if noise > 0.0:
        for j in range(4):
            state[j] += (2.0 * uniform(rng) - 1.0) * noise


@njit(cache=True, inline="always")
def cart_pole_loop_step(state, action, params, rng):
    """:func:`cart_pole_step` for the learning loop (deterministic: ``rng`` is not used)."""
    return cart_pole_step(state, action, params)


@njit(cache=True)
def _batch_step(states, actions, params, rewards, terminated):
    for r in range(states.shape[0]):
        rewards[r], terminated[r] = cart_pole_step(states[r], actions[r], params)


def make_params(
    gravity: float,
    mass_cart: float,
    mass_pole: float,
    half_length: float,
    force: float,
    tau: float,
    integrator: str,
    angle_limit: float,
    half_width: float,
    drop_penalty: float,
    max_steps: int,
    start_noise: float,
) -> tuple[np.ndarray, int, float]:
    """Check every constructor argument; return (params, max_steps, start_noise)."""
    params = np.zeros(N_PARAMS, dtype=np.float64)
    gravity = real("gravity", gravity)
    if gravity < 0.0:
        raise ValueError(f"gravity must be >= 0 (m/s^2, pulling the pole down); got {gravity!r}")
    params[GRAVITY] = gravity
    params[MASS_CART] = positive("mass_cart", mass_cart, "kg")
    params[MASS_POLE] = positive("mass_pole", mass_pole, "kg")
    params[HALF_LENGTH] = positive("half_length", half_length, "m, half the pole's length")
    params[FORCE] = positive("force", force, "N, the magnitude of each push")
    params[TAU] = positive("tau", tau, "s, the time step")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {INTEGRATORS}; got {integrator!r}")
    params[INTEGRATOR] = float(INTEGRATORS.index(integrator))
    angle_limit = positive("angle_limit", angle_limit, "rad")
    if angle_limit > math.pi:
        raise ValueError(f"angle_limit must be in (0, pi] rad; got {angle_limit!r}")
    params[ANGLE_LIMIT] = angle_limit
    params[HALF_WIDTH] = positive("half_width", half_width, "m, half the track's length")
    params[DROP_PENALTY] = real("drop_penalty", drop_penalty)
    max_steps = count("max_steps", max_steps)
    start_noise = real("start_noise", start_noise)
    if not 0.0 <= start_noise < angle_limit or start_noise > params[HALF_WIDTH]:
        raise ValueError(
            f"start_noise must be in [0, angle_limit) and <= half_width, so that the start is "
            f"on the track and not terminal; got {start_noise!r}"
        )
    return params, max_steps, start_noise


def start_state(state: np.ndarray, params: np.ndarray, start_noise: float, np_random) -> None:
    """The Python API's start: :func:`cart_pole_reset`, then, if ``start_noise`` > 0, each
    component plus a uniform draw from [−start_noise, start_noise) of ``np_random``."""
    cart_pole_reset(state, params)
    if start_noise > 0.0:
        state += np_random.uniform(-start_noise, start_noise, size=4)


def render_track(state: np.ndarray, half_width: float) -> str:
    """The ``"ansi"`` rendering: the track with the cart and the pole's lean, and the state."""
    x, _, xi, _ = state
    width = 41  # characters of track
    col = int(round((x + half_width) / (2 * half_width) * (width - 1)))
    track = ["-"] * width
    track[col] = "/" if xi > 0.1 else "\\" if xi < -0.1 else "|"
    return "[" + "".join(track) + f"]  x={x:+.3f} m  xi={xi:+.3f} rad"


def observation_space(params: np.ndarray) -> spaces.Box:
    # The angle bound leaves room for the one step that carries the pole past the limit. The
    # velocities are not bounded by the model: their bound is the largest float32 (finite, as
    # Gymnasium's env checker asks).
    big = np.finfo(np.float32).max
    high = np.array(
        [params[HALF_WIDTH], big, 2.0 * params[ANGLE_LIMIT], big], dtype=np.float32
    )
    return spaces.Box(-high, high, dtype=np.float32)


class CartPoleEnv(KernelEnv):
    """The cart-pole of Harutyunyan et al. (2015): balance a pole for 10000 steps.

    ## Description
    A pole is hinged to a cart that moves along a frictionless track (Michie & Chambers 1968;
    the physics of Barto, Sutton & Anderson 1983, as in Gymnasium's ``CartPole``). The agent
    pushes the cart left or right with a fixed force and must keep the pole from falling for
    as long as possible. The paper's changes to the classic task: the pole falls only past
    ±π/4, the track [−4, 4] has "soft" sides (the cart does not crash), an episode succeeds
    after 10000 steps, and the only reward is a penalty on the drop.

    ## Action space
    ``Discrete(2)``:

    | action | push                          |
    |--------|-------------------------------|
    | 0      | left: force −``force`` on cart |
    | 1      | right: force +``force`` on cart |

    ## Observation space
    ``Box(4,)``, float32 (the state is float64 inside):

    | index | observation                 | min            | max           |
    |-------|-----------------------------|----------------|---------------|
    | 0     | cart position x (m)         | −half_width    | half_width    |
    | 1     | cart velocity ẋ (m/s)       | −F32_MAX       | F32_MAX       |
    | 2     | pole angle ξ (rad)          | −2·angle_limit | 2·angle_limit |
    | 3     | pole angular velocity ξ̇ (rad/s) | −F32_MAX   | F32_MAX       |

    ξ is 0 upright and positive when the pole leans to the right (+x), the side to push
    towards to catch it. Before the drop |ξ| ≤ angle_limit; the terminal observation may
    pass it by one step's rotation, for which the bound 2·angle_limit leaves room (as
    Gymnasium does). The velocities are unbounded; their bound is the largest float32
    (``F32_MAX`` ≈ 3.4e38) rather than infinity, which Gymnasium's env checker warns about.

    ## Rewards
    −``drop_penalty`` (default −1) on the transition in which the pole falls, 0 on every
    other, including the last step of a successful episode.

    ## Starting state
    ``(0, 0, 0, 0)``: the cart at rest in the middle of the track, the pole upright and still.
    With ``start_noise`` > 0, :meth:`reset` instead draws each component uniformly from
    [−start_noise, start_noise] with ``self.np_random``. The learning loop's kernel
    (:func:`cart_pole_loop_reset`, given by :meth:`kernel`) draws the same noise from each
    run's own random stream, so that runs stay reproducible and independent of each other.

    ## Episode end
    * Termination: the pole falls, |ξ| > ``angle_limit`` (default π/4) after a step.
    * Truncation (success): ``max_steps`` steps (default 10000) without a drop.

    ## Arguments
    * ``gravity`` (float, default 9.8): m/s², ≥ 0.
    * ``mass_cart`` (float, default 1.0): kg, > 0.
    * ``mass_pole`` (float, default 0.1): kg, > 0.
    * ``half_length`` (float, default 0.5): half the pole's length (m), > 0.
    * ``force`` (float, default 10.0): magnitude of a push (N), > 0.
    * ``tau`` (float, default 0.02): seconds per step, > 0.
    * ``integrator`` (str, default ``"euler"``): ``"euler"`` (explicit: positions move with
      the old velocities, as Barto et al. and Gymnasium) or ``"semi-implicit"`` (positions
      move with the updated velocities). The paper's experiment in ``experiments`` uses
      ``integrator="semi-implicit", tau=0.005``, which reproduces its claims best (see
      ``docs/cart-pole.md``); the defaults here stay Barto et al.'s.
    * ``angle_limit`` (float, default π/4): the pole falls past ±angle_limit rad, in (0, π].
    * ``half_width`` (float, default 4.0): the track is [−half_width, half_width] m, > 0.
    * ``drop_penalty`` (float, default 1.0): the reward on a drop is −drop_penalty.
    * ``max_steps`` (int, default 10000): the success horizon, ≥ 1.
    * ``start_noise`` (float, default 0.0): half-width of the uniform start noise, in
      [0, angle_limit) and ≤ half_width.

    ``gymnasium.make("advice/CartPole-v0")`` after ``import envs``; the kernel's ``params``
    vector holds the constants in the order above (integrator as 0 or 1).

    ## What the paper leaves open, and our choices
    * Physics (masses, length, force, time step, integrator): the classic constants above,
      frictionless, explicit Euler, as in Gymnasium.
    * Soft sides: when a step would carry the cart past a side, its position is clamped to the
      side and its velocity set to 0 (a fully inelastic stop). The pole's state is not
      changed by the stop; the next step's dynamics act from the stopped cart.
    * The drop penalty: −1.
    * The start state: deterministic, all zeros (the paper does not say; Gymnasium draws from
      ±0.05, available here as ``start_noise=0.05``).
    * Success is a truncation (``truncated=True``), not a termination: the state after 10000
      steps is not terminal, so a learner still bootstraps from it.

    ## Version history
    * v0: the paper's task.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 50}
    action_names = "0 (push left) or 1 (push right)"

    def __init__(
        self,
        gravity: float = 9.8,
        mass_cart: float = 1.0,
        mass_pole: float = 0.1,
        half_length: float = 0.5,
        force: float = 10.0,
        tau: float = 0.02,
        integrator: str = "euler",
        angle_limit: float = math.pi / 4,
        half_width: float = 4.0,
        drop_penalty: float = 1.0,
        max_steps: int = 10000,
        start_noise: float = 0.0,
        render_mode: str | None = None,
    ):
        self._params, self.max_steps, self.start_noise = make_params(
            gravity, mass_cart, mass_pole, half_length, force, tau, integrator,
            angle_limit, half_width, drop_penalty, max_steps, start_noise,
        )  # fmt: skip
        # The constants as plain attributes, for reading (the kernel reads ``_params``).
        p = self._params
        self.gravity, self.mass_cart, self.mass_pole = p[GRAVITY], p[MASS_CART], p[MASS_POLE]
        self.half_length, self.force, self.tau = p[HALF_LENGTH], p[FORCE], p[TAU]
        self.integrator = integrator
        self.angle_limit, self.half_width = p[ANGLE_LIMIT], p[HALF_WIDTH]
        self.drop_penalty = p[DROP_PENALTY]
        self.render_mode = render_mode
        self.observation_space = observation_space(self._params)
        self.action_space = spaces.Discrete(2)
        self._state = np.zeros(4, dtype=np.float64)
        self._elapsed = 0

    def kernel(self) -> EnvKernel:
        """The compiled dynamics, for the learning loop; its start noise is drawn from each run's
        own stream (none at the default ``start_noise`` = 0)."""
        return EnvKernel(
            step=cart_pole_loop_step,
            reset=cart_pole_loop_reset,
            params=np.append(self._params, self.start_noise),
            state_dim=4,
            n_actions=2,
            max_steps=self.max_steps,
            name=f"CartPole({self.integrator}, ±{self.half_width:g} m)",
        )

    @property
    def state(self) -> np.ndarray:
        """A copy of the float64 state (x, x_dot, xi, xi_dot)."""
        return self._state.copy()

    def _obs(self) -> np.ndarray:
        return self._state.astype(np.float32)

    def _reset_state(self) -> None:
        start_state(self._state, self._params, self.start_noise, self.np_random)

    def _step_state(self, action: int) -> tuple[float, bool]:
        return cart_pole_step(self._state, action, self._params)

    def render(self):
        if self.render_mode != "ansi":
            return None
        return render_track(self._state, self.half_width)


class CartPoleVectorEnv(KernelVectorEnv):
    """``num_envs`` independent copies of :class:`CartPoleEnv`, stepped by one compiled loop.

    Same arguments as :class:`CartPoleEnv` plus ``num_envs``; the same step kernel. Finished
    sub-environments reset on the next step (Gymnasium's ``NEXT_STEP`` autoreset), to the
    deterministic start, plus noise from ``self.np_random`` if ``start_noise`` > 0.
    """

    def __init__(
        self,
        num_envs: int = 1,
        gravity: float = 9.8,
        mass_cart: float = 1.0,
        mass_pole: float = 0.1,
        half_length: float = 0.5,
        force: float = 10.0,
        tau: float = 0.02,
        integrator: str = "euler",
        angle_limit: float = math.pi / 4,
        half_width: float = 4.0,
        drop_penalty: float = 1.0,
        max_steps: int = 10000,
        start_noise: float = 0.0,
        render_mode: str | None = None,
    ):
        self._params, max_steps, self.start_noise = make_params(
            gravity, mass_cart, mass_pole, half_length, force, tau, integrator,
            angle_limit, half_width, drop_penalty, max_steps, start_noise,
        )  # fmt: skip
        self.integrator = integrator
        self.render_mode = render_mode
        self._setup_runs(num_envs, observation_space(self._params), spaces.Discrete(2),
                         n_actions=2, state_shape=(4,), max_steps=max_steps)

    def _obs(self) -> np.ndarray:
        return self._states.astype(np.float32)

    def _add_start_noise(self, rows: np.ndarray) -> None:
        n = int(np.count_nonzero(rows))
        if self.start_noise > 0.0 and n:
            self._states[rows] += self.np_random.uniform(
                -self.start_noise, self.start_noise, size=(n, 4)
            )

    def _restart(self, rows: np.ndarray) -> None:
        for r in np.flatnonzero(rows):
            cart_pole_reset(self._states[r], self._params)
        self._add_start_noise(rows)

    def _step_runs(self, actions, rewards, terminated) -> None:
        _batch_step(self._states, actions, self._params, rewards, terminated)
