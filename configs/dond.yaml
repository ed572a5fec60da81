# Deal-or-No-Deal (thesis section 5.3.2): MaskablePPO (algo ppo on a masked domain) against
# the value-aware partner (the thesis's heuristic can be exploited by "propose, then AGREE",
# 6.2 of 10, which every agent learnt whatever its hints; results/dond/DoND-heuristic-v0
# keeps those runs); the baseline against expert hints (every step and every
# 5th), the noisy expert, random hints and LLM hints (the mock backend: the expert without the
# partner's values), three seeds. Hints enter as the thesis's structured features (act
# one-hot, proposal ÷ counts, confidence, availability). 18 runs of 30,000 frames (some
# 15,000 negotiations each; the return levels off by about 15,000 frames, BENCHMARKS.md).
#   rl-trainer sweep configs/dond.yaml      (then: rl-trainer report results/dond)
# The thesis's network: one hidden layer of 64 for the policy and the value, lr 3e-4 (as
# benchmarks/dond.py); the report gives the 100-episode rolling return and deal rate.
out: results/dond
# The prior as these runs were made, its head start kept (--prior-decay 0; docs/hint-use.md)
prior_decay: 0
domain: dond
env: DoND-value-aware-v0
algo: ppo
net_arch: [64]
learning_rate: 3.0e-4
frames: 30000
n_envs: 8
processes: 2
seeds: [0, 1, 2]
hint_encoding: structured
history: 4
backend: mock          # the local hint server's backend; drop it for the embedded model
deadline_ms: 1000
methods:
  - {name: baseline, hints: none}
  - {name: expert f=1, hints: oracle, hint_every: 1}
  - {name: expert f=5, hints: oracle, hint_every: 5}
  - {name: noisy expert q=0.2, hints: noisy, hint_every: 1, noise: 0.2}
  - {name: random f=1, hints: random, hint_every: 1}
  - {name: llm f=1 (mock), hints: llm, hint_every: 1}
  # The hint as a policy prior (--hint-use prior, docs/hint-use.md): an observation alone
  # must be learnt before it helps, and at this budget every agent above settles for taking
  # the partner's counter-offer; the prior follows the hint from the first update. The
  # prior reads the hinted action, so these hints enter as the one-hot over the 129 actions.
  - {name: expert f=1 prior, hints: oracle, hint_every: 1, hint_encoding: onehot, hint_use: prior}
  - {name: expert f=5 prior, hints: oracle, hint_every: 5, hint_encoding: onehot, hint_use: prior}
  - {name: noisy expert q=0.2 prior, hints: noisy, hint_every: 1, noise: 0.2, hint_encoding: onehot, hint_use: prior}
  - {name: random f=1 prior, hints: random, hint_every: 1, hint_encoding: onehot, hint_use: prior}
  - {name: llm f=1 (mock) prior, hints: llm, hint_every: 1, hint_encoding: onehot, hint_use: prior}
