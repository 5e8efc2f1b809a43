"""The VAE: generation, the decoded manifold as a constraint, checkpoints, the compiled evaluator."""

import copy

import numpy as np
import pytest
import torch
from scipy.optimize import least_squares

import learned_constraints as lc
from learned_constraints.vae.estimator import PRESETS
from problems.analytic import Sphere

torch.set_num_threads(1)


def sphere_points(n, seed=0):
    X = np.random.default_rng(seed).standard_normal((n, 3))
    return X / np.linalg.norm(X, axis=1, keepdims=True)


def surface_points(n, seed=0):
    """A curved 2-D surface in R^4 (l = 2)."""
    uv = np.random.default_rng(seed).uniform(-1, 1, (n, 2))
    return np.column_stack([uv, np.sin(uv[:, 0]) * 0.5, uv[:, 0] * uv[:, 1]])


@pytest.fixture(scope="module")
def sphere_vae():
    return lc.VAE(latent_dim=2, hidden_sizes=(32, 32), epochs=80, batch_size=32, seed=0, progress=False).fit(
        sphere_points(1500)
    )


@pytest.fixture(scope="module")
def surface_vae():
    return lc.VAE(latent_dim=2, hidden_sizes=(16, 16), epochs=40, batch_size=32, seed=0, progress=False).fit(
        surface_points(800)
    )


def test_shapes(sphere_vae):
    X = sphere_points(7, seed=1)
    assert (sphere_vae.ambient_dim, sphere_vae.codim) == (3, 1)
    assert sphere_vae.sample(11, seed=0).shape == (11, 3)
    assert sphere_vae.sample(0).shape == (0, 3)
    assert sphere_vae.reconstruct(X).shape == (7, 3)
    assert sphere_vae.encode(X).shape == (7, 2)
    assert sphere_vae.h(X).shape == (7, 1)
    assert sphere_vae.jacobian(X).shape == (7, 1, 3)
    projected, converged = sphere_vae.project(X)
    assert projected.shape == (7, 3) and converged.shape == (7,) and converged.dtype == bool


def test_learns_the_sphere(sphere_vae):
    truth = Sphere()
    generated = sphere_vae.sample(5000, seed=0)
    assert np.abs(truth.h(generated)).mean() < 0.25
    assert np.abs(truth.h(sphere_vae.reconstruct(sphere_points(500, seed=2)))).mean() < 0.25
    # no collapse: the samples span most of the data's extent in every coordinate
    assert (np.ptp(generated, axis=0) > 1.2).all()


def test_sample_is_reproducible_by_seed(sphere_vae):
    np.testing.assert_array_equal(sphere_vae.sample(5, seed=3), sphere_vae.sample(5, seed=3))
    assert not np.array_equal(sphere_vae.sample(5, seed=3), sphere_vae.sample(5, seed=4))


def test_fit_is_deterministic_by_seed():
    X = sphere_points(300)
    first = lc.VAE(2, hidden_sizes=(8,), epochs=3, seed=5, progress=False).fit(X)
    second = lc.VAE(2, hidden_sizes=(8,), epochs=3, seed=5, progress=False).fit(X)
    other = lc.VAE(2, hidden_sizes=(8,), epochs=3, seed=6, progress=False).fit(X)
    np.testing.assert_array_equal(first.sample(20, seed=0), second.sample(20, seed=0))
    np.testing.assert_array_equal(first.h(X[:20]), second.h(X[:20]))
    assert not np.allclose(first.sample(20, seed=0), other.sample(20, seed=0))


