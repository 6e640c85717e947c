"""A new user's synergies end to end (paper 003): DTW-aligned adaptation, the user synergy file, Eq. 8 on a robot,
the live loop driven by them, and the Figs. 8-9 comparison on real glove recordings."""
from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from conftest import ROOT, one_error_line, shared_path

from handsyn.cli.main import main
from handsyn.datasets import read_landmark_table, world_landmarks_array
from handsyn.errors import ModelFileError
from handsyn.hand.angles import PAPER_JOINTS
from handsyn.hand.state import angles_from_paper_posture
from handsyn.robots import load_robot
from handsyn.robots.mapping.joint import JointMapping
from handsyn.robots.mapping.synergy import SynergyMapping
from handsyn.synergies.new_user import UserSynergies
from handsyn.synergies.user_model import (UserSynergyModel, align_user_recordings, glove_to_paper,
                                          robot_synergies)

FIXTURE = ROOT / "tests" / "fixtures" / "hand_media_landmarks.csv"


def _user(rng: np.random.Generator, method: str = "pca", k: int = 2) -> UserSynergyModel:
    B = np.linalg.qr(rng.normal(size=(11, k)))[0] * 20.0
    off = rng.uniform(10, 50, size=11)
    pairs = off + rng.normal(size=(40, k)) @ B.T
    return UserSynergyModel.from_synergies(UserSynergies(off, B), method, PAPER_JOINTS, pairs, {"why": "test"})


def test_user_file_round_trips_and_bad_values_are_named(tmp_path):
    m = _user(np.random.default_rng(0))
    path = m.save(tmp_path / "u.hsyn")
    back = UserSynergyModel.load(path)
    assert back.method == "pca" and back.n_synergies == 2 and back.joints_ == PAPER_JOINTS
    np.testing.assert_array_equal(back.basis_, m.basis_)
    np.testing.assert_array_equal(back.pair_postures_, m.pair_postures_)
    assert back.info_ == {"why": "test"}
    # a basis whose shape does not fit the joints: the file and the problem are named
    with zipfile.ZipFile(path) as z:
        manifest, arrays = z.read("manifest.json"), z.read("arrays.npz")
    import io
    a = dict(np.load(io.BytesIO(arrays)))
    a["basis"] = a["basis"][:5]
    buf = io.BytesIO()
    np.savez(buf, **a)
    bad = tmp_path / "bad.hsyn"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("manifest.json", manifest)
        z.writestr("arrays.npz", buf.getvalue())
    with pytest.raises(ModelFileError, match=r"bad\.hsyn.*basis has shape \(5, 2\), expected \(11, 2\)"):
        UserSynergyModel.load(bad)
    m2 = json.loads(manifest)
    m2["params"]["method"] = "magic"
    with zipfile.ZipFile(bad, "w") as z:
        z.writestr("manifest.json", json.dumps(m2))
        z.writestr("arrays.npz", arrays)
    with pytest.raises(ModelFileError, match="'method'"):
        UserSynergyModel.load(bad)


def test_eq8_recovers_a_linear_robot_and_the_mapping_computes_it():
    """Robot postures that are exactly linear in the coefficients come back exactly (Eq. 8 with the offset row);
    the live mapping (compiled and NumPy) gives r0 + B_r B^+ (q - offset) for any posture."""
    rng = np.random.default_rng(1)
    user = _user(rng, "tucker", 3)
    C = user.coefficients(user.pair_postures_)
    r0, W = rng.normal(size=16), rng.normal(size=(16, 3))
    got_r0, got_B = robot_synergies(user.synergies, user.pair_postures_, r0 + C @ W.T)
    np.testing.assert_allclose(got_r0, r0, atol=1e-9)
    np.testing.assert_allclose(got_B, W, atol=1e-9)

    spec = load_robot("allegro")
    maps = [SynergyMapping.from_user(spec, user, smoothing=1, jit=j) for j in (False, True)]
    jm = JointMapping(spec, smoothing=1, jit=False)
    Q = np.clip(jm.map_angles(angles_from_paper_posture(user.pair_postures_)), spec.lower, spec.upper)
    r0, Br = robot_synergies(user.synergies, user.pair_postures_, Q)
    for q in rng.uniform(0, 90, size=(5, 11)):
        want = r0 + Br @ user.coefficients(q[None])[0]
        a = angles_from_paper_posture(q)
        for m in maps:
            np.testing.assert_allclose(m.map_arrays(None, a), want, atol=1e-9)
    # the pairs lie in the user's synergy space: they map to what the joint mapping gives them, but for the
    # joint limits' clipping (the one nonlinearity)
    got = np.stack([maps[0].map_posture(q) for q in user.pair_postures_])
    assert np.mean(np.abs(got - Q)) < 0.02


