# LLM hints (f=5) from the tuned embedded model: Gemma 3 270M with the LoRA adapter that
# `hint-tune train` made (models/minigrid-relative, see its manifest.json), served merged by
# a local hint server the sweep starts, on the three Minigrid envs, 3 seeds. The same budget
# and settings as configs/results_llm.yaml (the untuned model), so the two rows compare; the
# adapter answers a primitive action to a prompt in the relative encoding, so the runs ask
# for those options. PickupLoc comes first: it is the RL comparison of docs/hint-tune.md.
#   rl-trainer sweep configs/results_tuned.yaml
out: results/minigrid
algo: ppo
frames: 2048
n_envs: 8
processes: 1
seeds: [0, 1, 2]
envs: [BabyAI-PickupLoc-v0, BabyAI-GoToObj-v0, BabyAI-OpenDoor-v0]
history: 4
deadline_ms: 10000
plot: false
adapter: models/minigrid-relative
encoding: relative
prompting: zero_shot
abstraction: primitive
methods:
  - {name: llm f=5 tuned, hints: llm, hint_every: 5}
