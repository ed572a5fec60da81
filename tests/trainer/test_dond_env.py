"""The Deal-or-No-Deal env: scenario rules, masks, rewards, the partners' rules and the expert."""

from __future__ import annotations

import doctest
import itertools
import json
from collections import Counter
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hintrl_schemas.domains.dond
import rl_trainer.domains.dond.dataset
import rl_trainer.domains.dond.env
import rl_trainer.domains.dond.partners
import rl_trainer.domains.dond.scenarios
from hintrl_schemas.domains.dond import (
    ACTIONS,
    N_ACTIONS,
    Act,
    NegotiationState,
    action_index,
    allocations_within,
    decode_action,
    legal_actions,
    remainder,
    worth,
)
from rl_trainer.domains.dond import dataset as dond_dataset
from rl_trainer.domains.dond.env import DondEnv, observe
from rl_trainer.domains.dond.partners import (
    THESIS_HORIZON,
    BargainerPartner,
    HeuristicPartner,
    PartnerView,
    RandomPartner,
    ValueAwarePartner,
    expert_action,
)
from rl_trainer.domains.dond.references import EXPERT, EXPLOIT, play
from rl_trainer.domains.dond.scenarios import (
    Scenario,
    check_scenario,
    format_scenario,
    read_scenarios,
    sample_scenario,
)

# Mine: the book 4, balls 2 each. The partner's: hats 3 each, the book and balls 1 each.
S = Scenario(counts=(1, 2, 3), my_values=(4, 0, 2), partner_values=(1, 3, 1))
END, AGREE, INSIST, DISAGREE = (
    action_index(a) for a in (Act.END, Act.AGREE, Act.INSIST, Act.DISAGREE)
)


def propose(b: int, h: int, k: int) -> int:
    return action_index(Act.PROPOSE, (b, h, k))


def env_on(
    scenario: Scenario, *, agent_starts: bool = True, **kwargs: Any
) -> tuple[DondEnv, dict[str, Any]]:
    env = DondEnv(agent_starts=agent_starts, **kwargs)
    _, info = env.reset(seed=0, options={"scenario": scenario})
    return env, info


@pytest.mark.parametrize(
    "module",
    [
        hintrl_schemas.domains.dond,
        rl_trainer.domains.dond.scenarios,
        rl_trainer.domains.dond.partners,
        rl_trainer.domains.dond.env,
        rl_trainer.domains.dond.dataset,
    ],
    ids=lambda m: m.__name__,
)
def test_docstring_examples(module: ModuleType) -> None:
    result = doctest.testmod(module)
    assert result.attempted > 0
    assert result.failed == 0


# Scenarios -----------------------------------------------------------------------------------


def test_sampled_scenarios_keep_every_rule() -> None:
    rng = np.random.default_rng(0)
    drawn = [sample_scenario(rng) for _ in range(3000)]
    for s in drawn:
        assert all(1 <= c <= 4 for c in s.counts)
        assert 5 <= sum(s.counts) <= 7
        assert worth(s.my_values, s.counts) == 10 == worth(s.partner_values, s.counts)
        pairs = list(zip(s.my_values, s.partner_values, strict=True))
        assert all(a > 0 or b > 0 for a, b in pairs)
        assert any(a > 0 and b > 0 for a, b in pairs)
    # The sampler reaches every allowed count vector, not a few favourites.
    allowed = {c for c in itertools.product(range(1, 5), repeat=3) if 5 <= sum(c) <= 7}
    assert {s.counts for s in drawn} == allowed


