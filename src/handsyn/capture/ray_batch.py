"""Landmarks of many recordings on a Ray cluster: Ray Data over the sources, a partitioned Parquet dataset out.

Each source (a video, an image, or a folder of images) is one work item, detected by
:func:`~handsyn.capture.detect_landmarks` inside a Ray actor that keeps one MediaPipe landmarker per source; a
video is therefore tracked frame after frame exactly as in one process, and every source's rows are the ones
``handsyn landmarks SOURCE`` writes. The output is a Parquet dataset partitioned by ``source_id`` (the source's
position in the sorted input list, ``00000``, ``00001``, ...); :func:`read_landmark_dataset` reads it back in
source, frame and hand order.

Ray is an optional dependency (``pip install 'handsyn[ray]'``); it is imported only here, on use.

Token authentication (Ray's default for every cluster since 2.61): a new local cluster gets a token made for the
run and passed to its workers through the environment (nothing is written to ``~/.ray``); a running cluster's
token is read from ``token_file`` (``--ray-token-file``), ``$RAY_AUTH_TOKEN``, ``$RAY_AUTH_TOKEN_PATH`` or
``~/.ray/auth_token``, in that order, and a cluster that refuses the connection for want of a token is one
:class:`~handsyn.errors.InputError` saying where to put it.
"""
from __future__ import annotations

import contextlib
import glob
import logging
import ipaddress
import os
import secrets
import socket
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from handsyn.capture.detector import detect_landmarks
from handsyn.capture.frames import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS, source_kind
from handsyn.capture.table import CAPTURE_METADATA_COLUMNS
from handsyn.errors import InputError, shorten

__all__ = ["expand_sources", "find_ray_token", "ray_detect_landmarks", "read_landmark_dataset"]


def expand_sources(inputs: Sequence[str | os.PathLike[str]]) -> list[str]:
    """The work items of ``inputs``, sorted and without duplicates.

    A folder holding videos gives its videos; a folder of images only is one source (as ``handsyn landmarks``
    reads it); a glob pattern gives its matches; a file is itself.

    Raises
    ------
    InputError
        A path that does not exist, a pattern that matches nothing, or no source at all.
    """
    out: set[str] = set()
    for raw in inputs:
        s = str(raw)
        if any(ch in s for ch in "*?["):
            hits = sorted(glob.glob(s, recursive=True))
            if not hits:
                raise InputError(f"{s}: the pattern matches no file")
            out.update(h for h in hits if Path(h).is_file())
            continue
        p = Path(s)
        if not p.exists():
            raise InputError(f"{s}: no such file or folder")
        if p.is_dir():
            videos = [f for f in p.iterdir() if f.is_file() and f.suffix.lower() in VIDEO_EXTENSIONS]
            if videos:
                out.update(str(f) for f in videos)
            elif any(f.suffix.lower() in IMAGE_EXTENSIONS for f in p.iterdir()):
                out.add(str(p))
            else:
                raise InputError(f"{s}: folder has no videos or images")
        else:
            out.add(str(p))
    if not out:
        raise InputError("no sources to process")
    return sorted(out)


class _Detector:
    """A Ray Data actor: detects the sources of a batch one after the other."""

    def __init__(self, model_path: str | None, num_hands: int, min_detection_confidence: float) -> None:
        self.model_path = model_path
        self.num_hands = num_hands
        self.min_detection_confidence = min_detection_confidence

    def __call__(self, batch: pd.DataFrame) -> pd.DataFrame:
        parts = []
        for sid, src in zip(batch["source_id"], batch["path"]):
            kind = source_kind(src)
            if kind == "camera":
                raise InputError(f"{src}: a camera cannot be processed on a cluster")
            table, _ = detect_landmarks(src, model_path=self.model_path, num_hands=self.num_hands,
                                        min_detection_confidence=self.min_detection_confidence)
            parts.append(table.assign(source_id=sid))
        return pd.concat(parts, ignore_index=True)


