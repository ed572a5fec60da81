# Issue 26: a level the baseline does not solve at a CPU budget (docs/hint-use.md):
# BabyAI-UnlockPickup (get the key, open the door, pick up the box behind it; the BabyAI bot
# solves it in 15-20 steps, the episode ends after 72), the baseline against the oracle at
# f=5 with the prior; one seed at 100,000 frames, what a shared 2-core machine had room for.
# Then the oracle at every step (f=1), the head start kept, to tell whether f=5 fails for its
# sparsity or the prior cannot carry this level at all. (f=1 with the default decay, 0.1, was
# stopped at 40,000 frames: 19 wins in its first 4,504 frames, none after, the hint followed
# on 11% of steps by then; docs/hint-use.md.)
#   rl-trainer sweep configs/hint_use_unsolved.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use
# The prior as these runs were made, its head start kept (--prior-decay 0; docs/hint-use.md)
prior_decay: 0
algo: ppo
n_envs: 8
processes: 1
seeds: [0]
history: 4
plot: false
hint_quality: false
envs:
  BabyAI-UnlockPickup-v0: {frames: 100_000, eval_every: 20_000}
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=5 prior, hints: oracle, hint_every: 5, hint_use: prior}
  - {name: oracle f=1 prior, hints: oracle, hint_every: 1, hint_use: prior}
