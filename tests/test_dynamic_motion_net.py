"""The compact temporal network (handsyn.gestures.dynamic.motion_net): the NumPy forward pass against an explicit
reference and, where PyTorch is installed (the optional extra train-net), against PyTorch's own forward pass; the
NumPy trainer (motion_net_numpy): its gradients against finite differences, its batch-norm folding, its schedule,
seeded determinism and a short real training run on SHREC'17; model files load, validate and refuse inconsistent
content; the torch backend names the missing extra."""
from __future__ import annotations

import sys
import warnings

import numpy as np
import pandas as pd
import pytest
from conftest import shared_path
from sklearn.base import clone
from sklearn.utils.estimator_checks import (check_do_not_raise_errors_in_init_or_set_params,
                                            check_estimator_cloneable, check_estimator_repr,
                                            check_get_params_invariance, check_mixin_order,
                                            check_no_attributes_set_in_init, check_parameters_default_constructible,
                                            check_set_params)

from handsyn.cli.main import main
from handsyn.errors import InputError, ModelFileError
from handsyn.gestures.dynamic import DynamicGestureModel, load_dynamic_model, load_sequences
from handsyn.gestures.dynamic.features import path_distance_features
from handsyn.gestures.dynamic.motion_net import (N_POSE_FEATURES, MotionNetClassifier, NetEnsembleClassifier,
                                                 _conv, _pool, layer_shapes, motion_net_forward, net_inputs,
                                                 pose_features)
from handsyn.gestures.dynamic import motion_net_numpy
from handsyn.gestures.dynamic.motion_net_train import train_motion_net
from handsyn.persist import load_model, save_model

# scikit-learn's data-independent API checks (as tests/test_estimator_checks.py runs them on the other sequence
# classifiers; fitting needs PyTorch, so the data checks are in the torch tests below)
API_CHECKS = (check_estimator_cloneable, check_estimator_repr, check_no_attributes_set_in_init,
              check_parameters_default_constructible, check_get_params_invariance, check_set_params,
              check_do_not_raise_errors_in_init_or_set_params, check_mixin_order)


def _hand_sequences(n_per_class: int = 8, seed: int = 0) -> tuple[list[np.ndarray], np.ndarray]:
    """Landmark sequences (T, 21, 3) of three moving gestures: a hand sliding right, sliding up, or closing."""
    rng = np.random.default_rng(seed)
    base = np.concatenate([np.zeros((1, 3)), rng.normal(size=(20, 3)) * 0.05], axis=0)
    base[(5, 9, 13, 17), :] = [[0.03, 0.08, 0], [0.0, 0.09, 0], [-0.02, 0.085, 0], [-0.04, 0.075, 0]]
    X, y = [], []
    for label in ("right", "up", "close"):
        for _ in range(n_per_class):
            t = np.linspace(0, 1, int(rng.integers(18, 40)))[:, None, None]
            seq = np.repeat(base[None], len(t), axis=0) + 0.002 * rng.standard_normal((len(t), 21, 3))
            if label == "right":
                seq = seq + t * np.array([0.2, 0, 0])
            elif label == "up":
                seq = seq + t * np.array([0, 0.2, 0])
            else:
                seq[:, (4, 8, 12, 16, 20)] *= 1 - 0.7 * t
            X.append(seq + rng.normal(size=3))
            y.append(label)
    return X, np.array(y)