def test_the_sampler_is_seeded() -> None:
    first = [sample_scenario(np.random.default_rng(7)) for _ in range(3)]
    again = [sample_scenario(np.random.default_rng(7)) for _ in range(3)]
    assert first == again
    assert sample_scenario(np.random.default_rng(8)) != first[0]


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        (Scenario((0, 3, 3), (0, 2, 2), (0, 2, 2)), "count"),
        (Scenario((1, 1, 2), (4, 2, 2), (4, 2, 2)), "items in all"),
        (Scenario((1, 2, 3), (4, 0, 1), (1, 3, 1)), "total 10"),
        (Scenario((1, 2, 3), (4, 0, 2), (4, 0, 2)), "at least one agent"),
        (Scenario((2, 2, 2), (5, 0, 0), (0, 3, 2)), "both agents"),
    ],
)
def test_a_scenario_breaking_a_rule_is_refused(scenario: Scenario, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_scenario(scenario)
    with pytest.raises(ValueError, match=message):
        DondEnv(scenarios=[scenario])


def test_scenario_file_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    scenarios = [sample_scenario(rng) for _ in range(20)]
    path = tmp_path / "scenarios.txt"
    path.write_text("# me, then the partner\n\n" + "\n".join(map(format_scenario, scenarios)))
    assert read_scenarios(path) == scenarios
    env = DondEnv(scenarios=read_scenarios(path))
    seen = {env.reset(seed=seed)[1]["state"].counts for seed in range(40)}
    assert seen <= {s.counts for s in scenarios}


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1 4 2 0 3 2", "twelve integers"),
        ("1 4 2 0 3 x 1 1 2 3 3 1", "twelve integers"),
        ("1 4 2 0 3 2 1 1 3 3 2 1", "counts must agree"),
        ("1 4 2 0 3 2 1 4 2 0 3 2", "at least one agent"),
    ],
)
def test_a_bad_scenario_line_is_refused_with_its_number(
    tmp_path: Path, line: str, message: str
) -> None:
    path = tmp_path / "bad.txt"
    path.write_text(format_scenario(S) + "\n" + line + "\n")
    with pytest.raises(ValueError, match=rf"bad.txt:2: .*{message}"):
        read_scenarios(path)


# Masks and observations ----------------------------------------------------------------------


def test_the_opening_mask_is_the_proposals_within_the_counts_and_end() -> None:
    env, info = env_on(S)
    mask = info["action_mask"]
    assert mask.shape == (N_ACTIONS,)
    assert mask.dtype == bool
    assert np.array_equal(mask, env.action_masks())
    legal = {ACTIONS[i] for i in np.flatnonzero(mask)}
    proposals = {f"PROPOSE({b},{h},{k})" for b in range(2) for h in range(3) for k in range(4)}
    assert legal == proposals | {"END"}


def test_the_mask_follows_the_turn_state() -> None:
    env, _ = env_on(S)
    # My proposal is refused: the partner counters, so I may agree, disagree or insist.
    _, _, terminated, _, info = env.step(propose(1, 2, 3))
    assert not terminated
    mask = info["action_mask"]
    assert mask[AGREE]
    assert mask[DISAGREE]
    assert mask[INSIST]
    assert mask[END]
    assert not mask[propose(2, 0, 0)]
    assert not mask[propose(0, 3, 0)]
    assert np.array_equal(mask, env.action_masks())


def test_an_illegal_action_ends_the_episode_without_a_deal() -> None:
    env, _ = env_on(S)
    _, reward, terminated, _, info = env.step(AGREE)  # nothing on the table
    assert (reward, terminated, info["is_success"], info["illegal_action"]) == (
        0.0,
        True,
        False,
        True,
    )
    env, _ = env_on(S)
    _, reward, terminated, _, info = env.step(propose(2, 0, 0))  # one book only
    assert (reward, terminated, info["illegal_action"]) == (0.0, True, True)


def test_the_observation_is_the_thesis_s_eighteen_values_and_my_last_offer() -> None:
    env = DondEnv(agent_starts=False)
    obs, _ = env.reset(seed=0, options={"scenario": S})
    # The heuristic partner opened with one of each item for me; I have not offered yet.
    thesis = [1 / 4, 2 / 4, 3 / 4, 0.4, 0.0, 0.2, 0, 0, 0, 1, 0, 0, 0, 0, 1, 1 / 2, 1 / 3, 0.9]
    assert np.allclose(obs["negotiation"], [*thesis, 0, 0, 0, 0])
    obs, *_ = env.step(propose(1, 1, 3))  # worth 3 to it, refused: it counters again
    assert np.allclose(obs["negotiation"][18:], [1, 1 / 2, 1, 1])
    assert env.observation_space.contains(obs)
    assert env.observation_space.contains(obs)
    revealed = DondEnv(agent_starts=False, reveal_partner_values=True)
    obs, _ = revealed.reset(seed=0, options={"scenario": S})
    assert np.allclose(obs["negotiation"][6:9], [0.1, 0.3, 0.1])


def test_observe_before_the_partner_has_moved() -> None:
    state = NegotiationState(S.counts, S.my_values, None, None, None, 10)
    values = observe(state, None)
    assert values.shape == (22,)
    assert not values[6:17].any()
    assert values[17] == 1.0
    assert not values[18:].any()


