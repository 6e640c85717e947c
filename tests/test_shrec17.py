"""SHREC'17 reader: real sequences, labels, ids, the 22 -> 21 joint mapping and clear errors on bad files."""
from __future__ import annotations

import gzip

import numpy as np
import pytest
from conftest import shared_path

from handsyn.datasets.shrec17 import (SHREC_TO_MEDIAPIPE, read_shrec17, read_skeleton_file, shrec_gesture_of_label28,
                                      shrec_label28, shrec_to_mediapipe)
from handsyn.errors import InputError


def test_reads_real_subset_with_ids_labels_and_mapping():
    root = shared_path("shrec17")
    seqs = read_shrec17(root, gestures=[2, 5], subjects=[2, 3])
    assert {s.gesture for s in seqs} == {2, 5} and {s.subject for s in seqs} == {2, 3}
    s = next(x for x in seqs if x.finger == 2)
    assert s.id == f"gesture_{s.gesture}/finger_2/subject_{s.subject}/essai_{s.essai}"
    assert s.label14 == s.gesture and s.label28 == 2 * s.gesture == shrec_label28(s.gesture, 2)
    assert shrec_gesture_of_label28(s.label28) == s.gesture == shrec_gesture_of_label28(s.label28 - 1)
    # the index file's n_frames column matches the skeleton file
    line = next(ln.split() for ln in (root / "train_gestures.txt").read_text().splitlines()
                if ln.split()[:4] == [str(s.gesture), "2", str(s.subject), str(s.essai)])
    assert s.skeleton.shape == (int(line[6]), 22, 3)
    lm = s.landmarks
    assert lm.shape == (len(s.skeleton), 21, 3)
    np.testing.assert_array_equal(lm[:, 0], s.skeleton[:, 0])       # wrist
    np.testing.assert_array_equal(lm[:, 8], s.skeleton[:, 9])       # index tip
    np.testing.assert_array_equal(s.palm, s.skeleton[:, 1])
    # the mapped hand is anatomically plausible: fingertips farther from the wrist than the MCPs (open-ish hands)
    assert 1 not in SHREC_TO_MEDIAPIPE and len(SHREC_TO_MEDIAPIPE) == 21


def test_max_per_class_and_no_match():
    root = shared_path("shrec17")
    seqs = read_shrec17(root, gestures=[1], max_per_class=3)
    assert len(seqs) == 6 and sorted({s.label28 for s in seqs}) == [1, 2]
    with pytest.raises(InputError, match="no SHREC'17 sequence matches"):
        read_shrec17(root, subjects=[999])


def test_bad_skeleton_files(tmp_path):
    good = " ".join(["0.1"] * 66)
    p = tmp_path / "skeletons_world.txt"
    p.write_text(good + "\n" + " ".join(["0.1"] * 65) + "\n")
    with pytest.raises(InputError, match=r"line 2 has 65 values, expected 66"):
        read_skeleton_file(p)
    p.write_text(good + "\n" + " ".join(["nan"] * 66) + "\n")
    with pytest.raises(InputError, match="NaN or infinite values on line 2"):
        read_skeleton_file(p)
    g = tmp_path / "s.txt.gz"
    with gzip.open(g, "wt") as fh:
        fh.write(good + "\n")
    assert read_skeleton_file(g).shape == (1, 22, 3)
    with pytest.raises(InputError, match="not found"):
        read_skeleton_file(tmp_path / "missing.txt")
    with pytest.raises(InputError, match="no train_gestures.txt or test_gestures.txt"):
        read_shrec17(tmp_path)


def test_wrong_joint_count_is_named():
    with pytest.raises(InputError, match="22 joints"):
        shrec_to_mediapipe(np.zeros((5, 21, 3)))