def _random_weights(filters: int, n_classes: int, duration: bool, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    w = {}
    for name, shape in layer_shapes(filters, n_classes, duration).items():
        w[name] = rng.normal(size=shape) / np.sqrt(np.prod(shape[1:]))
        w[f"{name}.b"] = 0.1 * rng.normal(size=shape[0])
    return w


def _fitted_without_torch(filters: int = 4, duration: bool = True) -> MotionNetClassifier:
    """A network with random weights, built through the loader (no PyTorch needed)."""
    spec = {"params": MotionNetClassifier(filters=filters, duration=duration).get_params(),
            "classes": ["close", "right", "up"], "n_features_in": N_POSE_FEATURES}
    arrays = {f"net.{k}": v for k, v in _random_weights(filters, 3, duration).items()}
    return MotionNetClassifier.from_state(spec, arrays)


# -- the NumPy forward pass -------------------------------------------------------------------------------------
def test_conv_and_pool_match_an_explicit_loop() -> None:
    rng = np.random.default_rng(1)
    x, w, b = rng.normal(size=(2, 5, 9)), rng.normal(size=(4, 5, 3)), rng.normal(size=4)
    xp = np.pad(x, ((0, 0), (0, 0), (1, 1)))
    ref = np.zeros((2, 4, 9))
    for n in range(2):
        for o in range(4):
            for t in range(9):
                ref[n, o, t] = np.sum(xp[n, :, t:t + 3] * w[o]) + b[o]
    ref = np.where(ref > 0, ref, 0.2 * ref)
    np.testing.assert_allclose(_conv(x, w, b), ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(_pool(x), np.maximum(x[:, :, 0:8:2], x[:, :, 1:8:2]))


def test_pose_features_are_normalised_and_keep_the_path_distance_features() -> None:
    X, _ = _hand_sequences(2)
    for lm in X[:3]:
        pose = pose_features(lm)
        assert pose.shape == (len(lm), N_POSE_FEATURES)
        # the temporal member reads the path + distance features from the normalised pose: the same values
        np.testing.assert_allclose(path_distance_features(pose.reshape(-1, 21, 3)), path_distance_features(lm),
                                   rtol=1e-9, atol=1e-9)
        p, jcd = net_inputs(pose, 32)
        assert p.shape == (32, 21, 3) and jcd.shape == (32, 210)
        assert np.isclose(jcd[0, 0], np.linalg.norm(p[0, 0] - p[0, 1]))


def test_forward_shapes_and_duration_input() -> None:
    clf = _fitted_without_torch()
    X = [pose_features(x) for x in _hand_sequences(2)[0]]
    z = clf.decision_function(X)
    assert z.shape == (len(X), 3) and np.isfinite(z).all()
    np.testing.assert_allclose(clf.predict_proba(X).sum(1), 1.0)
    # the log length is an input: the same poses at another length score differently
    doubled = [np.repeat(x, 2, axis=0) for x in X]
    assert not np.allclose(clf.decision_function(doubled), z)
    # stop_at: a dense layer's activations (the embedding); the logits are the output layer applied to head.1's
    pose, jcd, ll = clf._inputs(X, clf.n_frames)
    ll = ll if clf.duration else None
    w = clf.weights_
    h0 = motion_net_forward(w, pose, jcd, ll, stop_at="head.0")
    h1 = motion_net_forward(w, pose, jcd, ll, stop_at="head.1")
    assert h0.shape == (len(X), w["head.0"].shape[0]) and h1.shape == (len(X), w["head.1"].shape[0])
    np.testing.assert_allclose(h1 @ w["out"].T + w["out.b"], z, rtol=1e-12, atol=1e-12)
    with pytest.raises(InputError, match="stop_at must be 'head.0' or 'head.1', got 'out'"):
        motion_net_forward(w, pose, jcd, ll, stop_at="out")


# -- model files ------------------------------------------------------------------------------------------------
def test_model_file_round_trip_and_validation(tmp_path) -> None:
    clf = _fitted_without_torch()
    spec, arrays = clf.to_state()
    X = [pose_features(x) for x in _hand_sequences(2)[0]]
    again = MotionNetClassifier.from_state(spec, arrays)
    np.testing.assert_array_equal(again.predict_proba(X), clf.predict_proba(X))

    bad = dict(arrays)
    bad["net.body.0"] = bad["net.body.0"][:, :-1]
    with pytest.raises(ValueError, match=r"net.body.0 must be finite floats of shape"):
        MotionNetClassifier.from_state(spec, bad)
    bad = {k: v for k, v in arrays.items() if k != "net.out.b"}
    with pytest.raises(ValueError, match=r"missing \['net.out.b'\]"):
        MotionNetClassifier.from_state(spec, bad)
    bad = dict(arrays, **{"net.head.1": np.full((128, 128), np.nan)})
    with pytest.raises(ValueError, match="net.head.1 must be finite"):
        MotionNetClassifier.from_state(spec, bad)
    with pytest.raises(ValueError, match="filters must be an integer"):
        MotionNetClassifier.from_state({**spec, "params": {**spec["params"], "filters": 0}}, arrays)
    with pytest.raises(ValueError, match=r"net.jcd.0 must be finite floats of shape \(16, 210, 1\)"):
        MotionNetClassifier.from_state({**spec, "params": {**spec["params"], "filters": 8}}, arrays)
    with pytest.raises(ValueError, match="classes must be a list"):
        MotionNetClassifier.from_state({**spec, "classes": ["a", "a", "b"]}, arrays)


def test_dynamic_model_file_of_a_net_loads_without_torch_and_refuses_a_corrupt_one(tmp_path) -> None:
    X, y = _hand_sequences(2)
    model = DynamicGestureModel("net")
    model.features_ = "pose"
    model.classifier_ = _fitted_without_torch()
    model.classes_ = model.classifier_.classes_
    path = model.save(tmp_path / "net.zip", metadata={"note": "random weights"})
    loaded = load_dynamic_model(path)
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))
    labels, scores = loaded.predict(X, margin=0.0)
    assert set(labels) <= {"close", "right", "up"} and np.all((scores >= 0) & (scores <= 1))

    lm = load_model(path)
    arrays = dict(lm.arrays)
    arrays["net.jcd.0"] = arrays["net.jcd.0"][:5]
    save_model(tmp_path / "bad.zip", lm.kind, lm.kind_version, lm.params, arrays)
    with pytest.raises(ModelFileError, match=r"bad.zip: corrupt dynamic gesture model .*net.jcd.0"):
        load_dynamic_model(tmp_path / "bad.zip")


