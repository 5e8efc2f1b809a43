"""The paper's VAE statistics and the coverage check."""

import json

import numpy as np
import pytest
import torch

import learned_constraints as lc
from learned_constraints.vae.evaluation import coverage_of, evaluate_vae
from problems.analytic import Sphere
from problems.inequalities import WithinBall

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def data():
    X = np.random.default_rng(0).standard_normal((600, 3))
    return X / np.linalg.norm(X, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def model(data):
    return lc.VAE(2, hidden_sizes=(32, 32), epochs=40, batch_size=32, progress=False).fit(data)


def test_statistics_match_a_direct_computation(model, data):
    report = evaluate_vae(model, data, Sphere(), n_generated=2000, seed=3)
    generated_error = np.abs(Sphere().h(model.sample(2000, seed=3)))[:, 0]
    reconstruction_error = np.abs(Sphere().h(model.reconstruct(data)))[:, 0]
    assert report.generated_mean == pytest.approx(generated_error.mean())
    assert report.generated_std == pytest.approx(generated_error.std())
    assert report.reconstruction_mean == pytest.approx(reconstruction_error.mean())
    assert (report.n_data, report.n_generated, report.kind) == (600, 2000, "equality")
    assert report.reconstruction_inside is None and report.generated_inside is None
    assert len(report.range_ratio) == 3 and 0.0 <= report.coverage <= 1.0
    assert json.loads(json.dumps(report.to_dict()))["collapsed"] == report.collapsed


def test_inequality_reports_the_share_inside(model, data):
    report = evaluate_vae(model, data, WithinBall((0, 0, 0), 1.0), kind="inequality", n_generated=2000)
    samples = model.sample(2000, seed=0)
    assert report.generated_inside == pytest.approx(np.mean(np.linalg.norm(samples, axis=1) <= 1.0))
    assert 0.0 < report.generated_inside <= 1.0


def test_coverage_sees_a_collapse(data):
    half = data[data[:, 0] > 0]
    range_ratio, coverage, _ = coverage_of(data, data, np.repeat(half, 5, axis=0))
    assert range_ratio[0] < 0.6 and coverage < 0.6
    range_ratio, coverage, _ = coverage_of(data, data, data)
    np.testing.assert_allclose(range_ratio, 1.0)
    assert coverage == 1.0


@pytest.mark.parametrize(
    "arguments, message",
    [
        ({"kind": "region"}, "kind must be 'equality' or 'inequality'"),
        ({"n_generated": 0}, "n_generated must be an integer >= 1"),
    ],
)
def test_bad_arguments_raise(model, data, arguments, message):
    with pytest.raises(lc.InvalidOption, match=message):
        evaluate_vae(model, data, Sphere(), **arguments)


def test_needs_a_vae(data):
    with pytest.raises(lc.InvalidOption, match="evaluate_vae needs a VAE model, got str"):
        evaluate_vae("model", data, Sphere())
