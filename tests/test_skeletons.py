"""Skeleton readers: MSRAction3D, UTKinect and skeleton-npz, with their errors."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import shared_path
from handsyn.body.skeletons import (KINECT_V1_JOINTS, MSR3D_JOINTS, SkeletonSet, joint_indices, read_msr3d,
                                    read_skeleton_npz, read_utkinect, write_skeleton_npz)
from handsyn.errors import InputError

FIXTURE = Path(__file__).parent / "fixtures" / "skeletons" / "msr3d_small.npz"


def _highest_joint(seq: np.ndarray, joints: tuple[str, ...]) -> str:
    f = seq[np.isfinite(seq).all(axis=(1, 2))][0]
    return joints[int(np.argmax(f[:, 1]))]


def test_msr3d_reads_the_standard_557_sequences_with_its_joint_order():
    s = read_msr3d(shared_path("kinect_skeletons", "MSRAction3D"))
    assert len(s) == 557 and s.joints == MSR3D_JOINTS
    assert sorted(set(s.subjects)) == list(range(1, 11)) and len(set(s.labels)) == 20
    # the head (row 20 of the file) is the highest joint in nearly every standing skeleton
    assert np.mean([_highest_joint(q, s.joints) == "head" for q in s.sequences]) > 0.95
    # the arm actions are done with the right arm: its hand moves more than the left in high arm waves
    L, R = s.joints.index("left_hand"), s.joints.index("right_hand")
    waves = [q for q, lab in zip(s.sequences, s.labels) if lab == "high_arm_wave"]
    assert np.mean([np.nanstd(q[:, R], 0).sum() > np.nanstd(q[:, L], 0).sum() for q in waves]) > 0.8
    # frames the tracker lost (all zeros in the file) are NaN, not skeletons at the origin
    assert not any(np.any(np.all(q == 0, axis=(1, 2))) for q in s.sequences)


def test_msr3d_action_subset_and_bad_folder(tmp_path):
    s = read_msr3d(shared_path("kinect_skeletons", "MSRAction3D"), actions=(1, 13))
    assert set(s.labels) == {"high_arm_wave", "bend"}
    with pytest.raises(InputError, match="no MSRAction3D skeleton files"):
        read_msr3d(tmp_path)
    bad = tmp_path / "a01_s01_e01_skeleton3D.txt"
    bad.write_text("1 2 3 4\n" * 19)
    with pytest.raises(InputError, match="20 rows of 'x y z confidence' per frame, got 19 rows"):
        read_msr3d(bad)


def test_utkinect_cuts_labelled_segments():
    s = read_utkinect(shared_path("kinect_skeletons", "UTKinect"))
    assert s.joints == KINECT_V1_JOINTS
    labels, counts = np.unique(s.labels, return_counts=True)
    assert len(labels) == 10 and len(s) == 199  # 10 x 20 segments, one 'carry' marked NaN in actionLabel.txt
    assert dict(zip(labels, counts))["carry"] == 19
    assert np.mean([_highest_joint(q, s.joints) == "head" for q in s.sequences]) > 0.95
    first = s.sequences[list(s.ids).index("s01_e01_walk")]
    assert len(first) > 10  # frames 252..390 of joints_s01_e01.txt


def test_skeleton_npz_round_trip(tmp_path):
    s = read_skeleton_npz(FIXTURE)
    assert len(s) == 34 and s.joints == MSR3D_JOINTS and set(s.labels) == {"high_arm_wave", "hand_clap", "bend"}
    out = write_skeleton_npz(tmp_path / "copy.npz", s)
    t = read_skeleton_npz(out)
    assert t.joints == s.joints and list(t.labels) == list(s.labels) and list(t.subjects) == list(s.subjects)
    assert all(np.allclose(a, b, equal_nan=True) for a, b in zip(s.sequences, t.sequences))


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def test_skeleton_npz_errors_name_the_problem(tmp_path):
    joints = np.array(["head", "neck", "torso"])
    seq = np.zeros((5, 3, 3))
    with pytest.raises(InputError, match="seq001 has 4 joints per frame but 'joints' names 3"):
        read_skeleton_npz(_npz(tmp_path / "a.npz", seq000=seq, seq001=np.zeros((5, 4, 3)), joints=joints))
    with pytest.raises(InputError, match="no 'joints' array"):
        read_skeleton_npz(_npz(tmp_path / "b.npz", seq000=seq))
    with pytest.raises(InputError, match="2 sequences but 1 labels"):
        read_skeleton_npz(_npz(tmp_path / "c.npz", seq000=seq, seq001=seq, joints=joints, label=np.array(["x"])))
    with pytest.raises(InputError, match="snake_case"):
        read_skeleton_npz(_npz(tmp_path / "d.npz", seq000=seq, joints=np.array(["Head", "neck", "torso"])))
    with pytest.raises(InputError, match="unknown key"):
        read_skeleton_npz(_npz(tmp_path / "e.npz", seq000=seq, joints=joints, frames=np.zeros(3)))
    with pytest.raises(InputError, match="expected \\(frames, joints, 3\\)"):
        read_skeleton_npz(_npz(tmp_path / "f.npz", seq000=np.zeros((5, 3, 2)), joints=joints))
    (tmp_path / "g.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable .npz"):
        read_skeleton_npz(tmp_path / "g.npz")


def test_joint_lookup_names_every_missing_joint():
    with pytest.raises(InputError, match="needs joint\\(s\\) right_elbow, right_hand, which the skeleton lacks"):
        joint_indices(("head", "shoulder_center"), ["head", "right_elbow", "right_hand"], "the model")
    with pytest.raises(InputError, match="duplicate joint names"):
        SkeletonSet([np.zeros((2, 2, 3))], ("head", "head"))
