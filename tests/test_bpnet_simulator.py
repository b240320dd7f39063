"""The BPnet simulator's library side: the net from option values (nets.bpnet_simulator),
its fit in steps, the CSV columns (nets.columns) and the paper's Tables 2-3 experiment as a
typed result (nets.table3)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from empirobot.datasets import paper_rows
from empirobot.errors import EmpirobotError
from empirobot.nets.bpnet_simulator import (
    MAX_LAYERS,
    check_size,
    fit_and_score,
    fit_in_steps,
    make_net,
    parse_batch,
    parse_layers,
    predict_csv,
)
from empirobot.nets.columns import read_csv_columns, read_training_data, split_names, write_csv
from empirobot.nets.table3 import PaperResult, paper_experiment


def test_paper_experiment_is_a_typed_result_that_beats_the_paper() -> None:
    x = paper_experiment(" b ", optimizer="lm", epochs=60)
    assert x.part == "B" and x.net.layers == (2, 10, 10, 4) and not hasattr(x.net, "theta_")
    r = x.run()
    assert isinstance(r, PaperResult) and r.net is x.net
    rows = paper_rows().B
    np.testing.assert_allclose(r.predicted, r.net.predict(rows.features))
    assert r.predicted.shape == (5, 4)
    assert r.ours.max_abs == pytest.approx(np.abs(r.predicted - rows.desired).max())
    assert r.ours.max_abs < 0.05  # the trained net fits its five rows
    assert r.theirs.max_abs == 10.0  # B row 2 th3, 7.5 desired, 17.5 printed
    assert r.theirs.mean_abs == pytest.approx(0.875)
    expected = np.mean(((rows.final - rows.desired) / r.net.y_scale_) ** 2)
    assert r.paper_loss == pytest.approx(expected) and r.paper_loss > r.net.loss_curve_[-1]
    assert r.seconds > 0 and r.net.n_iter_ <= 60
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.seconds = 0.0  # type: ignore[misc]


def test_paper_experiment_follows_its_options() -> None:
    a = paper_experiment("A", "delta", 300, 0.1, 0.5, 3)
    assert a.part == "A" and a.net.layers == (3, 10, 10, 4)
    p = a.net.get_params()
    assert (p["epochs"], p["learning_rate"], p["momentum"], p["random_state"]) == (300, 0.1, 0.5, 3)
    assert p["batch"] == "full" and p["alpha"] == 0.0
    assert a.run().net.n_iter_ == 300
    with pytest.raises(EmpirobotError, match="--part must be A or B, got 'C'"):
        paper_experiment("C")
    with pytest.raises(EmpirobotError, match="optimizer must be"):
        paper_experiment("A", "adam")


def test_fit_in_steps_reports_every_epoch_once() -> None:
    rows = paper_rows().A
    net = make_net(rows.layers, "delta", 1003, 0.2, 0.9, "full", 0, 0.0)
    calls: list[tuple[int, float | None]] = []
    seconds = fit_in_steps(net, rows.features, rows.desired, lambda *a: calls.append(a))
    assert seconds > 0
    assert sum(n for n, _ in calls) == 1003 == net.n_iter_  # the bar ends full
    assert [n for n, _ in calls] == [5] * 200 + [3]  # 200 steps of 5 epochs, then the rest
    assert calls[-1][1] == net.loss_curve_[-1]  # the last step shows the final loss
    assert calls[0][1] == pytest.approx(net.loss_curve_[4])  # the loss after epoch 5


def test_fit_in_steps_turns_bad_data_into_one_clear_error() -> None:
    net = make_net((2, 3, 1), "delta", 5, 0.2, 0.9, "full", 0, 0.0)
    with pytest.raises(EmpirobotError, match=r"finite|NaN"):
        fit_in_steps(net, [[1.0, np.nan], [2.0, 3.0]], [[1.0], [2.0]])


def test_options_are_parsed_or_refused_by_name() -> None:
    assert parse_batch("online") == "online" and parse_batch("8") == 8
    with pytest.raises(EmpirobotError, match="--batch must be full, online or a size"):
        parse_batch("big")
    assert parse_layers("", 3, 4) == (3, 10, 10, 4)
    with pytest.raises(EmpirobotError, match="does not match the data"):
        parse_layers("3,10,2", 2, 2)
    with pytest.raises(EmpirobotError, match=f"2..{MAX_LAYERS} positive sizes"):
        parse_layers("2," * MAX_LAYERS + "2", 2, 2)
    with pytest.raises(EmpirobotError, match="above the limit of 1,000"):
        parse_layers("2,1001,2", 2, 2)
    with pytest.raises(EmpirobotError, match="activation must be"):
        make_net((2, 2), "delta", 5, 0.2, 0.9, "full", 0, 0.0, "gelu")
    lm = make_net((2, 900, 900, 2), "lm", 5, 0.2, 0.9, "full", 0, 0.0)
    with pytest.raises(EmpirobotError, match="needs a Jacobian of"):
        check_size(lm, 10)
    check_size(make_net((2, 900, 900, 2), "delta", 5, 0.2, 0.9, "full", 0, 0.0), 10)
    check_size(make_net((2, 10, 2), "lm", 5, 0.2, 0.9, "full", 0, 0.0), 10)


def test_columns_round_trip_and_training_data(tmp_path: Path) -> None:
    assert split_names("a, b,", "--inputs") == ["a", "b"]
    with pytest.raises(EmpirobotError, match="--outputs: a column is named twice"):
        split_names("a,a", "--outputs")
    with pytest.raises(EmpirobotError, match="--inputs: give at least one column name"):
        split_names(" , ", "--inputs")
    path = tmp_path / "d.csv"
    data = np.array([[1.5, -2.0, 1e-3], [1 / 3, 7.0, 2e8]])
    write_csv(path, ["x", "y", "z"], data)
    np.testing.assert_allclose(read_csv_columns(path, ["z", "x"]), data[:, [2, 0]], rtol=1e-9)
    rows = read_training_data(path, "x,y", "z")
    assert rows.input_names == ("x", "y") and rows.output_names == ("z",) and rows.n_rows == 2
    np.testing.assert_allclose(rows.Y[:, 0], data[:, 2], rtol=1e-9)
    write_csv(path, ["x", "y", "z"], data[:1])
    with pytest.raises(EmpirobotError, match="1 data row\\(s\\); training needs at least 2"):
        read_training_data(path, "x,y", "z")


def test_train_then_predict_a_csv(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (30, 2))
    path = tmp_path / "d.csv"
    write_csv(path, ["a", "b", "s"], np.c_[X, X.sum(axis=1)])
    rows = read_training_data(path, "a,b", "s")
    net = make_net((2, 5, 1), "lm", 50, 0.2, 0.9, "full", 0, 0.0)
    result = fit_and_score(net, rows)
    assert result.errors.max_abs < 0.05 and result.data is rows and result.seconds > 0
    model = net.save(tmp_path / "m.npz")
    p = predict_csv(model, path)
    assert p.header == ["a", "b", "s"] and len(p.rows) == 30
    np.testing.assert_allclose(p.rows[0][:2], X[0], rtol=1e-9)  # the file's 10 digits
    np.testing.assert_allclose(p.P, net.predict(X))
    assert p.errors is not None and p.errors.max_abs == pytest.approx(result.errors.max_abs)
    write_csv(path, ["b", "a"], X)  # no output column: predictions without errors
    assert predict_csv(model, path).errors is None
    nameless = make_net((2, 5, 1), "lm", 5, 0.2, 0.9, "full", 0, 0.0)
    nameless.fit(X, X[:, :1])
    with pytest.raises(EmpirobotError, match="the model has no input column names"):
        predict_csv(nameless.save(tmp_path / "n.npz"), path)
