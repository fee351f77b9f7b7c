"""The aggregators: exact flat actions on hand-built batches, ties, exploration, and their use by the envs."""

from __future__ import annotations

import catalogue
import numpy as np
import pytest
from gymnasium import spaces

from soc_envs import catch_v0, pac_boy_v0
from soc_envs.aggregators import (
    AGGREGATORS,
    ActionProduct,
    Aggregator,
    GeneralizedMean,
    MajorityVote,
    MaxQ,
    Projection,
    RankVote,
    SumQ,
    argmax_random_ties,
    make_aggregator,
)
from soc_envs.core.rng import BatchUniforms, generators_from_seeds

DRAWS = 3000


def uniforms(batch: int = 1, seed: int = 0) -> BatchUniforms:
    """One independent stream per row, all derived from ``seed``."""
    return BatchUniforms(generators_from_seeds([seed * 1000 + i for i in range(batch)]))


def q(*rows: list[list[float]]) -> np.ndarray:
    """float32[B, n, A] from nested lists (the envs hand the aggregators float32)."""
    return np.array(rows, dtype=np.float32)


def mask(*rows: list[int]) -> np.ndarray:
    return np.array(rows, dtype=bool)


def frequencies(agg: Aggregator, outputs: np.ndarray, active: np.ndarray, num_actions: int, seed: int = 0):
    """Fraction of DRAWS calls on the single case (B = 1) that give each flat action."""
    u = uniforms(seed=seed)
    counts = np.zeros(num_actions, dtype=np.int64)
    for _ in range(DRAWS):
        counts[agg(outputs, active, num_actions, u)[0]] += 1
    return counts / DRAWS


# -- exact flat actions on hand-built batches (each row a different case) ------------------------


def test_majority_vote_counts_active_votes_only():
    votes = np.array(
        [
            [2, 2, 2, 1, 0],  # plain majority
            [1, 1, 1, 3, 3],  # the 1-voters are inactive: 3 wins, though 1 has more votes overall
            [0, 0, 3, 3, 3],  # the 3-voters are inactive: 0 wins
        ]
    )
    active = mask([1, 1, 1, 1, 1], [0, 0, 1, 1, 1], [1, 1, 1, 0, 0])
    agg = MajorityVote()
    np.testing.assert_array_equal(agg.scores(votes, active, 4), [[1, 1, 3, 0], [0, 1, 0, 2], [2, 0, 0, 1]])
    out = agg(votes, active, 4, uniforms(3))
    assert out.dtype == np.int64
    np.testing.assert_array_equal(out, [2, 3, 0])


def test_sum_q_sums_active_agents():
    outputs = q(
        [[3, 0, 2], [0, 3, 2]],  # sums [3, 3, 4]: neither agent's own argmax
        [[1, 2, 0], [100, 0, 0]],  # the second agent is inactive
        [[-1, -5, -3], [-2, -1, -3]],  # negative values: sums [-3, -6, -6]
        [[-1, -5, -3], [-9, 9, 9]],  # inactive agent ignored with negative active values
    )
    active = mask([1, 1], [1, 0], [1, 1], [1, 0])
    agg = SumQ()
    np.testing.assert_allclose(agg.scores(outputs, active, 3), [[3, 3, 4], [1, 2, 0], [-3, -6, -6], [-1, -5, -3]])
    np.testing.assert_array_equal(agg(outputs, active, 3, uniforms(4)), [2, 1, 0, 0])


def test_max_q_follows_the_most_confident_active_agent():
    outputs = q(
        [[5, 0, 0], [0, 4.9, 4.8], [0, 4.9, 4.8]],  # max [5, 4.9, 4.8] -> 0 (the sum would pick 1)
        [[10, 0, 0], [0, 1, 2], [0, 0, 0]],  # the confident agent is inactive
        [[-1, -2, -3], [-5, 0, -5], [-4, -4, -0.5]],  # all active values negative; inactive 0 ignored
    )
    active = mask([1, 1, 1], [0, 1, 1], [1, 0, 1])
    agg = MaxQ()
    np.testing.assert_allclose(agg.scores(outputs, active, 3)[2], [-1, -2, -0.5])
    np.testing.assert_array_equal(agg(outputs, active, 3, uniforms(3)), [0, 2, 2])
    assert SumQ()(outputs[:1], active[:1], 3, uniforms())[0] == 1


