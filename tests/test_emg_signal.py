"""EMG filters, linear envelope, rest threshold, features and channel checks, against independent references."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from handsyn.emg.readers import read_3dc_file, read_myo_file
from handsyn.emg import (
    EmgQualityWarning,
    EnvelopeSpec,
    LiveEnvelope,
    RestThreshold,
    channel_quality,
    check_channels,
    feature_names,
    linear_envelope,
    sliding_windows,
    td_features,
)
from handsyn.errors import InputError

FIX = Path(__file__).parent / "fixtures" / "emg"
REST = FIX / "3dc" / "train" / "3dc_EMG_gesture_0_0.txt"
POWER = FIX / "3dc" / "train" / "3dc_EMG_gesture_0_7.txt"


def test_envelope_of_gaussian_noise_is_its_mean_absolute_value():
    # white noise of std s keeps sqrt(1 - 30/500) of its std above 30 Hz; E|x| = std * sqrt(2/pi)
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 50.0, size=(20000, 2)) + np.array([300.0, -800.0])    # DC offsets removed by the high-pass
    env = linear_envelope(x, 1000.0)
    expected = 50.0 * np.sqrt(1 - 30 / 500) * np.sqrt(2 / np.pi)
    np.testing.assert_allclose(env[2000:-2000].mean(axis=0), expected, rtol=0.03)


def test_envelope_follows_a_doubling_of_amplitude_without_delay():
    rng = np.random.default_rng(1)
    gain = np.where(np.arange(20000) < 10000, 1.0, 2.0)[:, None]
    env = linear_envelope(rng.normal(size=(20000, 1)) * gain, 1000.0)
    assert env[14000:18000].mean() / env[2000:6000].mean() == pytest.approx(2.0, rel=0.05)
    # zero phase: the envelope crosses the midpoint at the step, not 1/f later
    mid = 0.5 * (env[2000:6000].mean() + env[14000:18000].mean())
    assert abs(int(np.argmax(env[:, 0] > mid)) - 10000) < 100


def test_live_envelope_is_the_same_in_chunks_of_any_size_and_matches_the_offline_level():
    rng = np.random.default_rng(2)
    x = rng.normal(0, 10, size=(6000, 3))
    whole = LiveEnvelope(1000.0, 3)(x)
    live = LiveEnvelope(1000.0, 3)
    bounds = np.cumsum(rng.integers(1, 120, size=200))
    parts = [live(c) for c in np.split(x, bounds[bounds < len(x)])]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=1e-9, atol=1e-9)
    offline = linear_envelope(x, 1000.0)
    np.testing.assert_allclose(whole[3000:].mean(axis=0), offline[3000:].mean(axis=0), rtol=0.05)


def test_live_envelope_equals_scipy_sosfilt_from_rest():
    rng = np.random.default_rng(3)
    x = rng.normal(0, 1, size=(3000, 1))
    hp, lp = EnvelopeSpec().design(1000.0)
    zi = signal.sosfilt_zi(hp)[:, :, None] * x[0]
    ref = signal.sosfilt(lp, np.abs(signal.sosfilt(hp, x, axis=0, zi=zi)[0]), axis=0)
    np.testing.assert_allclose(LiveEnvelope(1000.0, 1)(x), np.maximum(ref, 0), atol=1e-12)


def test_a_rate_that_breaks_the_filter_is_an_error_naming_the_source_nyquist_and_cutoff():
    rec = read_myo_file(FIX / "myo" / "7.txt")
    slow = dataclasses.replace(rec, rate_hz=50.0)
    with pytest.raises(InputError, match=r"7.txt: high-pass cut-off 30 Hz is not below the Nyquist frequency "
                                         r"25 Hz of a 50 Hz signal"):
        linear_envelope(slow)
    with pytest.raises(InputError, match="low-pass cut-off 150 Hz is not below the Nyquist frequency 100 Hz"):
        linear_envelope(rec, spec=EnvelopeSpec(lowpass_hz=150.0))
    with pytest.raises(InputError, match="sampling rate must be a positive number"):
        linear_envelope(rec.data, rate_hz=0.0)
    with pytest.raises(InputError, match="too few to filter"):
        linear_envelope(rec.data[:12], rate_hz=200.0)
    assert linear_envelope(rec).shape == (400, 8)            # the paper's 30 Hz / 1 Hz suit the 200 Hz Myo


def test_rest_threshold_ignores_rest_and_fires_on_a_real_power_grip():
    rest, power = read_3dc_file(REST), read_3dc_file(POWER)
    thr = RestThreshold(k=3.0).fit(linear_envelope(rest))
    assert thr.fit(linear_envelope(rest)) is thr
    v_rest = thr.activation(linear_envelope(rest))
    v_power = thr.activation(linear_envelope(power))
    assert np.mean(v_rest > 0) < 0.05
    assert np.all(v_power > 0) and v_power.mean() > 10 * max(v_rest.mean(), 1e-9)
    per_channel = RestThreshold(combine="none").fit(linear_envelope(rest)).activation(linear_envelope(power))
    assert per_channel.shape == (500, 10) and (per_channel >= 0).all()
    thr.set_maximum(linear_envelope(power))
    risen = np.isfinite(thr.scale_)
    assert risen.sum() >= 5
    v = RestThreshold(combine="none").fit(linear_envelope(rest)).set_maximum(linear_envelope(power))
    np.testing.assert_allclose(np.percentile(v.activation(linear_envelope(power))[:, risen], 95, axis=0), 1.0,
                               rtol=1e-9)
    with pytest.raises(InputError, match="never rises above the rest threshold"):
        thr.set_maximum(linear_envelope(rest) * 0.5)


def _naive_td4(w: np.ndarray, dz: float) -> list[float]:
    n = len(w)
    mav = sum(abs(v) for v in w) / n
    wl = sum(abs(w[i + 1] - w[i]) for i in range(n - 1)) / n
    zc = sum(1 for i in range(n - 1) if w[i] * w[i + 1] < 0 and abs(w[i + 1] - w[i]) >= dz) / n
    ssc = sum(1 for i in range(1, n - 1) if (w[i] - w[i - 1]) * (w[i] - w[i + 1]) > 0
              and (abs(w[i] - w[i - 1]) >= dz or abs(w[i] - w[i + 1]) >= dz)) / n
    return [mav, wl, zc, ssc]


def test_td4_features_match_a_loop_implementation_on_real_windows():
    x = read_3dc_file(POWER).data - read_3dc_file(POWER).data.mean(axis=0)
    windows, starts = sliding_windows(x, 200, 50)
    assert windows.shape == (7, 200, 10) and list(starts) == [0, 50, 100, 150, 200, 250, 300]
    dz = 5.0
    F = td_features(windows, "td4", dz)
    names = feature_names("td4", [f"ch{i}" for i in range(1, 11)])
    assert F.shape == (7, 40) and names[0] == "mav_ch1" and names[-1] == "ssc_ch10"
    for wi in (0, 6):
        for ch in (0, 4, 9):
            got = F[wi, [ch, 10 + ch, 20 + ch, 30 + ch]]
            np.testing.assert_allclose(got, _naive_td4(windows[wi, :, ch], dz), rtol=1e-12)


def test_ar4_recovers_a_known_autoregressive_process_and_hjorth_mobility_of_a_sine():
    rng = np.random.default_rng(4)
    a = np.array([0.5, -0.3, 0.2, -0.1])
    x = signal.lfilter([1.0], np.r_[1.0, -a], rng.normal(size=20000))
    F = td_features(x[None, :, None], "td4log+ar")
    names = feature_names("td4log+ar", ["c"])
    assert len(names) == 12 and F.shape == (1, 12)
    ar = F[0, [names.index(f"ar4{k}_c") for k in range(1, 5)]]
    np.testing.assert_allclose(ar, a, atol=0.03)
    t = np.arange(1000)
    sine = np.sin(2 * np.pi * 50 * t / 1000.0)
    G = td_features(sine[None, :, None], "td4log+ar")
    assert G[0, names.index("hjorth1_c")] == pytest.approx(2 * np.sin(np.pi * 50 / 1000), rel=0.01)
    # mean |sin| over 20 samples per period is cot(pi/20) / 10
    assert G[0, names.index("logmav_c")] == pytest.approx(np.log(1 / np.tan(np.pi / 20) / 10 + 1e-3), rel=1e-9)


def test_flat_and_saturated_channels_warn_naming_the_file_and_channels():
    rec = read_3dc_file(POWER)
    data = rec.data.copy()
    data[:, 2] = 7.0                                           # flat: a disconnected electrode
    lim = np.percentile(np.abs(data[:, 5]), 80)
    data[:, 5] = np.clip(data[:, 5], -lim, lim)                # clipped at +/- lim for 20 % of the samples
    bad = dataclasses.replace(rec, data=data)
    assert channel_quality(rec).ok
    with pytest.warns(EmgQualityWarning) as caught:
        q = check_channels(bad)
    assert q.flat == (2,) and q.saturated == (5,)
    messages = [str(w.message) for w in caught]
    assert any("3dc_EMG_gesture_0_7.txt: flat channel(s) ch3 " in m for m in messages)
    assert any("3dc_EMG_gesture_0_7.txt: saturated channel(s) ch6 20.0 %" in m for m in messages)
    myo = read_myo_file(FIX / "myo" / "7.txt")
    clipped = dataclasses.replace(myo, data=np.clip(myo.data * 20, -128, 127))
    frac = np.mean((clipped.data <= -128) | (clipped.data >= 127), axis=0)
    assert channel_quality(clipped).saturated == tuple(np.flatnonzero(frac > 0.01)) != ()
    quiet = np.round(np.random.default_rng(5).normal(0, 1.0, size=(2000, 2)))   # -3..3: extremes recur, no clipping
    assert channel_quality(quiet).ok
    with pytest.raises(InputError, match="every EMG channel is flat"):
        check_channels(dataclasses.replace(rec, data=np.zeros_like(data)))


def test_nan_samples_are_an_error_naming_sample_and_channel():
    x = np.zeros((500, 3))
    x[123, 1] = np.nan
    with pytest.raises(InputError, match="non-finite EMG value at sample 123, channel 1"):
        linear_envelope(x, 1000.0, source="stream")
