"""Synergies for new users (tucker, pca, rpca, user-pca, auto): the model on exact synthetic tensors, the protocol,
the NPZ reader's errors, ``handsyn synergies evaluate``, and the paper's claims on the real CyberGlove grasps."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import shared_path

from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.evaluation import every_nth_splits
from handsyn.synergies.new_user import (
    ADAPT_STEP,
    AUTO_CANDIDATES,
    NewUserSynergies,
    UserSynergies,
    evaluate_in_gallery,
    evaluate_left_out,
    l1_subspace,
    load_subject_recordings,
)
from handsyn.synergies.tucker import mode_product


def _gallery(n_subj=4, n=320, J=8, ranks=(8, 2, 3), seed=0):
    """Subjects (n_subj, n, J) that follow one exact Tucker model, plus a new user with a new subject factor."""
    rng = np.random.default_rng(seed)
    core = rng.normal(size=ranks)
    A1 = np.linalg.qr(rng.normal(size=(J, ranks[0])))[0]
    A2 = np.linalg.qr(rng.normal(size=(n, ranks[1])))[0]
    A3 = rng.normal(size=(n_subj + 1, ranks[2]))
    T = mode_product(mode_product(mode_product(core, A1, 0), A2, 1), A3, 2)     # (J, n, subjects)
    X = np.transpose(T, (2, 1, 0))
    return X[:n_subj], X[n_subj]


def test_user_synergies_are_least_squares_reconstructions():
    rng = np.random.default_rng(0)
    B, off = rng.normal(size=(6, 2)), rng.normal(size=6)
    syn = UserSynergies(off, B)
    Q = off + rng.normal(size=(10, 2)) @ B.T
    np.testing.assert_allclose(syn.reconstruct(Q), Q, atol=1e-12)        # in the span: exact
    P = rng.normal(size=(5, 6))
    c = np.linalg.lstsq(B, (P - off).T, rcond=None)[0].T
    np.testing.assert_allclose(syn.coefficients(P), c, atol=1e-12)
    assert syn.mean_absolute_error(P) == pytest.approx(np.abs(off + c @ B.T - P).mean())


def test_tucker_recovers_a_new_users_synergies_from_a_few_samples():
    gallery, user = _gallery()
    [(ad, sc)] = every_nth_splits(user.shape[0], ADAPT_STEP)
    model = NewUserSynergies("tucker", 2, tucker_rank=2).fit(gallery)
    assert model.tucker_error_ < 1e-7
    assert model.adapt(user[ad], ad).mean_absolute_error(user[sc]) < 1e-8
    # the gallery subjects' own factors reproduce them (Fig. 6)
    assert max(evaluate_in_gallery(gallery, model).values()) < 1e-8
    # PCA of the gallery cannot: each person's synergies differ
    assert NewUserSynergies("pca", 2).fit(gallery).adapt(user[ad]).mean_absolute_error(user[sc]) > 1e-3
    with pytest.raises(InputError, match="needs the gallery sample index"):
        model.adapt(user[ad])


def test_protocol_split_is_every_16th_sample():
    [(ad, sc)] = every_nth_splits(4000, ADAPT_STEP)
    assert len(ad) == 250 and len(sc) == 3750 and set(ad) | set(sc) == set(range(4000))
    assert ad[:3].tolist() == [0, 16, 32]
    with pytest.raises(InputError, match="too short for the protocol"):
        list(every_nth_splits(20, ADAPT_STEP))


def test_l1_subspace_lowers_the_absolute_error_of_pca_under_heavy_tails():
    rng = np.random.default_rng(4)
    Y = rng.normal(size=(400, 2)) @ rng.normal(size=(2, 6)) + rng.standard_t(1.5, size=(400, 6)) * 0.3
    l1 = l1_subspace(Y, 2)
    pca = NewUserSynergies("user-pca", 2).fit(Y[None]).adapt(Y)
    assert l1.mean_absolute_error(Y) < pca.mean_absolute_error(Y)
    np.testing.assert_allclose(l1.basis.T @ l1.basis, np.eye(2), atol=1e-10)


def test_auto_chooses_its_gallery_weight_inside_the_gallery_only():
    gallery, user = _gallery(n=320)
    noisy = gallery + 0.01 * np.random.default_rng(1).normal(size=gallery.shape)
    model = NewUserSynergies("auto", 2).fit(noisy)
    assert set(model.validation_) == {f"{w:g}/{f}" for w, f in AUTO_CANDIDATES}
    assert f"{model.auto_weight_:g}/{model.auto_gallery_}" == min(model.validation_, key=model.validation_.get)
    # the validation is the left-out evaluation of each candidate on the gallery alone
    w, form = AUTO_CANDIDATES[1]
    inner = evaluate_left_out(noisy, NewUserSynergies("auto", 2, auto_weight=w, auto_gallery=form))
    assert model.validation_[f"{w:g}/{form}"] == pytest.approx(np.mean(list(inner.values())))


def test_bad_inputs_are_named(tmp_path):
    gallery, user = _gallery()
    with pytest.raises(InputError, match="unknown method 'svd'"):
        NewUserSynergies("svd").fit(gallery)
    with pytest.raises(InputError, match=r"must be \(n, 8\) like the gallery"):
        NewUserSynergies("pca").fit(gallery).adapt(user[:, :5])
    with pytest.raises(InputError, match="3 adaptation samples cannot give 3 synergies"):
        NewUserSynergies("user-pca", 3).fit(gallery).adapt(user[:3])
    with pytest.raises(InputError, match="tucker_rank must be in 3..320"):
        NewUserSynergies("tucker", 3, tucker_rank=2).fit(gallery)
    raw = np.transpose(gallery, (1, 2, 0))                                   # (samples, joints, subjects)
    np.savez(tmp_path / "a.npz", X_by_subject=raw, subjects=np.array([1, 2, 3, 4]))
    with pytest.raises(InputError, match=r"a.npz: subject\(s\) 9 not in the file; it holds subjects 1, 2, 3, 4"):
        load_subject_recordings(tmp_path / "a.npz", [2, 9])
    np.savez(tmp_path / "b.npz", X_by_subject=raw)
    with pytest.warns(UserWarning, match="b.npz: no 'subjects' array; numbering the subjects 1..4"):
        load_subject_recordings(tmp_path / "b.npz")
    np.savez(tmp_path / "c.npz", X_by_subject=raw, subjects=np.array([1, 2]))
    with pytest.raises(InputError, match="c.npz: 'subjects' lists 2 subjects, X_by_subject holds 4"):
        load_subject_recordings(tmp_path / "c.npz")
    bad = raw.copy()
    bad[3, 2, 1] = np.nan
    np.savez(tmp_path / "d.npz", X_by_subject=bad, subjects=np.array([5, 6, 7, 8]))
    with pytest.raises(InputError, match="d.npz: subject 6 has 1 NaN"):
        load_subject_recordings(tmp_path / "d.npz")
    np.savez(tmp_path / "e.npz", angles=raw)
    with pytest.raises(InputError, match="e.npz: no array 'X_by_subject'"):
        load_subject_recordings(tmp_path / "e.npz")


def test_cli_evaluate_prints_a_table_then_one_json_line(tmp_path, capsys):
    gallery, user = _gallery()
    raw = np.transpose(np.concatenate([gallery, user[None]]), (1, 2, 0))
    np.savez(tmp_path / "g.npz", X_by_subject=raw, subjects=np.array([1, 2, 3, 4, 5]))
    assert main(["synergies", "evaluate", "--train", str(tmp_path / "g.npz"), "--train-subjects", "1,2,3,4",
                 "--test", str(tmp_path / "g.npz"), "--test-subjects", "5", "--method", "tucker", "--k", "2",
                 "--tucker-rank", "2"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    res = json.loads(lines[-1])
    assert res["method"] == "tucker" and res["k"] == 2 and list(res["subjects"]) == ["5"]
    assert res["mean"] < 1e-6 and "adapt from 20 of 320 samples" in lines[0]
    np.savez(tmp_path / "h.npz", X_by_subject=raw[:, :5], subjects=np.arange(5))
    assert main(["synergies", "evaluate", "--train", str(tmp_path / "g.npz"), "--test", str(tmp_path / "h.npz"),
                 "--method", "pca"]) == 2
    assert "differ from" in capsys.readouterr().err


def test_real_glove_subjects_follow_the_papers_figure_6_and_auto_beats_user_pca():
    """West & Hogan CyberGlove grasps, 4 subjects, the protocol (250 of 4000 samples adapt)."""
    X, labels, _ = load_subject_recordings(shared_path("cyberglove_grasps", "reach_to_grasp.npz"))
    assert labels == [1, 2, 3, 4]
    deg = {m: np.degrees(list(evaluate_in_gallery(X, NewUserSynergies(m, 2)).values())) for m in ("tucker", "pca")}
    assert np.all(deg["tucker"] < deg["pca"])        # Fig. 6: training subjects, every one
    # a new user (leave-one-subject-out, subjects 1 and 4): auto at its nested choice for this protocol (w = 0)
    [(ad, sc)] = every_nth_splits(X.shape[1], ADAPT_STEP)
    for u in (0, 3):
        gallery = np.delete(X, u, axis=0)
        user_pca = NewUserSynergies("user-pca", 2).fit(gallery).adapt(X[u][ad])
        auto = NewUserSynergies("auto", 2, auto_weight=0.0).fit(gallery).adapt(X[u][ad])
        pca = NewUserSynergies("pca", 2).fit(gallery).adapt(X[u][ad])
        e = {n: np.degrees(s.mean_absolute_error(X[u][sc])) for n, s in
             (("user-pca", user_pca), ("auto", auto), ("pca", pca))}
        assert e["auto"] < e["user-pca"] - 0.1 < e["pca"] - 1.0
