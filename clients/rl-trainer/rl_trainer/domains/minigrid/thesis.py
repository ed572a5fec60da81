"""The thesis's Minigrid figures (Tables 5.4-5.6) and how our runs differ, for the results
page (``rl_trainer.reporting.results_page``)."""

from __future__ import annotations

from rl_trainer.reporting.thesis import ThesisComparison, ThesisEnv

ROBUSTNESS_ENVS = ("BabyAI-GoToObj-v0", "BabyAI-PickupLoc-v0")

THESIS_FIGURES = (
    "https://github.com/Vab-jain/master-thesis-codebase/blob/"
    "f5880cb11b051976a2fc19d1342abf262fc5c0c4/minigrid-rl-llm/5_RL_agent_comparison/"
)
"""The thesis's own plots (PNG in its repository, linked rather than copied)."""


# The thesis's LLM was Llama-3.3-70B through an API; ours is the embedded Gemma 3 270M.
THESIS: dict[str, ThesisEnv] = {
    "BabyAI-GoToObj-v0": ThesisEnv(
        3_000_000,
        {
            "baseline": 100.0,
            "baseline +text": 99.6,
            "oracle f=1": 100.0,
            "oracle f=5": 100.0,
            "llm f=5 embedded": 100.0,
        },
        {
            "baseline": {"50": "1.08M", "75": "1.58M"},
            "llm f=5 embedded": {"50": "120K", "75": "180K"},
        },
        "results_gotoobj_final",
    ),
    "BabyAI-OpenDoor-v0": ThesisEnv(
        3_000_000,
        {
            "baseline": 74.2,
            "baseline +text": 75.9,
            "oracle f=1": 100.0,
            "oracle f=5": 96.4,
            "llm f=5 embedded": 75.0,
        },
        {
            "baseline": {"50": "475K", "75": "950K"},
            "llm f=5 embedded": {"50": "400K", "75": "800K"},
        },
        "results_opendoor_final",
    ),
    "BabyAI-PickupLoc-v0": ThesisEnv(
        5_000_000,
        {
            "baseline": 17.2,
            "baseline +text": 15.9,
            "oracle f=1": 99.4,
            "oracle f=5": 42.1,
            "llm f=5 embedded": 29.5,
        },
        {"baseline": {"25": "never"}, "llm f=5 embedded": {"25": "reached"}},
        "results_pickuploc_final",
    ),
}


DIFFERENCES = """\
## How these runs differ from the thesis's

These are our figures at a CPU budget, not a reproduction; the thesis's numbers sit beside
ours for orientation. Where they differ, these are the known reasons:

- **Budget.** 50,000 frames per run on GoToObj, 100,000 on OpenDoor and PickupLoc (LLM
  runs: 2,048), sized so that the whole grid fits about 75 minutes of an idle 2-core machine
  (`configs/results_minigrid.yaml`); the thesis ran 3M (GoToObj, OpenDoor) and 5M
  (PickupLoc) frames. Our final success is where a run stands after 2-3% of the thesis's
  frames, so a lower figure here is not a contradiction; frames to a threshold compare
  directly where both reach it.
- **Settings.** Ours, not the thesis's (those are `configs/thesis_*.yaml`): the 7×7
  egocentric view (the thesis: the full grid), the hint as one-hot plus an availability bit
  (the thesis: learned 32-d and 16-d embeddings), SB3's PPO with 8 envs × 128 steps and lr
  2.5e-4 (the thesis: torch-ac, 32 × 256, lr 1e-4 or 5e-4), hints at every due step (the
  thesis's LLM runs: with probability 0.5).
- **Window.** Our rolling success is over 100 episodes; the thesis's over 1,000, with
  thresholds only after 1,000 episodes. Both final figures are in the tables (the same
  `episodes.csv`); frames to thresholds are ours (100).
- **Seeds.** Three seeds (0, 1, 2) and bootstrap intervals; the thesis ran one seed (42).
- **The LLM.** The embedded Gemma 3 270M (4-bit) on the CPU, at a tiny budget; the thesis
  called Llama-3.3-70B through an API. Our LLM rows show that the path works and how good
  the hints are, not what a strong model does.
- **At 2,048 frames the success columns say nothing about the hints.** With the same seed,
  the hinted runs' first 2,048 frames are the same episodes, one for one, whatever the hint
  source: the oracle, the noisy oracle at q = 1.0, the untuned and the tuned model. At
  most a few late episodes differ. PPO's first policy is nearly uniform (SB3 initialises
  its action head with gain 0.01), and the hint cannot move it before the agent has learnt
  to read it. Compare the LLM rows by their hint columns; their success is the seed's.
- **Its two bugs are not reproduced.** An unparsable answer is the neutral hint (counted
  `invalid_output`), not an available `done`; a failed call is the neutral hint (counted),
  never a silent switch to the oracle.
- **Not in the thesis.** Noisy and random hints and the robustness sweep are ours:
  they have no thesis figure.
- **How much the agents use the hint** (the tables' last column: the share of hinted steps
  whose action was the hint's; chance is 1/7 ≈ 14%). Where it is near chance, the policy
  has not yet learnt to use the hint at this budget, so neither a good hint can help much
  nor a misleading one hurt: the oracle's large margins in the thesis come after millions
  of frames. Where it is below chance for a misleading source, the policy has learnt to
  avoid the hint, the thesis's discounting in its strongest form.
- **What the hints are worth** (the column before it: the share of shown hints that were
  the bot's action). The oracle's are all of them by construction and the noisy oracle's
  about 1 − q; for the LLM rows it is the model's measured quality on the states the agent
  really visited, and its bar is the best constant answer on the same states (each run's
  `summary.json`, `hint_quality.best_constant`).
- Success is the env's `is_success`, which for BabyAI is the thesis's "return > 0".
- **Speed.** Our GoToObj baseline reaches 50% in tens of thousands of frames where the
  thesis's needed about a million (Table 5.5). The settings above differ in many ways at once
  (the view, PPO's update size and learning rate); which of them matters is not measured here:
  running `configs/thesis_gotoobj.yaml` would tell.
"""


COMPARISON = ThesisComparison(
    figures=THESIS_FIGURES,
    envs=THESIS,
    robustness_envs=ROBUSTNESS_ENVS,
    differences=DIFFERENCES,
)
