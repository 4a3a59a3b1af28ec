"""robot.joint_chain: a chain split at its offset joints moves the tip as the URDF at q + d."""
import numpy as np
import pytest

from dualgrasp.robot.joint_chain import (ChainSample, chain_links, sample_from_base_poses, sample_from_lookup,
                                         sample_from_model)
from dualgrasp.robot.kinematics import load_urdf

FREE = ["left_s1", "left_e0", "left_e1", "left_w0", "left_w1"]
D = np.radians([0.3, -0.2, 0.25, 0.4, -0.35])


@pytest.fixture(scope="module")
def model():
    return load_urdf()


def _full(d):
    out = np.zeros(7)
    out[[1, 2, 3, 4, 5]] = d
    return out


def test_the_sample_with_offsets_is_the_urdf_at_q_plus_d(model):
    links = chain_links(model, "left", list(reversed(FREE)), tip="hand_camera")
    assert links.joints == tuple(FREE)                      # chain order, whatever was given
    assert links.pairs[0] == ("base", "left_lower_shoulder") and links.pairs[-1][1] == "left_hand_camera"
    rng = np.random.default_rng(1)
    lower, upper, _ = model.joint_limits("left")
    for _ in range(5):
        q = rng.uniform(lower, upper)
        sample = sample_from_model(model, "left", q, links)
        np.testing.assert_allclose(sample.pose(), model.fk("left", q, tip="hand_camera"), atol=1e-12)
        np.testing.assert_allclose(sample.pose(D), model.fk("left", q + _full(D), tip="hand_camera"), atol=1e-12)
        # the same from lookups (tf): every pair asked once
        asked = []

        def lookup(parent, child):
            asked.append((parent, child))
            return model.frame_transform(dict(zip(model.arm_joint_names("left"), q)), child, root=parent)

        np.testing.assert_allclose(sample_from_lookup(links, lookup).pose(D), sample.pose(D), atol=1e-12)
        assert tuple(asked) == links.pairs
        # and from base -> frame poses (what a tf listener gives at one stamp)
        joints = dict(zip(model.arm_joint_names("left"), q))
        poses = {f: model.frame_transform(joints, f) for f in links.frames}
        from_base = sample_from_base_poses(links, poses)
        np.testing.assert_allclose(from_base.pose(D), sample.pose(D), atol=1e-12)
        assert from_base.joints == sample.joints == tuple(FREE)


def test_a_chain_of_every_joint_restricted_to_some_is_the_chain_split_at_them(model):
    every = chain_links(model, "left", model.arm_joint_names("left"))
    some = chain_links(model, "left", FREE)
    q = np.array([0.2, -0.4, 0.1, 1.1, -0.3, 0.8, 0.4])
    restricted = sample_from_model(model, "left", q, every).restricted(list(reversed(FREE)))
    direct = sample_from_model(model, "left", q, some)
    assert restricted.joints == direct.joints
    for a, b in zip(restricted.segments, direct.segments):
        np.testing.assert_allclose(a, b, atol=1e-12)
    with pytest.raises(ValueError, match="split at"):
        direct.restricted(["left_s0"])


def test_bad_chains_are_refused(model):
    with pytest.raises(ValueError, match="offset joints"):
        chain_links(model, "left", ["right_s1"])
    with pytest.raises(ValueError, match="offset joints"):
        chain_links(model, "left", [])
    links = chain_links(model, "left", FREE)
    sample = sample_from_model(model, "left", np.zeros(7), links)
    with pytest.raises(ValueError):
        sample.pose(np.zeros(4))
    with pytest.raises(ValueError, match="segments"):
        ChainSample(sample.segments[:-1], sample.axes)