def test_dtw_alignment_puts_a_slowed_user_on_the_gallery_axis():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 1, 50)
    shape = np.stack([np.sin(np.pi * t * (j + 1) / 3) for j in range(11)], axis=1) * 60
    gallery = np.stack([np.concatenate([shape, shape[::-1]]) + rng.normal(0, 1, (100, 11)) for _ in range(3)])
    slow = np.linspace(0, 1, 140) ** 2                   # the user lingers at the start of the first motion
    rec_a = np.stack([np.interp(slow, t, shape[:, j]) for j in range(11)], axis=1)
    aligned, idx = align_user_recordings({"b": shape[::-1][::2], "a": rec_a}, gallery, ["a", "b"])
    assert idx.tolist() == list(range(100))              # gallery order, whatever order they were given in
    assert np.mean(np.abs(aligned[:50] - shape)) < 1.5
    with pytest.raises(Exception, match="not in the gallery"):
        align_user_recordings({"c": shape}, gallery, ["a", "b"])


def test_pipeline_runs_on_user_synergies_within_limits(tmp_path):
    from handsyn.runtime import FramePipeline
    path = _user(np.random.default_rng(3)).save(tmp_path / "u.hsyn")
    spec = load_robot("allegro")
    pipe = FramePipeline(spec, f"synergy:{path}", gestures=False, synergies=False)
    df = read_landmark_table(FIXTURE)
    n = 0
    for w, h in zip(world_landmarks_array(df), df["handedness"]):
        res = pipe.process(w, None, 1.0, h)
        assert res.ok and spec.within_limits(res.command)
        n += 1
    assert n > 0 and pipe.bad_frames == 0


def test_run_refuses_synergies_without_the_synergy_mapping(tmp_path, capsys):
    path = _user(np.random.default_rng(4)).save(tmp_path / "u.hsyn")
    assert main(["run", "--source", str(FIXTURE.parent), "--robot", "allegro", "--synergies", str(path)]) == 2
    assert "--synergies USER_FILE goes with --mapping synergy" in one_error_line(capsys)


def test_glove_to_paper_flips_flexion_to_positive_degrees():
    dof = ("T_MCP", "T_IP", "I_MCP", "I_PIP", "M_MCP", "M_PIP", "R_MCP", "R_PIP", "L_MCP", "L_PIP", "W_Pitch")
    p = glove_to_paper(np.full((1, 11), -np.pi / 4), dof)[0]
    assert p[PAPER_JOINTS.index("index_mcp")] == pytest.approx(45.0)
    assert p[PAPER_JOINTS.index("wrist_cmc")] == 0.0
    with pytest.raises(Exception, match="lacks DoF .*T_IP"):
        glove_to_paper(np.zeros((1, 1)), ("T_MCP",))