def test_rank_vote_borda_count_with_ties_inside_a_ranking():
    outputs = q(
        # Borda points [3,0,1,2] + [0,1,3,2] + [0,1,3,2] = [3,2,7,6] -> 2 (the sum of Q would pick 0)
        [[100, 0, 1, 2], [0, 1, 3, 2], [0, 1, 3, 2]],
        # ties within agent 0: [1,1,0,0] -> [2.5,2.5,0.5,0.5]; agent 1 -> [0,2,1,3]; agent 2 inactive
        [[1, 1, 0, 0], [0, 2, 1, 3], [9, 0, 0, 0]],
        # an indifferent agent adds the same 1.5 to every action; agent 1 -> [1,1,3,1]
        [[5, 5, 5, 5], [0, 0, 1, 0], [0, 0, 0, 0]],
    )
    active = mask([1, 1, 1], [1, 1, 0], [1, 1, 0])
    agg = RankVote()
    np.testing.assert_allclose(
        agg.scores(outputs, active, 4),
        [[3, 2, 7, 6], [2.5, 4.5, 1.5, 3.5], [2.5, 2.5, 4.5, 2.5]],
    )
    np.testing.assert_array_equal(agg(outputs, active, 4, uniforms(3)), [2, 1, 2])
    assert SumQ()(outputs[:1], active[:1], 4, uniforms())[0] == 0


def _random_q(rng: np.random.Generator, batch: int, agents: int, actions: int):
    outputs = rng.normal(size=(batch, agents, actions)).astype(np.float32) * 3
    active = rng.random((batch, agents)) < 0.6
    active[np.arange(batch), rng.integers(agents, size=batch)] = True  # at least one agent per row
    return outputs, active


def test_generalized_mean_p1_ranks_like_sum():
    outputs, active = _random_q(np.random.default_rng(1), 300, 5, 4)
    expected = SumQ()(outputs, active, 4, uniforms(300))
    np.testing.assert_array_equal(GeneralizedMean(p=1.0)(outputs, active, 4, uniforms(300)), expected)


def test_generalized_mean_large_p_ranks_like_max():
    outputs = q(
        [[10, 0, 0], [0, 6, 5], [0, 6, 5]],  # max -> 0, sum -> 1
        [[0, 0, 8], [7, 7.5, 0], [7, 7, 1]],  # max -> 2, sum -> 1
        [[1, 2, 3], [3.5, 2, 1], [9, 0, 0]],  # third agent inactive: max -> 0
    )
    active = mask([1, 1, 1], [1, 1, 1], [1, 1, 0])
    big_p = GeneralizedMean(p=50.0)(outputs, active, 3, uniforms(3))
    np.testing.assert_array_equal(big_p, [0, 2, 0])
    np.testing.assert_array_equal(MaxQ()(outputs, active, 3, uniforms(3)), [0, 2, 0])
    np.testing.assert_array_equal(SumQ()(outputs[:2], active[:2], 3, uniforms(2)), [1, 1])
    np.testing.assert_array_equal(GeneralizedMean(p=1.0)(outputs[:2], active[:2], 3, uniforms(2)), [1, 1])


def test_generalized_mean_p0_is_the_geometric_mean():
    # shifted by the row minimum (0) + 1: [4,1,2.5] and [1,4,2.5] -> geometric means [2, 2, 2.5]
    outputs = q([[3, 0, 1.5], [0, 3, 1.5]])
    active = mask([1, 1])
    agg = GeneralizedMean(p=0)
    scores = agg.scores(outputs, active, 3)
    assert np.all(np.isfinite(scores))
    np.testing.assert_allclose(np.exp(scores[0]), [2.0, 2.0, 2.5], rtol=1e-6)
    assert agg(outputs, active, 3, uniforms())[0] == 2
    # and on random rows: the argmax of the geometric mean of the shifted values over active agents
    outputs, active = _random_q(np.random.default_rng(2), 200, 4, 5)
    x = outputs.astype(np.float64)
    floor = np.where(active[:, :, None], x, np.inf).min(axis=(1, 2), keepdims=True)
    logs = (
        np.where(active[:, :, None], np.log(np.where(active[:, :, None], x - floor + 1, 1.0)), 0.0).sum(axis=1)
        / active.sum(axis=1)[:, None]
    )
    np.testing.assert_array_equal(agg(outputs, active, 5, uniforms(200)), logs.argmax(axis=1))


