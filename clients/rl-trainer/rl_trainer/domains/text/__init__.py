"""The generic text domain on the trainer's side: any text env (``wrapper``'s docstring says
what one gives) as ``Discrete(MAX_COMMANDS)`` slots over its admissible commands, masked.

``--env`` names the env:

- ``TextKeyDoor-v0``: the domain's own small game (``demo``), the default;
- ``textworld:PATH``: TextWorld games, a file or a folder (``text-games`` makes them);
- ``module:function``: a user's function returning a text env (``examples/own_env.py``);
- any id registered with Gymnasium, or Gymnasium's ``module:ID`` (the module imported first,
  as it registers its envs: ``minigrid:MiniGrid-Empty-5x5-v0``); with ``--domain text``,
  since such an id is not found from ``--env`` alone.

An env that is not a text env becomes one through ``--text-describer`` and
``--text-actions`` (``described``): a function that says its state in words, and the
commands that name its own actions. The oracle is ``--text-oracle``'s function where one is
given, else the env's ``info["oracle_command"]``, where it gives one.

>>> env = DOMAIN.make_env(oracle=True)
>>> obs, info = env.reset(seed=0)
>>> state = state_of({"wire": obs["wire"][None]}, 0)
>>> state["admissible"], info["oracle_action"], int(info["action_mask"].sum())
(['go to the study', 'inventory', 'look'], 0, 3)
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from hintrl_schemas.domains.text import ACTIONS, NAME
from rl_trainer.domains.base import EnvSettings, TrainerDomain
from rl_trainer.domains.text import demo
from rl_trainer.domains.text.described import DescribedEnv
from rl_trainer.domains.text.hooks import imported, named_callable
from rl_trainer.domains.text.textworld import PREFIX, TextWorldEnv, game_files
from rl_trainer.domains.text.wrapper import TextCommands, admissible_of, goal_of, state_of

if TYPE_CHECKING:
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


@dataclass(frozen=True)
class TextEnvOptions:
    """The text domain's env options (``TrainArgs`` fields of the same names)."""

    text_step_limit: int = 50
    """Steps before a text episode is cut short."""
    text_describer: str | None = None
    """For an env whose observations are not text: a function ``module:function``,
    (observation, info) → the state in words, or (those words, the goal)."""
    text_actions: str | None = None
    """For an env whose actions are not commands: ``module:NAME``, a list of commands
    (command i plays the env's Discrete action i), a mapping {command: action}, or a
    function (observation, info) → either, the commands admissible in that state."""
    text_oracle: str | None = None
    """The oracle (``--hints oracle``, hint quality) instead of ``info["oracle_command"]``:
    a function ``module:function``, (description, admissible commands, info) → the command
    to hint, or None."""


def base_env(env_id: str, limit: int, *, commands: bool = True) -> gym.Env[Any, Any]:
    """The env ``env_id`` names (the module docstring's forms); ``commands``: its actions are
    command strings (else its own, which ``--text-actions`` names)."""
    if env_id == demo.ENV_ID:
        return demo.KeyDoorEnv()
    if env_id.startswith(PREFIX):
        return TextWorldEnv(game_files(env_id.removeprefix(PREFIX)), max_steps=limit + 1)
    registered = registered_id(env_id)
    if registered is not None:
        made: gym.Env[Any, Any] = gym.make(registered, disable_env_checker=True)
        # Unwrapped for command strings: Gymnasium's wrappers expect the action space's own
        # actions (and the text domain has its own step limit).
        return made.unwrapped if commands else made
    env: gym.Env[Any, Any] = named_callable(env_id, "--env")()
    return env


def registered_id(env_id: str) -> str | None:
    """The Gymnasium id that ``env_id`` names: itself, or the ID of ``module:ID`` (an ID is
    no Python name: it has a dash, as in ``-v0``); None for neither."""
    if env_id in gym.registry:
        return env_id
    module, colon, name = env_id.partition(":")
    if not colon or all(part.isidentifier() for part in name.split(".")):
        return None
    imported(module, env_id, "--env")
    if name not in gym.registry:
        raise ValueError(f"--env {env_id!r}: importing {module} registers no env {name!r}")
    return name


def env_factory(settings: EnvSettings) -> gym.Env[Any, Any]:
    options = settings.options or TextEnvOptions()
    env = base_env(settings.env_id, options.text_step_limit, commands=not options.text_actions)
    if options.text_describer or options.text_actions:
        env = DescribedEnv(env, describer=options.text_describer, actions=options.text_actions)
    hook = named_callable(options.text_oracle, "--text-oracle") if options.text_oracle else None
    return TextCommands(
        env,
        limit=options.text_step_limit,
        oracle=settings.oracle,
        oracle_sample=settings.oracle_sample,
        oracle_hook=hook,
    )


def owns_env(env_id: str) -> bool:
    """The demo, TextWorld games, and any ``module:function``: no other domain's ids have a
    colon."""
    return env_id == demo.ENV_ID or ":" in env_id


def takes_env(env_id: str) -> bool:
    """What it owns, and, named with ``--domain text``, any id registered with Gymnasium."""
    return owns_env(env_id) or env_id in gym.registry


@cache
def features_extractor() -> type[BaseFeaturesExtractor]:
    """The policy's input: the hashed n-grams of the text and of each command slot, and the
    hint keys as they are; ``wire`` is left out. Built on first use (torch)."""
    import torch
    from stable_baselines3.common.preprocessing import get_flattened_obs_dim
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class TextFeatures(BaseFeaturesExtractor):
        def __init__(self, observation_space: gym.spaces.Dict) -> None:
            self.keys = [k for k in observation_space.spaces if k != "wire"]
            size = sum(get_flattened_obs_dim(observation_space[k]) for k in self.keys)
            super().__init__(observation_space, size)

        def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
            return torch.cat([observations[k].float().flatten(1) for k in self.keys], dim=1)

    return TextFeatures


DOMAIN = TrainerDomain(
    name=NAME,
    actions=ACTIONS,
    default_env=demo.ENV_ID,
    owns_env=owns_env,
    takes_env=takes_env,
    env_factory=env_factory,
    state_of=state_of,
    goal_of=goal_of,
    features_extractor=features_extractor,
    env_options=TextEnvOptions,
    has_action_masks=True,
    action_names_of=admissible_of,
    wire_only_keys=("wire",),
    evaluator="rl_trainer.domains.text.evaluate:run_text",
    # hint-eval makes its envs with the options that train on them: the same flags.
    eval_options=TextEnvOptions,
)

__all__ = ["DOMAIN", "TextEnvOptions", "base_env", "env_factory", "state_of"]
