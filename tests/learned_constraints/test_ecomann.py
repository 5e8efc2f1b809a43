"""ECoMaNN: learns the sphere, exact folded layers, determinism, checkpoints, input errors."""

import json
import zipfile
from functools import partial

import numpy as np
import pytest
import torch

import learned_constraints as lc
from learned_constraints import CheckpointError, InvalidData, InvalidOption, NotFitted
from learned_constraints.ecomann.losses import ECoMaNNLossWeights, mlp_value_and_jacobian
from learned_constraints.learned_manifold import LearnedManifold
from learned_constraints.networks import TanhMLP
from problems.analytic import Sphere


def sphere_points(n, seed=0, radius=1.0, center=(0.0, 0.0, 0.0)):
    x = np.random.default_rng(seed).normal(size=(n, 3))
    return radius * x / np.linalg.norm(x, axis=1, keepdims=True) + np.asarray(center)


@pytest.fixture(scope="module")
def sphere_model():
    # Off-centre and not of unit radius: the input normalisation must handle it.
    X = sphere_points(2000, radius=2.0, center=(1.0, -3.0, 0.5))
    return lc.ECoMaNN(refinement_iterations=0, epochs=6, progress=False, seed=0).fit(X), X


def test_a_short_training_learns_the_sphere(sphere_model):
    model, X = sphere_model
    truth = Sphere((1.0, -3.0, 0.5), 2.0)
    probes = np.random.default_rng(5).uniform(X.min(0), X.max(0), size=(300, 3))
    projected, converged = model.project(probes)
    success = converged & (truth.error(projected) < 0.1)
    assert success.mean() > 0.9
    assert np.median(np.abs(model.h(X))) < 0.05
    assert model.codim == 1 and model.ambient_dim == 3


def test_fitted_attributes(sphere_model):
    model, X = sphere_model
    assert isinstance(model.network_, TanhMLP)
    np.testing.assert_allclose(model.input_offset_, X.mean(axis=0))
    assert model.input_scale_ > 0 and model.output_scale_ > 0 and model.epsilon_ > 0
    assert model.codim_ == 1 and model.ambient_dim_ == 3 and model.n_neighbors_ == 10
    assert len(model.history_) == 6 and 0 <= model.best_epoch_ < 6
    best = model.history_[model.best_epoch_]["validation_loss"]
    assert best == min(record["validation_loss"] for record in model.history_)
    assert model.get_params()["codim"] is None and model.get_params()["epochs"] == 6


def test_mlp_layers_reproduce_h_exactly(sphere_model):
    model, X = sphere_model
    layers = model.mlp_layers()
    assert all(w.dtype == np.float64 and w.shape[0] == b.shape[0] for w, b in layers)
    Q = np.random.default_rng(1).normal(size=(50, 3)) * 3
    value = Q.T
    for weight, bias in layers[:-1]:
        value = np.tanh(weight @ value + bias[:, None])
    value = layers[-1][0] @ value + layers[-1][1][:, None]
    np.testing.assert_allclose(value.T, model.h(Q), rtol=1e-12, atol=1e-12)


