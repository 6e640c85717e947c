"""PLS control laws: the affine law against OLS and scikit-learn, variance tables, groups, law files, the robot
mapping and ``handsyn pls``, on synthetic pairs and on the real CyberGlove grasps."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, shared_path
from sklearn.cross_decomposition import PLSRegression

from handsyn.cli.main import main
from handsyn.datasets import read_landmark_table
from handsyn.datasets.landmark_table import world_landmarks_array
from handsyn.errors import InputError, ModelFileError
from handsyn.persist import save_model
from handsyn.hand import HUMAN_ANGLES, HandState
from handsyn.robots import load_robot, make_mapping
from handsyn.pls.mapping import PLSMapping
from handsyn.pls.pairing import postures_from_glove
from handsyn.pls.law import LAW_KIND, PLSControlLaw, error_summary, parse_groups

FIXTURE = ROOT / "tests" / "fixtures" / "hand_media_landmarks.csv"


def _pairs(n=300, p=6, q=3, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, p)) @ rng.normal(size=(p, p))
    Y = X @ rng.normal(size=(p, q)) + rng.normal(size=q) + 0.1 * rng.normal(size=(n, q))
    return X, Y


def test_full_rank_law_is_ordinary_least_squares():
    X, Y = _pairs()
    law = PLSControlLaw(X.shape[1]).fit(X, Y)
    sol = np.linalg.lstsq(np.c_[X, np.ones(len(X))], Y, rcond=None)[0]
    np.testing.assert_allclose(law.coef_, sol[:-1], atol=1e-9)
    np.testing.assert_allclose(law.intercept_, sol[-1], atol=1e-9)
    # with every component, all of X's variance and the OLS R^2 of Y are explained
    v = law.variance_[0]
    assert v.x.sum() == pytest.approx(1.0, abs=1e-9)
    r2 = 1 - np.sum((X @ sol[:-1] + sol[-1] - Y) ** 2) / np.sum((Y - Y.mean(0)) ** 2)
    assert v.y.sum() == pytest.approx(r2, abs=1e-9)


def test_truncated_law_matches_sklearn_and_predict_is_one_product():
    X, Y = _pairs()
    law = PLSControlLaw(2).fit(X, Y)
    ref = PLSRegression(2, scale=False).fit(X, Y)
    np.testing.assert_allclose(law.predict(X), ref.predict(X), atol=1e-10)
    np.testing.assert_allclose(law.predict(X[0]), X[0] @ law.coef_ + law.intercept_)
    v = law.variance_[0]
    assert np.all(np.diff(v.y) <= 1e-12) or v.y[0] > 0   # shares are positive fractions
    assert 0 < v.x.sum() < 1 and 0 < v.y.sum() < 1


def test_groups_predict_each_output_from_its_own_inputs_only():
    X, Y = _pairs()
    names_in, names_out = [f"a{i}" for i in range(3)] + [f"b{i}" for i in range(3)], ["ra", "rb0", "rb1"]
    law = PLSControlLaw(2, ["thumb:a*=ra", "b*=rb*"], names_in, names_out).fit(X, Y)
    assert law.coef_[3:, 0].tolist() == [0, 0, 0] and np.all(law.coef_[:3, 1:] == 0)
    solo = PLSControlLaw(2).fit(X[:, 3:], Y[:, 1:])
    np.testing.assert_allclose(law.coef_[3:, 1:], solo.coef_, atol=1e-12)
    np.testing.assert_allclose(law.intercept_[1:], solo.intercept_, atol=1e-12)
    assert [v.name for v in law.variance_] == ["thumb", "group2"]


@pytest.mark.parametrize("groups, message", [
    (["x*=y0", "x0=y0,y1"], "robot joint 'y0' is already predicted by group"),
    (["x*=y0"], "robot joints y1 are in no group"),
    (["z*=y*"], r"human pattern 'z\*' matches none of x0, x1"),
    (["x0,x1"], "expected HUMAN_PATTERNS=ROBOT_PATTERNS"),
])
def test_bad_groups_are_named(groups, message):
    with pytest.raises(InputError, match=message):
        parse_groups(groups, ["x0", "x1"], ["y0", "y1"])


def test_bad_pairs_give_clear_errors_or_warnings():
    X, Y = _pairs()
    with pytest.raises(InputError, match="must pair row by row: 300 human rows vs 299 robot rows"):
        PLSControlLaw(2).fit(X, Y[:-1])
    with pytest.raises(InputError, match="3 paired samples cannot support 3 PLS components"):
        PLSControlLaw(3).fit(X[:3], Y[:3])
    with pytest.raises(InputError, match="input_names has 2 names for 6 columns"):
        PLSControlLaw(2, input_names=["a", "b"]).fit(X, Y)
    Xn = X.copy()
    Xn[5, 2] = np.nan
    with pytest.raises(InputError, match="first at row 5, column 2"):
        PLSControlLaw(2).fit(Xn, Y)
    with pytest.warns(UserWarning, match="group 'g' has 1 inputs: using 1 PLS components, not 3"):
        PLSControlLaw(3, ["g:x0=y0", "x1,x2,x3=y1,y2"]).fit(X[:, :4], Y)
    law = PLSControlLaw(2).fit(X, Y)
    with pytest.raises(InputError, match="the law takes 6 inputs"):
        law.predict(X[:, :5])


def test_law_file_round_trip_and_validation(tmp_path):
    X, Y = _pairs()
    law = PLSControlLaw(2, ["x0,x1,x2=y0", "x3,x4,x5=y1,y2"], input_unit="rad").fit(X, Y)
    path = law.save(tmp_path / "law.hpls", extra={"note": "synthetic"})
    back = PLSControlLaw.load(path)
    np.testing.assert_array_equal(back.predict(X), law.predict(X))
    assert back.input_unit == "rad" and back.groups_ == law.groups_ and back.extra_ == {"note": "synthetic"}
    np.testing.assert_array_equal(back.variance_[1].y, law.variance_[1].y)
    params = {"input_names": ["a", "b"], "output_names": ["c"], "input_unit": "deg", "output_unit": "rad",
              "groups": [{"name": "all", "inputs": ["a", "b"], "outputs": ["c"]}],
              "variance": [{"name": "all", "x": [0.5], "y": [0.5], "joint": [0.5]}]}
    bad = save_model(tmp_path / "bad.hpls", LAW_KIND, 1, params, {"coef": np.zeros((3, 1)), "intercept": np.zeros(1)})
    with pytest.raises(ModelFileError, match=r"array 'coef' has dtype float64 and shape \(3, 1\), expected float and "
                                             r"\(2, 1\)"):
        PLSControlLaw.load(bad)
    nan = save_model(tmp_path / "nan.hpls", LAW_KIND, 1, params,
                     {"coef": np.array([[np.nan], [0.0]]), "intercept": np.zeros(1)})
    with pytest.raises(ModelFileError, match="holds NaN or inf"):
        PLSControlLaw.load(nan)
    with pytest.raises(ModelFileError, match="expected 'pls-control-law'"):
        PLSControlLaw.load(save_model(tmp_path / "other.hsm", "static-gesture-classifier", 1, {}))


def _real_states():
    df = read_landmark_table(FIXTURE)
    return [HandState.from_landmarks(w, handedness=h) for w, h in zip(world_landmarks_array(df), df["handedness"])]


def test_pls_mapping_drives_a_robot_from_the_live_hand_state(tmp_path):
    spec = load_robot("sr_fingers")
    states = _real_states()
    rng = np.random.default_rng(1)
    names = ("thumb_mcp", "thumb_ip", "index_mcp", "middle_pip")
    X = rng.uniform(0, 90, size=(80, 4))
    Y = np.radians(X[:, [0, 1, 2]] * [0.5, 1.0, 0.8])                 # rad, predicts 3 of the 6 joints
    law = PLSControlLaw(3, input_names=names, output_names=("rt_j2", "rt_j3", "rf_j2")).fit(X, Y)
    path = law.save(tmp_path / "law.hpls")
    m = make_mapping(f"pls:{path}", spec)
    assert isinstance(m, PLSMapping)
    for st in states:
        q = m.map(st)
        x = np.array([st.angle(n) for n in names])
        expect = spec.reference.copy()
        expect[[spec.index("rt_j2"), spec.index("rt_j3"), spec.index("rf_j2")]] = law.predict(x)
        np.testing.assert_allclose(q, expect, atol=1e-12)
    # a law in radians on the human side and degrees on the robot side gives the same command
    law_rd = PLSControlLaw(3, input_names=names, output_names=("rt_j2", "rt_j3", "rf_j2"), input_unit="rad",
                           output_unit="deg").fit(np.radians(X), np.degrees(Y))
    np.testing.assert_allclose(PLSMapping(spec, law_rd).map(states[0]), m.map(states[0]), atol=1e-9)


def test_pls_mapping_refuses_laws_that_do_not_fit_the_runtime_or_robot(tmp_path):
    X, Y = _pairs(q=2)
    glove_law = PLSControlLaw(2, input_names=[f"T_{i}" for i in range(6)], output_names=["rt_j1", "rt_j2"]).fit(X, Y)
    with pytest.raises(InputError, match="reads T_0, .* which the live hand state does not provide"):
        PLSMapping(load_robot("sr_fingers"), glove_law)
    law = PLSControlLaw(2, input_names=HUMAN_ANGLES[:6], output_names=["rt_j1", "wrist"]).fit(X, Y)
    with pytest.raises(InputError, match="predicts wrist, which robot 'sr_fingers' does not have"):
        PLSMapping(load_robot("sr_fingers"), law)
    with pytest.raises(InputError, match="needs a control-law file"):
        make_mapping("pls", load_robot("sr_fingers"))
    video = ROOT / "src" / "handsyn" / "data" / "media" / "human_hand_video.mp4"
    assert main(["run", "--source", str(video), "--law", "x.hpls"]) == 2


def test_error_summary_counts_the_share_within_the_threshold():
    e = np.array([[1.0, -12.0], [9.9, 10.0], [-30.0, 0.0]])
    s = error_summary(e)
    assert s["within"] == pytest.approx(4 / 6) and s["mae"] == pytest.approx(np.abs(e).mean())
    assert s["mae_per_output"] == pytest.approx([40.9 / 3, 22.0 / 3])
    share = dict(zip(zip(s["histogram"]["edges"][:-1], s["histogram"]["edges"][1:]), s["histogram"]["share"]))
    assert sum(share.values()) == pytest.approx(1.0)
    assert share[("-inf", "-30.0")] == 0 and share[("-30.0", "-20.0")] == share[("-20.0", "-10.0")] == share[("10.0", "20.0")] == pytest.approx(1 / 6)
    assert share[("0.0", "5.0")] == pytest.approx(2 / 6) and share[("5.0", "10.0")] == pytest.approx(1 / 6)


def test_cli_pair_with_the_direction_mapping(tmp_path, capsys):
    h, r = tmp_path / "h.csv", tmp_path / "r.csv"
    assert main(["pls", "pair", str(FIXTURE), "--robot", "sr_fingers", "--mapping", "direction",
                 "--human-out", str(h), "--robot-out", str(r)]) == 0
    assert "direction mapping on sr_fingers" in capsys.readouterr().out
    spec = load_robot("sr_fingers")
    R = pd.read_csv(r).to_numpy()
    assert len(R) == 8 and np.all(R >= spec.lower - 1e-12) and np.all(R <= spec.upper + 1e-12)
    assert np.ptp(R, axis=0).max() > 0.05      # the postures follow the hand, not one fixed command


def test_cli_pair_fit_report_on_real_landmarks(tmp_path, capsys):
    h, r, law = tmp_path / "h.csv", tmp_path / "r.csv", tmp_path / "sr.hpls"
    assert main(["pls", "pair", str(FIXTURE), "--robot", "sr_fingers", "--mapping", "joint",
                 "--human-out", str(h), "--robot-out", str(r)]) == 0
    H, R = pd.read_csv(h), pd.read_csv(r)
    assert len(H) == len(R) == 8 and list(R.columns) == list(load_robot("sr_fingers").joints)
    assert main(["pls", "fit", "--human", str(h), "--robot", str(r), "-k", "2", "--groups",
                 "thumb:thumb_*=rt_*", "fingers:index_*,middle_*,ring_*,pinky_*,abd_*=rf_*", "-o", str(law)]) == 0
    capsys.readouterr()
    assert main(["pls", "report", str(law), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert [g["name"] for g in rep["groups"]] == ["thumb", "fingers"] and rep["n_pairs"] == 8
    assert "frame" not in rep["inputs"]   # landmark-table metadata is not a joint
    # the stored training errors are the law's own errors on the tables, in degrees
    back = PLSControlLaw.load(law)
    e = np.degrees(back.predict(H[list(back.input_names_)].to_numpy()) - R.to_numpy())
    assert rep["training_errors"]["mae"] == pytest.approx(np.abs(e).mean())
    assert rep["training_errors"]["within"] == pytest.approx(np.mean(np.abs(e) <= 10))
    short = tmp_path / "short.csv"
    R.iloc[:5].to_csv(short, index=False)
    assert main(["pls", "fit", "--human", str(h), "--robot", str(short), "-o", str(law)]) == 2
    assert f"{h} has 8 rows and {short} 5" in capsys.readouterr().err


def test_sub_synergy_laws_beat_the_whole_hand_law_on_left_out_glove_subjects(tmp_path, capsys):
    """Paper 001 Fig. 8 analogue on real glove postures (robot side from the stated rule), subjects held out."""
    from handsyn.datasets.cyberglove import load_cyberglove_grasps
    data = load_cyberglove_grasps(shared_path("cyberglove_grasps"))
    spec = load_robot("sr_fingers")
    G = data.angles[:, ::8]                                        # 500 samples per subject
    R = np.stack([postures_from_glove(g, data.dof, spec) for g in G])
    hand = [d for d in data.dof if d[0] in "TIMRL" and d != "PA"]
    H = pd.DataFrame(np.degrees(G.reshape(-1, 23)), columns=data.dof)[hand]
    H["subject"] = np.repeat(data.subjects, G.shape[1])
    h, r = tmp_path / "glove.csv", tmp_path / "sr.csv"
    H.to_csv(h, index=False)
    pd.DataFrame(R.reshape(-1, 6), columns=spec.joints).to_csv(r, index=False)
    held = {}
    for name, groups in (("whole", []), ("groups", ["--groups", "T_*=rt_*", "I_*,M_*,R_*,L_*=rf_*"])):
        out = tmp_path / f"{name}.hpls"
        assert main(["pls", "fit", "--human", str(h), "--robot", str(r), "--split-col", "subject", "-k", "3",
                     *groups, "-o", str(out)]) == 0
        held[name] = PLSControlLaw.load(out).extra_["held_out_errors"]
    assert "leave one subject out (4 values)" in capsys.readouterr().out
    assert held["groups"]["within"] > held["whole"]["within"] + 0.1
    assert held["groups"]["within"] > 0.9 and held["whole"]["within"] > 0.5


def test_frame_pipeline_runs_a_pls_law_and_keeps_commands_within_limits(tmp_path):
    from handsyn.runtime import FramePipeline
    spec = load_robot("sr_fingers")
    df = read_landmark_table(FIXTURE)
    rng = np.random.default_rng(2)
    X = rng.uniform(0, 90, size=(60, len(HUMAN_ANGLES)))
    Y = np.radians(X[:, :6]) * 5.0                                     # a law that overshoots the joint limits
    law = PLSControlLaw(4, input_names=HUMAN_ANGLES, output_names=spec.joints).fit(X, Y)
    path = law.save(tmp_path / "big.hpls")
    pipe = FramePipeline(spec, f"pls:{path}", gestures=False, synergies=False)
    for w, h in zip(world_landmarks_array(df), df["handedness"]):
        res = pipe.process(w, None, 1.0, h)
        assert res.ok and spec.within_limits(res.command)
    assert pipe.bad_frames == 0


def test_the_glove_pairing_rule_is_robot_data(tmp_path):
    """Issue 20: the SR fingers' glove rule lives in their YAML (glove_pairing), validated like every block."""
    from handsyn.errors import InputError
    from handsyn.robots import load_robot
    spec = load_robot("sr_fingers")
    assert spec.glove_pairing["rt_j1"] == {"T_Rot": 1.0, "T_ABD": 0.5}
    assert spec.glove_pairing["rf_j2"] == {f"{f}_MCP": 0.25 for f in "IMRL"}
    dof = ("T_Rot", "T_ABD", "T_MCP", "T_IP", "I_ABD", "M_ABD", "R_ABD", "L_ABD", "I_MCP", "M_MCP", "R_MCP",
           "L_MCP", "I_PIP", "M_PIP", "R_PIP", "L_PIP")
    q = postures_from_glove(np.full((1, len(dof)), 0.2), dof, spec)[0]
    assert q[spec.index("rt_j1")] == pytest.approx(spec.reference[spec.index("rt_j1")] + 0.3)
    assert q[spec.index("rf_j3")] == pytest.approx(spec.reference[spec.index("rf_j3")] + 0.2)
    with pytest.raises(InputError, match="no 'glove_pairing' rule"):
        postures_from_glove(np.zeros((1, len(dof))), dof, load_robot("mitra"))
    with pytest.raises(InputError, match="reads glove DoF 'T_IP'"):
        postures_from_glove(np.zeros((1, 3)), ("T_Rot", "T_ABD", "T_MCP"), spec)
    text = Path(spec.source).read_text(encoding="utf-8")
    for bad, msg in (("rt_j3: {T_IP: 1.0}", "not a joint of this robot"), ("rt_j3: {T_IP: .nan}", "finite number"),
                     ("rt_j3: {T_IP: true}", "finite number")):
        src = text.replace("rt_j3: {T_IP: 1.0}", bad.replace("rt_j3", "rx_j9") if "joint" in msg else bad, 1)
        f = tmp_path / "sr.yaml"
        f.write_text(src, encoding="utf-8")
        with pytest.raises(InputError, match=msg):
            load_robot(str(f))
