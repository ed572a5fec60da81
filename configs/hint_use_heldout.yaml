# Issue 26's default --hint-use, chosen on a held-out seed (as issue 17 chose prompts): the
# screen's settings (configs/hint_use_screen.yaml) on seed 2, which the screen (seeds 0, 1)
# never ran. Every mode on each of the screen's sources; the observation mode and the
# baseline run here too, so that the held-out comparison needs no other folder.
#   rl-trainer sweep configs/hint_use_heldout.yaml
#   python -m rl_trainer.reporting.hint_use_report
out: results/hint_use_heldout
# The prior as these runs were made, its head start kept (--prior-decay 0; docs/hint-use.md)
prior_decay: 0
algo: ppo
n_envs: 8
processes: 2
seeds: [2]
history: 4
# --prior-decay counted hinted steps when these runs were made (frames is the default now)
prior_decay_unit: hinted
plot: false
hint_quality: false
envs:
  BabyAI-PickupLoc-v0: {frames: 100_000, eval_every: 20_000}
  BabyAI-GoToObj-v0: {frames: 50_000, eval_every: 10_000}
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=1 observation, hints: oracle, hint_every: 1, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=1 prior, hints: oracle, hint_every: 1, hint_use: prior, envs: [BabyAI-PickupLoc-v0]}
  - {name: oracle f=1 kickstart, hints: oracle, hint_every: 1, hint_use: kickstart, envs: [BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0 observation, hints: noisy, noise: 1.0, hint_every: 1, envs: [BabyAI-GoToObj-v0]}
  - {name: noisy q=1.0 prior, hints: noisy, noise: 1.0, hint_every: 1, hint_use: prior, envs: [BabyAI-GoToObj-v0]}
  - {name: noisy q=1.0 kickstart, hints: noisy, noise: 1.0, hint_every: 1, hint_use: kickstart, envs: [BabyAI-GoToObj-v0]}
  - {name: random observation, hints: random, hint_every: 1, envs: [BabyAI-GoToObj-v0]}
  - {name: random prior, hints: random, hint_every: 1, hint_use: prior, envs: [BabyAI-GoToObj-v0]}
  - {name: random kickstart, hints: random, hint_every: 1, hint_use: kickstart, envs: [BabyAI-GoToObj-v0]}
  # The prior with its head start falling over 10% of the budget's hinted steps, the
  # decay the screen chose on seeds 0 and 1 (configs/hint_use_decay.yaml)
  - {name: oracle f=1 prior d=0.1, hints: oracle, hint_every: 1, hint_use: prior, prior_decay: 0.1, envs: [BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0 prior d=0.1, hints: noisy, noise: 1.0, hint_every: 1, hint_use: prior, prior_decay: 0.1, envs: [BabyAI-GoToObj-v0]}
  - {name: random prior d=0.1, hints: random, hint_every: 1, hint_use: prior, prior_decay: 0.1, envs: [BabyAI-GoToObj-v0]}
  # ... and with its trust held at or above 0 (--prior-floor 0), which the screen's seeds
  # chose over no floor (configs/hint_use_floor.yaml)
  - {name: oracle f=1 prior d=0.1 floor=0, hints: oracle, hint_every: 1, hint_use: prior, prior_decay: 0.1, prior_floor: 0, envs: [BabyAI-PickupLoc-v0]}
  - {name: noisy q=1.0 prior d=0.1 floor=0, hints: noisy, noise: 1.0, hint_every: 1, hint_use: prior, prior_decay: 0.1, prior_floor: 0, envs: [BabyAI-GoToObj-v0]}
  - {name: random prior d=0.1 floor=0, hints: random, hint_every: 1, hint_use: prior, prior_decay: 0.1, prior_floor: 0, envs: [BabyAI-GoToObj-v0]}
