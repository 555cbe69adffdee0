import json
import math
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mobipush.collection import CollectionConfig, PolicyError, collect, collection_policy
from mobipush.data import (
    ContactFilter,
    Dataset,
    DatasetError,
    contact_mask,
    finite_difference_velocities,
    spike_mask,
    split_episodes,
    transitions,
    ukf_velocities,
)
from mobipush.data.schema import SCHEMA, SHARD_DIR

SMALL = CollectionConfig(episodes=6, seed=11)


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("data") / "ds"
    collect(SMALL, out, workers=1)
    return out


def test_schema_and_manifest(small_dataset):
    data = Dataset.open(small_dataset)
    assert data.table().schema.names == SCHEMA.names
    manifest = data.manifest
    assert manifest["episodes"] == 6 and manifest["samples"] == data.num_rows and manifest["complete"]
    assert manifest["object"]["length"] == 0.48 and manifest["limits"]["v_max"] == 0.5
    assert manifest["units"]["robot_theta"] == "rad" and manifest["policy"] == "navigation"
    arrays = data.arrays()
    # one row per 0.1 s step, the last row of each episode flagged
    for e in data.episodes:
        rows = arrays["episode"] == e
        np.testing.assert_allclose(np.diff(arrays["time"][rows]), 0.1, atol=1e-9)
        assert arrays["last"][rows][-1] and not arrays["last"][rows][:-1].any()
    assert np.all(arrays["command_v"] >= 0) and np.all(arrays["command_v"] <= 0.5)


def test_collection_start_follows_table_3_1(small_dataset):
    arrays = Dataset.open(small_dataset).arrays()
    first = arrays["step"] == 0
    obj, robot = arrays["object"][first], arrays["robot"][first]
    to_origin = np.arctan2(-obj[:, 1], -obj[:, 0])
    assert np.all(np.abs(np.angle(np.exp(1j * (obj[:, 2] - to_origin)))) <= math.radians(30) + 1e-6)
    assert np.all(np.abs(np.angle(np.exp(1j * (robot[:, 2] - obj[:, 2])))) <= math.radians(5) + 1e-6)
    assert np.all(arrays["in_contact"][first])


def test_same_seed_same_bytes_regardless_of_workers(small_dataset, tmp_path):
    collect(SMALL, tmp_path / "again", workers=2)
    for name in ["manifest.json"] + [f"{SHARD_DIR}/episode-{e:06d}.parquet" for e in range(6)]:
        assert (tmp_path / "again" / name).read_bytes() == (small_dataset / name).read_bytes(), name


def test_resume_after_interrupt_keeps_finished_episodes(small_dataset, tmp_path):
    out = tmp_path / "interrupted"

    def stop_after_three(done, total):
        if done >= 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        collect(SMALL, out, workers=1, progress=stop_after_three)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["episodes"] == 3 and not manifest["complete"]
    with pytest.raises(ValueError, match="--resume"):
        collect(SMALL, out, workers=1)
    collect(SMALL, out, workers=1, resume=True)
    assert (out / "manifest.json").read_bytes() == (small_dataset / "manifest.json").read_bytes()


def test_corrupt_shard_rejected(small_dataset, tmp_path):
    import shutil

    copy = tmp_path / "corrupt"
    shutil.copytree(small_dataset, copy)
    shard = copy / SHARD_DIR / "episode-000002.parquet"
    shard.write_bytes(shard.read_bytes()[:200])
    with pytest.raises(DatasetError, match="episode-000002"):
        Dataset.open(copy)
    shard.unlink()
    with pytest.raises(DatasetError, match="missing"):
        Dataset.open(copy)
    (copy / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match="JSON"):
        Dataset.open(copy)


def test_shard_with_wrong_columns_rejected(small_dataset, tmp_path):
    import shutil

    copy = tmp_path / "columns"
    shutil.copytree(small_dataset, copy)
    path = copy / SHARD_DIR / "episode-000001.parquet"
    pq.write_table(pq.read_table(path).drop(["friction"]), path)
    with pytest.raises(DatasetError, match="episode-000001"):
        Dataset.open(copy)


