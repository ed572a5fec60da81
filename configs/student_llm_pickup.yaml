# Issue 28's last question on PickupLoc at the issue's 500,000 frames: the yardsticks for the
# LLM-through-the-student runs of configs/student_llm.yaml's header (PickupLoc, 500K), the
# baseline and the oracle at the same cadence and prior (f=5, --prior-decay 0.1, the mode
# issue 26's grid ran), the same PPO settings, 3 seeds, into the same folder:
#   rl-trainer sweep configs/student_llm_pickup.yaml
out: results/student_llm
algo: ppo
n_envs: 8
processes: 2
seeds: [0, 1, 2]
history: 0
plot: false
hint_use: prior
prior_decay: 0.1
# counted in hinted steps when these runs were made (frames is the default now)
prior_decay_unit: hinted
envs:
  BabyAI-PickupLoc-v0: {frames: 500_000, eval_every: 100_000}
methods:
  - {name: baseline 500K, hints: none, hint_use: observation}
  - {name: oracle f=5 prior d=0.1 500K, hints: oracle, hint_every: 5}