def test_adapt_a_held_out_glove_user_from_raw_recordings_and_drive_the_robot(tmp_path, capsys):
    """Subject 4's own raw recordings (not in the gallery of subjects 1-3), DTW-aligned: a Tucker file that the
    synergy mapping turns into Allegro commands; its reconstruction error is that of the gallery methods."""
    npz = shared_path("cyberglove_grasps", "reach_to_grasp.npz")
    raw = shared_path("cyberglove_grasps", "reach_to_grasp_raw.npz")
    out = tmp_path / "s4.hsyn"
    assert main(["synergies", "adapt", "--gallery", str(npz), "--gallery-subjects", "1,2,3", "--glove-raw", str(raw),
                 "--subject", "4", "--method", "tucker", "--k", "2", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "5 motion(s) DTW-aligned" in err
    mae = float(err.split("MAE on the other 3750: ")[1].split(" deg")[0])
    assert 5.0 < mae < 15.0
    user = UserSynergyModel.load(out)
    assert user.method == "tucker" and user.info_["gallery_subjects"] == [1, 2, 3]
    assert user.pair_postures_.shape == (250, 11) and np.allclose(user.offset_, 0)
    spec = load_robot("allegro")
    m = SynergyMapping.from_user(spec, user, smoothing=1)
    q = m.map_posture(np.median(user.pair_postures_, axis=0))
    assert spec.within_limits(np.clip(q, spec.lower, spec.upper)) and np.all(np.isfinite(q))
    # a glove table (DoF columns + motion) gives the same user as the raw file
    import pandas as pd
    z = np.load(raw)
    dof = [str(d) for d in np.load(npz)["dof"]]
    rows = [pd.DataFrame(z[f"s4_{o}_angles"], columns=dof).assign(motion=o) for o in ("scissors", "zip_tie")]
    table = tmp_path / "s4.csv"
    pd.concat(rows).to_csv(table, index=False)
    out2 = tmp_path / "s4b.hsyn"
    assert main(["synergies", "adapt", "--gallery", str(npz), "--gallery-subjects", "1,2,3", "--glove", str(table),
                 "--method", "user-pca", "--k", "2", "-o", str(out2)]) == 0
    assert UserSynergyModel.load(out2).info_["motions"] == ["scissors", "zip_tie"]


@pytest.mark.slow
def test_robot_errors_on_unseen_glove_users(capsys):
    """Figs. 8-9 analogue: the methods that use the user's own samples give the robot postures of the user's true
    synergies far more closely than the gallery-only ones (real glove data, leave-one-subject-out)."""
    npz = shared_path("cyberglove_grasps", "reach_to_grasp.npz")
    assert main(["synergies", "robot-errors", "--gallery", str(npz), "--robot", "allegro", "--k", "2",
                 "--methods", "tucker,pca,rpca,user-pca"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])["methods"]
    assert res["user-pca"]["vs_true"] < 0.5 * min(res[m]["vs_true"] for m in ("tucker", "pca", "rpca"))
    assert all(1.0 < res[m]["vs_true"] < 10.0 for m in ("tucker", "pca", "rpca"))
    assert res["user-pca"]["vs_direct"] < res["pca"]["vs_direct"]


def test_damaged_user_files_are_one_clear_error(tmp_path_factory):
    """Fuzz: a mutated user synergy file loads as a valid model or fails with one short handsyn error."""
    from _fuzz import clean_or_valid, mutated
    from hypothesis import HealthCheck, given, settings

    good = _user(np.random.default_rng(5)).save(tmp_path_factory.mktemp("u") / "u.hsyn").read_bytes()

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(mutated(good))
    def check(data: bytes) -> None:
        p = tmp_path_factory.mktemp("m") / "case.hsyn"
        p.write_bytes(data)
        m = clean_or_valid(lambda: UserSynergyModel.load(p))
        if isinstance(m, UserSynergyModel):
            assert m.basis_.shape == (len(m.joints_), m.n_synergies)

    check()


def test_adapt_from_camera_landmarks(tmp_path, capsys):
    """A camera user's landmark table (real MediaPipe hands) with a 'motion' column: DTW-aligned to the glove
    gallery in the paper joints, a user-pca file the synergy mapping accepts."""
    import pandas as pd
    npz = shared_path("cyberglove_grasps", "reach_to_grasp.npz")
    df = pd.read_csv(FIXTURE).copy()            # one block, so the new column is not a fragment
    half = len(df) // 2
    df["motion"] = ["scissors"] * half + ["screwdriver"] * (len(df) - half)
    table = tmp_path / "cam.csv"
    df.to_csv(table, index=False)
    out = tmp_path / "cam.hsyn"
    assert main(["synergies", "adapt", "--gallery", str(npz), "--landmarks", str(table), "--method", "user-pca",
                 "--k", "2", "--step", "8", "-o", str(out)]) == 0
    user = UserSynergyModel.load(out)
    assert user.info_["motions"] == ["scissors", "screwdriver"] and user.info_["n_aligned"] == 1600
    assert user.pair_postures_.shape == (200, 11)
    SynergyMapping.from_user(load_robot("mitra"), user)
    bad = tmp_path / "bad.csv"
    df.assign(motion="juggling").to_csv(bad, index=False)
    assert main(["synergies", "adapt", "--gallery", str(npz), "--landmarks", str(bad), "-o", str(out)]) == 2
    assert "'juggling' are not in the gallery" in one_error_line(capsys)


@pytest.mark.slow
def test_run_drives_a_robot_with_user_synergies_from_the_camera(tmp_path, capsys):
    """`handsyn run --synergies USER_FILE --mapping synergy` on the shared video through the real detector."""
    from handsyn.demo import media_path
    path = _user(np.random.default_rng(6)).save(tmp_path / "u.hsyn")
    assert main(["run", "--source", str(media_path("human_hand_video.mp4")), "--robot", "mitra", "--mapping",
                 "synergy", "--synergies", str(path), "--max-frames", "15", "--json", "-q"]) == 0
    out = capsys.readouterr().out
    report = json.loads(out[out.index("{"):])
    assert report["mapping"] == f"synergy:{path}" and report["frames"] == 15
