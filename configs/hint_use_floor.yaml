# Issue 26: the decayed prior (configs/hint_use_decay.yaml) with its trust held at or above 0
# (--prior-floor 0), against random hints' cost: the decayed prior's learnt trust ended
# below 0 on the held-out seed (the agent avoided the action a random hint names). On the
# screen's seeds (0, 1), beside the decay screen's runs in the same folder.
#   rl-trainer sweep configs/hint_use_floor.yaml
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
prior_decay: 0.1
prior_floor: 0
envs:
  BabyAI-GoToObj-v0: {frames: 50_000, eval_every: 0}
methods:
  - {name: random prior d=0.1 floor=0, hints: random, hint_every: 1}
  - {name: noisy q=1.0 prior d=0.1 floor=0, hints: noisy, noise: 1.0, hint_every: 1}
