# Issue 26: the prior's head start let fall (--prior-decay), against the cost the screen
# measured (configs/hint_use_screen.yaml: always-wrong hints cost the prior 10 points on
# GoToObj at 50,000 frames, random ones 16, and 22 on the held-out seed). g0 falls to 0 over
# d × the budget's frames counted in hinted steps; the trust the source earned (speed·w)
# stays. The same sources and settings as the screen, on its seeds (0, 1); the screen's
# prior rows are d = 0.
#   rl-trainer sweep configs/hint_use_decay.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use_decay
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1]
history: 4
plot: false
hint_quality: false
hint_use: prior
# --prior-decay counted hinted steps when these runs were made (frames is the default now)
prior_decay_unit: hinted
envs:
  BabyAI-GoToObj-v0: {frames: 50_000, eval_every: 0}
  BabyAI-PickupLoc-v0: {frames: 100_000, eval_every: 0}
methods:
  - {name: noisy q=1.0 prior d=0.1, hints: noisy, noise: 1.0, hint_every: 1, prior_decay: 0.1, envs: [BabyAI-GoToObj-v0]}
  - {name: random prior d=0.1, hints: random, hint_every: 1, prior_decay: 0.1, envs: [BabyAI-GoToObj-v0]}
  - {name: oracle f=1 prior d=0.1, hints: oracle, hint_every: 1, prior_decay: 0.1, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=5 prior d=0.1, hints: oracle, hint_every: 5, prior_decay: 0.1, envs: [BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0 prior d=0.25, hints: noisy, noise: 1.0, hint_every: 1, prior_decay: 0.25, envs: [BabyAI-GoToObj-v0]}
  - {name: random prior d=0.25, hints: random, hint_every: 1, prior_decay: 0.25, envs: [BabyAI-GoToObj-v0]}
  - {name: oracle f=1 prior d=0.25, hints: oracle, hint_every: 1, prior_decay: 0.25, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=5 prior d=0.25, hints: oracle, hint_every: 5, prior_decay: 0.25, envs: [BabyAI-PickupLoc-v0]}
