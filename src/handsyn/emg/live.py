"""Live EMG from Lab Streaming Layer (LSL): an inlet source yielding chunks, and an outlet to stream recordings.

LSL is how most EMG amplifiers and armband bridges publish samples on a lab network. :class:`LslEmgSource`
finds a stream (by name, type or source id), reads its rate and channel labels, and returns the samples that
arrived since the last call as :class:`EmgChunk` objects (``(n, n_channels)`` samples and their LSL timestamps).
:class:`LslEmgOutlet` publishes samples, e.g. to replay a recorded file into a live pipeline.

``pylsl`` (whose wheels bundle liblsl) is imported only when a source or outlet is created; when it is missing
or its library cannot load, that raises one :class:`LslUnavailableError` saying how to install it.
"""
from __future__ import annotations

import time
import uuid
from dataclasses import dataclass
from typing import Any

import numpy as np

from handsyn.emg.readers import EmgRecording
from handsyn.errors import HandsynError, InputError

__all__ = ["EmgChunk", "LslEmgSource", "LslEmgOutlet", "LslUnavailableError", "LslStreamNotFoundError",
           "replay_recording"]

INSTALL_HINT = "pip install 'handsyn[lsl]' (or pip install pylsl)"


class LslUnavailableError(HandsynError, ImportError):
    """pylsl (or the liblsl it bundles) is not installed or cannot be loaded."""


class LslStreamNotFoundError(HandsynError, LookupError):
    """No LSL stream matched within the timeout."""


def _pylsl() -> Any:
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:  # pylsl raises RuntimeError when liblsl fails to load
        raise LslUnavailableError(f"live EMG over LSL needs pylsl with its liblsl ({exc}); {INSTALL_HINT}") from None
    return pylsl


@dataclass(frozen=True)
class EmgChunk:
    """Samples that arrived together.

    Attributes
    ----------
    samples : ndarray (n, n_channels)
        In the stream's units.
    timestamps : ndarray (n,)
        LSL clock, s (corrected to the local clock when the source was opened with ``clock_sync``).
    """

    samples: np.ndarray
    timestamps: np.ndarray

    def __len__(self) -> int:
        return int(self.samples.shape[0])


class LslEmgSource:
    """Read an EMG stream from LSL.

    Parameters
    ----------
    name : str, optional
        Stream name to match.
    stream_type : str, optional
        Stream type to match (``"EMG"`` by default; None matches any type).
    source_id : str, optional
        Source id to match (the most specific choice when several amplifiers stream at once).
    timeout_s : float
        How long :meth:`open` waits for a matching stream, s.
    buffer_s : float
        How much the inlet buffers when the caller falls behind, s.
    clock_sync : bool
        Correct timestamps to the local clock (LSL clock-sync, dejitter, monotonize).

    Attributes (after :meth:`open`)
    ----------
    rate_hz : float
        Nominal rate of the stream, Hz.
    n_channels : int
    channel_names : tuple of str
        The stream's channel labels, or ``ch1..chN`` when it has none.
    """

    def __init__(self, name: str | None = None, stream_type: str | None = "EMG", source_id: str | None = None,
                 timeout_s: float = 5.0, buffer_s: float = 10.0, clock_sync: bool = True) -> None:
        self.name = name
        self.stream_type = stream_type
        self.source_id = source_id
        self.timeout_s = float(timeout_s)
        self.buffer_s = float(buffer_s)
        self.clock_sync = clock_sync
        self._inlet: Any = None
        self.samples_received = 0
        self.last_data_time: float | None = None

    @property
    def description(self) -> str:
        parts = [f"{k}={v!r}" for k, v in (("name", self.name), ("type", self.stream_type),
                                           ("source_id", self.source_id)) if v is not None]
        return "LSL stream " + (", ".join(parts) if parts else "(any)")

    def open(self) -> LslEmgSource:
        """Find the stream and open an inlet.

        Raises
        ------
        LslUnavailableError
            pylsl cannot be imported.
        LslStreamNotFoundError
            No stream matched within ``timeout_s``.
        InputError
            The stream has no nominal rate (irregular) or no channels.
        """
        pylsl = _pylsl()
        conds = [f"{k}='{v}'" for k, v in (("name", self.name), ("type", self.stream_type),
                                            ("source_id", self.source_id)) if v is not None]
        for v in (self.name, self.stream_type, self.source_id):
            if v is not None and "'" in v:
                raise InputError(f"LSL stream property {v!r} must not contain a quote")
        pred = " and ".join(conds)
        found = (pylsl.resolve_bypred(pred, 1, self.timeout_s) if pred
                 else pylsl.resolve_streams(self.timeout_s))
        if not found:
            raise LslStreamNotFoundError(f"no {self.description} found within {self.timeout_s:g} s; is the "
                                         f"amplifier streaming on this network?")
        info = found[0]
        flags = (pylsl.proc_clocksync | pylsl.proc_dejitter | pylsl.proc_monotonize) if self.clock_sync else 0
        inlet = pylsl.StreamInlet(info, max_buflen=max(1, int(np.ceil(self.buffer_s))), recover=True,
                                  processing_flags=flags)
        full = inlet.info(timeout=self.timeout_s)
        rate, n = float(full.nominal_srate()), int(full.channel_count())
        if rate <= 0 or n <= 0:
            inlet.close_stream()
            raise InputError(f"{self.description}: needs a regular rate and channels, got {rate:g} Hz, {n} channels")
        labels = full.get_channel_labels()
        self.rate_hz, self.n_channels = rate, n
        self.channel_names = (tuple(str(x) for x in labels) if labels and all(labels)
                              else tuple(f"ch{i + 1}" for i in range(n)))
        self.stream_name = full.name()
        inlet.open_stream(timeout=self.timeout_s)
        if self.clock_sync:
            # the first clock offset takes a few round trips; fetched lazily, it stalls the first pull that holds
            # samples (0.5 s here) and a stream faster than the buffer overflows it then (the oldest samples go)
            inlet.time_correction(timeout=self.timeout_s)
        self._inlet = inlet
        return self

    def read(self, timeout_s: float = 0.0, max_samples: int = 4096) -> EmgChunk:
        """Samples that arrived since the last call (possibly none), waiting up to ``timeout_s`` for the first."""
        if self._inlet is None:
            raise InputError(f"{self.description} is not open; call open() first")
        samples, stamps = self._inlet.pull_chunk(timeout=timeout_s, max_samples=max_samples)
        if not stamps:
            return EmgChunk(np.zeros((0, self.n_channels)), np.zeros(0))
        x = np.asarray(samples, dtype=float).reshape(len(stamps), self.n_channels)
        self.samples_received += len(stamps)
        self.last_data_time = time.monotonic()
        return EmgChunk(x, np.asarray(stamps, dtype=float))

    def seconds_since_data(self) -> float:
        """Time since the last sample arrived, s (inf before the first); a live loop's staleness check."""
        return float("inf") if self.last_data_time is None else time.monotonic() - self.last_data_time

    def close(self) -> None:
        if self._inlet is not None:
            self._inlet.close_stream()
            self._inlet = None

    def __enter__(self) -> LslEmgSource:
        return self.open() if self._inlet is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()


