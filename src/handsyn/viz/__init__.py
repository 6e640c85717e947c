"""Pictures for people: hand landmarks drawn on images, annotated MP4 videos, report figures."""
from handsyn.viz.compose import compose_side_by_side, write_image
from handsyn.viz.draw import FINGER_COLORS, PALM_COLOR, draw_caption, draw_hand, landmarks_to_pixels
from handsyn.viz.figures import pyplot, save_figure
from handsyn.viz.video import VideoWriter

__all__ = ["draw_hand", "draw_caption", "landmarks_to_pixels", "FINGER_COLORS", "PALM_COLOR", "VideoWriter",
           "pyplot", "save_figure", "compose_side_by_side", "write_image"]
