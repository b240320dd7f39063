"""The memory of reliabilities: the four rules and their properties."""

import numpy as np
import pytest

from empirobot.control.empirical import ReliabilityMemory


def linear_net(X: np.ndarray) -> np.ndarray:
    """A stand-in net: joints = first feature in each joint, degrees."""
    X = np.atleast_2d(X)
    return np.repeat(X[:, :1] * 0.1, 4, axis=1)


def memory() -> ReliabilityMemory:
    return ReliabilityMemory(
        scales={"A": np.array([10.0, 10.0, 10.0]), "B": np.array([10.0, 10.0])}
    )


def test_empty_memory_selects_the_net() -> None:
    m = memory()
    c = m.select("A", np.array([100.0, 50.0, 0.0]), linear_net)
    assert c.source == "net" and c.entry is None
    np.testing.assert_allclose(c.q_deg, [10.0] * 4)
    assert c.reliability == m.net_prior


def test_rule2_success_raises_and_rule1_then_prefers_it() -> None:
    m = memory()
    x = np.array([100.0, 50.0, 0.0])
    c = m.select("A", x, linear_net)
    i = m.reward("A", x, c)
    # r = 0.5 + 0.3 * (1 - 0.5) = 0.65
    assert m.r[i] == pytest.approx(0.65)
    again = m.select("A", x, linear_net)
    assert again.entry == i and again.reliability == pytest.approx(0.65)


def test_rule3_failure_lowers_and_rule4_new_output_wins() -> None:
    m = memory()
    x = np.array([100.0, 50.0, 0.0])
    c = m.select("A", x, linear_net)
    i = m.punish("A", x, c)
    assert m.r[i] == pytest.approx(0.25)  # 0.5 * (1 - 0.5)
    better = np.array([11.0, 9.0, 10.0, 10.0])
    j = m.add("A", x, better, "servo")
    assert m.r[j] == pytest.approx(0.65)
    chosen = m.select("A", x, linear_net)
    assert chosen.entry == j
    np.testing.assert_allclose(chosen.q_deg, better)


def test_entry_carries_its_correction_to_a_neighbour() -> None:
    m = memory()
    x = np.array([100.0, 50.0, 0.0])
    correction = np.array([1.0, -1.0, 0.5, 0.0])
    m.add("A", x, linear_net(x)[0] + correction, "servo")
    x2 = x + np.array([5.0, 0.0, 0.0])
    c = m.select("A", x2, linear_net)
    np.testing.assert_allclose(c.q_deg, linear_net(x2)[0] + correction)
    # d = 0.5 -> r = 0.65 * (1 - 0.5 * 0.25)
    assert c.reliability == pytest.approx(0.65 * (1 - 0.5 * 0.25))
    far = m.select("A", x + np.array([30.0, 0.0, 0.0]), linear_net)
    assert far.source == "net"


def test_parts_are_kept_apart() -> None:
    m = memory()
    m.add("A", np.array([1.0, 2.0, 3.0]), np.ones(4), "teacher")
    assert m.select("B", np.array([1.0, 2.0]), linear_net).source == "net"


def test_reliabilities_stay_in_unit_interval_under_random_outcomes() -> None:
    rng = np.random.default_rng(7)
    m = memory()
    for _ in range(400):
        x = rng.uniform(0, 40, size=3)
        c = m.select("A", x, linear_net)
        roll = rng.random()
        if roll < 0.4:
            m.reward("A", x, c)
        elif roll < 0.8:
            m.punish("A", x, c)
        else:
            m.add("A", x, rng.normal(size=4), "servo")
        r = np.array(m.r)
        assert np.all((r >= 0) & (r <= 1))
    best = m.select("A", np.array([20.0, 20.0, 20.0]), linear_net)
    cands = m.candidates("A", np.array([20.0, 20.0, 20.0]), linear_net)
    assert best.reliability == max(c.reliability for c in cands)


def test_reliable_returns_the_training_set() -> None:
    m = memory()
    m.add("A", np.array([1.0, 2.0, 3.0]), np.ones(4), "servo")
    c = m.select("A", np.array([30.0, 30.0, 30.0]), linear_net)
    m.punish("A", np.array([30.0, 30.0, 30.0]), c)
    X, Q = m.reliable("A")
    assert X.shape == (1, 3) and Q.shape == (1, 4)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="up"):
        ReliabilityMemory(scales={"A": np.ones(3)}, up=0.0)
    with pytest.raises(ValueError, match="positive"):
        ReliabilityMemory(scales={"A": np.array([1.0, -1.0])})
    m = memory()
    with pytest.raises(KeyError, match="unknown part"):
        m.select("Z", np.zeros(3), linear_net)
    with pytest.raises(ValueError, match="3 finite"):
        m.select("A", np.array([1.0, np.nan, 0.0]), linear_net)
    with pytest.raises(ValueError, match="source"):
        m.add("A", np.zeros(3), np.zeros(4), "oracle")
