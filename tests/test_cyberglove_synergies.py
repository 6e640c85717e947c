"""Postural synergies of real CyberGlove data (West & Hogan) and the comparison with Santello's synergies."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_path

from handsyn.datasets.cyberglove import CYBERGLOVE_DOF, load_cyberglove_grasps
from handsyn.datasets.santello import SANTELLO_JOINTS, load_santello_synergies
from handsyn.errors import InputError
from handsyn.synergies.glove import MATCHED_JOINTS, check_cyberglove_subjects, compare_with_santello


@pytest.fixture(scope="module")
def glove():
    return load_cyberglove_grasps(shared_path("cyberglove_grasps"))


def test_postural_pca_reproduces_the_authors_vaf_and_synergies(glove):
    assert glove.angles.shape[1:] == (4000, 23) and glove.dof == CYBERGLOVE_DOF
    checks = check_cyberglove_subjects(glove)
    assert [c.subject for c in checks] == [1, 2, 3, 4]
    for c in checks:
        assert c.vaf_max_abs_diff <= 1e-6, c.subject
        assert np.all(c.direction_abs_cos >= 0.999), (c.subject, c.direction_abs_cos)
        assert c.vaf.sum() == pytest.approx(1.0)
    # synergies needed (reported in docs/synergies.md): 3-4 for 80 %, 7-10 for 98 %
    assert [c.n_for_80 for c in checks] == [4, 3, 3, 3]
    assert [c.n_for_98 for c in checks] == [10, 10, 9, 7]


def test_first_synergy_resembles_santellos_on_the_finger_flexions(glove):
    santello = load_santello_synergies(shared_path("santello_synergies"))
    assert santello.synergies.shape == (15, 20)
    # the middle finger's abduction is SynGrasp's reference joint: zero in every synergy
    assert np.all(santello.synergies[:, SANTELLO_JOINTS.index("M_ABD")] == 0)
    assert len(MATCHED_JOINTS) == 12
    for c in check_cyberglove_subjects(glove):
        m = compare_with_santello(c.components, glove.dof, santello)
        assert m.shape == (2, 2) and np.all(m <= 1 + 1e-12)
        assert m[0, 0] >= 0.8, (c.subject, m)  # first synergies: a common "close all fingers" pattern


def test_readers_name_the_problem(tmp_path):
    with pytest.raises(InputError, match="CyberGlove data file not found"):
        load_cyberglove_grasps(tmp_path)
    np.savez(tmp_path / "reach_to_grasp.npz", X_by_subject=np.zeros((10, 23, 2)))
    with pytest.raises(InputError, match="missing arrays VAF_by_subject, V_by_subject, subjects"):
        load_cyberglove_grasps(tmp_path)
    with pytest.raises(InputError, match="Santello synergy file not found"):
        load_santello_synergies(tmp_path)
