"""The 21-landmark MediaPipe hand: landmark indices, names and finger chains.

Indices follow MediaPipe (Olikkal et al. 2024, Fig. 2): 0 wrist; thumb 1 CMC, 2 MCP, 3 IP, 4 tip; index 5 MCP,
6 PIP, 7 DIP, 8 tip; middle 9-12; ring 13-16; pinky 17-20.
"""
from __future__ import annotations

__all__ = [
    "N_LANDMARKS", "LANDMARK_NAMES", "WRIST", "FINGERS", "FINGER_CHAINS", "FINGERTIPS", "MCP", "HAND_CONNECTIONS",
]

N_LANDMARKS = 21
WRIST = 0
FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
# landmark chain from the wrist to the tip of each digit
FINGER_CHAINS: dict[str, tuple[int, ...]] = {
    "thumb": (0, 1, 2, 3, 4),
    "index": (0, 5, 6, 7, 8),
    "middle": (0, 9, 10, 11, 12),
    "ring": (0, 13, 14, 15, 16),
    "pinky": (0, 17, 18, 19, 20),
}
FINGERTIPS: dict[str, int] = {f: c[-1] for f, c in FINGER_CHAINS.items()}
MCP: dict[str, int] = {"thumb": 2, "index": 5, "middle": 9, "ring": 13, "pinky": 17}
LANDMARK_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_tip",
)
# bones drawn in pictures (same as MediaPipe's HAND_CONNECTIONS)
HAND_CONNECTIONS: tuple[tuple[int, int], ...] = (
    (0, 1), (1, 2), (2, 3), (3, 4),
    (0, 5), (5, 6), (6, 7), (7, 8),
    (5, 9), (9, 10), (10, 11), (11, 12),
    (9, 13), (13, 14), (14, 15), (15, 16),
    (13, 17), (0, 17), (17, 18), (18, 19), (19, 20),
)