def test_split_by_episode_is_disjoint_and_reproducible():
    split = split_episodes(range(422), seed=0)
    assert (len(split.train), len(split.validation), len(split.test)) == (295, 42, 85)
    sets = [set(split.train), set(split.validation), set(split.test)]
    assert not (sets[0] & sets[1] or sets[0] & sets[2] or sets[1] & sets[2])
    assert set().union(*sets) == set(range(422))
    assert split_episodes(range(422), seed=0) == split
    assert split_episodes(range(422), seed=1) != split


def test_contact_filter_hand_made_cases():
    robot = np.zeros((5, 5))
    obj = np.zeros((5, 6))
    obj[0, 0:2] = (0.66, 0.0)  # centred contact: kept
    obj[1, 0:2] = (0.66, 0.24)  # at the end of the face: d = 0.702 < 0.74, |y| = 0.24 < 0.367: kept
    obj[2, 0:2] = (0.80, 0.0)  # 14 cm gap: d = 0.80 > 0.74: dropped
    obj[3, 0:2] = (0.40, 0.50)  # beside the bumper: |y| = 0.5 > 0.367: dropped
    obj[4, 0:2] = (0.66, 0.30)  # d = 0.725 passes, |y| = 0.30 < 0.367 passes: kept
    np.testing.assert_array_equal(contact_mask(robot, obj), [True, True, False, False, True])
    tight = ContactFilter(epsilon=0.01)
    np.testing.assert_array_equal(contact_mask(robot, obj, tight), [True, False, False, False, False])
    # the robot's heading matters for the lateral test: turned 90 deg, the object ahead is now beside it
    robot[0, 2] = math.pi / 2
    assert not contact_mask(robot[:1], obj[:1])[0]


def test_spike_mask_and_transitions():
    robot = np.zeros((4, 5))
    obj = np.zeros((4, 6))
    obj[2, 5] = 20.0  # a UKF spike in omega
    keep = spike_mask(robot, obj)
    np.testing.assert_array_equal(keep, [True, True, False, True])
    episodes = np.array([0, 0, 0, 1])
    steps = np.array([0, 1, 2, 0])
    cur, nxt = transitions(episodes, steps, keep)
    np.testing.assert_array_equal(cur, [0])
    np.testing.assert_array_equal(nxt, [1])


def test_velocity_estimates_from_noisy_poses():
    dt = 0.1
    t = np.arange(80) * dt
    truth = np.column_stack([0.3 * t, 0.1 * np.sin(t), np.pi - 0.05 + 0.2 * t])  # crosses +-pi
    rng = np.random.default_rng(0)
    noisy = truth + rng.normal(0, [0.002, 0.002, 0.005], truth.shape)
    noisy[:, 2] = np.angle(np.exp(1j * noisy[:, 2]))
    true_vel = np.column_stack([np.full_like(t, 0.3), 0.1 * np.cos(t), np.full_like(t, 0.2)])
    fd = finite_difference_velocities(noisy, dt)
    ukf = ukf_velocities(noisy, dt)
    err_fd = np.abs(fd[10:] - true_vel[10:]).mean(axis=0)
    err_ukf = np.abs(ukf[10:] - true_vel[10:]).mean(axis=0)
    assert np.all(err_fd < [0.05, 0.05, 0.1])
    assert np.all(err_ukf < err_fd)  # the filter smooths the noise the differences amplify


def test_bad_collection_input_rejected():
    with pytest.raises(ValueError, match="episodes"):
        CollectionConfig(episodes=0)
    with pytest.raises(ValueError, match="mass"):
        CollectionConfig(obj="box:mass=0")
    with pytest.raises(PolicyError, match="unknown policy"):
        collection_policy("wander")
    with pytest.raises(PolicyError, match="unknown controller"):
        collection_policy("controller:nope")
    with pytest.raises(PolicyError, match="unknown controller"):  # a collection-only policy does not push
        CollectionConfig(policy="controller:navigation")
    assert collection_policy("controller:mppi") == "mppi" and collection_policy("navigation") == "navigation"


def test_random_policy_collects_within_limits(tmp_path):
    manifest = collect(CollectionConfig(episodes=2, seed=0, policy="random"), tmp_path / "r", workers=1)
    arrays = Dataset.open(tmp_path / "r").arrays()
    assert manifest["policy"] == "random"
    assert arrays["command_v"].max() <= 0.5 and np.abs(arrays["command_omega"]).max() <= 0.5
    assert np.std(arrays["command_omega"]) > 0.01


