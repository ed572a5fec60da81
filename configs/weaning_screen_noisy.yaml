# The weaning screen's two rows that did not fit its first round, on OpenDoor (the level where
# distillation teaches at 100,000 frames): hint dropout (a due hint withheld with probability
# 0.5) and the noisy oracle (wrong on half of its hints, q = 0.5), the latter both through
# self-distillation, whose teacher weighs a hint by what following it returned, and through
# LLM4Teach's schedule, which copies a hint with a weight of 10. The same settings and seeds
# as configs/weaning_screen.yaml, into the same folder, so that the baseline and the random
# controls beside them are the screen's own runs.
# Not run to its end yet: started 2026-12-25 14:54Z at commit 2bb29dc and stopped for the
# hinter's tuning after 40,000 frames of its first run (the bot as the source makes an
# OpenDoor run of 100,000 frames about 50 minutes of a core); the sweep resumes from its
# checkpoints.
#   rl-trainer sweep configs/weaning_screen_noisy.yaml
#   rl-trainer report results/weaning_screen
out: results/weaning_screen
algo: ppo
n_envs: 8
processes: 1
seeds: [0, 1]
history: 4
plot: false
hint_quality: false
mission_tokens: true
hint_every: 5
envs:
  BabyAI-OpenDoor-v0: {frames: 100_000}
methods:
  - {name: noisy q=0.5 f=5 prior+kickstart self, hints: noisy, noise: 0.5, hint_use: prior+kickstart, kickstart_teacher: self}
  - {name: noisy q=0.5 f=5 prior+kickstart llm4teach, hints: noisy, noise: 0.5, hint_use: prior+kickstart, kickstart_preset: llm4teach}
  - {name: oracle f=5 prior dropout 0.5, hints: oracle, hint_use: prior, hint_probability: 0.5}