@pytest.mark.parametrize("p", [-1.0, -5.0, -50.0])
def test_generalized_mean_negative_p_picks_the_max_min_action(p):
    # action 2 is nobody's favourite but nobody dislikes it: min per action [0, 0, 2]
    outputs = q([[10, 0, 2], [0, 10, 2]], [[10, 0, 2], [0, 10, 2]])
    active = mask([1, 1], [1, 0])  # second row: one agent only, its favourite wins
    np.testing.assert_array_equal(GeneralizedMean(p=p)(outputs, active, 3, uniforms(2)), [2, 0])


def test_generalized_mean_ignores_inactive_agents():
    outputs = q([[1, 0, 0], [0, 2, 0], [-100, -100, 50]])
    active = mask([1, 1, 0])
    for p in (-2.0, 0.0, 1.0, 2.0, 50.0):
        assert GeneralizedMean(p=p)(outputs, active, 3, uniforms())[0] in (0, 1)
        assert GeneralizedMean(p=p)(outputs, active, 3, uniforms())[0] != 2


def test_generalized_mean_rejects_bad_p():
    with pytest.raises(ValueError, match="p must be finite"):
        GeneralizedMean(p=float("inf"))
    with pytest.raises(ValueError, match="p must not be NaN"):
        GeneralizedMean(p=float("nan"))
    with pytest.raises(TypeError, match="p must be a number"):
        GeneralizedMean(p="2")


def test_projection_passes_one_agents_action_through():
    outputs = np.array([[0, 2], [1, 0], [2, 1]])
    active = mask([1, 1], [1, 1], [1, 1])
    np.testing.assert_array_equal(Projection()(outputs, active, 3, uniforms(3)), [0, 1, 2])
    np.testing.assert_array_equal(Projection(index=1)(outputs, active, 3, uniforms(3)), [2, 0, 1])
    np.testing.assert_array_equal(Projection(index=1).scores(outputs, active, 3)[0], [0, 0, 1])
    with pytest.raises(ValueError, match="index must be >= 0"):
        Projection(index=-1)


def test_action_product_default_table_is_the_row_major_index():
    agg = ActionProduct((3, 3))
    outputs = np.array([[0, 0], [1, 2], [2, 1], [2, 2]])
    active = np.ones((4, 2), dtype=bool)
    np.testing.assert_array_equal(agg(outputs, active, 9, uniforms(4)), [0, 5, 7, 8])
    three = ActionProduct([2, 3, 2])
    outputs = np.array([[1, 2, 1], [0, 1, 0], [1, 0, 1]])
    expected = np.ravel_multi_index(outputs.T, (2, 3, 2))
    np.testing.assert_array_equal(three(outputs, np.ones((3, 3), dtype=bool), 12, uniforms(3)), expected)
    assert agg.partial_action_space(0) == spaces.Discrete(3)
    assert three.partial_action_space(1) == spaces.Discrete(3)


