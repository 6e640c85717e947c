"""The 28-fold reproduction of Olikkal et al. and the ``handsyn synergies`` commands."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sklearn.decomposition import PCA

from handsyn.cli.main import main
from handsyn.errors import ModelFileError
from handsyn.persist import load_model, save_model
from handsyn.synergies import GestureLibrary, default_reconstructor, posture_to_velocity_profile, \
    synthetic_gesture_postures, synthetic_gesture_profiles
from handsyn.synergies.inputs import read_profile_file, write_profile_csv
from handsyn.evaluation import cyclic_splits

FIXTURES = Path(__file__).parent / "fixtures" / "synergies"


def test_fold_design_tests_each_gesture_eight_times():
    folds = [te for _, te in cyclic_splits(28, 8)]
    assert len(folds) == 28
    assert all(len(np.unique(f)) == 8 for f in folds)
    counts = np.bincount(np.concatenate(folds), minlength=28)
    assert np.all(counts == 8)
    # test sets are spread over the table, not contiguous blocks
    assert all(np.max(np.diff(f)) < 8 for f in folds)


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("olikkal")
    rc = main(["synergies", "reproduce-olikkal", "-o", str(out)])
    assert rc == 0
    return out, json.loads((out / "results.json").read_text())


@pytest.mark.slow
def test_reproduce_olikkal_writes_table_json_and_figures(reproduction):
    out, res = reproduction
    for name in ("olikkal_table.md", "variance_explained.png", "synergies_fig7.png", "reconstruction_fig5.png",
                 "gesture_error_fig6.png"):
        assert (out / name).stat().st_size > 1000, name
    assert (out / "variance_explained.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(res["per_gesture_accuracy"]) == set(synthetic_gesture_postures())
    assert set(res["tests_per_gesture"].values()) == {8}
    # variance explained, recomputed here by the textbook route: for each of the 28 folds, the singular values
    # of the 20 training gestures' cascaded (11 x 100 -> 1100) velocity matrix, uncentred as in Eq. (2), and
    # sklearn's PCA for the centred variant; mean over folds
    names, P = synthetic_gesture_profiles(100)
    uncentred, centred = [], []
    for _, test in cyclic_splits(28, 8):
        M = np.delete(P, test, axis=0).reshape(20, -1)
        sv2 = np.linalg.svd(M, compute_uv=False) ** 2
        uncentred.append(np.cumsum(sv2)[:6] / sv2.sum())
        centred.append(np.cumsum(PCA(n_components=6).fit(M).explained_variance_ratio_))
    cum = [s["cumulative_mean"] for s in res["per_synergy"][:6]]
    np.testing.assert_allclose(cum, np.mean(uncentred, axis=0), rtol=1e-9)
    np.testing.assert_allclose([s["cumulative_mean_centred_pca"] for s in res["per_synergy"][:6]],
                               np.mean(centred, axis=0), rtol=1e-9)
    assert res["variance_1_6"] == pytest.approx(cum[5])
    assert res["n_synergies_98"] == int(np.argmax(np.mean(uncentred, axis=0) >= 0.98)) + 1
    assert res["mean_accuracy"] == pytest.approx(np.mean(list(res["per_gesture_accuracy"].values())))
    # against the paper's published numbers (Olikkal et al. 2024, §5.1: "the first six synergies together
    # captured about 98.5 % of the variance"; "28 hand gestures were reconstructed with an accuracy of 95.7 %"):
    # six synergies pass 98 % here too, and our accuracy is within 3.5 points of theirs
    assert res["variance_1_6"] >= 0.98 and res["n_synergies_98"] <= 6
    assert abs(res["mean_accuracy"] - 0.957) <= 0.035
    table = (out / "olikkal_table.md").read_text()
    # the table sets the paper's numbers (as printed in §5.1) beside ours, as recomputed above
    assert f"| variance explained, synergy 1 | 65.6 % | {100 * np.mean(uncentred, axis=0)[0]:.1f} % |" in table
    assert f"| mean reconstruction accuracy (28 folds) | 95.7 % | {100 * res['mean_accuracy']:.1f} % |" in table


def test_fit_encode_add_reconstruct_round_trip(tmp_path, capsys):
    model = tmp_path / "m.hsyn"
    assert main(["synergies", "fit", "-o", str(model), "--exclude", "7"]) == 0
    lib = GestureLibrary.load(model)
    assert "7" not in lib.trained_on and len(lib.trained_on) == 27 and lib.reconstructor.n_synergies_ == 6
    seven = posture_to_velocity_profile(synthetic_gesture_postures()["7"])
    write_profile_csv(seven, tmp_path / "seven.csv")
    np.testing.assert_allclose(read_profile_file(tmp_path / "seven.csv"), seven, rtol=1e-15)
    assert main(["synergies", "encode", str(model), str(tmp_path / "seven.csv"), "--name", "seven", "--add",
                 "-o", str(tmp_path / "code.json")]) == 0
    code = json.loads((tmp_path / "code.json").read_text())
    expected = default_reconstructor(exclude="7").accuracy(seven)
    assert code["accuracy"] == pytest.approx(expected, rel=1e-9)
    lib = GestureLibrary.load(model)
    assert lib.entries["seven"].accuracy == pytest.approx(expected, rel=1e-9)
    np.testing.assert_allclose(lib.entries["seven"].profile, seven)
    # a real demonstration (landmark table) joins the library too
    assert main(["synergies", "encode", str(model), str(FIXTURES / "asl_B_to_A.csv"), "--name", "fist",
                 "--mode", "movement", "--add"]) == 0
    lib = GestureLibrary.load(model)
    assert set(lib.entries) == {"seven", "fist"} and 0.5 < lib.entries["fist"].accuracy <= 1.0
    assert main(["synergies", "reconstruct", str(model), str(tmp_path / "seven.csv"), "-o",
                 str(tmp_path / "rec.csv"), "--write", "velocity"]) == 0
    rec = read_profile_file(tmp_path / "rec.csv")
    np.testing.assert_allclose(rec, lib.reconstructor.reconstruct(seven), atol=1e-12)
    # same name again: refused, model unchanged
    before = model.read_bytes()
    assert main(["synergies", "encode", str(model), str(tmp_path / "seven.csv"), "--name", "seven", "--add"]) == 2
    assert "already in the library" in capsys.readouterr().err
    assert model.read_bytes() == before
    # --output-model without --add would silently write nothing
    assert main(["synergies", "encode", str(model), str(tmp_path / "seven.csv"), "--output-model",
                 str(tmp_path / "other.hsyn")]) == 2
    assert "--output-model only applies with --add" in capsys.readouterr().err
    assert not (tmp_path / "other.hsyn").exists()


def test_cli_errors_never_leave_a_model(tmp_path, capsys):
    model = tmp_path / "m.hsyn"
    assert main(["synergies", "fit", "-o", str(model), "--variance-threshold", "1.5"]) == 2
    assert "handsyn: error: variance_threshold: must be in (0, 1], got 1.5" in capsys.readouterr().err
    assert not model.exists() and list(tmp_path.iterdir()) == []
    np.savez(tmp_path / "empty.npz", profiles=np.zeros((0, 11, 100)))
    assert main(["synergies", "fit", "-o", str(model), "--profiles", str(tmp_path / "empty.npz")]) == 2
    assert "training set is empty" in capsys.readouterr().err
    np.savez(tmp_path / "ten.npz", profiles=np.ones((4, 10, 100)))
    assert main(["synergies", "fit", "-o", str(model), "--profiles", str(tmp_path / "ten.npz")]) == 2
    assert "has 10 joints, expected 11" in capsys.readouterr().err
    assert not model.exists()
    assert main(["synergies", "fit", "-o", str(model), "--exclude", "U"]) == 2
    assert "unknown gesture 'U'" in capsys.readouterr().err


def test_model_file_is_checked_on_load(tmp_path):
    save_model(tmp_path / "other.hsyn", "static-gesture-classifier", 1, {})
    with pytest.raises(ModelFileError, match="expected 'synergy-model'"):
        GestureLibrary.load(tmp_path / "other.hsyn")
    lib = GestureLibrary(default_reconstructor())
    lib.save(tmp_path / "m.hsyn")
    m = load_model(tmp_path / "m.hsyn")
    assert m.kind == "synergy-model" and m.kind_version == 1 and "synergies" in m.arrays
    save_model(tmp_path / "v9.hsyn", "synergy-model", 9, m.params, m.arrays)
    with pytest.raises(ModelFileError, match="version 9 is not supported"):
        GestureLibrary.load(tmp_path / "v9.hsyn")
    arrays = dict(m.arrays)
    arrays["synergies"] = arrays["synergies"][:, :10]
    save_model(tmp_path / "bad.hsyn", "synergy-model", 1, m.params, arrays)
    with pytest.raises(ModelFileError, match="inconsistent with 11 joints"):
        GestureLibrary.load(tmp_path / "bad.hsyn")
    (tmp_path / "junk.hsyn").write_bytes(b"not a zip")
    with pytest.raises(ModelFileError, match="not a handsyn model file"):
        GestureLibrary.load(tmp_path / "junk.hsyn")


@pytest.mark.slow
def test_the_experiment_runs_on_real_mediapipe_postures():
    from conftest import shared_path

    from handsyn.synergies.paper_reproduction import asl_letter_profiles, real_data_summary

    csv = shared_path("asl_letters", "asl_letters.csv")
    names, profiles = asl_letter_profiles(csv)
    assert len(names) == 22 and profiles.shape == (22, 11, 100)  # the table's letters; no numbers in the file
    res = real_data_summary(csv)
    assert res["n_test_per_fold"] == 6
    # numbers documented in docs/synergies.md (real: 91.7 %; synthetic synergies on real postures: 85.1 %)
    assert 0.85 <= res["mean_accuracy"] <= 0.97
    assert 0.75 <= res["synthetic_synergies_on_real_mean_accuracy"] <= 0.92
    assert res["variance_1_6"] >= 0.98


def test_fit_on_a_labelled_landmark_table(tmp_path, capsys):
    model = tmp_path / "real.hsyn"
    assert main(["synergies", "fit", "-o", str(model), "--landmarks", str(FIXTURES / "asl_B_to_A.csv"),
                 "--sub-synergies", "--n-synergies", "1"]) == 0
    assert "thumb: 1" in capsys.readouterr().err
    lib = GestureLibrary.load(model)
    assert lib.trained_on == ["B", "A"]
    assert lib.reconstructor.component_group_.tolist() == ["thumb", "fingers"]
    assert lib.reconstructor.joint_groups["thumb"] == ["thumb_mcp", "thumb_ip"]
    assert main(["synergies", "fit", "-o", str(model), "--landmarks", str(tmp_path / "none.csv")]) == 2
    assert "landmark table not found" in capsys.readouterr().err


def test_a_photo_is_a_posture_demonstration(tmp_path, capsys):
    # one photo of a held gesture is the paper's own input (end posture -> Eq. 1 profile)
    from handsyn.demo import media_path
    from handsyn.synergies import velocity_profile_to_posture

    model = tmp_path / "m.hsyn"
    assert main(["synergies", "fit", "-o", str(model)]) == 0
    out = tmp_path / "victory.csv"
    assert main(["synergies", "reconstruct", str(model), str(media_path("victory.jpg")), "-o", str(out),
                 "--write", "velocity"]) == 0
    end = dict(zip(GestureLibrary.load(model).joints, velocity_profile_to_posture(read_profile_file(out))))
    assert min(end["ring_pip"], end["pinky_pip"]) > 40 > max(end["index_pip"], end["middle_pip"])
    assert main(["synergies", "encode", str(model), str(media_path("victory.jpg")), "--name", "peace", "--add"]) == 0
    assert GestureLibrary.load(model).entries["peace"].accuracy > 0.9
    capsys.readouterr()
    before = model.read_bytes()
    assert main(["synergies", "encode", str(model), str(media_path("victory.jpg")), "--mode", "movement",
                 "--name", "x", "--add"]) == 2
    assert "a photo holds one posture, not a movement" in capsys.readouterr().err
    assert model.read_bytes() == before


def test_fit_on_an_empty_landmark_table_names_the_file(tmp_path, capsys):
    head = (FIXTURES / "asl_B_to_A.csv").read_text().splitlines()[0]
    (tmp_path / "empty.csv").write_text(head + "\n")
    assert main(["synergies", "fit", "-o", str(tmp_path / "m.hsyn"), "--landmarks", str(tmp_path / "empty.csv")]) == 2
    assert "empty.csv: table has no rows; nothing to train on" in capsys.readouterr().err
    assert not (tmp_path / "m.hsyn").exists()


def test_damaged_model_files_give_one_error_line(tmp_path, capsys):
    # bit rot / a bad copy inside each member's deflate stream: a CRC error or a zlib error (the manifest's
    # first bytes give "invalid distance too far back"); each must end in one error line, never a traceback
    import struct
    import zipfile

    good = tmp_path / "m.hsyn"
    GestureLibrary(default_reconstructor()).save(good)
    raw = good.read_bytes()
    profile = tmp_path / "p.npz"
    np.savez(profile, profile=posture_to_velocity_profile(synthetic_gesture_postures()["A"]))
    with zipfile.ZipFile(good) as zf:
        members = zf.infolist()
    for info in members:
        name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26:info.header_offset + 30])
        data = info.header_offset + 30 + name_len + extra_len
        for frac in (0.1, 0.3, 0.5, 0.9):
            bad = bytearray(raw)
            at = data + int(frac * info.compress_size)
            bad[at:at + 8] = bytes(b ^ 0xFF for b in bad[at:at + 8])
            path = tmp_path / f"bad_{info.filename}_{frac}.hsyn"
            path.write_bytes(bytes(bad))
            assert main(["synergies", "encode", str(path), str(profile)]) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and err[0].startswith(f"handsyn: error: {path}: "), err


def test_model_file_hyper_parameters_are_checked_on_load(tmp_path):
    GestureLibrary(default_reconstructor()).save(tmp_path / "m.hsyn")
    m = load_model(tmp_path / "m.hsyn")
    for key, value, message in (("l1_penalty_scale", "zzz", "l1_penalty_scale: must be 'relative' or 'absolute'"),
                                ("l1_penalty", -1.0, "l1_penalty: must be a positive number"),
                                ("tol", 0.0, "tol: must be a positive number")):
        save_model(tmp_path / "bad.hsyn", m.kind, m.kind_version, {**m.params, key: value}, m.arrays)
        with pytest.raises(ModelFileError, match=f"bad.hsyn: {message}"):
            GestureLibrary.load(tmp_path / "bad.hsyn")


def test_a_model_file_of_0_1_0_with_l_and_l_scale_still_loads(tmp_path):
    GestureLibrary(default_reconstructor()).save(tmp_path / "m.hsyn")
    m = load_model(tmp_path / "m.hsyn")
    old = {k: v for k, v in m.params.items() if not k.startswith("l1_penalty")}
    save_model(tmp_path / "old.hsyn", m.kind, m.kind_version, {**old, "l": 0.05, "l_scale": "absolute"}, m.arrays)
    r = GestureLibrary.load(tmp_path / "old.hsyn").reconstructor
    assert r.l1_penalty == 0.05 and r.l1_penalty_scale == "absolute"


def test_reproduce_refuses_a_file_as_output_folder_before_running(tmp_path, capsys):
    target = tmp_path / "results.md"
    target.write_text("keep me\n")
    assert main(["synergies", "reproduce-olikkal", "-o", str(target)]) == 2
    assert f"handsyn: error: {target}: exists and is not a folder" in capsys.readouterr().err
    assert target.read_text() == "keep me\n"


def test_short_windows_get_distinct_default_shifts(tmp_path, capsys):
    from handsyn.synergies.bank import paper_shifts

    assert paper_shifts(100) == (-20, -10, 0, 10, 20) and paper_shifts(5) == (-1, 0, 1) and paper_shifts(2) == (0,)
    assert main(["synergies", "fit", "-o", str(tmp_path / "m.hsyn"), "--n-samples", "5"]) == 0
    assert GestureLibrary.load(tmp_path / "m.hsyn").reconstructor.shifts_.tolist() == [-1, 0, 1]


def test_demonstration_hand_choice_is_checked(tmp_path):
    import pandas as pd

    from handsyn.errors import InputError
    from handsyn.synergies.inputs import demonstration_profile

    df = pd.read_csv(FIXTURES / "asl_B_to_A.csv")
    with pytest.raises(InputError, match="has no 'hand' column .* --hand 1 cannot be chosen"):
        demonstration_profile(FIXTURES / "asl_B_to_A.csv", 100, hand=1)
    two = pd.concat([df.assign(hand=0), df.assign(hand=1)], ignore_index=True)
    two.to_csv(tmp_path / "two.csv", index=False)
    np.testing.assert_allclose(demonstration_profile(tmp_path / "two.csv", 100, hand=1),
                               demonstration_profile(FIXTURES / "asl_B_to_A.csv", 100))
    with pytest.raises(InputError, match=r"no rows for hand 2 \(hands in the table: 0, 1\)"):
        demonstration_profile(tmp_path / "two.csv", 100, hand=2)
