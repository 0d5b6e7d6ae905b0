"""The agent's image: the 320x240 RGB screen as an 84x84 grayscale ``uint8`` array of shape (1, 84, 84).

As the original's ``ProcessFrame``, with PIL: bilinear resize to 84x84 and the "L" conversion
(ITU-R 601-2 luma). Departures: the conversion to gray comes before the resize (the original
resized the RGB frame first); both steps are linear, so the two orders differ only by rounding, at
most 1 gray level, and converting the small image is the cheaper order (docs/decisions.md "The
agent's ViZDoom image"). The
image stays ``uint8`` (0..255) to keep rollout memory low; the network divides by 255 (the
original stored float32 in [0, 1]). A finished episode has
no screen (ViZDoom's ``get_state()`` is None after death or exit): its image is all zeros, as the
original's terminal observation was.
"""

from __future__ import annotations

import numpy as np
from PIL import Image

IMAGE_SIZE = 84
IMAGE_SHAPE = (1, IMAGE_SIZE, IMAGE_SIZE)


def agent_image(screen: np.ndarray | None) -> np.ndarray:
    """(1, 84, 84) uint8 from a (240, 320, 3) uint8 RGB screen, or zeros when there is none."""
    if screen is None:
        return np.zeros(IMAGE_SHAPE, dtype=np.uint8)
    height, width = screen.shape[:2]
    rgb = Image.frombuffer("RGB", (width, height), np.ascontiguousarray(screen), "raw", "RGB", 0, 1)
    small = rgb.convert("L").resize((IMAGE_SIZE, IMAGE_SIZE), Image.BILINEAR)
    return np.array(small, dtype=np.uint8)[None]
