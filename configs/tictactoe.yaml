# TicTacToe (thesis section 5.3.1): the masked DQN against the random opponent, the baseline
# against oracle hints (f=1, f=5), LLM hints (f=5, f=10), random hints and the hint as an
# index (Figure 5.7), three seeds; the baseline and oracle hints against the heuristic too,
# and the baseline in self-play: 30 runs of 20,000 frames (some 5,700 games each), about
# 5 CPU-minutes in all (measured: 4 min 49 s; 20 min of wall time on 2 cores that others
# loaded to 20).
# The agent makes at most 5 moves a game, so with f=5 or f=10 its only hint is at its first
# move, where the mock's heuristic and the oracle agree: those runs coincide with the mock.
#   rl-trainer sweep configs/tictactoe.yaml      (then: rl-trainer report results/tictactoe)
out: results/tictactoe
domain: tictactoe
algo: dqn
opponent: random
frames: 20000
n_envs: 8
processes: 2
seeds: [0, 1, 2]
backend: mock          # the local hint server's backend; drop it for the embedded model
deadline_ms: 1000
methods:
  - {name: baseline, hints: none}
  - {name: oracle f=1, hints: oracle, hint_every: 1}
  - {name: oracle f=5, hints: oracle, hint_every: 5}
  - {name: llm f=5 (mock), hints: llm, hint_every: 5}
  - {name: llm f=10 (mock), hints: llm, hint_every: 10}
  - {name: random f=1, hints: random, hint_every: 1}
  - {name: oracle f=1 index, hints: oracle, hint_every: 1, hint_encoding: index}
  - {name: baseline, hints: none, opponent: heuristic}
  - {name: oracle f=1, hints: oracle, hint_every: 1, opponent: heuristic}
  - {name: baseline, hints: none, opponent: self}