def test_forward_mode_jacobian_matches_autograd(sphere_model):
    model, X = sphere_model
    Q = torch.from_numpy(X[:20].copy())
    values, jacobians = mlp_value_and_jacobian(model.network_, Q)
    reference = torch.autograd.functional.jacobian(lambda q: model.network_(q).sum(0), Q).permute(1, 0, 2)
    torch.testing.assert_close(jacobians, reference, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(values, model.network_(Q))


def test_the_models_jacobian_is_forward_mode_and_equals_autograd(sphere_model):
    model, X = sphere_model
    Q = X[:30] * 1.1
    values, jacobians = model.value_and_jacobian(Q)
    reference_values, reference = LearnedManifold.value_and_jacobian(model, Q)  # l backward passes
    np.testing.assert_allclose(values, reference_values, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(jacobians, reference, rtol=1e-10, atol=1e-12)
    assert type(model).value_and_jacobian is not LearnedManifold.value_and_jacobian


def test_forward_mode_jacobian_through_input_jacobians_is_the_chain_rule(sphere_model):
    model, X = sphere_model
    rng = np.random.default_rng(2)
    inputs = torch.from_numpy(X[:20].copy())
    input_jacobians = torch.from_numpy(rng.normal(size=(20, 3, 5)))  # d inputs / dx for 5 coordinates x
    values, jacobians = mlp_value_and_jacobian(model.network_, inputs, input_jacobians)
    _, with_respect_to_inputs = mlp_value_and_jacobian(model.network_, inputs)
    assert jacobians.shape == (20, 1, 5)
    torch.testing.assert_close(jacobians, with_respect_to_inputs @ input_jacobians, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(values, model.network_(inputs))


def test_save_and_load_round_trip(sphere_model, tmp_path):
    model, X = sphere_model
    path = tmp_path / "sphere.npz"
    model.save(path)
    loaded = lc.load(path)
    assert isinstance(loaded, lc.ECoMaNN)
    np.testing.assert_array_equal(loaded.h(X[:100]), model.h(X[:100]))
    np.testing.assert_array_equal(loaded.jacobian(X[:10]), model.jacobian(X[:10]))
    assert loaded.best_epoch_ == model.best_epoch_ and loaded.get_params() == model.get_params()
    with zipfile.ZipFile(path) as archive, archive.open("meta.npy") as handle:
        meta = json.loads(str(np.lib.format.read_array(handle, allow_pickle=False)))
    fitted = meta["fitted"]
    assert meta["kind"] == "ecomann" and meta["format_version"] == 2 and meta["params"]["seed"] == model.seed
    assert fitted["ambient_dim_"] == 3 and fitted["codim_"] == 1 and fitted["input_scale_"] == model.input_scale_
    assert len(fitted["data_hash_"]) == 64 and fitted["training_seconds_"] > 0
    with np.load(path, allow_pickle=False) as archive:  # plain float64 arrays, named by the fitted state
        assert {archive[name].dtype for name in archive.files if name != "meta"} == {np.dtype(np.float64)}
        assert {"array/input_offset_", "array/network_", "array/samples_"} <= set(archive.files)
    for name in lc.ECoMaNN.fitted_state.names:  # every fitted attribute survives
        mine, theirs = getattr(loaded, name), getattr(model, name)
        if name in ("network_", "features_", "domain_", "affine_fit_"):
            continue  # compared through h, or elsewhere
        if isinstance(theirs, np.ndarray):
            np.testing.assert_array_equal(mine, theirs)
        else:
            assert mine == theirs, name


def test_projection_keeps_to_the_training_data_box_unless_told_otherwise(sphere_model):
    model, X = sphere_model
    lower, upper = model.domain_
    np.testing.assert_array_equal(lower, X.min(axis=0))
    np.testing.assert_array_equal(upper, X.max(axis=0))
    center = np.array([1.0, -3.0, 0.5])
    starts = center + np.random.default_rng(2).normal(size=(200, 3)) * 3.0  # many outside the box
    kept, _ = model.project(starts)
    assert ((kept >= lower) & (kept <= upper)).all()
    free, free_converged = model.project(starts, bounds=None)
    assert ((free < lower) | (free > upper)).any(axis=1)[free_converged].any()  # the sphere reaches past the data
    narrow = (center - 0.5, center + 0.5)
    inside, _ = model.project(starts, bounds=narrow)
    assert ((inside >= narrow[0]) & (inside <= narrow[1])).all()


def test_data_flat_in_a_coordinate_get_a_box_of_some_width_there():
    from problems.analytic import UnitCircle3D

    angles = np.random.default_rng(4).uniform(0.0, 2.0 * np.pi, 1000)
    X = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(1000)])  # the circle in z = 0 (l = 2)
    model = lc.ECoMaNN(refinement_iterations=0, epochs=8, progress=False, seed=0).fit(X)
    lower, upper = model.domain_
    half_width = 0.01 * np.ptp(X, axis=0).max() / 2
    np.testing.assert_allclose([lower[2], upper[2]], [-half_width, half_width], rtol=1e-9)
    np.testing.assert_array_equal(lower[:2], X[:, :2].min(axis=0))
    probes = np.random.default_rng(5).uniform(lower, upper, size=(200, 3))
    projected, converged = model.project(probes)
    # Pinned to z = 0 exactly, the two learned equations in x, y would meet at isolated points
    # (measured: 47.5 % converge); a slab of 1 % of the width lets the projection reach the curve.
    assert (converged & (UnitCircle3D().error(projected) < 0.1)).mean() > 0.95


@pytest.mark.parametrize(
    "bounds, match",
    [
        ("everywhere", "'data', None or"),
        ((np.zeros(2), np.ones(2)), "shape \\(3,\\)"),
        ((np.ones(3), np.zeros(3)), "lower <= upper"),
        (5, "'data', None or"),
    ],
)
def test_bad_projection_bounds_are_refused(sphere_model, bounds, match):
    with pytest.raises(InvalidOption, match=match):
        sphere_model[0].project(np.zeros((1, 3)), bounds=bounds)


def test_the_data_box_survives_a_checkpoint_and_an_older_checkpoint_projects_without_one(sphere_model, tmp_path):
    from learned_constraints.checkpoints import read_checkpoint, save_checkpoint

    model, X = sphere_model
    path = tmp_path / "sphere.npz"
    model.save(path)
    loaded = lc.load(path)
    for mine, theirs in zip(loaded.domain_, model.domain_):
        np.testing.assert_array_equal(mine, theirs)
    meta, arrays = read_checkpoint(path)
    del meta["fitted"]["domain_"]
    save_checkpoint(path, meta, arrays)
    older = lc.load(path)
    assert older.domain_ is None
    starts = np.random.default_rng(3).normal(size=(50, 3)) * 4.0
    np.testing.assert_array_equal(older.project(starts)[0], model.project(starts, bounds=None)[0])


@pytest.fixture(scope="module")
def cap_model():
    # The cap z > 0.3 of the unit sphere: below it the learned zero set is an extrapolation.
    X = sphere_points(3000, seed=7)
    X = X[X[:, 2] > 0.3]
    return lc.ECoMaNN(refinement_iterations=0, epochs=6, progress=False, seed=0).fit(X), X


def test_landings_far_from_the_data_are_projected_again_from_nearer_the_data(cap_model):
    from scipy.spatial import cKDTree

    from learned_constraints.constraint.planning_model import RETRY_REACH_SHARE
    from learned_constraints.learned_manifold import LearnedManifold

    model, X = cap_model
    np.testing.assert_array_equal(model.samples_, X)
    tree = cKDTree(X)
    starts = np.random.default_rng(8).uniform([-1.5, -1.5, -1.5], [1.5, 1.5, 0.0], size=(300, 3))
    plain, plain_converged = LearnedManifold.project(model, starts, bounds=None)
    kept, converged = model.project(starts, bounds=None)
    assert (converged >= plain_converged).all()
    assert (np.linalg.norm(model.h(kept[converged]), axis=1) <= 1e-5).all()
    plain_distance, distance = tree.query(plain)[0], tree.query(kept)[0]
    # The planner's numpy forward pass and torch's agree to rounding (about 1e-16).
    changed = np.linalg.norm(kept - plain, axis=1) > 1e-9
    assert changed.sum() >= 20  # the plain projection ends below the cap for many of these starts
    # Only far or failed landings are retried, and a retry is kept only when it lands nearer.
    radius = RETRY_REACH_SHARE * model.output_scale_
    assert ((plain_distance[changed] > radius) | ~plain_converged[changed]).all()
    assert (distance[changed & plain_converged] < plain_distance[changed & plain_converged]).all()
    np.testing.assert_allclose(kept[~changed], plain[~changed], atol=1e-9)


def test_the_samples_survive_a_checkpoint_an_older_one_projects_without_retry_and_a_tampered_one_is_refused(
    cap_model, tmp_path
):
    from learned_constraints.checkpoints import read_checkpoint, save_checkpoint
    from learned_constraints.learned_manifold import LearnedManifold

    model, X = cap_model
    path = tmp_path / "cap.npz"
    model.save(path)
    starts = np.random.default_rng(9).uniform(-1.5, 1.5, size=(100, 3))
    np.testing.assert_array_equal(lc.load(path).project(starts)[0], model.project(starts)[0])
    meta, arrays = read_checkpoint(path)
    tampered = dict(arrays, samples_=arrays["samples_"][::-1].copy())
    save_checkpoint(tmp_path / "tampered.npz", meta, tampered)
    with pytest.raises(CheckpointError, match="do not match the data hash"):
        lc.load(tmp_path / "tampered.npz")
    del arrays["samples_"]
    save_checkpoint(path, meta, arrays)
    older = lc.load(path)
    assert older.samples_ is None
    np.testing.assert_allclose(older.project(starts)[0], LearnedManifold.project(model, starts)[0], atol=1e-9)


def test_a_crafted_pickle_is_refused(tmp_path):
    path = tmp_path / "evil.npz"
    np.savez(path, meta=np.array([{"kind": "ecomann"}], dtype=object))
    with pytest.raises(CheckpointError, match="corrupt|not a learned-constraints model"):
        lc.load(path)


def test_same_seed_gives_identical_weights_and_another_seed_does_not():
    X = sphere_points(400, seed=3)

    def weights(seed):
        model = lc.ECoMaNN(refinement_iterations=3, epochs=2, progress=False, seed=seed).fit(X)
        return np.concatenate([w.ravel() for layer in model.network_.numpy_weights() for w in layer])

    first = weights(4)
    np.testing.assert_array_equal(first, weights(4))
    assert not np.array_equal(first, weights(5))


def test_circle_gets_two_constraints_and_codim_can_be_forced():
    t = np.random.default_rng(0).uniform(0, 2 * np.pi, 300)
    X = np.c_[np.cos(t), np.sin(t), np.zeros_like(t)]
    model = lc.ECoMaNN(refinement_iterations=0, epochs=1, progress=False).fit(X)
    assert model.codim == 2 and model.h(X).shape == (300, 2) and model.jacobian(X[:4]).shape == (4, 2, 3)
    forced = lc.ECoMaNN(refinement_iterations=0, codim=1, epochs=1, progress=False).fit(X)
    assert forced.codim == 1


def test_mining_rounds_add_a_third_of_the_epochs_until_no_spurious_zeros_are_found():
    X = sphere_points(400, seed=2)
    model = lc.ECoMaNN(refinement_iterations=0, epochs=6, mining_rounds=3, progress=False).fit(X)
    mined = model.mined_points_
    assert 1 <= len(mined) <= 3
    # Every round but a last one below 1 % of the 2000 probes trains 6 // 3 = 2 epochs more.
    trained_rounds = len(mined) if mined[-1] >= 20 else len(mined) - 1
    assert all(count >= 20 for count in mined[:trained_rounds])
    assert len(model.history_) == 6 + 2 * trained_rounds
    assert 0 <= model.best_epoch_ < len(model.history_)
    assert lc.ECoMaNN(refinement_iterations=0, epochs=2, mining_rounds=0, progress=False).fit(X).mined_points_ == []


def test_far_landing_term_measures_where_the_gauss_newton_steps_land_and_on_manifold_the_samples():
    from learned_constraints.ecomann.losses import LANDING_STEPS, ecomann_loss

    torch.manual_seed(1)
    network = TanhMLP(3, [8], 2)
    far_points = torch.randn(1, 4, 3, dtype=torch.float64)
    samples = torch.randn(1, 1, 3, dtype=torch.float64)
    distances = torch.full((4, 3), 0.5, dtype=torch.float64)  # offsets: ||o|| = sqrt(0.75)
    batch = {
        "points": samples,
        "valid": torch.ones(1, 1, dtype=torch.float64),
        "tangent_bases": torch.eye(3, dtype=torch.float64)[None, :, :1],
        "normal_bases": torch.eye(3, dtype=torch.float64)[None, :, 1:],
        "far_points": far_points,
        "far_offsets": distances[None],
    }
    slots = {
        "levels": torch.zeros(1),
        "coefficients": torch.zeros(1, 2),
        "mirror_slots": torch.zeros(1, dtype=torch.long),
    }
    weights = ECoMaNNLossWeights()
    visited = []

    normals = torch.eye(3, dtype=torch.float64)[:, :2].expand(4, 3, 2)  # e_x, e_y normal; e_z tangent

    def exactly_on_a_sample(points):  # every landing point is a sample: nothing to learn
        visited.append(points.clone())
        return points, normals

    def shifted_by(offset):
        return lambda points: (points + torch.tensor(offset, dtype=torch.float64), normals)

    terms = ecomann_loss(
        partial(mlp_value_and_jacobian, network), batch, slots, 2.0, 1e-3, weights, exactly_on_a_sample
    )[1]
    assert float(terms["far_landing"].detach()) == 0.0
    assert len(visited) == LANDING_STEPS
    values, jacobians = mlp_value_and_jacobian(network, far_points[0])
    first = far_points[0] - torch.stack([torch.linalg.pinv(J) @ h for h, J in zip(values, jacobians)])
    assert torch.allclose(visited[0], first, atol=1e-9)  # the first landing is one Gauss-Newton step
    assert not torch.allclose(visited[1], first)  # the second is another step from there

    def far_landing(offset, start_distance):
        offsets = torch.full((1, 4, 3), start_distance / np.sqrt(3.0), dtype=torch.float64)  # ||o|| = D(p)
        terms = ecomann_loss(
            partial(mlp_value_and_jacobian, network),
            {**batch, "far_offsets": offsets},
            slots,
            2.0,
            1e-3,
            weights,
            shifted_by(offset),
        )[1]
        return float(terms["far_landing"].detach())

    # Landing 0.5 along the tangent from 0.25 away: log(1 + (0.5 / 0.25)^2) after every step.
    assert far_landing([0, 0, 0.5], 0.25) == pytest.approx(np.log(5.0), rel=1e-9)
    assert far_landing([0, 0, 0.5], 1.0) == pytest.approx(np.log(1.25), rel=1e-9)
    # Landing two levels (epsilon = 1e-3) off along a normal: log(1 + 4 + (2e-3 / 0.25)^2).
    assert far_landing([2e-3, 0, 0], 0.25) == pytest.approx(np.log(5.0 + 6.4e-5), rel=1e-9)
    assert (
        float(
            ecomann_loss(partial(mlp_value_and_jacobian, network), batch, slots, 2.0, 1e-3, weights)[1]["far_landing"]
        )
        == 0.0
    )
    on_manifold = float(terms["on_manifold"].detach())
    assert on_manifold == pytest.approx(float((2.0 * network(samples[0])).detach().pow(2).sum()), rel=1e-9)
    assert on_manifold > 0


def test_codim_before_fit_is_the_requested_value():
    assert lc.ECoMaNN().codim is None
    assert lc.ECoMaNN(codim=2).codim == 2
    with pytest.raises(NotFitted, match="call fit"):
        lc.ECoMaNN().h(np.zeros((1, 3)))


@pytest.mark.parametrize(
    "X, options, error, match",
    [
        (np.full((100, 3), np.inf), {}, InvalidData, "NaN or inf"),
        (np.zeros(30), {}, InvalidData, "2-D"),
        (sphere_points(8), {}, InvalidData, "at least 11"),
        (np.ones((40, 3)), {}, InvalidData, "All points of X are equal"),
        (sphere_points(50), {"codim": 3}, InvalidOption, "1 <= l <= d-1 = 2"),
        (sphere_points(50), {"codim": 0}, InvalidOption, "out of range"),
        (sphere_points(50), {"hidden_sizes": (0,)}, InvalidOption, "hidden_sizes"),
        (sphere_points(50), {"epsilon": -1.0}, InvalidOption, "epsilon must be > 0"),
        (sphere_points(50), {"epochs": 0}, InvalidOption, "epochs must be"),
        (sphere_points(50), {"loss_weights": {"norm_level": 1}}, InvalidOption, "ECoMaNNLossWeights"),
        (sphere_points(50), {"mining_rounds": -1}, InvalidOption, "mining_rounds must be"),
    ],
)
def test_bad_input_is_refused(X, options, error, match):
    with pytest.raises(error, match=match):
        lc.ECoMaNN(progress=False, **options).fit(X)


def test_negative_loss_weights_are_refused():
    with pytest.raises(InvalidOption, match="'same_level' must be a number >= 0"):
        ECoMaNNLossWeights(same_level=-1.0)


def test_ecomann_follows_the_scikit_learn_estimator_conventions():
    from sklearn.base import clone

    weights = ECoMaNNLossWeights(on_manifold=2.0)
    model = lc.ECoMaNN(codim=None, hidden_sizes=(8, 5), epochs=1, mining_rounds=0, loss_weights=weights,
                       progress=False, seed=4)  # fmt: skip
    assert model.get_params()["hidden_sizes"] == (8, 5) and model.get_params()["loss_weights"] is weights
    model.fit(sphere_points(200))
    assert model.codim == 1 and model.get_params()["codim"] is None  # fitted l; the argument as given
    fresh = clone(model)
    assert fresh.get_params() == model.get_params() and not hasattr(fresh, "network_")
    assert fresh.set_params(codim=2, epochs=3) is fresh
    assert (fresh.codim, fresh.epochs) == (2, 3)
    assert "hidden_sizes=(8, 5)" in repr(model)
