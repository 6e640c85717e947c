"""SHREC'17 reader: real sequences, labels, ids, the 22 -> 21 joint mapping and clear errors on bad files."""
from __future__ import annotations

import gzip

import numpy as np
import pytest

from handsyn.datasets.shrec17 import (read_shrec17, read_skeleton_file, shrec_gesture_of_label28,
                                      shrec_label28, shrec_to_mediapipe)
from handsyn.errors import InputError


def test_reads_real_subset_with_ids_labels_and_mapping(shrec17_root):
    root = shrec17_root
    seqs = read_shrec17(root, gestures=[3, 5], subjects=[2, 3])
    assert {s.gesture for s in seqs} == {3, 5} and {s.subject for s in seqs} == {2, 3}
    s = next(x for x in seqs if x.finger == 2)
    assert s.id == f"gesture_{s.gesture}/finger_2/subject_{s.subject}/essai_{s.essai}"
    assert s.label14 == s.gesture and s.label28 == 2 * s.gesture == shrec_label28(s.gesture, 2)
    assert shrec_gesture_of_label28(s.label28) == s.gesture == shrec_gesture_of_label28(s.label28 - 1)
    # the index file's n_frames column matches the skeleton file
    line = next(ln.split() for ln in (root / "train_gestures.txt").read_text().splitlines()
                if ln.split()[:4] == [str(s.gesture), "2", str(s.subject), str(s.essai)])
    assert s.skeleton.shape == (int(line[6]), 22, 3)
    # values as written in the original text file (first line: the wrist's x, y, z, then the palm's)
    with gzip.open(root / s.id / "skeletons_world.txt.gz", "rt") as fh:
        first = [float(v) for v in fh.readline().split()]
    np.testing.assert_array_equal(s.skeleton[0].ravel(), first)
    lm = s.landmarks
    assert lm.shape == (len(s.skeleton), 21, 3)
    np.testing.assert_array_equal(lm[:, 0], s.skeleton[:, 0])       # wrist
    np.testing.assert_array_equal(lm[:, 8], s.skeleton[:, 9])       # index tip
    np.testing.assert_array_equal(s.palm, s.skeleton[:, 1])


def _length(lm: np.ndarray, chain: tuple[int, ...]) -> np.ndarray:
    return sum(np.linalg.norm(lm[:, a] - lm[:, b], axis=-1) for a, b in zip(chain, chain[1:]))


def test_mapped_hands_are_anatomical_on_every_sequence(shrec17_root):
    """Checks from hand anatomy, not from the mapping table: a wrong joint order or unit breaks them."""
    seqs = read_shrec17(shrec17_root)
    assert len(seqs) == 39
    for s in seqs:
        lm = s.landmarks   # MediaPipe order: 0 wrist, 5/9/13/17 index/middle/ring/pinky MCP, 4k+4 tips
        d = lambda a, b: np.linalg.norm(lm[:, a] - lm[:, b], axis=-1)  # noqa: E731
        # an adult hand in metres: wrist to middle MCP 7-14 cm (median over the sequence)
        assert 0.07 < np.median(d(0, 9)) < 0.14, s.id
        # the middle finger (MCP to tip) is longer than the little finger
        assert np.median(_length(lm, (9, 10, 11, 12))) > np.median(_length(lm, (17, 18, 19, 20))), s.id
        # the MCP knuckles run across the palm in order: index-to-pinky is the widest span, in every frame
        assert np.all((d(5, 17) > d(5, 9)) & (d(5, 17) > d(9, 13)) & (d(5, 17) > d(13, 17))), s.id
        # SHREC's palm joint (dropped by the mapping) lies inside the palm: near the wrist + MCPs centroid
        centre = lm[:, [0, 5, 9, 13, 17]].mean(1)
        assert np.median(np.linalg.norm(s.palm - centre, axis=-1) / d(0, 9)) < 0.4, s.id


def test_max_per_class_and_no_match(shrec17_root):
    seqs = read_shrec17(shrec17_root, gestures=[1], max_per_class=3)
    assert len(seqs) == 6 and sorted({s.label28 for s in seqs}) == [1, 2]
    with pytest.raises(InputError, match="no SHREC'17 sequence matches"):
        read_shrec17(shrec17_root, subjects=[999])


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