@pytest.mark.parametrize("model_name", ["sphere_vae", "surface_vae"])
def test_each_foot_step_brings_h_closer_to_zero_on_decoded_points(model_name, request):
    """h vanishes on the decoded manifold to second order in the foot-point error, which each
    Gauss-Newton step shrinks: its largest |h| on decoded points falls tenfold or more per step."""
    model = request.getfixturevalue(model_name)
    decoded = model.reconstruct(model.sample(300, seed=1))  # points D(E(.)) on the decoded manifold
    worst = []
    for steps in (0, 1, 2):
        stepped = copy.deepcopy(model)
        stepped.foot_steps = steps
        worst.append(np.abs(stepped.h(decoded)).max())
    assert worst[1] < 0.1 * worst[0] and worst[2] < 0.1 * worst[1]
    assert np.abs(model.h(decoded)).max() == worst[model.foot_steps] < 1e-3  # small fixtures: coarse encoders
    # and the Jacobian has orthonormal rows there (rank l)
    jacobians = model.jacobian(decoded)
    gram = jacobians @ jacobians.transpose(0, 2, 1)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(model.codim), gram.shape), atol=1e-9)


def test_h_is_a_distance_for_codim_one(sphere_vae):
    """With the foot point found to rounding h is the signed distance to the decoded manifold; with
    the default step h moves by the offset along its normal, to a percent."""
    decoded = sphere_vae.reconstruct(sphere_points(50, seed=4))
    exact = copy.deepcopy(sphere_vae)
    exact.foot_steps = 20
    for model, rtol in ((exact, 1e-6), (sphere_vae, 1e-2)):
        normals = model.jacobian(decoded)[:, 0, :]
        np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
        moved = model.h(decoded + 1e-3 * normals)[:, 0] - model.h(decoded)[:, 0]
        np.testing.assert_allclose(moved, 1e-3, rtol=rtol)
    assert np.abs(exact.h(decoded)).max() < 1e-9


