# A sweep that finishes on a 2-core laptop in a few minutes: GoToObj, PPO, two seeds, the
# baseline against oracle hints (f=1 and f=5) and LLM hints from the mock backend.
#   rl-trainer sweep configs/short.yaml      (then: rl-trainer report runs/short)
out: runs/short
algo: ppo
frames: 20000
n_envs: 8
processes: 2
seeds: [0, 1]
envs: [BabyAI-GoToObj-v0]
backend: mock          # the local hint server's backend; drop it for the embedded model
deadline_ms: 1000
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
  - {name: oracle f=5, hints: oracle, hint_every: 5}
  - {name: llm f=5 (mock), hints: llm, hint_every: 5}