def test_two_histories_that_call_for_different_acts_look_different() -> None:
    # The same counts, values, partner offer and turn; only my last offer differs, and with
    # it whether INSIST gets a deal: the thesis's 18 values cannot tell them apart.
    partner = HeuristicPartner(S)
    insist_wins = NegotiationState(S.counts, S.my_values, Act.PROPOSE, (1, 1, 1), (0, 1, 2), 7)
    insist_loses = NegotiationState(S.counts, S.my_values, Act.PROPOSE, (1, 1, 1), (1, 2, 0), 7)
    wins = partner.accepts(remainder(S.counts, (0, 1, 2)), insisted=True, turns_remaining=6)
    loses = partner.accepts(remainder(S.counts, (1, 2, 0)), insisted=True, turns_remaining=6)
    assert (wins, loses) == (True, False)
    a, b = observe(insist_wins, None), observe(insist_loses, None)
    assert np.array_equal(a[:18], b[:18])
    assert not np.array_equal(a, b)


def test_gymnasium_accepts_the_env() -> None:
    check_env(DondEnv(oracle=True), skip_render_check=True)


# Rewards -------------------------------------------------------------------------------------


def test_the_partner_accepting_pays_the_agent_its_proposal() -> None:
    # The thesis's env overwrote `done` and paid 0 here.
    env, _ = env_on(S)
    _, reward, terminated, truncated, info = env.step(propose(1, 0, 3))  # it keeps both hats: 6
    assert (terminated, truncated, info["is_success"]) == (True, False, True)
    assert reward == 10.0 == info["return_raw"]
    assert info["deal"] == (1, 0, 3)
    assert info["return_normalised"] == pytest.approx(
        10.0 / HeuristicPartner(S).best_deal_value(THESIS_HORIZON)
    )


def test_agreeing_pays_the_partner_offer() -> None:
    env, _ = env_on(S, agent_starts=False)
    _, reward, terminated, _, info = env.step(AGREE)  # its offer: one of each for me
    assert (reward, terminated, info["is_success"], info["deal"]) == (6.0, True, True, (1, 1, 1))


def test_insisting_repeats_my_offer_and_lowers_the_heuristic_bar() -> None:
    env, _ = env_on(S)
    # (1, 1, 1) for me leaves it (0, 1, 2), worth 5: refused at 0.55, accepted at 0.5.
    _, reward, terminated, _, info = env.step(propose(1, 1, 1))
    assert (reward, terminated) == (0.0, False)
    assert info["state"].my_last_offer == (1, 1, 1)
    _, reward, terminated, _, info = env.step(INSIST)
    assert (reward, terminated, info["deal"]) == (6.0, True, (1, 1, 1))


def test_end_and_running_out_of_turns_pay_nothing() -> None:
    env, _ = env_on(S)
    _, reward, terminated, _, info = env.step(END)
    assert (reward, terminated, info["is_success"]) == (0.0, True, False)
    for agent_starts in (True, False):
        env, info = env_on(S, agent_starts=agent_starts)
        moves = 0
        terminated = False
        while not terminated:
            # Everything for me: the heuristic partner never accepts it.
            _, reward, terminated, _, info = env.step(propose(1, 2, 3))
            moves += 1
            assert reward == 0.0
        # Ten turns over both agents: five each.
        assert moves == 5
        assert info["state"].turns_remaining == 0
        assert not info["is_success"]


def test_an_episode_does_not_go_on_after_its_end() -> None:
    env, _ = env_on(S)
    env.step(END)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(END)


def test_episodes_are_seeded() -> None:
    def play(seed: int) -> list[Any]:
        env = DondEnv(partner="random")
        rng = np.random.default_rng(seed)
        _, info = env.reset(seed=seed)
        trace: list[Any] = [info["state"]]
        terminated = False
        while not terminated:
            action = int(rng.choice(np.flatnonzero(info["action_mask"])))
            _, reward, terminated, _, info = env.step(action)
            trace += [action, reward, info["state"]]
        return trace

    assert play(5) == play(5)
    assert play(5) != play(6)


# Partners ------------------------------------------------------------------------------------


