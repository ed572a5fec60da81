"""The hintrl RL trainer: envs, hint sources, the hint wrapper, algorithms and the CLI."""
