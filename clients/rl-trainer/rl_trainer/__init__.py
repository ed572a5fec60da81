"""The hintrl RL trainer (skeleton: the trainer issue fills it in)."""