def test_action_product_custom_table():
    # (horizontal, vertical) -> one of 9 moves, in an order unlike the default ravel
    table = np.array([[6, 3, 0], [7, 4, 1], [8, 5, 2]])
    agg = ActionProduct((3, 3), table=table)
    outputs = np.array([[0, 0], [0, 2], [1, 1], [2, 0], [2, 2]])
    out = agg(outputs, np.ones((5, 2), dtype=bool), 9, uniforms(5))
    np.testing.assert_array_equal(out, [6, 0, 4, 8, 2])
    np.testing.assert_array_equal(agg.scores(outputs, np.ones((5, 2), dtype=bool), 9).argmax(axis=1), out)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"shape": (3, 3), "table": np.zeros((3, 2), dtype=np.int64)}, "table must be an int array of shape"),
        ({"shape": (3, 3), "table": np.zeros((3, 3))}, "table must be an int array of shape"),
        ({"shape": ()}, "shape must name at least one agent"),
        ({"shape": (3, 0)}, "shape entry must be >= 1"),
    ],
)
def test_action_product_rejects_bad_tables(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ActionProduct(**kwargs)


# -- ties ------------------------------------------------------------------------------------------

TIE_CASES = [
    # (aggregator, outputs [1, n(, A)], active [1, n], A, tied actions)
    (MajorityVote(), np.array([[0, 0, 2, 2, 3]]), mask([1, 1, 1, 1, 1]), 4, [0, 2]),
    (MajorityVote(), np.array([[1, 1, 3, 0, 2]]), mask([0, 1, 1, 1, 1]), 4, [0, 1, 2, 3]),
    (SumQ(), q([[1, 1, 1, 0], [0, 0, 0, 0]]), mask([1, 1]), 4, [0, 1, 2]),
    (SumQ(), q([[2, 0, 1], [0, 2, 0.5]]), mask([1, 1]), 3, [0, 1]),
    (MaxQ(), q([[3, 0, 1], [1, 3, 2]]), mask([1, 1]), 3, [0, 1]),
    (RankVote(), q([[3, 2, 1, 0], [0, 1, 2, 3]]), mask([1, 1]), 4, [0, 1, 2, 3]),
    (RankVote(), q([[2, 1, 0], [1, 2, 0], [0, 0, 9]]), mask([1, 1, 0]), 3, [0, 1]),
    (GeneralizedMean(p=2.0), q([[1, 0, 0], [0, 1, 0]]), mask([1, 1]), 3, [0, 1]),
    (GeneralizedMean(p=0.0), q([[1, 0, 0], [0, 1, 0]]), mask([1, 1]), 3, [0, 1]),
]
TIE_IDS = [f"{type(c[0]).__name__}-{i}" for i, c in enumerate(TIE_CASES)]


@pytest.mark.parametrize(("agg", "outputs", "active", "num_actions", "tied"), TIE_CASES, ids=TIE_IDS)
def test_ties_are_broken_uniformly(agg, outputs, active, num_actions, tied):
    freq = frequencies(agg, outputs, active, num_actions)
    for a in range(num_actions):
        if a in tied:
            assert abs(freq[a] - 1 / len(tied)) < 0.05, (a, freq)
        else:
            assert freq[a] == 0, (a, freq)


@pytest.mark.parametrize(("agg", "outputs", "active", "num_actions", "tied"), TIE_CASES[:3], ids=TIE_IDS[:3])
def test_same_seed_same_tie_breaks(agg, outputs, active, num_actions, tied):
    batch = np.repeat(outputs, 8, axis=0)
    active = np.repeat(active, 8, axis=0)

    def sequence(seed):
        u = uniforms(8, seed)
        return np.stack([agg(batch, active, num_actions, u) for _ in range(40)])

    first, again, other = sequence(3), sequence(3), sequence(4)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    assert set(np.unique(first)) == set(tied)
    # each row of the batch has its own stream: the rows do not all break ties alike
    assert any(not np.array_equal(first[:, 0], first[:, j]) for j in range(1, 8))


def test_argmax_reads_one_uniform_per_row_tie_or_not():
    scores_tied = np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 2.0]])
    scores_clear = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    after = []
    for scores in (scores_tied, scores_clear):
        u = uniforms(2, seed=9)
        argmax_random_ties(scores, u)
        after.append(u.draw(3))
    np.testing.assert_array_equal(after[0], after[1])
    reference = uniforms(2, seed=9).draw(4)[:, 1:]
    np.testing.assert_array_equal(after[0], reference)


# -- epsilon-greedy --------------------------------------------------------------------------------

EPSILON_CASES = [
    # (class, kwargs, outputs, active, A, the greedy action)
    (MajorityVote, {}, np.array([[2, 2, 1]]), mask([1, 1, 1]), 4, 2),
    (SumQ, {}, q([[0, 1, 5, 0], [0, 1, 0, 0]]), mask([1, 1]), 4, 2),
    (Projection, {}, np.array([[1]]), mask([1]), 4, 1),
    (ActionProduct, {"shape": (2, 2)}, np.array([[1, 0]]), mask([1, 1]), 4, 2),
]
EPSILON_IDS = [c[0].__name__ for c in EPSILON_CASES]