def test_the_heuristic_partner_thresholds_and_counter_offer() -> None:
    p = HeuristicPartner(S)
    assert p.accepts((0, 2, 0), insisted=False, turns_remaining=9)  # 6
    assert not p.accepts((0, 1, 2), insisted=False, turns_remaining=9)  # 5 < 5.5
    assert p.accepts((0, 1, 2), insisted=True, turns_remaining=9)  # 5 >= 5
    assert not p.accepts((1, 1, 0), insisted=True, turns_remaining=9)  # 4
    rng = np.random.default_rng(0)
    refused = p.respond(PartnerView(Act.PROPOSE, (1, 2, 3), 9), rng)
    assert (refused.act, refused.offer_to_agent) == (Act.PROPOSE, (1, 1, 1))
    opening = p.respond(PartnerView(None, None, 10), rng)
    assert (opening.act, opening.offer_to_agent) == (Act.PROPOSE, (1, 1, 1))
    assert p.respond(PartnerView(Act.INSIST, (1, 1, 1), 7), rng).act is Act.AGREE


def test_the_value_aware_partner_keeps_what_it_values() -> None:
    p = ValueAwarePartner(S)  # its values (1, 3, 1): the hats are what it wants
    assert p.counter_offer() == (1, 0, 1)  # it keeps both hats and two balls: 8 of its 10
    rng = np.random.default_rng(0)
    refused = p.respond(PartnerView(Act.PROPOSE, (1, 2, 3), 9), rng)
    assert (refused.act, refused.offer_to_agent) == (Act.PROPOSE, p.counter_offer())
    # It accepts as the thesis's partner does.
    assert p.accepts((0, 2, 0), insisted=False, turns_remaining=9)
    assert not p.accepts((0, 1, 2), insisted=False, turns_remaining=9)


def exploit_score(partner: Any) -> float:
    return play(partner, EXPLOIT, episodes=300).raw


def expert_score(partner: Any) -> float:
    return play(partner, EXPERT, episodes=300).raw


def test_the_value_aware_partner_cannot_be_exploited_by_agreeing() -> None:
    # Against the thesis's partner the exploit keeps three quarters of the expert's return;
    # against the value-aware one under two thirds (4.9 of 8.0): offers that the partner's
    # hidden values accept are what pays.
    assert exploit_score("heuristic") > 0.72 * expert_score("heuristic")
    assert exploit_score("value-aware") < 0.65 * expert_score("value-aware")


def best_reached(scenario: Scenario, *, agent_starts: bool, max_turns: int = 10) -> float:
    """The best normalised return of a family of plays: ask for everything until the last
    move whose offer the partner can answer, then propose one allocation there; or agree
    to the partner's offer at the last move."""
    env = DondEnv(partner="bargainer", agent_starts=agent_starts, max_turns=max_turns)
    plans = [propose(*a) for a in allocations_within(scenario.counts)] + [AGREE]
    best = 0.0
    for plan in plans:
        _, info = env.reset(seed=0, options={"scenario": scenario})
        done = False
        while not done:
            t = info["state"].turns_remaining
            legal = legal_actions(info["state"])
            if plan == AGREE:
                action = AGREE if t <= 2 and AGREE in legal else propose(*scenario.counts)
            else:
                action = plan if t <= 3 else propose(*scenario.counts)
            if action not in legal:
                action = END
            _, _, done, _, info = env.step(action)
        assert info["return_normalised"] <= 1.0 + 1e-9, (scenario, agent_starts, plan)
        best = max(best, info["return_normalised"])
    return best


def test_the_bargainer_s_best_deal_is_within_reach_whoever_opens() -> None:
    # Opening, the agent's last offer is answered with 1 turn left; when the partner opens,
    # with 2 left, where a bargainer asks more: the normaliser must be the deal reachable.
    rng = np.random.default_rng(7)
    scenarios = [sample_scenario(rng) for _ in range(25)]
    for scenario in scenarios:
        for agent_starts in (True, False):
            assert best_reached(scenario, agent_starts=agent_starts) == pytest.approx(1.0), (
                scenario,
                agent_starts,
            )


def test_the_bargainer_concedes_over_the_env_s_own_turns() -> None:
    env = DondEnv(partner="bargainer", max_turns=20, agent_starts=True)
    env.reset(seed=0, options={"scenario": S})
    p = env.partner
    assert isinstance(p, BargainerPartner)
    total = worth(S.partner_values, S.counts)
    assert p.asking(20) == pytest.approx(0.8 * total)
    assert p.asking(1) == pytest.approx(0.5 * total)
    assert 0.5 * total < p.asking(10) < 0.8 * total  # halfway, not yet conceded in full
    assert best_reached(S, agent_starts=False, max_turns=20) == pytest.approx(1.0)