class LslEmgOutlet:
    """Publish EMG samples as an LSL stream.

    Parameters
    ----------
    name : str
    rate_hz : float
    channel_names : sequence of str
    stream_type : str
    source_id : str, optional
        A unique id (random by default) so a receiver can pick this stream.
    """

    def __init__(self, name: str, rate_hz: float, channel_names: tuple[str, ...] | list[str],
                 stream_type: str = "EMG", source_id: str | None = None) -> None:
        pylsl = _pylsl()
        if not (np.isfinite(rate_hz) and rate_hz > 0) or not channel_names:
            raise InputError(f"an LSL EMG outlet needs a positive rate and channels, got {rate_hz} Hz, "
                             f"{len(channel_names)} channels")
        self.source_id = source_id or f"handsyn-{uuid.uuid4().hex[:12]}"
        info = pylsl.StreamInfo(name, stream_type, len(channel_names), float(rate_hz), pylsl.cf_float32,
                                self.source_id)
        info.set_channel_labels(list(channel_names))
        self.n_channels = len(channel_names)
        self._outlet = pylsl.StreamOutlet(info)

    def push(self, samples: np.ndarray) -> None:
        """Send samples (n, n_channels)."""
        x = np.ascontiguousarray(samples, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.n_channels:
            raise InputError(f"samples must have shape (n, {self.n_channels}), got {x.shape}")
        if len(x):
            self._outlet.push_chunk(x)

    def have_consumers(self) -> bool:
        return bool(self._outlet.have_consumers())

    def wait_for_consumers(self, timeout_s: float) -> bool:
        return bool(self._outlet.wait_for_consumers(timeout_s))


def replay_recording(rec: EmgRecording, outlet: LslEmgOutlet, chunk: int = 50, realtime: bool = True,
                     speed: float = 1.0) -> int:
    """Push a recording into an outlet ``chunk`` samples at a time, paced at ``speed`` times its rate when
    ``realtime`` (``speed`` 10: ten times faster than it was recorded, a receiver's buffer still never floods).

    Returns the number of samples sent.
    """
    if rec.n_channels != outlet.n_channels:
        raise InputError(f"{rec.source}: {rec.n_channels} channels, the outlet has {outlet.n_channels}")
    if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not (np.isfinite(speed) and speed > 0):
        raise InputError(f"the replay speed must be a positive number (1: real time), got {speed!r}")
    t0 = time.monotonic()
    for i in range(0, rec.n_samples, chunk):
        if realtime:
            delay = t0 + i / (rec.rate_hz * speed) - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        outlet.push(rec.data[i: i + chunk])
    return rec.n_samples