@pytest.mark.parametrize(
    ("cls", "kwargs", "outputs", "active", "num_actions", "greedy"), EPSILON_CASES, ids=EPSILON_IDS
)
def test_epsilon_zero_never_deviates(cls, kwargs, outputs, active, num_actions, greedy):
    freq = frequencies(cls(**kwargs, epsilon=0.0), outputs, active, num_actions)
    assert freq[greedy] == 1.0


@pytest.mark.parametrize(
    ("cls", "kwargs", "outputs", "active", "num_actions", "greedy"), EPSILON_CASES, ids=EPSILON_IDS
)
def test_epsilon_one_is_uniform(cls, kwargs, outputs, active, num_actions, greedy):
    freq = frequencies(cls(**kwargs, epsilon=1.0), outputs, active, num_actions)
    np.testing.assert_allclose(freq, 1 / num_actions, atol=0.04)


@pytest.mark.parametrize(
    ("cls", "kwargs", "outputs", "active", "num_actions", "greedy"), EPSILON_CASES, ids=EPSILON_IDS
)
def test_epsilon_deviates_at_the_expected_rate(cls, kwargs, outputs, active, num_actions, greedy):
    freq = frequencies(cls(**kwargs, epsilon=0.3), outputs, active, num_actions)
    deviation = 1 - freq[greedy]
    assert abs(deviation - 0.3 * (num_actions - 1) / num_actions) < 0.04, freq
    # a deviation is uniform over the other actions
    others = np.delete(freq, greedy)
    np.testing.assert_allclose(others, 0.3 / num_actions, atol=0.03)


def test_epsilon_same_seed_same_exploration():
    agg = SumQ(epsilon=0.5)
    outputs, active = q([[0, 1, 5, 0]]), mask([1])

    def sequence(seed):
        u = uniforms(seed=seed)
        return [int(agg(outputs, active, 4, u)[0]) for _ in range(200)]

    assert sequence(1) == sequence(1)
    assert sequence(1) != sequence(2)


# -- make_aggregator -------------------------------------------------------------------------------

NAMES = {
    "majority_vote": MajorityVote,
    "sum": SumQ,
    "max": MaxQ,
    "rank_vote": RankVote,
    "generalized_mean": GeneralizedMean,
    "projection": Projection,
    "product": ActionProduct,
}


def test_every_name_is_registered():
    assert AGGREGATORS == NAMES


@pytest.mark.parametrize("name", sorted(NAMES))
def test_make_aggregator_by_name(name):
    kwargs = {"shape": (2, 2)} if name == "product" else {}
    agg = make_aggregator(name, **kwargs)
    assert type(agg) is NAMES[name]
    assert agg.name == name
    assert agg.epsilon == 0.0


def test_make_aggregator_with_kwargs():
    gm = make_aggregator("generalized_mean", p=-3.0, epsilon=0.25)
    assert (gm.p, gm.epsilon) == (-3.0, 0.25)
    assert make_aggregator("projection", index=2).index == 2
    assert make_aggregator("product", shape=[3, 3]).shape == (3, 3)
    assert make_aggregator("sum", epsilon=1).epsilon == 1.0


def test_make_aggregator_passes_instances_through():
    agg = MaxQ(epsilon=0.1)
    assert make_aggregator(agg) is agg
    with pytest.raises(ValueError, match="keyword arguments are only accepted with an aggregator name"):
        make_aggregator(agg, epsilon=0.2)


def test_make_aggregator_unknown_name():
    with pytest.raises(ValueError, match="unknown aggregator 'median'"):
        make_aggregator("median")


@pytest.mark.parametrize("spec", [3, None, SumQ, ["sum"]])
def test_make_aggregator_wrong_type(spec):
    with pytest.raises(TypeError, match="aggregator must be a name or an Aggregator"):
        make_aggregator(spec)


def test_make_aggregator_unknown_kwarg():
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        make_aggregator("sum", p=2.0)