def test_net_methods_refuse_trajectories() -> None:
    X, y = _hand_sequences(2)
    with pytest.raises(InputError, match="'net' method reads hand landmark sequences"):
        DynamicGestureModel("net", input_kind="trajectory").fit([x[:, 8, :2] for x in X], y)


def test_the_torch_backend_without_torch_names_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "torch", None)   # as if PyTorch were not installed
    X, y = _hand_sequences(2)
    for method, params in (("net", {"backend": "torch"}), ("net-ensemble", {"net_params": {"backend": "torch"}})):
        with pytest.raises(InputError, match=r"pip install 'handsyn\[train-net\]'"):
            DynamicGestureModel(method, classifier_params=params).fit(X, y)
    with pytest.raises(InputError, match="unknown network backend 'jax'"):
        DynamicGestureModel("net", classifier_params={"backend": "jax"}).fit(X, y)


# -- the NumPy trainer ------------------------------------------------------------------------------------------
def _batch(rng: np.random.Generator, B: int = 5, T: int = 8):
    return (rng.normal(size=(B, T, 21, 3)), rng.normal(size=(B, T, 210)), rng.normal(size=B) + 3,
            rng.integers(0, 3, B))


@pytest.mark.parametrize("duration", [True, False])
def test_numpy_gradients_match_finite_differences(duration) -> None:
    rng = np.random.default_rng(3)
    params, _ = motion_net_numpy.init_params(2, 3, duration, rng, np.float64)
    for k in params:   # batch-norm scales and shifts away from 1 and 0, so their gradients are really tested
        if k.endswith((".g", ".beta")):
            params[k] = params[k] + 0.3 * rng.normal(size=params[k].shape)
    pose, jcd, ll, y = _batch(rng)
    ll = ll if duration else None
    _, grads = motion_net_numpy.forward_backward(params, pose, jcd, ll, y, 3)
    assert set(grads) == set(params)
    worst = 0.0
    for key, w in params.items():
        for _ in range(3):
            ix = tuple(int(rng.integers(0, n)) for n in w.shape)
            old, h = w[ix], 1e-6
            w[ix] = old + h
            up = motion_net_numpy.forward_backward(params, pose, jcd, ll, y, 3)[0]
            w[ix] = old - h
            down = motion_net_numpy.forward_backward(params, pose, jcd, ll, y, 3)[0]
            w[ix] = old
            num = (up - down) / (2 * h)
            # relative, with an absolute floor for gradients near zero (central differences err by ~1e-9)
            worst = max(worst, abs(num - grads[key][ix]) / (1e-4 * max(abs(num), abs(grads[key][ix])) + 1e-7))
    assert worst < 1.0


def test_numpy_trainer_folds_batch_norm_as_the_inference_reads_it() -> None:
    rng = np.random.default_rng(4)
    params, stats = motion_net_numpy.init_params(2, 3, True, rng, np.float64)
    for k in params:
        if k.endswith((".g", ".beta")):
            params[k] = params[k] + 0.3 * rng.normal(size=params[k].shape)
    pose, jcd, ll, y = _batch(rng)
    # momentum 1: the running statistics become this batch's own, so inference must reproduce the training logits
    _, _, z = motion_net_numpy.forward_backward(params, pose, jcd, ll, y, 3, stats=stats, momentum=1.0,
                                                return_logits=True)
    weights = motion_net_numpy.fold_params(params, stats, 2, 3, True)
    assert {k: v.shape for k, v in weights.items() if not k.endswith(".b")} == layer_shapes(2, 3, True)
    np.testing.assert_allclose(motion_net_forward(weights, pose, jcd, ll), z, rtol=1e-10, atol=1e-10)


