"""Dataset generators: every point satisfies its ground truth, same seed gives the same bytes, the
points are locally of the dimension the metadata claims, and bad requests fail clearly."""

import json

import mujoco
import numpy as np
import pytest
from scipy.spatial import cKDTree

from learned_constraints.data_files import read_points
from learned_constraints.exceptions import InvalidOption, UnknownName
from problems.dataset_catalog import DATASETS, dataset_names
from problems.datasets import generate_dataset, ground_truth_for, site_features, write_generated_dataset
from problems.robots import load_model

SMALL = {"nav": 400, "sphere": 400, "circle": 300, "plane": 400, "orient": 600, "tilt": 300, "handover": 300}


@pytest.fixture(scope="module")
def generated():
    return {name: generate_dataset(name, n=SMALL[name], seed=0, progress=False) for name in dataset_names()}


def test_the_paper_sizes_and_dimensions():
    expected = {
        "nav": (15000, 2),
        "sphere": (10000, 3),
        "plane": (999, 3),
        "orient": (21153, 6),
        "tilt": (2000, 6),
        "handover": (2002, 8),
        "circle": (1000, 3),
    }
    assert {name: (info.default_n, info.ambient_dim) for name, info in DATASETS.items()} == expected


@pytest.mark.parametrize("name", sorted(SMALL))
def test_every_point_satisfies_the_ground_truth(generated, name):
    q, meta = generated[name]
    assert q.shape == (SMALL[name], meta["ambient_dim"])
    truth = ground_truth_for(meta)
    values = truth.h(q)
    assert values.shape == (len(q), meta["codim"])
    assert np.abs(values).max() < 1e-6
    for key in ("name", "ambient_dim", "codim", "kind", "seed", "generator", "constraint"):
        assert key in meta
    if meta.get("robot"):
        lower, upper = np.array(meta["joint_limits"]["lower"]), np.array(meta["joint_limits"]["upper"])
        assert np.all(q >= lower) and np.all(q <= upper)


def _local_dimension(q: np.ndarray, k: int) -> int:
    """Most common local-PCA dimension: at each probed point, the number of eigenvalues of its k
    neighbours' covariance above 10 % of the largest (curvature puts the normal ones at a few %)."""
    tree = cKDTree(q)
    _, neighbours = tree.query(q, k=k + 1)
    dims = []
    for rows in neighbours[:: max(1, len(q) // 200)]:
        offsets = q[rows[1:]] - q[rows[1:]].mean(axis=0)
        eigenvalues = np.linalg.svd(offsets, compute_uv=False) ** 2
        dims.append(int(np.sum(eigenvalues > 0.1 * eigenvalues[0])))
    return int(np.bincount(dims).argmax())


@pytest.mark.parametrize(
    "name, n, k",
    [("sphere", 2000, 20), ("circle", 1000, 10), ("plane", 2000, 20), ("orient", 6000, 40), ("handover", 3000, 30)],
)
def test_equality_datasets_are_locally_of_the_claimed_dimension(name, n, k):
    q, meta = generate_dataset(name, n=n, seed=1, progress=False)
    assert meta["kind"] == "equality"
    assert _local_dimension(q, k) == meta["ambient_dim"] - meta["codim"] == meta["manifold_dim"]


@pytest.mark.parametrize("name", ["nav", "tilt"])
def test_inequality_datasets_fill_their_region(generated, name):
    q, meta = generated[name]
    assert meta["kind"] == "inequality"
    truth = ground_truth_for(meta)
    assert np.all(truth.h(q) == 0.0)
    outside = q + 10.0  # far outside the disc / joint-space cone
    if name == "nav":
        assert np.all(truth.h(outside) > 0)


def test_same_seed_same_bytes_and_prefix_stable(tmp_path):
    for name in ("orient", "nav"):
        a, meta_a = generate_dataset(name, n=200, seed=7, progress=False)
        b, meta_b = generate_dataset(name, n=200, seed=7, progress=False)
        assert a.tobytes() == b.tobytes() and meta_a == meta_b
        c, _ = generate_dataset(name, n=200, seed=8, progress=False)
        assert not np.array_equal(a, c)
        longer, _ = generate_dataset(name, n=300, seed=7, progress=False)
        np.testing.assert_array_equal(longer[:200], a)
    write_generated_dataset(tmp_path / "x.npz", a, meta_a)
    write_generated_dataset(tmp_path / "y.npz", b, meta_b)
    assert (tmp_path / "x.npz").read_bytes() == (tmp_path / "y.npz").read_bytes()


def test_written_file_round_trips(tmp_path, generated):
    q, meta = generated["plane"]
    path = tmp_path / "plane.npz"
    write_generated_dataset(path, q, meta)
    X, read_meta = read_points(path)
    np.testing.assert_array_equal(X, q)
    assert read_meta == json.loads(json.dumps(meta))
    assert np.abs(ground_truth_for(read_meta).h(X)).max() < 1e-6


def test_errors():
    with pytest.raises(UnknownName, match="Unknown dataset 'cube'. Available: circle, handover, nav"):
        generate_dataset("cube")
    with pytest.raises(UnknownName, match="Unknown dataset 'cube'"):
        ground_truth_for({"name": "cube"})
    with pytest.raises(InvalidOption, match="N must be an integer >= 1, got 0"):
        generate_dataset("nav", n=0)
    with pytest.raises(InvalidOption, match="seed must be a non-negative integer, got 1.5"):
        generate_dataset("nav", n=5, seed=1.5)
    with pytest.raises(InvalidOption, match="only .* of 500 valid points after 100 candidates"):
        generate_dataset("orient", n=500, max_attempts=100, progress=False)


@pytest.mark.parametrize("name", [name for name in sorted(SMALL) if DATASETS[name].robot is not None])
def test_site_features_are_the_mujoco_poses_of_the_datasets_sites(generated, name):
    q, _ = generated[name]
    features = site_features(name)
    info = DATASETS[name]
    assert features.site_names == info.sites and features.ambient_dim == info.ambient_dim
    model = load_model(info.robot)
    data = mujoco.MjData(model)
    values, _ = features.value_and_jacobian(q[:5])
    for row, point in zip(values, q[:5]):
        data.qpos[: len(point)] = point
        mujoco.mj_kinematics(model, data)
        for index, site in enumerate(info.sites):
            pose = row[12 * index : 12 * (index + 1)]
            np.testing.assert_allclose(pose[:3], data.site(site).xpos, atol=1e-9)
            np.testing.assert_allclose(pose[3:], data.site(site).xmat, atol=1e-9)


def test_datasets_without_a_robot_have_no_site_features():
    assert site_features("sphere") is None and site_features("circle") is None
