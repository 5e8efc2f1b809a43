"""The generic training loop: selection of the best epoch, early stopping, Ctrl-C, determinism."""

import numpy as np
import pytest
import torch

from learned_constraints import InvalidData, InvalidOption
from learned_constraints.training import TrainingOptions, split_rows, train_module


def regression_data(n=200, seed=0):
    generator = torch.Generator().manual_seed(seed)
    x = torch.randn(n, 3, generator=generator, dtype=torch.float64)
    y = x @ torch.tensor([[1.0], [-2.0], [0.5]], dtype=torch.float64) + 0.3
    return {"x": x, "y": y}


def linear_model(seed=0):
    model = torch.nn.Linear(3, 1, dtype=torch.float64)
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.copy_(torch.randn(parameter.shape, generator=generator, dtype=torch.float64))
    return model


def mse(model):
    def loss(batch):
        error = model(batch["x"]) - batch["y"]
        return (error**2).mean(), {"abs": error.abs().mean()}

    return loss


def options(**overrides):
    return TrainingOptions(**{"epochs": 20, "batch_size": 32, "learning_rate": 0.05, "progress": False, **overrides})


def test_training_fits_and_keeps_the_best_epoch():
    model = linear_model()
    data = regression_data()
    result = train_module(model, mse(model), data, options())
    validation = [record["validation_loss"] for record in result.history]
    assert result.best_epoch == int(np.argmin(validation))
    assert result.best_loss == min(validation) < 1e-2
    assert {"train_loss", "validation_loss", "validation_abs"} <= set(result.history[0])
    _, validation_rows = split_rows(200, 0.15, 0)
    with torch.no_grad():
        index = torch.from_numpy(validation_rows)
        final = float(((model(data["x"][index]) - data["y"][index]) ** 2).mean())
    assert final == pytest.approx(result.best_loss, rel=1e-12)


def test_the_progress_bar_counts_steps_and_shows_the_loss(capsys):
    model = linear_model()
    # 170 training rows in batches of 32: 6 steps an epoch, 18 in 3 epochs.
    train_module(model, mse(model), regression_data(), options(epochs=3, progress=True, patience=None))
    shown = capsys.readouterr().err
    assert "18/18" in shown and "step" in shown
    assert "epoch=3/3" in shown and "loss=" in shown and "val=" in shown
    assert "<" in shown  # tqdm's elapsed<remaining


def test_the_validation_split_is_capped():
    train_rows, validation_rows = split_rows(10_000, 0.15, 0, max_validation_rows=100)
    assert len(validation_rows) == 100 and len(train_rows) == 9_900
    assert not set(train_rows) & set(validation_rows)
    assert len(split_rows(200, 0.15, 0, max_validation_rows=100)[1]) == 30  # below the cap, the share


def test_same_seed_gives_identical_parameters():
    weights = []
    for _ in range(2):
        model = linear_model(seed=1)
        train_module(model, mse(model), regression_data(), options(epochs=3, seed=7))
        weights.append(torch.cat([p.detach().ravel() for p in model.parameters()]))
    assert torch.equal(weights[0], weights[1])


def test_patience_stops_a_run_that_no_longer_improves():
    model = linear_model()
    constant = torch.nn.Parameter(torch.zeros((), dtype=torch.float64))
    model.register_parameter("unused", constant)
    result = train_module(
        model, lambda batch: (batch["x"] * 0).sum() + constant * 0 + 1.0, regression_data(), options(patience=3)
    )
    assert result.stopped_early and len(result.history) == 4 and result.best_epoch == 0


def test_ctrl_c_keeps_the_best_parameters_so_far():
    model = linear_model()
    calls = {"n": 0}
    inner = mse(model)

    def interrupting(batch):
        calls["n"] += 1
        if calls["n"] > 40:
            raise KeyboardInterrupt
        return inner(batch)

    result = train_module(model, interrupting, regression_data(), options())
    assert result.interrupted and len(result.history) >= 1
    assert result.best_epoch == len(result.history) - 1 or result.best_loss <= min(
        r["validation_loss"] for r in result.history
    )