COLLECTION_REFERENCES = Path(__file__).parent / "references" / "collection-shards.json"
CROSS_CPU_TOLERANCE = 1e-4
"""How far a re-collected shard's float columns may be from the shipped one's on another instruction-set family
(m, rad, m/s, rad/s). Measured between the AMX machine that wrote the shipped dataset and an AVX2-only one: at most
9e-6 (command_omega; float32 GEMM rounding of the navigation command at step 0, carried by the physics over the
episode), so 1e-4 is 11x that and still 10x below the 1 mm of the mocap noise model."""


def test_collection_reproduces_the_shipped_dataset(tmp_path):
    """The episode loop and the registry's navigation controller write the shards the shipped dataset has: the same
    rows, flags and values within :data:`CROSS_CPU_TOLERANCE` on any CPU, and the same bytes as the reference this
    CPU's instruction-set family recorded (``tests/references/collection-shards.json``)."""
    import hashlib

    from mobipush.collection.collect import collect_episode
    from mobipush.core import asset_path
    from mobipush.core.cpu import isa_family

    dataset = asset_path("datasets/box-sim")
    shipped = json.loads((dataset / "manifest.json").read_text())
    references = json.loads(COLLECTION_REFERENCES.read_text())["families"]
    family = references.get(isa_family())
    assert references["amx"]["shards"] == {str(s["episode"]): s["sha256"] for s in shipped["shards"]
                                           if s["episode"] in (0, 1, 2)}  # the shipped dataset's own digests
    config = CollectionConfig(**{k: v for k, v in shipped["collection"].items() if k != "friction"})
    for episode in (0, 1, 2):
        collect_episode(config, tmp_path, episode)
        name = f"episode-{episode:06d}.parquet"
        ours, theirs = pq.read_table(tmp_path / SHARD_DIR / name), pq.read_table(dataset / SHARD_DIR / name)
        assert ours.schema == theirs.schema and ours.num_rows == theirs.num_rows
        for column in ours.schema.names:
            a, b = ours[column].to_numpy(), theirs[column].to_numpy()
            if a.dtype.kind == "f":
                np.testing.assert_allclose(a, b, atol=CROSS_CPU_TOLERANCE, rtol=0, err_msg=f"{name} {column}")
            else:
                assert (a == b).all(), f"{name} {column}"
        if family is not None:  # bytes within the family that recorded them
            digest = hashlib.sha256((tmp_path / SHARD_DIR / name).read_bytes()).hexdigest()
            assert digest == family["shards"][str(episode)], f"{name} on a {isa_family()} CPU"


def test_bumper_contact_from_poses_matches_the_simulator():
    """The contact flag a lab computes from mocap poses agrees with MuJoCo's along pushes that lose contact."""
    from mobipush.core.state import sample_initial_condition
    from mobipush.data.preprocess import bumper_contact
    from mobipush.spec.objects import parse_object_spec
    from mobipush.world import FrictionVariability, Scenario, World

    for obj in ("box", "cylinder"):
        spec = parse_object_spec(obj)
        world = World(Scenario(obj=obj, friction=FrictionVariability.none()))
        agree = total = 0
        for seed in range(4):
            ic = sample_initial_condition(seed, spec.face_length)
            s = world.reset(robot_angle=ic.robot_angle, object_angle=ic.object_angle, contact_offset=ic.contact_offset)
            for _ in range(15):
                c = bumper_contact(s.robot, s.object, spec)
                if abs(s.contact_angle) < math.radians(35):  # off the arc the real bumper is not a circle
                    assert abs(c.gap - s.contact_gap) < 0.01
                agree += c.in_contact == s.in_contact
                total += 1
                s = world.step((0.3, 0.45 if seed % 2 else -0.45))
        assert agree / total > 0.95
    assert not bumper_contact(np.array([-2.0, 0, 0]), np.zeros(3), parse_object_spec("box")).in_contact


def test_pose_filter_wrap_is_wrap_angle_bit_for_bit():
    from mobipush.data.pose_filter import _wrap
    from mobipush.geometry import wrap_angle

    values = np.concatenate([np.random.default_rng(0).uniform(-40, 40, 20000),
                             [math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 0.0, 1e-300, 2 * math.pi]])
    assert all(_wrap(float(v)) == wrap_angle(float(v)) for v in values)
