"""Capture: images, folders, videos and cameras -> MediaPipe hand landmarks -> the landmark table.

MediaPipe is imported only when a :class:`HandLandmarkDetector` is created, so importing this package is cheap.
See ``docs/capture.md`` for model resolution, the handedness convention and the record fields.
"""
from handsyn.capture.detector import RUNNING_MODES, CaptureSummary, HandLandmarkDetector, detect_landmarks
from handsyn.capture.frames import (
    IMAGE_EXTENSIONS,
    VIDEO_EXTENSIONS,
    Frame,
    frame_count,
    iter_frames,
    list_images,
    read_image,
    source_fps,
    source_kind,
    source_name,
)
from handsyn.capture.landmarker_models import (
    INSTALL_HINT,
    MODEL_ENV_VAR,
    MODEL_FILENAME,
    MODEL_SHA256,
    SHIPPED_MODEL_PATH,
    file_sha256,
    installed_model_path,
    resolve_model_path,
)
from handsyn.capture.observation import HANDEDNESS_LABELS, HandObservation
from handsyn.capture.table import CAPTURE_METADATA_COLUMNS, observations_to_table

__all__ = [
    # model
    "resolve_model_path", "installed_model_path", "file_sha256", "MODEL_SHA256", "MODEL_ENV_VAR", "MODEL_FILENAME",
    "INSTALL_HINT", "SHIPPED_MODEL_PATH",
    # records
    "HandObservation", "HANDEDNESS_LABELS", "observations_to_table", "CAPTURE_METADATA_COLUMNS",
    # frames
    "Frame", "iter_frames", "frame_count", "source_fps", "source_kind", "source_name", "read_image", "list_images",
    "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS",
    # detection
    "HandLandmarkDetector", "detect_landmarks", "CaptureSummary", "RUNNING_MODES",
]