def noisy_mean_problem():
    """A location fitted to noisy targets: the optimum is their mean, the steps rattle around it."""
    targets = torch.randn(1000, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    module = torch.nn.Module()
    module.location = torch.nn.Parameter(torch.full((2,), 4.0, dtype=torch.float64))

    def loss(batch):
        return ((batch["target"] - module.location) ** 2).sum(-1).mean()

    return module, loss, {"target": targets}


def test_the_parameter_average_is_validated_and_kept():
    errors = {None: [], 0.99: []}
    for seed in range(4):
        for decay in errors:
            module, loss, data = noisy_mean_problem()
            settings = options(epochs=10, batch_size=4, learning_rate=0.2, average_decay=decay, seed=seed)
            result = train_module(module, loss, data, settings)
            train_rows, validation_rows = (torch.from_numpy(rows) for rows in split_rows(1000, 0.15, seed))
            with torch.no_grad():
                kept = float(loss({"target": data["target"][validation_rows]}))
            assert kept == pytest.approx(result.best_loss, rel=1e-12)  # the average is what was validated
            optimum = data["target"][train_rows].mean(0)
            errors[decay].append(float(torch.linalg.vector_norm(module.location.detach() - optimum)))
    assert np.mean(errors[0.99]) < 0.5 * np.mean(errors[None]), errors  # measured: 0.32


def test_rows_per_epoch_limits_the_batches():
    model = linear_model()
    seen = []

    def counting(batch):
        if torch.is_grad_enabled():
            seen.append(batch["x"].shape[0])
        return mse(model)(batch)

    train_module(model, counting, regression_data(), options(epochs=2, max_rows_per_epoch=50, batch_size=20))
    assert seen == [20, 20, 10, 20, 20, 10]


def test_a_diverging_loss_is_reported():
    model = linear_model()
    with pytest.raises(InvalidOption, match="Lower the learning rate"):
        train_module(model, lambda batch: model(batch["x"]).sum() * float("nan"), regression_data(), options())


def test_inconsistent_data_is_refused():
    model = linear_model()
    data = {"x": torch.zeros(10, 3), "y": torch.zeros(9, 1)}
    with pytest.raises(InvalidData, match="one common first dimension"):
        train_module(model, mse(model), data, options())
    with pytest.raises(InvalidData, match="at least 2 rows"):
        train_module(model, mse(model), {"x": torch.zeros(1, 3)}, options())


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"epochs": 0}, "epochs must be"),
        ({"batch_size": 0}, "batch_size must be"),
        ({"learning_rate": -1.0}, "learning_rate must be > 0"),
        ({"validation_fraction": 1.0}, r"validation_fraction must be in \[0, 1\)"),
        ({"patience": 0}, "patience must be"),
        ({"lr_patience": 0}, "lr_patience must be"),
        ({"max_rows_per_epoch": 0}, "max_rows_per_epoch must be"),
        ({"max_validation_rows": 0}, "max_validation_rows must be"),
        ({"average_decay": 1.0}, r"average_decay must be a float in \(0, 1\)"),
        ({"average_decay": 0}, r"average_decay must be a float in \(0, 1\)"),
    ],
)
def test_bad_options_are_refused(overrides, match):
    with pytest.raises(InvalidOption, match=match):
        TrainingOptions(**overrides)


def test_a_split_of_demonstrations_holds_out_whole_demonstrations():
    groups = np.repeat(np.arange(10), 50)  # 10 demonstrations of 50 rows
    train, validation = split_rows(len(groups), 0.15, seed=0, groups=groups)
    assert set(groups[train]).isdisjoint(groups[validation])
    assert len(validation) == 50  # the demonstration that fits within 15 % of the rows
    assert np.array_equal(np.sort(np.concatenate([train, validation])), np.arange(len(groups)))
    again = split_rows(len(groups), 0.15, seed=0, groups=groups)
    assert np.array_equal(again[1], validation)
    # Two demonstrations are too few to hold one out: rows are drawn as without groups.
    two = np.repeat([0, 1], 250)
    assert np.array_equal(split_rows(500, 0.15, seed=0, groups=two)[1], split_rows(500, 0.15, seed=0)[1])
