# Issue 27: the seed's headline at its own budget (Table 5.4: PickupLoc at 5,000,000 frames,
# oracle f=1 99.4% final success against the baseline's 17.2%), with the thesis's settings
# (configs/thesis_pickuploc.yaml's: the full grid, the hint as a learned embedding, torch-ac's
# PPO hyperparameters, a 1,000-episode window), its seed 42 first. Checkpointed every
# 250,000 frames, so a stopped sweep resumes where it was:
#   rl-trainer sweep configs/thesis_budget.yaml
out: results/thesis
algo: ppo
frames: 5_000_000
checkpoint_every: 250_000
n_envs: 32
vec: dummy
processes: 2
seeds: [42]
envs: [BabyAI-PickupLoc-v0]
observation: full
hint_input: embedding
ppo_steps: 256
learning_rate: 5.0e-4
ent_coef: 0.015
metrics_window: 1000
history: 4
plot: false
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