@pytest.mark.parametrize("max_turns", [4, 10, 20])
def test_the_turns_feature_stays_in_its_bounds(max_turns: int) -> None:
    env = DondEnv(partner="random", max_turns=max_turns)
    for seed in range(20):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        assert obs["negotiation"][17] == pytest.approx(info["state"].turns_remaining / max_turns)
        done = False
        while not done:
            obs, _, done, _, info = env.step(legal_actions(info["state"])[0])
            assert env.observation_space.contains(obs), (max_turns, obs["negotiation"][17])


def test_the_bargainer_concedes_from_its_target_to_its_bottom_line() -> None:
    p = BargainerPartner(S, target=0.8, bottom=0.5)
    asks = [p.asking(t) for t in range(10, 0, -1)]
    assert asks[0] == pytest.approx(8.0)
    assert asks[-1] == pytest.approx(5.0)
    assert all(a >= b for a, b in itertools.pairwise(asks))
    share = (0, 1, 2)  # worth 5 to it
    assert not p.accepts(share, insisted=True, turns_remaining=9)
    assert p.accepts(share, insisted=False, turns_remaining=1)
    rng = np.random.default_rng(0)
    first = p.respond(PartnerView(None, None, 10), rng)
    assert first.act is Act.PROPOSE
    assert first.offer_to_agent is not None
    assert worth(S.partner_values, remainder(S.counts, first.offer_to_agent)) >= 8
    # Asked the same at the next turn, it repeats itself: an INSIST.
    again = p.respond(PartnerView(Act.DISAGREE, None, 9), rng)
    assert (again.act, again.offer_to_agent) == (Act.INSIST, first.offer_to_agent)
    # It never accepts less than its bottom line, even at the last turn.
    assert not p.accepts((1, 0, 2), insisted=True, turns_remaining=1)  # worth 3


def test_the_random_partner_plays_only_legal_acts() -> None:
    rng = np.random.default_rng(0)
    seen: set[Act] = set()
    for _ in range(300):
        p = RandomPartner(S)
        opening = p.respond(PartnerView(None, None, 10), rng)
        assert opening.act is Act.PROPOSE  # nothing to agree to, insist on, or end yet
        seen.add(opening.act)
        move = p.respond(PartnerView(Act.DISAGREE, None, 8), rng)
        assert move.act not in (Act.AGREE, Act.DISAGREE)
        seen.add(move.act)
        move = p.respond(PartnerView(Act.PROPOSE, (1, 0, 0), 6), rng)
        seen.add(move.act)
        if move.offer_to_agent is not None:
            assert all(0 <= n <= c for n, c in zip(move.offer_to_agent, S.counts, strict=True))
    assert seen == set(Act)


# The expert ----------------------------------------------------------------------------------


def best_share_it_accepts(s: Scenario, threshold: float) -> int:
    return max(
        worth(s.my_values, a)
        for a in itertools.product(*(range(c + 1) for c in s.counts))
        if worth(s.partner_values, remainder(s.counts, a)) >= threshold * 10
    )


def test_the_expert_is_always_legal_and_always_closes_with_the_heuristic() -> None:
    env = DondEnv(partner="heuristic", oracle=True)
    insisted = 0
    for seed in range(150):
        _, info = env.reset(seed=seed)
        terminated = False
        while not terminated:
            action = info["oracle_action"]
            assert action in legal_actions(info["state"])
            insisted += action == INSIST
            _, _, terminated, _, info = env.step(action)
        assert info["is_success"]
        # At least the best share it accepts after an insist, and no more than any deal.
        assert info["return_raw"] >= best_share_it_accepts(env.scenario, 0.5)
        assert info["return_normalised"] <= 1.0
    assert insisted > 0  # the insist plan was needed somewhere


@pytest.mark.parametrize("partner", ["bargainer", "random"])
def test_the_expert_is_legal_with_every_partner(partner: Any) -> None:
    env = DondEnv(partner=partner, oracle=True)
    deals = 0
    for seed in range(80):
        _, info = env.reset(seed=seed)
        terminated = False
        while not terminated:
            assert info["oracle_action"] in legal_actions(info["state"])
            _, _, terminated, _, info = env.step(info["oracle_action"])
        deals += info["is_success"]
        assert 0.0 <= info["return_normalised"] <= 1.0
    assert deals > 0