@pytest.mark.parametrize("name", sorted(NAMES))
@pytest.mark.parametrize("epsilon", [-0.1, 1.5, float("nan")])
def test_bad_epsilon_value(name, epsilon):
    kwargs = {"shape": (2, 2)} if name == "product" else {}
    with pytest.raises(ValueError, match="epsilon must"):
        make_aggregator(name, epsilon=epsilon, **kwargs)


@pytest.mark.parametrize("name", sorted(NAMES))
@pytest.mark.parametrize("epsilon", ["x", None, True])
def test_bad_epsilon_type(name, epsilon):
    kwargs = {"shape": (2, 2)} if name == "product" else {}
    with pytest.raises(TypeError, match="epsilon must be a number"):
        make_aggregator(name, epsilon=epsilon, **kwargs)


def test_agent_action_spaces():
    assert MajorityVote().agent_action_space(4) == spaces.Discrete(4)
    box = SumQ().agent_action_space(4)
    assert isinstance(box, spaces.Box)
    assert (box.shape, box.dtype) == ((4,), np.float32)


# -- the aggregators inside the envs ---------------------------------------------------------------


def _expected_scores(name: str, stacked: np.ndarray) -> np.ndarray:
    """Independent reference of each aggregator's scores, float64[A], from float[n_live, A] (no ties)."""
    x = stacked.astype(np.float64)
    if name == "sum":
        return x.sum(axis=0)
    if name == "max":
        return x.max(axis=0)
    if name == "rank_vote":
        return np.argsort(np.argsort(x, axis=1), axis=1).sum(axis=0).astype(np.float64)
    if name == "generalized_mean":  # the default p = 2
        shifted = x - x.min() + 1
        return np.sqrt((shifted**2).mean(axis=0))
    raise AssertionError(name)


def _untied_q_values(env, rng: np.random.Generator, name: str) -> dict[str, np.ndarray]:
    """Distinct Q-values for the live agents whose aggregate has a clear best action."""
    while True:
        actions = {a: rng.normal(size=4).astype(np.float32) for a in env.agents}
        scores = np.sort(_expected_scores(name, np.stack(list(actions.values()))))
        if scores[-1] - scores[-2] > 1e-3 * max(1.0, abs(scores[-1])):
            return actions


@pytest.mark.parametrize("config", catalogue.params("q_values"))
def test_pac_boy_flat_action_is_the_aggregate_of_the_q_values(config):
    name = config.kwargs().get("aggregator", "sum")  # the sum is the default for Q-values
    env = config.parallel_env()
    assert type(env.aggregator) is NAMES[name]
    assert env.action_type == "q_values"
    env.reset(seed=11)
    space = env.action_space("fruit_0")
    assert isinstance(space, spaces.Box) and space.shape == (4,) and space.dtype == np.float32
    rng = np.random.default_rng(5)
    seen = set()
    for _ in range(25):
        if not env.agents:
            break
        actions = _untied_q_values(env, rng, name)
        expected = int(_expected_scores(name, np.stack(list(actions.values()))).argmax())
        _, _, _, _, infos = env.step(actions)
        assert {info["flat_action"] for info in infos.values()} == {expected}
        seen.add(expected)
    assert len(seen) > 1  # the check saw more than one flat action


def test_pac_boy_eaten_fruit_agents_no_longer_count():
    """Only live agents' Q-values count: with all-negative Q-values an eaten agent's zeros would win under max."""
    env = pac_boy_v0.parallel_env(aggregator="max", fruit_probability=1.0)
    env.reset(seed=2)
    t = 0
    while len(env.agents) == len(env.possible_agents):  # wander until a fruit is eaten
        env.step(dict.fromkeys(env.agents, np.eye(4, dtype=np.float32)[t % 4 if t < 8 else 1]))
        t += 1
    assert env.agents
    rng = np.random.default_rng(0)
    for _ in range(10):
        actions = {a: v - 10 for a, v in _untied_q_values(env, rng, "max").items()}
        expected = int(np.stack(list(actions.values())).max(axis=0).argmax())
        _, _, _, _, infos = env.step(actions)
        assert infos["ghost_0"]["flat_action"] == expected


