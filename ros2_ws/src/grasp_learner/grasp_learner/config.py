"""Hyperparameters of the DDPG + HER learner and the named presets that fill them.

The defaults of :class:`DDPGHERConfig` are the reference values of Plappert et al. (2018),
"Multi-Goal Reinforcement Learning", Table 11. Presets are data: they live in
``config/presets.yaml`` of this package and are turned into a validated config by
:func:`make_config`.

Each field is described once, in the class docstring's ``Attributes:`` section
(:data:`FIELD_DESCRIPTIONS` reads it, e.g. for ``ros2 param describe``), and the range of each
numeric field is stated once, in :data:`FIELD_BOUNDS`, which :func:`validate` checks.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

PACKAGE_NAME = "grasp_learner"
PRESETS_FILE = Path("config") / "presets.yaml"
REPLAY_STRATEGIES = ("future", "none")
DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?")
"""The values of the ``device`` field (whether that device exists is checked where it is used)."""


@dataclass(frozen=True)
class DDPGHERConfig:
    """All settings of one DDPG + HER training run.

    Attributes:
        hidden_sizes: Widths of the hidden ReLU layers of both actor and critic.
        layer_norm: Layer normalisation of every hidden layer of both networks (before its
            ReLU), as in the D4PG and TD-MPC lines of work; off in the paper.
        max_u: Action bound; the actor outputs ``max_u * tanh(.)``.
        actor_lr: Adam learning rate of the actor.
        critic_lr: Adam learning rate of the critic.
        buffer_size: Replay capacity in transitions (whole episodes of this many steps in all).
        polyak: Target smoothing: ``target <- polyak * target + (1 - polyak) * main``.
        action_l2: Weight of the ``(pi(s) / max_u)^2`` penalty in the actor loss.
        clip_obs: Observations and goals are clipped to ``[-clip_obs, clip_obs]`` before
            normalisation.
        norm_clip: Normalised observations and goals are clipped to ``[-norm_clip, norm_clip]``.
        norm_eps: Floor on the normaliser's standard deviation.
        gamma: Discount factor.
        clip_return: Clip the critic's target to ``[-1 / (1 - gamma), 0]`` (rewards in {-1, 0}).
        n_step: Rewards summed before the critic's target bootstraps (n-step returns, as
            multi-step HER: Yang et al. 2021): ``sum_i gamma^i r_(t+i) + gamma^n Q'(s_(t+n))``
            for i < n, cut at the episode's end, each reward recomputed for the (relabelled)
            goal. 1 is DDPG's one-step target. The later steps followed the behaviour policy,
            so n > 1 is biased, for reward that reaches n steps back per update.
        twin_critics: Two critics of the same shape, each fitted to the smaller of their two
            target values (clipped double Q, Fujimoto et al. 2018, "Addressing Function
            Approximation Error in Actor-Critic Methods"), against the value overestimation of
            a single critic; the actor and the Q-filter use the first one. Off in the paper.
        averaged_policy: Act in test episodes (each epoch's, and ``evaluate``'s) with the
            target actor, the Polyak average of the actor's recent weights (``polyak`` per
            cycle: a time constant of ``1 / (1 - polyak)`` cycles), instead of its latest
            weights, which each cycle's updates move; exploration keeps the latest. The
            updates are the same either way. Off in the paper.
        batch_size: Transitions per gradient update.
        demo_batch_size: Demonstration transitions per gradient update, drawn with HER
            relabelling from the demonstration buffer (``train --demos``) besides the
            batch_size from the replay buffer; unused without demonstrations. Nair et al.
            (2018) draw 128 of each batch of 1024 from their demonstrations.
        bc_weight: Weight of the behaviour-cloning term of the actor loss,
            ``sum_i ||pi(s_i, g_i) - a_i||^2 / demo_batch_size`` over the demonstration samples
            (samples the Q-filter drops add 0, but still count in the divisor, so the term does
            not grow as the filter lets fewer through). Nair et al. weight the Q term (and the
            action penalty) by lambda_1 = 1e-3 and the summed BC term by lambda_2 = 0.0078, about
            1 / N_D for their N_D = 128 demonstration samples. Adam's steps do not depend on the
            scale of the whole loss (but for its epsilon), so theirs is this loss with the Q term
            at weight 1 and bc_weight = lambda_2 * N_D / lambda_1, about 1000, the default.
        q_filter: Behaviour-clone only the demonstration samples whose action the current
            critic values above the actor's, ``Q(s, g, a_demo) > Q(s, g, pi(s, g))`` (Nair et
            al.'s Q-filter), so the actor stops imitating where it has become the better one.
        demo_success_only: Keep only the demonstration episodes that succeed at their last step
            (at the goal, and for soft objects undamaged); the others are dropped when the bags
            are loaded. A demonstrator whose grasp sometimes fails (a teleoperator, or the
            scripted expert on soft fruit) then teaches only what worked.
        n_rollouts_per_cycle: Rollouts per cycle; each rollout runs every worker once, so each
            worker contributes this many episodes per cycle. 0 trains offline, from a buffer
            prefilled from bags (:meth:`Trainer.prefill`).
        n_cycles: Cycles per epoch; a cycle is the rollouts, ``n_batches`` updates and one
            target update.
        n_batches: Gradient updates per cycle.
        actor_update_interval: Take the actor step in every k-th gradient update only (the
            critic steps in each), as TD3's delayed policy updates do; 1 steps both every time.
        overlap_updates: Run each cycle's gradient updates in a second thread while its
            rollouts are collected, with the policy as it was when the cycle began. The updates
            then see the episodes of the cycles before, not of this one (one cycle of lag).
            This uses a core that would otherwise wait on the environments.
        n_test_rollouts: Deterministic test episodes at the end of each epoch.
        random_eps: Probability that an exploration action is replaced by a uniform random one.
        noise_eps: Standard deviation of the Gaussian exploration noise, as a fraction of max_u.
        noise_correlation: Correlation from one step to the next of each training episode's
            exploration noise, an AR(1) process ``n_t = rho n_(t-1) + sqrt(1 - rho^2) e_t`` of
            the same standard deviation (0: independent every step, as Plappert et al.). An
            arm that comes to rest at each step's target low-passes the actions, so white noise
            mostly cancels; correlated noise moves it (DDPG's Ornstein-Uhlenbeck noise, and the
            coloured noise of Eberhard et al. 2023, serve the same end).
        object_position_noise: Standard deviation (m) of Gaussian noise on the object's
            position in the observations of the training episodes (not the test episodes', not
            the achieved goals HER relabels with), each coordinate of every step drawn afresh
            from a generator seeded by the episode's reset seed. Andrychowicz et al. (2017,
            section 4.6) retrained their real Fetch's policy so with 1 cm: acting on a camera's
            estimates it then succeeded on 5 of 5 trials instead of 2 of 5. Only for tasks whose
            observation has an ``object_position``. 0 draws nothing.
        grasp_start_fraction: Fraction of the training episodes that start with the object
            already held in the closed gripper (``Reset.start`` "grasp"), each episode drawn
            from the run's seeded generator; test episodes never do. Andrychowicz et al.
            (2017) started half of their pick-and-place training episodes so. Only for tasks
            with an object and a gripper that opens (PickAndPlace): the others refuse such a
            reset. 0 draws nothing, so a run is what it would be without the field.
        contact_start_fraction: Fraction of the training episodes that start with the closed
            gripper beside the object (``Reset.start`` "contact") instead of in the neutral pose,
            drawn as ``grasp_start_fraction`` is (from the same number, so the two together
            must not exceed 1); test episodes never do. Only for tasks with an object and a
            blocked gripper (Push, Slide). 0 for both draws nothing.
        replay_strategy: HER goal relabelling: ``"future"`` or ``"none"`` (plain replay).
        replay_k: Relabelled-to-original ratio; ``future_p = 1 - 1 / (1 + replay_k)``.
        movement_priority: Share of each sampled batch whose episodes are drawn in proportion
            to how far their achieved goal moved (the object, in the object tasks), the rest
            uniformly (``grasp_learner.her``); 0 samples uniformly and draws nothing more.
            The demonstration buffer always samples uniformly.
        limit_relabel_p: Share of the sampled transitions (replay and demonstrations, and the
            normaliser's samples) whose goal's grip limit is redrawn, log-uniformly from 0.5 to
            2 times the grip that damages the object, after the future relabelling
            (``grasp_learner.her``): a crushed episode then teaches which grip would have been
            within a limit, instead of only failure. Only for a goal with a grip limit (the soft
            task's ``grip_goal``, reward type ``sparse_grip_limit`` or ``dense_grip_limit``):
            the trainer refuses it otherwise. 0, the default, draws nothing; not measured in
            training yet.
        n_epochs: Maximum number of epochs.
        n_workers: Number of parallel environment instances (the vectorised env's num_envs).
        torch_threads: Threads torch may use for the network computations.
        ignore_observations: Observation fields the networks do not see: comma-separated names
            of the task's layout (``get_task_spec``), e.g. ``pad_normal_forces`` to learn a
            soft task without touch; empty, they see every field. The replay buffer and bags
            keep the whole observation.
        device: Where the networks and the sampled batches live: ``cpu``, or ``cuda``
            (``cuda:N``) when a CUDA GPU is present. The replay buffer, HER sampling and the
            normaliser statistics stay on the CPU; evaluation always acts on the CPU.
        seed: Seed of every random stream of the run (torch and the numpy generators).
        success_target: Stop after the first epoch at which the test success rate (over
            the last ``success_window`` epochs) is at least this value, in (0, 1]; ``None``
            disables early stopping and runs all epochs.
        success_window: Epochs whose test episodes the stop rule pools: the mean test
            success of the last ``success_window`` epochs (``success_window *
            n_test_rollouts`` episodes) must reach ``success_target``. One epoch's 10
            episodes are a small sample: a policy that succeeds on 80 % of episodes shows 9 or
            10 of 10 in 38 % of epochs, and 45 or more of 50 (5 epochs) in 5 %.
    """

    hidden_sizes: tuple[int, ...] = (256, 256, 256)
    layer_norm: bool = False
    ignore_observations: str = ""
    max_u: float = 1.0
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    buffer_size: int = 1_000_000
    polyak: float = 0.95
    action_l2: float = 1.0
    clip_obs: float = 200.0
    norm_clip: float = 5.0
    norm_eps: float = 1e-2
    gamma: float = 0.98
    clip_return: bool = True
    n_step: int = 1
    twin_critics: bool = False
    averaged_policy: bool = False
    batch_size: int = 256
    demo_batch_size: int = 128
    bc_weight: float = 1000.0
    q_filter: bool = True
    demo_success_only: bool = True
    n_rollouts_per_cycle: int = 2
    n_cycles: int = 50
    n_batches: int = 40
    actor_update_interval: int = 1
    overlap_updates: bool = False
    n_test_rollouts: int = 10
    random_eps: float = 0.3
    noise_eps: float = 0.2
    noise_correlation: float = 0.0
    object_position_noise: float = 0.0
    grasp_start_fraction: float = 0.0
    contact_start_fraction: float = 0.0
    replay_strategy: str = "future"
    replay_k: int = 4
    movement_priority: float = 0.0
    limit_relabel_p: float = 0.0
    n_epochs: int = 50
    n_workers: int = 1
    torch_threads: int = 1
    device: str = "cpu"
    seed: int = 0
    success_target: float | None = 0.95
    success_window: int = 1

    @property
    def ignored_observations(self) -> tuple[str, ...]:
        """The field names of :attr:`ignore_observations`, in order."""
        return tuple(name.strip() for name in self.ignore_observations.split(",") if name.strip())

    @property
    def future_p(self) -> float:
        """Probability that a sampled transition gets a relabelled (future) goal."""
        if self.replay_strategy == "none":
            return 0.0
        return 1.0 - 1.0 / (1.0 + self.replay_k)


def _attribute_descriptions(cls: type) -> dict[str, str]:
    """Each entry of the ``Attributes:`` section of a Google-style class docstring, as plain text.

    Inline markup goes: ````x```` becomes ``x`` and ``:meth:`f``` becomes ``f``.
    """
    _, _, section = (inspect.getdoc(cls) or "").partition("\nAttributes:\n")
    entries: dict[str, list[str]] = {}
    for line in section.splitlines():
        entry = re.match(r"^    (\w+): (.*)$", line)
        if entry:
            entries[entry[1]] = [entry[2]]
        elif line.startswith("        ") and entries:
            entries[next(reversed(entries))].append(line.strip())
        elif line.strip():
            break  # the section ends at the first line that is not indented as one
    return {
        name: re.sub(r":\w+:`([^`]*)`", r"\1", " ".join(text)).replace("``", "")
        for name, text in entries.items()
    }


FIELD_DESCRIPTIONS: dict[str, str] = _attribute_descriptions(DDPGHERConfig)
"""Every field's description, from the :class:`DDPGHERConfig` docstring."""


@dataclass(frozen=True)
class Bounds:
    """The values a numeric config field may take: finite, and between ``low`` and ``high``.

    Attributes:
        low: Smallest value, or None for no lower bound.
        high: Largest value, or None for no upper bound.
        low_open: ``low`` itself is excluded.
        high_open: ``high`` itself is excluded.
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            return False
        return self.high is None or (
            value < self.high or (not self.high_open and value == self.high)
        )

    def __str__(self) -> str:
        """The bounds as the error messages state them: ``> 0``, ``in [0, 1]``, ``in (0, 1)``."""
        if self.high is None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        if self.low is None:
            return f"{'<' if self.high_open else '<='} {self.high:g}"
        opening, closing = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"in {opening}{self.low:g}, {self.high:g}{closing}"

    def closed(self, integer: bool) -> tuple[float | None, float | None]:
        """The smallest closed range that holds these bounds (exact for integers).

        Args:
            integer: The field is an integer, so an open bound moves to the next integer.
        """
        low, high = self.low, self.high
        if integer:
            if low is not None:
                low = math.floor(low) + 1 if self.low_open else math.ceil(low)
            if high is not None:
                high = math.ceil(high) - 1 if self.high_open else math.floor(high)
        return low, high

    def is_closed(self, integer: bool) -> bool:
        """Whether :meth:`closed` states these bounds exactly."""
        return integer or not (self.low_open or self.high_open)


_POSITIVE = Bounds(0.0, low_open=True)
_NON_NEGATIVE = Bounds(0.0)
_FRACTION = Bounds(0.0, 1.0)

FIELD_BOUNDS: dict[str, Bounds] = {
    "max_u": _POSITIVE,
    "actor_lr": _POSITIVE,
    "critic_lr": _POSITIVE,
    "buffer_size": _POSITIVE,
    "polyak": _FRACTION,
    "action_l2": _NON_NEGATIVE,
    "clip_obs": _POSITIVE,
    "norm_clip": _POSITIVE,
    "norm_eps": _POSITIVE,
    "gamma": Bounds(0.0, 1.0, low_open=True, high_open=True),
    "n_step": _POSITIVE,
    "batch_size": _POSITIVE,
    "demo_batch_size": _POSITIVE,
    "bc_weight": _NON_NEGATIVE,
    # 0 rollouts per cycle trains offline, from a replay buffer prefilled from bags.
    "n_rollouts_per_cycle": _NON_NEGATIVE,
    "n_cycles": _POSITIVE,
    "n_batches": _POSITIVE,
    "actor_update_interval": _POSITIVE,
    "n_test_rollouts": _POSITIVE,
    "random_eps": _FRACTION,
    "noise_eps": _NON_NEGATIVE,
    "noise_correlation": Bounds(0.0, 1.0, high_open=True),
    "object_position_noise": _NON_NEGATIVE,
    "grasp_start_fraction": _FRACTION,
    "contact_start_fraction": _FRACTION,
    "replay_k": _NON_NEGATIVE,
    "movement_priority": _FRACTION,
    "limit_relabel_p": _FRACTION,
    "n_epochs": _POSITIVE,
    "n_workers": _POSITIVE,
    "torch_threads": _POSITIVE,
    "seed": _NON_NEGATIVE,
    "success_target": Bounds(0.0, 1.0, low_open=True),
    "success_window": _POSITIVE,
}
"""The allowed values of every numeric field (None is valid too where the field's type has it)."""


def default_presets_path() -> Path:
    """Locates ``presets.yaml`` for the copy of this package that is running.

    The file beside the module's package directory is used when it exists (running from the
    source tree). An installed module has no such file next to it, so the package's share
    directory from the ament index (``share/grasp_learner/config/presets.yaml``) is used.

    Returns:
        Path of the presets file.

    Raises:
        FileNotFoundError: If neither location holds the file.
    """
    beside_module = Path(__file__).resolve().parents[1] / PRESETS_FILE
    if beside_module.is_file():
        return beside_module
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:
        raise FileNotFoundError(
            f"{beside_module} does not exist and ament_index_python is not importable"
        ) from None
    try:
        installed = Path(get_package_share_directory(PACKAGE_NAME)) / PRESETS_FILE
    except PackageNotFoundError:
        raise FileNotFoundError(
            f"{beside_module} does not exist and package {PACKAGE_NAME!r} is not installed"
        ) from None
    if not installed.is_file():
        raise FileNotFoundError(f"neither {beside_module} nor {installed} exists")
    return installed


def load_presets(path: Path | str | None = None) -> dict[str, dict[str, Any]]:
    """Reads the named presets.

    Args:
        path: YAML file mapping preset names to mappings of config fields; defaults to
            :func:`default_presets_path`.

    Returns:
        Preset name to its raw (not yet coerced) field values.

    Raises:
        ValueError: If the file is not a mapping of names to mappings.
    """
    file = Path(path) if path is not None else default_presets_path()
    with file.open(encoding="utf-8") as stream:
        data = yaml.safe_load(stream)
    if not isinstance(data, dict):
        raise ValueError(f"{file}: expected a mapping of preset names, got {type(data).__name__}")
    presets: dict[str, dict[str, Any]] = {}
    for name, values in data.items():
        if values is None:
            values = {}
        if not isinstance(values, dict):
            raise ValueError(f"{file}: preset {name!r} must be a mapping")
        presets[str(name)] = dict(values)
    return presets


def make_config(
    preset: str,
    overrides: dict[str, Any] | None = None,
    presets_path: Path | str | None = None,
) -> DDPGHERConfig:
    """Builds a validated config from a named preset and per-run overrides.

    Fields a preset leaves out keep their dataclass defaults. Values are coerced to the
    field's type (so strings such as ``"1e-3"`` from a command line are accepted).

    Args:
        preset: Name of a preset in the presets file.
        overrides: Field values that replace the preset's.
        presets_path: Presets file; defaults to :func:`default_presets_path`.

    Returns:
        The config.

    Raises:
        ValueError: On an unknown preset, an unknown field, a value of the wrong type or a
            value out of range.
    """
    presets = load_presets(presets_path)
    if preset not in presets:
        raise ValueError(f"unknown preset {preset!r}; valid presets: {sorted(presets)}")
    return _build({**presets[preset], **(overrides or {})})


def make_saved_config(
    preset: str,
    hyperparameters: dict[str, Any],
    overrides: dict[str, Any] | None = None,
    presets_path: Path | str | None = None,
) -> DDPGHERConfig:
    """The config a saved run (its ``config.json``) trained with, ``overrides`` on top.

    A run saves every field it had, so its preset only fills the fields added since. A preset
    renamed or removed since the run was saved leaves those at the dataclass defaults (the
    paper's values) instead of refusing a run whose every value is on record.

    Raises:
        ValueError: As :func:`make_config`, for an unknown field or a value out of range.
    """
    base = load_presets(presets_path).get(preset, {})
    return _build({**base, **hyperparameters, **(overrides or {})})


def _build(values: dict[str, Any]) -> DDPGHERConfig:
    """A validated config from field values; the fields not given keep their defaults."""
    hints = typing.get_type_hints(DDPGHERConfig)
    valid = [field.name for field in dataclasses.fields(DDPGHERConfig)]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown}; valid keys: {valid}")
    coerced = {name: _coerce(name, value, hints[name]) for name, value in values.items()}
    config = DDPGHERConfig(**coerced)
    validate(config)
    return config


def validate(config: DDPGHERConfig) -> None:
    """Checks that every field of a config is in range.

    Args:
        config: The config to check.

    Raises:
        ValueError: Listing every field that is out of range.
    """
    problems: list[str] = []

    def require(ok: bool, message: str) -> None:
        if not ok:
            problems.append(message)

    require(len(config.hidden_sizes) > 0, "hidden_sizes must not be empty")
    require(all(size > 0 for size in config.hidden_sizes), "hidden_sizes must be positive")
    hints = typing.get_type_hints(DDPGHERConfig)
    for name, bounds in FIELD_BOUNDS.items():
        value = getattr(config, name)
        if value is None and type(None) in typing.get_args(hints[name]):
            continue
        require(value in bounds, f"{name} must be {bounds}, got {value}")
    require(
        config.replay_strategy in REPLAY_STRATEGIES,
        f"replay_strategy must be one of {list(REPLAY_STRATEGIES)}, got {config.replay_strategy!r}",
    )
    require(
        config.grasp_start_fraction + config.contact_start_fraction <= 1.0,
        "grasp_start_fraction + contact_start_fraction must be <= 1, got "
        f"{config.grasp_start_fraction} + {config.contact_start_fraction}",
    )
    require(
        DEVICE_PATTERN.fullmatch(config.device) is not None,
        f"device must be cpu, cuda or cuda:N, got {config.device!r}",
    )
    if problems:
        raise ValueError("invalid config: " + "; ".join(problems))


def _coerce(name: str, value: Any, hint: Any) -> Any:
    """Converts a raw preset or override value to the type of the field ``name``.

    Args:
        name: Field name, for error messages.
        value: Raw value (from YAML, a command line or a parameter server).
        hint: The field's resolved type annotation.

    Returns:
        The value as the field's type.

    Raises:
        ValueError: If the value cannot be read as that type.
    """
    try:
        if hint is bool:
            return _as_bool(value)
        if hint is int:
            return _as_int(value)
        if hint is float:
            return _as_float(value)
        if hint is str:
            if not isinstance(value, str):
                raise TypeError(f"expected a string, got {type(value).__name__}")
            return value
        if hint == tuple[int, ...]:
            if isinstance(value, str):
                value = [item for item in value.strip("[]() ").split(",") if item.strip()]
            if not isinstance(value, (list, tuple)):
                raise TypeError(f"expected a sequence of ints, got {type(value).__name__}")
            return tuple(_as_int(item) for item in value)
        if typing.get_origin(hint) in (typing.Union, types.UnionType) and set(
            typing.get_args(hint)
        ) == {float, type(None)}:
            if value is None or (isinstance(value, str) and value.lower() in ("none", "null")):
                return None
            return _as_float(value)
    except (TypeError, ValueError) as error:
        raise ValueError(f"config key {name!r}: invalid value {value!r}: {error}") from None
    raise TypeError(f"config key {name!r} has an unsupported annotation {hint!r}")


def _as_bool(value: Any) -> bool:
    """Reads a bool, also from the strings ``true`` / ``false``."""
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    raise TypeError(f"expected a bool, got {type(value).__name__}")


def _as_int(value: Any) -> int:
    """Reads an int, also from a whole float (``1e6``) or a numeric string."""
    if isinstance(value, bool):
        raise TypeError("expected an int, got bool")
    if isinstance(value, int):
        return value
    if isinstance(value, str):
        value = float(value) if any(char in value for char in ".eE") else int(value)
        if isinstance(value, int):
            return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    raise TypeError(f"expected an int, got {value!r}")


def _as_float(value: Any) -> float:
    """Reads a float from a number or a numeric string."""
    if isinstance(value, bool):
        raise TypeError("expected a float, got bool")
    if isinstance(value, (int, float, str)):
        return float(value)
    raise TypeError(f"expected a float, got {type(value).__name__}")