def test_the_expert_agrees_to_an_offer_at_least_as_good_as_what_it_could_get() -> None:
    p = HeuristicPartner(S)
    # Its offer of everything beats any share it would accept.
    state = NegotiationState(S.counts, S.my_values, Act.PROPOSE, (1, 2, 3), None, 9)
    assert expert_action(state, S, p) == AGREE
    # One of each (6 for me) is worse than the 10 it accepts: propose that instead.
    state = NegotiationState(S.counts, S.my_values, Act.PROPOSE, (1, 1, 1), None, 9)
    assert decode_action(expert_action(state, S, p)) == (Act.PROPOSE, (1, 0, 3))
    # At the last turn nobody can answer a proposal: take what is offered.
    state = NegotiationState(S.counts, S.my_values, Act.PROPOSE, (1, 1, 1), None, 1)
    assert expert_action(state, S, p) == AGREE
    state = NegotiationState(S.counts, S.my_values, Act.DISAGREE, (1, 1, 1), None, 1)
    assert expert_action(state, S, p) == END


def test_the_expert_reads_the_bargainer_s_concessions() -> None:
    p = BargainerPartner(S)
    for t in (10, 6, 2):
        state = NegotiationState(S.counts, S.my_values, None, None, None, t)
        act, allocation = decode_action(expert_action(state, S, p))
        assert act is Act.PROPOSE
        assert allocation is not None
        share = remainder(S.counts, allocation)
        # Accepted at once, or after its concession when the expert insists a round later.
        now = p.accepts(share, insisted=False, turns_remaining=t - 1)
        assert now or (t >= 4 and p.accepts(share, insisted=True, turns_remaining=t - 3))


# The dataset ---------------------------------------------------------------------------------


def test_the_dataset_is_the_curated_seeded_hundred(tmp_path: Path, monkeypatch: Any) -> None:
    out = tmp_path / "dond.jsonl"
    monkeypatch.setattr("sys.argv", ["dond-dataset", "--out", str(out)])
    dond_dataset.main()
    contexts = dond_dataset.load(out)
    assert len(contexts) == 100
    assert [c["id"] for c in contexts] == list(range(100))
    acts = Counter(c["expert"]["act_type"] for c in contexts)
    assert acts == {"PROPOSE": 60, "AGREE": 30, "INSIST": 10}
    keys = set()
    for c in contexts:
        # Each state is what the seeded episode showed, and its expert act is the oracle's.
        scenario = Scenario(
            *(tuple(c["scenario"][k]) for k in ("counts", "my_values", "partner_values"))
        )
        check_scenario(scenario)
        state = c["state"]
        keys.add(json.dumps([state, c["scenario"]], sort_keys=True))
        negotiation = NegotiationState(
            tuple(state["counts"]),
            tuple(state["my_values"]),
            Act(state["partner_last_act"]) if state["partner_last_act"] else None,
            tuple(state["partner_offer"]) if state["partner_offer"] else None,
            tuple(state["my_last_offer"]) if state["my_last_offer"] else None,
            state["turns_remaining"],
        )
        expert = c["expert"]
        assert expert["action"] in legal_actions(negotiation)
        assert expert["action"] == expert_action(negotiation, scenario, HeuristicPartner(scenario))
        assert ACTIONS[expert["action"]] == expert["action_name"]
        if expert["act_type"] == "PROPOSE":
            assert expert["action_name"] == "PROPOSE({},{},{})".format(*expert["oA"])
    assert len(keys) == 100
    # Seeded: the same file again.
    again = dond_dataset.build(dond_dataset.DatasetArgs())
    assert again == contexts


def test_dataset_quotas_must_add_up() -> None:
    with pytest.raises(ValueError, match="add up"):
        dond_dataset.build(dond_dataset.DatasetArgs(size=5, quotas=(("PROPOSE", 3),)))
    with pytest.raises(ValueError, match="unknown acts"):
        dond_dataset.build(dond_dataset.DatasetArgs(size=3, quotas=(("OFFER", 3),)))


def test_agreement_with_the_expert_counts_act_and_exact_matches() -> None:
    context = {"expert": {"act_type": "PROPOSE", "action": propose(1, 0, 3)}}
    assert dond_dataset.agreement(context, propose(1, 0, 3)) == {
        "valid": True,
        "act": True,
        "exact": True,
    }
    assert dond_dataset.agreement(context, propose(1, 0, 2))["act"]
    assert not dond_dataset.agreement(context, propose(1, 0, 2))["exact"]
    assert dond_dataset.agreement(context, AGREE) == {"valid": True, "act": False, "exact": False}
    assert not any(dond_dataset.agreement(context, None).values())