@pytest.mark.parametrize("config", catalogue.params("vote"))
def test_pac_boy_unanimous_vote_is_the_flat_action(config):
    env = config.parallel_env()
    assert type(env.aggregator) is MajorityVote
    assert env.action_space("ghost_1") == spaces.Discrete(4)
    env.reset(seed=3)
    for t in range(16):
        action = [0, 3, 1, 2][t % 4]
        _, _, _, _, infos = env.step(dict.fromkeys(env.agents, action))
        assert {info["flat_action"] for info in infos.values()} == {action}


def test_pac_boy_majority_vote_of_live_agents():
    env = pac_boy_v0.parallel_env()
    env.reset(seed=4)
    for t in range(10):
        live = env.agents
        winner = t % 4
        # a bare majority for the winner, the rest split between the other three actions
        votes = {a: winner if i <= len(live) // 2 else (winner + 1 + i % 3) % 4 for i, a in enumerate(live)}
        _, _, _, _, infos = env.step(votes)
        assert infos[live[0]]["flat_action"] == winner


def test_catch_sum_aggregator_makes_low_agent_submit_q_values():
    env = catch_v0.parallel_env(aggregator="sum")
    space = env.action_space("low_0")
    assert isinstance(space, spaces.Box)
    assert (space.shape, space.dtype) == ((3,), np.float32)
    assert env.action_space("high_0") == spaces.Discrete(3)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    seen = set()
    while env.agents:
        values = rng.normal(size=3).astype(np.float32)
        _, _, _, _, infos = env.step({"high_0": 1, "low_0": values})
        assert infos["low_0"]["flat_action"] == infos["high_0"]["flat_action"] == int(values.argmax())
        seen.add(int(values.argmax()))
    assert seen == {0, 1, 2}


def test_catch_default_projection_passes_the_low_action_through():
    env = catch_v0.parallel_env()
    assert type(env.aggregator) is Projection
    env.reset(seed=0)
    for t in range(10):
        _, _, _, _, infos = env.step({"high_0": 0, "low_0": t % 3})
        assert infos["low_0"]["flat_action"] == t % 3


def test_catch_majority_vote_aggregator():
    env = catch_v0.parallel_env(aggregator="majority_vote")
    assert env.action_space("low_0") == spaces.Discrete(3)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({"high_0": 0, "low_0": 2})
    assert infos["low_0"]["flat_action"] == 2


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"action_type": "vote", "aggregator": "sum"}, "does not match"),
        ({"action_type": "vote", "aggregator": "rank_vote"}, "does not match"),
        ({"action_type": "q_values", "aggregator": "majority_vote"}, "does not match"),
        ({"action_type": "q_values", "aggregator": MajorityVote()}, "does not match"),
        ({"action_type": "vote", "aggregator": ActionProduct((4,))}, "combines partial actions"),
        ({"action_type": "votes"}, "action_type must be one of"),
    ],
)
def test_pac_boy_mismatched_action_type_and_aggregator(config, match):
    with pytest.raises(ValueError, match=match):
        pac_boy_v0.parallel_env(**config)


def test_catch_rejects_product_aggregator():
    with pytest.raises(ValueError, match="use projection"):
        catch_v0.parallel_env(aggregator=ActionProduct((3,)))


def _tied_flat_actions(env_fn, seed: int, steps: int) -> list[int]:
    env = env_fn()
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            env.reset()
        zeros = {a: np.zeros(env.action_space(a).shape, dtype=np.float32) for a in env.agents}
        if "high_0" in zeros:
            zeros["high_0"] = 1
        _, _, _, _, infos = env.step(zeros)
        out.append(next(iter(infos.values()))["flat_action"])
    return out


@pytest.mark.parametrize("config", catalogue.params("ties"))
def test_same_seed_same_tie_breaks_through_the_env(config):
    env_fn = config.parallel_env
    first = _tied_flat_actions(env_fn, 21, 40)
    assert first == _tied_flat_actions(env_fn, 21, 40)
    assert first != _tied_flat_actions(env_fn, 22, 40)
    assert len(set(first)) == len(set(range(env_fn().metadata["num_flat_actions"])))
