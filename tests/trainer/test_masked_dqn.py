"""The masked DQN: its target on hand-made transitions, ε-greedy over legal moves only, the
observation flattening, the frozen copy, and a short run on TicTacToe."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv

from rl_trainer.algos.masked_dqn import DQNConfig, Flattener, GreedyPolicy, MaskedDQN
from rl_trainer.domains.tictactoe.env import TicTacToeEnv, board_of, legal_moves

# These networks are tiny (tests/trainer/conftest.py).
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def tictactoe_venv(n: int = 2, opponent: str = "random") -> DummyVecEnv:
    venv = DummyVecEnv([lambda: TicTacToeEnv(opponent)] * n)  # type: ignore[arg-type]
    venv.seed(0)
    return venv


def linear_dqn(online: list[float], target: list[float]) -> MaskedDQN:
    """A DQN whose networks ignore the state: their biases are the given Q-values."""
    agent = MaskedDQN(tictactoe_venv(1), seed=0, config=DQNConfig(hidden=(), gamma=0.5))
    for net, q in ((agent.q, online), (agent.target, target)):
        layer = net[0]
        assert isinstance(layer, torch.nn.Linear)
        with torch.no_grad():
            layer.weight.zero_()
            layer.bias.copy_(torch.tensor(q))
    return agent


def target_of(agent: MaskedDQN, legal: list[int], terminated: float = 0.0) -> float:
    mask = torch.zeros(1, 9, dtype=torch.bool)
    mask[0, legal] = True
    next_obs = torch.zeros(1, agent.flatten.dim)
    value = agent.td_target(torch.tensor([1.0]), next_obs, mask, torch.tensor([terminated]))
    return float(value.item())


def test_the_target_takes_the_online_argmax_over_legal_moves_valued_by_the_target_net() -> None:
    online = [10.0, 1.0, 2.0, 0, 0, 0, 0, 0, 0]  # its best move, cell 0, is illegal
    target = [100.0, 5.0, -3.0, 0, 0, 0, 0, 0, 0]
    agent = linear_dqn(online, target)
    # Double DQN over legal moves: the online net picks cell 2, the target net values it -3.
    # Ignoring the mask would give 1 + 0.5·100; a plain max over the target net 1 + 0.5·5.
    assert target_of(agent, legal=[1, 2]) == pytest.approx(1.0 + 0.5 * -3.0)


def test_no_bootstrap_at_a_terminal_state_or_without_a_legal_move() -> None:
    agent = linear_dqn([10.0] * 9, [100.0] * 9)
    assert target_of(agent, legal=[1, 2], terminated=1.0) == 1.0
    assert target_of(agent, legal=[]) == 1.0


def test_acting_is_greedy_over_legal_moves_and_explores_only_among_them() -> None:
    agent = linear_dqn([10.0, 1.0, 2.0, 0, 0, 0, 0, 0, 0], [0.0] * 9)
    masks = np.zeros((2000, 9), dtype=bool)
    masks[:, [1, 2, 7]] = True
    x = np.zeros((2000, agent.flatten.dim), dtype=np.float32)
    assert set(agent.act(x, masks, epsilon=0.0)) == {2}
    counts = np.bincount(agent.act(x, masks, epsilon=1.0), minlength=9)
    assert set(np.flatnonzero(counts)) == {1, 2, 7}
    assert counts[[1, 2, 7]].min() > 550  # uniform: about 667 each


def test_a_dict_observation_flattens_with_discrete_keys_one_hot() -> None:
    space = spaces.Dict(
        {"board": spaces.Box(0, 1, (4,)), "hint": spaces.Discrete(3), "avail": spaces.Box(0, 1)}
    )
    flatten = Flattener.for_space(space)
    obs = {"board": np.ones((2, 4)), "hint": np.array([0, 2]), "avail": np.array([[1.0], [0]])}
    # gymnasium sorts a Dict's keys: avail, board, hint
    assert flatten(obs).tolist() == [[1, 1, 1, 1, 1, 1, 0, 0], [0, 1, 1, 1, 1, 0, 0, 1]]
    neutral = flatten.one({**flatten.neutral(), "board": np.zeros(4)})
    assert neutral.tolist() == [0, 0, 0, 0, 0, 0, 0, 1]  # the index encoding's "none"


def test_a_short_run_never_tries_an_illegal_move_and_learns_from_full_games(
    tmp_path: Path,
) -> None:
    config = DQNConfig(learning_starts=64, batch_size=32, target_update_every=200)
    agent = MaskedDQN(tictactoe_venv(4), seed=0, config=config)
    games: list[float] = []

    def on_step(frames: int, infos: list[dict[str, object]]) -> None:
        games.extend(float(i["episode"]["r"]) for i in infos if "episode" in i)  # type: ignore[index]

    from stable_baselines3.common.vec_env import VecMonitor

    agent.env = VecMonitor(agent.env)
    agent.learn(1_000, on_step=on_step)  # the env raises on any illegal move
    assert agent.num_timesteps >= 1_000
    assert agent.updates > 100
    assert len(games) > 100
    ends = agent.buffer.terminated[: len(agent.buffer)] == 1
    assert ends.sum() == pytest.approx(len(games), abs=4)
    assert not agent.buffer.next_masks[: len(agent.buffer)][ends].any()
    # The frozen copy plays legal moves, and survives a save and a load.
    path = tmp_path / "dqn.pt"
    agent.save(path)
    loaded = GreedyPolicy.load(path)
    board = TicTacToeEnv().reset(seed=3)[0]["board"]
    assert np.allclose(
        loaded.q_values({"board": board}), agent.frozen_policy().q_values({"board": board})
    )
    assert loaded.act({"board": board}, board[27:]) in legal_moves(board_of(board))


def test_on_dond_the_network_reads_the_observation_not_the_wire_integers(tmp_path: Path) -> None:
    from rl_trainer.algos.models import build_model
    from rl_trainer.domains import get_domain
    from rl_trainer.domains.dond.env import OBSERVATION_SIZE
    from rl_trainer.train import TrainArgs

    domain = get_domain("dond")
    venv = DummyVecEnv([lambda: domain.make_env("DoND-value-aware-v0")] * 2)
    args = TrainArgs(env="DoND-value-aware-v0", algo="dqn", frames=1_000, out=tmp_path)
    agent = build_model(args, venv, 0, tmp_path)
    assert [f.key for f in agent.flatten.fields] == ["negotiation"]
    assert agent.flatten.dim == OBSERVATION_SIZE