def test_one_cycle_schedule_as_pytorch() -> None:
    total, lr = 200, 2e-3
    values = [motion_net_numpy.one_cycle(s, total, lr) for s in range(total)]
    lrs, betas = np.array(values).T
    assert np.isclose(lrs[0], lr / 25) and np.isclose(betas[0], 0.95)
    peak = int(0.15 * total) - 1                        # OneCycleLR's end of the warm-up
    assert np.isclose(lrs[peak], lr) and np.isclose(betas[peak], 0.85) and lrs.argmax() == peak
    assert np.isclose(lrs[-1], lr / 25 / 1e4) and np.isclose(betas[-1], 0.95)
    assert np.all(np.diff(lrs[:peak + 1]) > 0) and np.all(np.diff(lrs[peak:]) < 0)


def test_numpy_training_learns_is_seeded_and_round_trips(tmp_path) -> None:
    X, y = _hand_sequences(8)
    params = {"epochs": 30, "filters": 4, "batch_size": 8, "learning_rate": 5e-3}
    model = DynamicGestureModel("net", classifier_params=params).fit(X, y)
    assert np.mean(model.predict(X, margin=0.0)[0] == y) >= 0.9
    again = clone(model).fit(X, y)                       # seeded: training twice gives the same network
    for k, w in model.classifier_.weights_.items():
        np.testing.assert_array_equal(again.classifier_.weights_[k], w)
    other = DynamicGestureModel("net", classifier_params={**params, "random_state": 1}).fit(X, y)
    assert not np.allclose(other.classifier_.weights_["out"], model.classifier_.weights_["out"])
    loaded = load_dynamic_model(model.save(tmp_path / "net.zip"))
    np.testing.assert_array_equal(loaded.predict_proba(X), model.predict_proba(X))
    assert loaded.classifier_.backend == "numpy"