@contextlib.contextmanager
def _ray_data_output(ray: Any) -> Iterator[None]:
    """Ray Data's progress bars and per-stage log lines on a terminal only (a log or a pipe gets warnings)."""
    if sys.stderr.isatty():
        yield
        return
    ctx = ray.data.DataContext.get_current()
    logger = logging.getLogger("ray.data")
    bars, level = ctx.enable_progress_bars, logger.level
    ctx.enable_progress_bars = False
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        ctx.enable_progress_bars = bars
        logger.setLevel(level)


def ray_detect_landmarks(inputs: Sequence[str | os.PathLike[str]], output: str | os.PathLike[str],
                         address: str | None = "auto", workers: int | None = None,
                         model_path: str | os.PathLike[str] | None = None, num_hands: int = 2,
                         min_detection_confidence: float = 0.5, ray_init: dict[str, Any] | None = None,
                         token_file: str | os.PathLike[str] | None = None) -> int:
    """Detect landmarks of every source on a Ray cluster and write a partitioned Parquet dataset.

    Parameters
    ----------
    inputs : sequence of path-like or glob patterns
        See :func:`expand_sources`.
    output : path-like
        Folder of the Parquet dataset (must not exist or be empty).
    address : str or None
        ``"auto"`` (the running cluster, ``RAY_ADDRESS``), ``"ray://host:port"`` / ``"host:port"``, or
        ``"local"`` (or None) for a new local cluster in this process, even where ``ray start`` left a cluster
        running. A cluster this call starts or connects to is shut down (disconnected) at the end; one this
        process already joined (``ray.init`` before the call) is used as it is and left running.
    workers : int, optional
        Actors (each one MediaPipe landmarker, one CPU); default: the cluster's CPUs, at most one per source.
    ray_init : dict, optional
        More ``ray.init`` arguments (e.g. ``num_cpus`` for a local cluster).
    token_file : path-like, optional
        File holding the cluster's authentication token (``ray get-auth-token`` on the head node prints it);
        default: ``$RAY_AUTH_TOKEN``, ``$RAY_AUTH_TOKEN_PATH``, ``~/.ray/auth_token``, and for a new local cluster
        a token made for this run.

    Returns
    -------
    int
        Rows written.
    """
    if address in (None, "local") and "ray" not in sys.modules:
        # a cluster of this machine only: its services on loopback (Ray reads this when it is imported; on Linux
        # it otherwise binds them to the machine's network address) and no usage report
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError:
        raise InputError("the Ray backend needs Ray: pip install 'handsyn[ray]'") from None
    sources = expand_sources(inputs)
    out = Path(output)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"{out}: exists and is not an empty folder; the dataset needs a new folder")
    started = False
    restore: Any = lambda: None  # noqa: E731 - the token environment to put back
    if not ray.is_initialized():
        # Ray's own address=None joins a cluster that `ray start` left on this machine; "local" starts a new one
        address = "local" if address is None else address
        _check_reachable(address, ray)
        token, where = find_ray_token(token_file)
        if token is None and address == "local":
            token, where = secrets.token_hex(32), "a token made for this run"
        restore = _use_token(ray, token)
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, **(ray_init or {}))
        except ConnectionError as exc:   # ray.exceptions.AuthenticationError is a ConnectionError
            restore()
            if type(exc).__name__ == "AuthenticationError":
                raise InputError(_token_message(address, where, str(exc))) from None
            raise InputError(f"Ray cluster {address!r}: cannot connect ({exc}); start one with 'ray start --head' "
                             "or run a local cluster (address None, --ray local)") from None
        except BaseException:
            restore()
            raise
        started = True
    try:
        cpus = int(ray.cluster_resources().get("CPU", 1))
        n = max(1, min(len(sources), workers or cpus))
        items = [{"source_id": f"{i:05d}", "path": s} for i, s in enumerate(sources)]
        ds = ray.data.from_items(items, override_num_blocks=len(items))
        ds = ds.map_batches(_Detector, batch_size=1, batch_format="pandas",
                            compute=ray.data.ActorPoolStrategy(size=n), num_cpus=1,
                            fn_constructor_kwargs={"model_path": None if model_path is None else str(model_path),
                                                   "num_hands": num_hands,
                                                   "min_detection_confidence": min_detection_confidence})
        with _ray_data_output(ray):
            ds = ds.materialize()
            rows = ds.count()
            ds.write_parquet(str(out), partition_cols=["source_id"])
        return int(rows)
    finally:
        if started:
            ray.shutdown()
            restore()