def distance_to_decoded_manifold(model, q):
    """Independent check: min over z of ||q - D(z)|| by scipy, from the 8 best latents of a grid and from E(q)."""
    grid = np.stack(np.meshgrid(np.linspace(-5, 5, 41), np.linspace(-5, 5, 41)), axis=-1).reshape(-1, 2)
    best = np.argsort(np.linalg.norm(model.decode(grid) - q, axis=1))[:8]
    starts = [*grid[best], model.encode(q[None, :])[0]]
    fits = [
        least_squares(lambda z: model.decode(z[None, :])[0] - q, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        for start in starts
    ]
    return min(np.linalg.norm(fit.fun) for fit in fits)


@pytest.mark.parametrize("model_name, data", [("sphere_vae", sphere_points), ("surface_vae", surface_points)])
def test_project_converges_onto_the_decoded_manifold(model_name, data, request):
    model = request.getfixturevalue(model_name)
    rng = np.random.default_rng(7)
    start = data(40, seed=8) + 0.05 * rng.standard_normal((40, model.ambient_dim))
    projected, converged = model.project(start, tol=1e-8)
    assert converged.mean() >= 0.95
    assert np.linalg.norm(model.h(projected[converged]), axis=1).max() <= 1e-8
    for q in projected[converged][:8]:
        assert distance_to_decoded_manifold(model, q) < 1e-4  # within curvature x (foot error)^2


@pytest.mark.parametrize("model_name", ["sphere_vae", "surface_vae"])
def test_compiled_evaluator_equals_autograd(model_name, request):
    """Random points in the data's bounding box [-1, 1]^d (both data sets fill it)."""
    model = request.getfixturevalue(model_name)
    evaluator = model.compiled_evaluator()
    d, l = model.ambient_dim, model.codim
    points = np.random.default_rng(9).uniform(-1.0, 1.0, (200, d))
    values, jacobians = model.value_and_jacobian(points)
    h_out, J_out = np.empty(l), np.empty((l, d))
    for x, value, jacobian in zip(points, values, jacobians):
        evaluator.evaluate(x, h_out, J_out, evaluator.floats, evaluator.ints)
        np.testing.assert_allclose(h_out, value, rtol=0, atol=1e-9)
        np.testing.assert_allclose(J_out, jacobian, rtol=0, atol=1e-9)
    assert model.compiled_evaluator() is evaluator  # packed once per fitted model


def test_save_load_round_trip(sphere_vae, tmp_path):
    path = tmp_path / "vae.npz"
    sphere_vae.save(path)
    loaded = lc.load(path)
    assert isinstance(loaded, lc.VAE)
    assert (loaded.ambient_dim, loaded.codim, loaded.latent_dim) == (3, 1, 2)
    X = sphere_points(30, seed=5)
    np.testing.assert_array_equal(loaded.h(X), sphere_vae.h(X))
    np.testing.assert_array_equal(loaded.reconstruct(X), sphere_vae.reconstruct(X))
    np.testing.assert_array_equal(loaded.sample(9, seed=2), sphere_vae.sample(9, seed=2))
    for mine, theirs in zip(loaded.domain_, sphere_vae.domain_):  # the box projections keep to
        np.testing.assert_array_equal(mine, theirs)


def two_arcs(n, seed=0):
    """Points on two arcs of the unit circle, (-60, 60) and (120, 240) degrees, with a gap between."""
    rng = np.random.default_rng(seed)
    angle = np.radians(rng.uniform(-60, 60, n) + 180 * (rng.random(n) < 0.5))
    return np.column_stack([np.cos(angle), np.sin(angle)])


def test_the_latent_mixture_keeps_generated_points_out_of_the_gap_the_prior_falls_into():
    X = two_arcs(1500)
    settings = dict(latent_dim=1, hidden_sizes=(32, 32), epochs=150, batch_size=64, seed=0, progress=False)
    settings["round_trips"] = 0  # the decoded draws themselves: the round trip would carry them out of the gap
    mixture = lc.VAE(**settings).fit(X)
    standard = lc.VAE(latent_prior="standard", **settings).fit(X)
    assert mixture.latent_mixture_.n_components > 1 and standard.latent_mixture_ is None

    def in_the_gap(points):  # more than 70 degrees from both arcs' centres
        return np.mean(np.abs(points[:, 0]) < np.cos(np.radians(70)))

    np.testing.assert_array_equal(mixture.reconstruct(X), standard.reconstruct(X))  # same training
    from_prior, from_mixture = standard.sample(5000, seed=0), mixture.sample(5000, seed=0)
    assert in_the_gap(from_prior) > 0.01
    assert in_the_gap(from_mixture) < 0.25 * in_the_gap(from_prior)
    off_circle = [np.abs(np.linalg.norm(points, axis=1) - 1).mean() for points in (from_prior, from_mixture)]
    assert off_circle[1] < 0.5 * off_circle[0]


def test_a_round_trip_reconstructs_the_decoded_draws(sphere_vae):
    direct, once, twice = (copy.copy(sphere_vae) for _ in range(3))
    for model, trips in ((direct, 0), (once, 1), (twice, 2)):
        model.round_trips, model.sample_in_box = trips, False  # the same draws for all three
    decoded, reconstructed = direct.sample(4000, seed=3), once.sample(4000, seed=3)
    np.testing.assert_allclose(reconstructed, sphere_vae.reconstruct(decoded), atol=1e-12)
    np.testing.assert_allclose(twice.sample(4000, seed=3), sphere_vae.reconstruct(reconstructed), atol=1e-12)
    assert (sphere_vae.round_trips, sphere_vae.sample_in_box) == (2, True)  # the defaults


def test_samples_keep_to_the_data_box_and_stay_decoded_points(sphere_vae):
    boxed = copy.copy(sphere_vae)
    lower, upper = np.array([-1.0, -1.0, -0.5]), np.array([1.0, 1.0, 1.0])  # cuts off a cap of the sphere
    boxed.domain_ = (lower, upper)
    free = copy.copy(boxed)
    free.sample_in_box = False
    drawn = free.sample(4000, seed=3)
    assert (~((drawn >= lower) & (drawn <= upper)).all(1)).mean() > 0.2
    inside = boxed.sample(4000, seed=3)
    assert inside.shape == (4000, 3) and ((inside >= lower) & (inside <= upper)).all()
    exact = copy.deepcopy(boxed)
    exact.foot_steps = 20  # h with the foot point found to rounding: zero on the decoded manifold only
    assert np.abs(exact.h(inside)).max() < 1e-6  # on the decoded manifold, as the free draws are
    np.testing.assert_array_equal(boxed.sample(50, seed=5), boxed.sample(50, seed=5))
    boxed.domain_ = (np.full(3, 5.0), np.full(3, 6.0))  # nothing decodes there
    with pytest.raises(lc.InvalidOption, match="fell inside the training data's box; set sample_in_box=False"):
        boxed.sample(100, seed=0)


def test_round_trips_bring_draws_off_the_codes_back_to_the_data():
    """A closed curve in R^3 with a 2-D latent space: its codes fill a curve, N(0, I) the plane."""
    angle = np.random.default_rng(0).uniform(0, 2 * np.pi, 1500)
    X = np.column_stack([np.cos(angle), np.sin(angle), 0.3 * np.sin(2 * angle)])

    def off_curve(points):
        radius, angle = np.hypot(points[:, 0], points[:, 1]), np.arctan2(points[:, 1], points[:, 0])
        return np.hypot(radius - 1, points[:, 2] - 0.3 * np.sin(2 * angle)).mean()

    model = lc.VAE(
        latent_dim=2, hidden_sizes=(32, 32), epochs=80, batch_size=32, latent_prior="standard", progress=False
    )
    model.fit(X)
    errors = []
    for trips in (0, 1):
        model.round_trips = trips
        errors.append(off_curve(model.sample(4000, seed=3)))
    assert errors[1] < 0.2 * errors[0]


def test_the_learned_decoder_variance_tracks_the_reconstruction_error():
    X = sphere_points(1000)
    model = lc.VAE(latent_dim=2, hidden_sizes=(16, 16), epochs=60, batch_size=32, seed=0, progress=False).fit(X)
    rms = np.sqrt(np.mean(((model.reconstruct(X) - X) / model.scale_) ** 2))
    assert 0.3 * rms < model.decoder_std_ < 3.0 * rms
    assert lc.VAE.from_preset("sphere", epochs=2, progress=False).fit(X).decoder_std_ is None


def test_beta_defaults_to_0_1_with_the_learned_variance_and_to_the_papers_0_25_with_the_fixed_one():
    assert (lc.VAE(2).beta_, lc.VAE(2, decoder_variance="fixed").beta_, lc.VAE(2, beta=0.5).beta_) == (0.1, 0.25, 0.5)


def test_presets_have_the_papers_settings():
    model = lc.VAE.from_preset("handover", seed=3)
    assert (model.hidden_sizes, model.latent_dim, model.beta, model.epochs, model.seed) == (
        (8, 6, 6, 4),
        7,
        0.25,
        500,
        3,
    )
    assert (model.decoder_variance, model.latent_prior, model.lr_patience, model.round_trips) == (
        "fixed",
        "standard",
        None,
        0,
    )
    assert (model.average_decay, model.sample_in_box) == (None, False)
    assert {name: (p.hidden_sizes, p.latent_dim) for name, p in PRESETS.items()} == {
        "nav": ((6, 4), 2),
        "plane": ((12, 9, 6), 2),
        "sphere": ((8, 6, 6, 4), 2),
        "orient": ((8, 6, 6, 4), 5),
        "tilt": ((8, 6, 6, 4), 3),
        "handover": ((8, 6, 6, 4), 7),
    }
    with pytest.raises(lc.UnknownName, match="Unknown VAE preset 'torus'. Available: handover, nav"):
        lc.VAE.from_preset("torus")


@pytest.mark.parametrize("latent_dim", [0, -1, 1.5, True, None])
def test_bad_latent_dim_raises(latent_dim):
    with pytest.raises(lc.InvalidOption, match="latent_dim must be an integer >= 1"):
        lc.VAE(latent_dim=latent_dim, progress=False).fit(sphere_points(50))


def test_latent_dim_above_d_raises():
    with pytest.raises(
        lc.InvalidOption, match=r"latent_dim=4 exceeds the data's dimension d=3; use 1 <= latent_dim <= d - 1"
    ):
        lc.VAE(latent_dim=4, progress=False).fit(sphere_points(50))


def test_latent_dim_equal_to_d_raises_unless_allowed():
    with pytest.raises(
        lc.InvalidOption, match=r"latent_dim=3 equals the data's dimension d=3, which leaves no constraint"
    ):
        lc.VAE(latent_dim=3, progress=False).fit(sphere_points(50))


def test_full_latent_model_generates_but_is_no_constraint():
    X = np.random.default_rng(0).uniform(-1, 1, (200, 2))
    model = lc.VAE.from_preset("nav", epochs=2, progress=False).fit(X)
    assert model.codim == 0 and model.sample(4, seed=0).shape == (4, 2)
    for call in (lambda: model.h(X), lambda: model.project(X), model.compiled_evaluator):
        with pytest.raises(lc.InvalidOption, match="latent_dim = d = 2: it generates a full-dimensional region"):
            call()


@pytest.mark.parametrize(
    "options, message",
    [
        ({"beta": -1.0}, "beta must be a finite number >= 0"),
        ({"epochs": 0}, "epochs must be an integer >= 1"),
        ({"foot_steps": -1}, "foot_steps must be an integer >= 0"),
        ({"foot_steps": True}, "foot_steps must be an integer >= 0"),
        ({"hidden_sizes": (8, 0)}, "hidden_sizes must be positive integers"),
        ({"validation_fraction": 1.0}, r"validation_fraction must be in \[0, 1\)"),
        ({"decoder_variance": "free"}, "decoder_variance must be one of 'learned', 'fixed', got 'free'"),
        ({"latent_prior": "flow"}, "latent_prior must be one of 'mixture', 'standard', got 'flow'"),
        ({"mixture_components": 0}, "mixture_components must be an integer >= 1 or None"),
        ({"round_trips": -1}, "round_trips must be an integer >= 0, got -1"),
        ({"round_trips": 1.5}, "round_trips must be an integer >= 0, got 1.5"),
        ({"average_decay": 1.0}, r"average_decay must be a number in \(0, 1\) or None, got 1.0"),
        ({"average_decay": "0.9"}, r"average_decay must be a number in \(0, 1\) or None, got '0.9'"),
        ({"sample_in_box": "yes"}, "sample_in_box must be True or False, got 'yes'"),
        ({"mixture_components": 51}, "mixture_components=51 exceeds the 50 training points"),
    ],
)
def test_bad_options_raise(options, message):
    with pytest.raises(lc.InvalidOption, match=message):
        lc.VAE(latent_dim=2, progress=False, **options).fit(sphere_points(50))


def test_unfitted_model_raises():
    with pytest.raises(lc.NotFitted, match="not fitted yet; call fit"):
        lc.VAE(2).sample(3)


def test_sample_rejects_bad_n(sphere_vae):
    with pytest.raises(lc.InvalidOption, match="n must be an integer >= 0"):
        sphere_vae.sample(-1)


def test_vae_follows_the_scikit_learn_estimator_conventions():
    from sklearn.base import clone

    model = lc.VAE(2, hidden_sizes=(8,), epochs=2, seed=3, progress=False)
    assert model.get_params()["latent_dim"] == 2 and model.get_params()["hidden_sizes"] == (8,)
    model.fit(sphere_points(120))
    fresh = clone(model)
    assert fresh.get_params() == model.get_params() and not hasattr(fresh, "decoder_")
    assert fresh.set_params(beta=0.5).beta_ == 0.5