@pytest.mark.parametrize("check", API_CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("est", [MotionNetClassifier(), NetEnsembleClassifier()], ids=lambda e: type(e).__name__)
def test_sklearn_api_checks(est, check) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        check(type(est).__name__, clone(est))


# -- with PyTorch: training and the torch forward pass --------------------------------------------------------------
@pytest.mark.slow
def test_numpy_forward_matches_torch_and_training_learns() -> None:
    torch = pytest.importorskip("torch", reason="PyTorch (optional extra train-net) is not installed")
    X, y = _hand_sequences(10)
    poses = [pose_features(x) for x in X]
    clf = MotionNetClassifier(filters=4, epochs=40, batch_size=16, learning_rate=5e-3)
    pose, jcd, log_len = clf._inputs(poses, 32)
    pose2, jcd2, _ = clf._inputs(poses, 64)
    classes = np.unique(y)
    weights, net = train_motion_net(pose, jcd, pose2, jcd2, log_len, np.searchsorted(classes, y), 3, filters=4,
                                    epochs=40, batch_size=16, learning_rate=5e-3, return_module=True)
    # batch normalisation learnt non-trivial statistics, so folding it is really tested
    assert not np.allclose(net.layers["body_0"][1].running_var.numpy(), 1.0)
    z_np = motion_net_forward(weights, pose, jcd, log_len)
    with torch.no_grad():
        z32 = net(torch.tensor(pose, dtype=torch.float32), torch.tensor(jcd, dtype=torch.float32),
                  torch.tensor(log_len, dtype=torch.float32)).numpy()
        z64 = net.double()(torch.tensor(pose), torch.tensor(jcd), torch.tensor(log_len)).numpy()
    np.testing.assert_allclose(z_np, z64, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(z_np, z32, rtol=1e-4, atol=1e-5)
    assert np.mean(classes[z_np.argmax(1)] == y) >= 0.9   # three easy gestures, seen in training


@pytest.mark.slow
def test_net_and_net_ensemble_fit_predict_save_load(tmp_path) -> None:
    X, y = _hand_sequences(8)
    for method in ("net", "net-ensemble"):
        net = {"epochs": 40, "filters": 4, "batch_size": 8, "learning_rate": 5e-3}
        params = net if method == "net" else {"net_params": net}
        model = DynamicGestureModel(method, classifier_params=params).fit(X, y)
        assert np.mean(model.predict(X, margin=0.0)[0] == y) >= 0.9
        loaded = load_dynamic_model(model.save(tmp_path / f"{method}.zip"))
        np.testing.assert_allclose(loaded.predict_proba(X), model.predict_proba(X), rtol=1e-12, atol=1e-12)
        if method == "net-ensemble":   # a loaded ensemble reports the settings it was trained with
            ens = loaded.classifier_
            assert {k: ens.net_params[k] for k in net} == net
            assert ens.temporal_params == model.classifier_.temporal_.get_params()
        if method == "net":   # seeded: training twice gives the same network
            again = clone(model).fit(X, y)
            np.testing.assert_allclose(again.predict_proba(X), model.predict_proba(X), rtol=1e-6, atol=1e-8)


def test_net_reads_shrec17(shrec17_root) -> None:
    s = load_sequences(shrec17_root, "shrec17", classes=14)
    pose = pose_features(s.sequences[0])
    np.testing.assert_allclose(path_distance_features(pose.reshape(-1, 21, 3)),
                               path_distance_features(s.sequences[0]), rtol=1e-9, atol=1e-9)
    clf = _fitted_without_torch()
    assert clf.predict_proba([pose_features(x) for x in s.sequences[:5]]).shape == (5, 3)


# -- the command line -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shrec_subset(tmp_path_factory, shrec17_root):
    """A SHREC'17-layout folder listing 3 gestures x 2 subjects (symlinks to the real sequences)."""
    root = tmp_path_factory.mktemp("shrec")
    keep = [line for line in (shrec17_root / "train_gestures.txt").read_text().splitlines()
            if int(line.split()[0]) in (5, 7, 8) and int(line.split()[2]) in (2, 3)]
    (root / "train_gestures.txt").write_text("\n".join(keep) + "\n")
    for g in (5, 7, 8):
        (root / f"gesture_{g}").symlink_to(shrec17_root / f"gesture_{g}")
    return root


def test_cli_trains_a_net_without_torch(shrec_subset, tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "torch", None)   # the default install: NumPy trains the network
    assert main(["train", "dynamic", "--data", str(shrec_subset), "--format", "shrec17", "--method", "net",
                 "-o", str(tmp_path / "net.zip")]) == 0
    model = load_dynamic_model(tmp_path / "net.zip")
    assert model.method == "net" and list(model.classes_) == ["5", "7", "8"]
    assert model.classifier_.backend == "numpy" and model.classifier_.epochs == 60


def test_numpy_training_on_real_shrec17_sequences() -> None:
    """A short run on a small subset of ../shared/data (4 gestures, 6 subjects train, 3 others test): well above
    chance (25 %) on people not in training (measured 86 %; temporal 94 % on the same split)."""
    s = load_sequences(shared_path("shrec17"), "shrec17", classes=14)
    keep = np.isin(s.labels, ["1", "5", "7", "9"])
    subjects = np.unique(s.groups)
    tr, te = keep & np.isin(s.groups, subjects[:6]), keep & np.isin(s.groups, subjects[6:9])
    model = DynamicGestureModel("net", classifier_params={"epochs": 30, "filters": 8, "batch_size": 32})
    model.fit([x for x, t in zip(s.sequences, tr) if t], s.labels[tr])
    pred = model.predict([x for x, t in zip(s.sequences, te) if t], margin=0.0)[0]
    assert np.mean(pred == s.labels[te]) >= 0.75


def test_cli_predicts_with_a_net_model_without_torch(shrec_subset, tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "torch", None)   # inference is NumPy only
    spec = {"params": MotionNetClassifier(filters=4).get_params(), "classes": ["5", "7", "8"],
            "n_features_in": N_POSE_FEATURES}
    model = DynamicGestureModel("net")
    model.features_ = "pose"
    model.classifier_ = MotionNetClassifier.from_state(
        spec, {f"net.{k}": v for k, v in _random_weights(4, 3, True).items()})
    model.classes_ = model.classifier_.classes_
    path = model.save(tmp_path / "net.zip", metadata={"format": "shrec17", "label_set": "shrec14"})
    out = tmp_path / "pred.csv"
    assert main(["predict-seq", str(path), str(shrec_subset), "--format", "shrec17", "-o", str(out),
                 "--margin", "0"]) == 0
    pred = pd.read_csv(out, dtype={"predicted": str})
    n = len((shrec_subset / "train_gestures.txt").read_text().splitlines())
    assert len(pred) == n and set(pred["predicted"]) <= {"5", "7", "8"}