TOKEN_HELP = ("run 'ray get-auth-token' on the head node and put the token in ~/.ray/auth_token on this machine, "
              "or set RAY_AUTH_TOKEN (or RAY_AUTH_TOKEN_PATH to a file holding it), or pass --ray-token-file FILE")
MAX_TOKEN_BYTES = 4096


def _read_token(path: Path, what: str) -> str:
    try:
        raw = path.read_bytes()[:MAX_TOKEN_BYTES + 1]
    except FileNotFoundError:
        raise InputError(f"{path}: {what} does not exist") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if len(raw) > MAX_TOKEN_BYTES:
        raise InputError(f"{path}: {what} is over {MAX_TOKEN_BYTES} bytes; a Ray token is one short line")
    try:
        token = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise InputError(f"{path}: {what} is not ASCII text; a Ray token is one line of letters and digits") from None
    if not token or any(c.isspace() for c in token):
        raise InputError(f"{path}: {what} is {'empty' if not token else 'not one word'}; "
                         "it must hold the one-line token that 'ray get-auth-token' prints")
    return token


def find_ray_token(token_file: str | os.PathLike[str] | None = None) -> tuple[str | None, str]:
    """The Ray authentication token to use, and where it came from.

    Looked up in Ray's own order after ``token_file``: ``$RAY_AUTH_TOKEN``, the file ``$RAY_AUTH_TOKEN_PATH``,
    ``~/.ray/auth_token``. With ``RAY_AUTH_MODE=disabled`` there is no token to use.

    Returns
    -------
    token : str or None
        None where none was found (or authentication is disabled).
    where : str
        The source, for messages ("--ray-token-file /path", "$RAY_AUTH_TOKEN", ...).

    Raises
    ------
    InputError
        ``token_file`` or ``$RAY_AUTH_TOKEN_PATH`` names a file that is missing, unreadable, empty or not a token.
    """
    if os.environ.get("RAY_AUTH_MODE", "").strip().lower() == "disabled":
        if token_file is not None:
            raise InputError("--ray-token-file given while RAY_AUTH_MODE=disabled; unset one of them")
        return None, "RAY_AUTH_MODE=disabled"
    if token_file is not None:
        return _read_token(Path(token_file), "the Ray token file"), f"--ray-token-file {token_file}"
    env = os.environ.get("RAY_AUTH_TOKEN", "").strip()
    if env:
        return env, "$RAY_AUTH_TOKEN"
    env_path = os.environ.get("RAY_AUTH_TOKEN_PATH", "").strip()
    if env_path:
        return _read_token(Path(env_path), "the file named by $RAY_AUTH_TOKEN_PATH"), f"$RAY_AUTH_TOKEN_PATH {env_path}"
    default = Path.home() / ".ray" / "auth_token"
    if default.is_file():
        return _read_token(default, "Ray's token file"), str(default)
    return None, "no token (none given, none in $RAY_AUTH_TOKEN, $RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token)"


