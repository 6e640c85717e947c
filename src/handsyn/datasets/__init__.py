"""Readers and writers of landmark tables and of the public data sets handsyn is tested on."""
from handsyn.datasets.landmark_table import (
    METADATA_COLUMNS,
    coord_columns,
    landmarks_array,
    landmarks_to_frame,
    read_landmark_table,
    table_dims,
    validate_landmark_table,
    world_columns,
    world_landmarks_array,
    write_landmark_table,
)

__all__ = [
    "METADATA_COLUMNS", "coord_columns", "landmarks_array", "landmarks_to_frame", "read_landmark_table",
    "table_dims", "validate_landmark_table", "world_columns", "world_landmarks_array", "write_landmark_table",
]
from handsyn.datasets.public import (  # noqa: E402
    read_asl_letters,
    read_kazuhito_keypoints,
    read_kazuhito_labels,
)

__all__ += ["read_asl_letters", "read_kazuhito_keypoints", "read_kazuhito_labels"]
from handsyn.datasets.autodetect import read_any_landmark_table  # noqa: E402

__all__ += ["read_any_landmark_table"]
from handsyn.datasets.cyberglove import load_cyberglove_grasps  # noqa: E402
from handsyn.datasets.santello import load_santello_synergies  # noqa: E402

__all__ += ["load_cyberglove_grasps", "load_santello_synergies"]
from handsyn.datasets.trajectory import read_trajectory_table, trajectories_from_frame  # noqa: E402

__all__ += ["read_trajectory_table", "trajectories_from_frame"]
