# Issue 27, Table 5.5's env at the thesis's budget: BabyAI-GoToObj-v0, 3,000,000 frames, the
# thesis's settings (configs/thesis_gotoobj.yaml's), seed 42; the thesis's baseline reaches 50%
# at 1.08M frames. A config of its own so that it can run beside configs/thesis_budget.yaml's
# sweep without two sweeps sharing a run:
#   rl-trainer sweep configs/thesis_budget_gotoobj.yaml
out: results/thesis
algo: ppo
frames: 3_000_000
checkpoint_every: 250_000
n_envs: 32
vec: dummy
processes: 2
seeds: [42]
envs: [BabyAI-GoToObj-v0]
observation: full
hint_input: embedding
ppo_steps: 256
learning_rate: 1.0e-4
ent_coef: 0.01
metrics_window: 1000
history: 4
plot: false
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