def _use_token(ray: Any, token: str | None) -> Any:
    """Put ``token`` in this process's environment for Ray (and a local cluster's workers, which inherit it).

    Returns the function that restores the environment as it was. Ray's C++ token loader caches the token it
    read, so its cache is reset on both sides of the change.
    """
    if token is None:
        return lambda: None
    saved = {k: os.environ.get(k) for k in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    os.environ["RAY_AUTH_TOKEN"] = token
    os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
    _reset_token_cache(ray)

    def restore() -> None:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        _reset_token_cache(ray)
    return restore


def _reset_token_cache(ray: Any) -> None:
    try:
        from ray._raylet import AuthenticationTokenLoader
    except ImportError:   # a Ray without token authentication: nothing cached
        return
    with contextlib.suppress(AttributeError):
        AuthenticationTokenLoader.instance().reset_cache()


def _token_message(address: str, where: str, detail: str) -> str:
    """The one error for a connection the cluster refused for its token (``detail``: Ray's message)."""
    if where.startswith("no token"):
        return f"Ray cluster {address!r} needs an authentication token and none was found: " + TOKEN_HELP
    return (f"Ray cluster {address!r} refused the token from {where} ({shorten(detail, 120)}); " + TOKEN_HELP)


def _host_port(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of an explicit ``host:port`` / ``ray://host:port`` address; None for ``auto``/``local``."""
    rest = address[len("ray://"):] if address.startswith("ray://") else address
    if address in ("auto", "local") or ":" not in rest:
        return None
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not port.isdigit() or not host:
        raise InputError(f"Ray cluster {address!r}: not an address; give host:port, ray://host:port, auto or local")
    return host, int(port)


def _listens(host: str, port: int, timeout_s: float) -> bool:
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except OSError:
        return False


def _check_reachable(address: str, ray: Any, timeout_s: float = 3.0) -> None:
    """Fail at once, naming the address, where ``ray.init`` would retry a connection for ever.

    Nothing listening at an explicit ``host:port`` is one case. The other: on Linux Ray replaces a loopback host by
    this machine's network address before connecting, so a cluster started on ``127.0.0.1`` only is unreachable
    even though the given address answers.
    """
    hp = _host_port(address)
    if hp is None:
        return
    host, port = hp
    if not _listens(host, port, timeout_s):
        raise InputError(f"Ray cluster {address!r}: nothing listens at {host}:{port} (refused or no answer in "
                         f"{timeout_s:g} s); start one with 'ray start --head --port={port}' or use --ray local")
    try:
        loopback = ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        loopback = False
    if loopback and os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "1").strip().lower() not in ("0", "false"):
        mapped = ray.util.get_node_ip_address()
        if not ipaddress.ip_address(mapped).is_loopback and not _listens(mapped, port, timeout_s):
            raise InputError(f"Ray cluster {address!r}: Ray connects to this machine's address {mapped}:{port} "
                             "instead of loopback, and the cluster does not listen there; start it with "
                             f"'ray start --head --node-ip-address={mapped}', or set "
                             "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 before starting both the cluster and handsyn")


def _capture_dtypes(df: pd.DataFrame) -> pd.DataFrame:
    """The landmark table's dtypes back (an all-null column comes back as objects)."""
    types = {c: t for c, t in CAPTURE_METADATA_COLUMNS.items() if c in df}
    types.update({c: "float64" for c in df.columns if c not in CAPTURE_METADATA_COLUMNS and c != "source_id"})
    return df.astype(types)


def read_landmark_dataset(path: str | os.PathLike[str]) -> pd.DataFrame:
    """A dataset written by :func:`ray_detect_landmarks` as one landmark table, in source, frame and hand order."""
    p = Path(path)
    if not p.is_dir():
        raise InputError(f"{p}: not a landmark dataset folder")
    parts = sorted(d for d in p.iterdir() if d.is_dir() and d.name.startswith("source_id="))
    if not parts:
        raise InputError(f"{p}: holds no source_id=... partitions (not written by ray_detect_landmarks)")
    # partition by partition: a source whose column is all NaN (stills without timestamps) may be stored as
    # Arrow's null type, which a whole-dataset read cannot merge with float64
    tables = [_capture_dtypes(pd.read_parquet(d)).copy().assign(source_id=d.name.split("=", 1)[1])
              for d in parts]
    df = pd.concat([t for t in tables if len(t)], ignore_index=True) if any(len(t) for t in tables) else tables[0]
    return df.sort_values(["source_id", "frame", "hand"], kind="stable").reset_index(drop=True)
