"""Rendering of the planar arm for both environments.

``rgb_array`` frames are drawn with numpy alone (no extra dependency): the workspace disk, the
reference path (blue), on a conveyor task the belt (brown: the segment its moving point covers
over the episode) and the object while the belt carries it (a brown square), the end-effector
path so far (orange), the current target (red), the three links (dark grey) with their joints,
the time as text and as a bar along the bottom edge (``t/T``), and on the per-step env the
gain multipliers of the last step. ``human`` mode shows the same frame
in a pygame window, like gymnasium's classic-control environments; pygame is imported only
then (``pip install "gfsclik[render]"``).
"""

from __future__ import annotations

import importlib.util
from typing import Any, List, Optional, Tuple

import numpy as np

from gfsclik._core import ConfigError

#: The render modes the envs advertise in ``metadata["render_modes"]``: ``rgb_array`` always,
#: ``human`` only where pygame is installed (``pip install "gfsclik[render]"``), so that
#: gymnasium's ``check_env``, which makes the env in every advertised mode, passes on an
#: install without pygame too.
RENDER_MODES: List[str] = (
    ["human", "rgb_array"] if importlib.util.find_spec("pygame") is not None else ["rgb_array"]
)

#: Colours (RGB).
BACKGROUND = (255, 255, 255)
WORKSPACE = (238, 238, 242)
AXES = (210, 210, 215)
REFERENCE = (60, 110, 200)
PATH = (240, 140, 20)
TARGET = (210, 40, 40)
LINK = (60, 60, 70)
JOINT = (20, 20, 25)
BAR = (120, 170, 120)
BELT = (196, 160, 120)
OBJECT = (150, 100, 50)

#: Text in frames.
TEXT = (40, 40, 48)

#: A 5 × 7 pixel font for the frame's text (rows top to bottom, "#" = ink), so that frames
#: need numpy alone. Only the characters the frames use.
_GLYPHS = {
    "0": [".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."],
    "1": ["..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."],
    "2": [".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"],
    "3": ["####.", "....#", "....#", ".###.", "....#", "....#", "####."],
    "4": ["...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."],
    "5": ["#####", "#....", "####.", "....#", "....#", "#...#", ".###."],
    "6": ["..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."],
    "7": ["#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."],
    "8": [".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."],
    "9": [".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."],
    ".": [".....", ".....", ".....", ".....", ".....", ".##..", ".##.."],
    "=": [".....", ".....", "#####", ".....", "#####", ".....", "....."],
    "/": ["....#", "....#", "...#.", "..#..", ".#...", "#....", "#...."],
    "-": [".....", ".....", ".....", "#####", ".....", ".....", "....."],
    " ": [".....", ".....", ".....", ".....", ".....", ".....", "....."],
    "t": [".#...", ".#...", "####.", ".#...", ".#...", ".#..#", "..##."],
    "s": [".....", ".....", ".####", "#....", ".###.", "....#", "####."],
    "T": ["#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."],
    "K": ["#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"],
    "p": [".....", ".....", "####.", "#...#", "####.", "#....", "#...."],
    "d": ["....#", "....#", ".####", "#...#", "#...#", "#...#", ".####"],
    "x": [".....", ".....", "#...#", ".#.#.", "..#..", ".#.#.", "#...#"],
    "i": ["..#..", ".....", ".##..", "..#..", "..#..", "..#..", ".###."],
    "m": [".....", ".....", "##.#.", "#.#.#", "#.#.#", "#...#", "#...#"],
    "e": [".....", ".....", ".###.", "#...#", "#####", "#....", ".###."],
}


def text_width(text: str, scale: int = 2) -> int:
    """Width in pixels of ``text`` drawn by :func:`draw_text` at ``scale``."""
    return 6 * scale * len(text)


def draw_text(img: np.ndarray, text: str, x: int, y: int, scale: int = 2,
              colour: Tuple[int, int, int] = TEXT) -> None:
    """Draws ``text`` into ``img`` with its top-left corner at pixel (x, y), each font pixel a
    ``scale`` × ``scale`` square; characters outside the font are drawn as blanks, pixels
    outside the image are cut."""
    h, w = img.shape[:2]
    for n, ch in enumerate(text):
        glyph = _GLYPHS.get(ch, _GLYPHS[" "])
        left = x + 6 * scale * n
        for r, row in enumerate(glyph):
            for c, cell in enumerate(row):
                if cell != "#":
                    continue
                y0, x0 = y + r * scale, left + c * scale
                if y0 >= h or x0 >= w or y0 + scale <= 0 or x0 + scale <= 0:
                    continue
                img[max(0, y0) : y0 + scale, max(0, x0) : x0 + scale] = colour


#: The render data of a core: arm joints (4, 2), end-effector path (n, 2), reference path
#: (m, 2), current target (2,) in m; reach (m), time t and duration T (s); the belt (2, 2) and
#: the object on it at t (1, 2) in m, each with 0 rows when there is none.
RenderData = Tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float, float, np.ndarray, np.ndarray
]


def check_render_mode(render_mode: Optional[str], modes: "list[str]") -> None:
    """Raises :class:`ConfigError` unless ``render_mode`` is None or one of ``modes``."""
    if render_mode == "human" and "human" not in modes:
        raise ConfigError(
            'invalid parameter `render_mode` = "human": it needs pygame, which is not '
            'installed (`pip install "gfsclik[render]"`); "rgb_array" works without it'
        )
    if render_mode is not None and render_mode not in modes:
        raise ConfigError(
            f"invalid parameter `render_mode` = {render_mode!r}: expected None or one of {modes}"
        )


class ArmRenderer:
    """Draws render data into ``height`` × ``width`` × 3 uint8 frames; shows them for ``human``."""

    def __init__(self, width: int = 500, height: int = 500, render_fps: int = 30) -> None:
        self.width = width
        self.height = height
        self.render_fps = render_fps
        self._window: Any = None
        self._clock: Any = None
        self._pygame: Any = None

    # --- drawing ----------------------------------------------------------------------------

    def frame(
        self, data: Optional[RenderData], gains: Optional[Tuple[float, float]] = None
    ) -> np.ndarray:
        """The frame of ``data`` (a blank workspace when ``data`` is None, before any reset):
        the arm and paths, the time as text (``t = 1.23 s / 6.00 s``) above a bar labelled
        ``t/T``, and, with ``gains``, the K_p and K_d multipliers applied at the last step
        (``Kp x1.00  Kd x1.25``)."""
        img = np.empty((self.height, self.width, 3), dtype=np.uint8)
        img[:] = BACKGROUND
        if data is None:
            return img
        arm, path, reference, target, reach, time_s, duration_s, belt, objects = data
        extent = 1.08 * float(reach)
        scale = 0.5 * min(self.width, self.height) / extent
        centre = np.array([0.5 * self.width, 0.5 * self.height])

        def px(points: np.ndarray) -> np.ndarray:
            p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
            return np.column_stack((centre[0] + scale * p[:, 0], centre[1] - scale * p[:, 1]))

        _disk(img, centre, scale * float(reach), WORKSPACE)
        _polyline(img, np.array([[0.0, centre[1]], [self.width - 1.0, centre[1]]]), 1, AXES)
        _polyline(img, np.array([[centre[0], 0.0], [centre[0], self.height - 1.0]]), 1, AXES)
        if len(belt) > 1:
            _polyline(img, px(belt), 8, BELT)
        _polyline(img, px(reference), 2, REFERENCE)
        for obj in px(objects):
            x, y = int(round(obj[0])), int(round(obj[1]))
            img[max(0, y - 6) : max(0, y + 7), max(0, x - 6) : max(0, x + 7)] = OBJECT
        if len(path) > 0:
            _polyline(img, px(path), 2, PATH)
        _disk(img, px(target)[0], 5.0, TARGET)
        joints = px(arm)
        _polyline(img, joints, 6, LINK)
        for j in joints[:-1]:
            _disk(img, j, 5.0, JOINT)
        _disk(img, joints[-1], 4.0, PATH)
        # Time bar along the bottom edge, t / T, labelled, with the time as text.
        frac = min(1.0, max(0.0, float(time_s) / max(float(duration_s), 1e-12)))
        img[self.height - 6 :, : int(round(frac * self.width))] = BAR
        draw_text(img, "t/T", 4, self.height - 6 - 2 - 14)
        draw_text(img, f"t = {float(time_s):.2f} s / {float(duration_s):.2f} s", 6, 6)
        if gains is not None:
            draw_text(img, f"Kp x{gains[0]:.2f}  Kd x{gains[1]:.2f}", 6, 24)
        return img

    # --- human mode -------------------------------------------------------------------------

    def show(self, frame: np.ndarray, caption: str = "gfsclik") -> None:
        """Shows ``frame`` in a pygame window at ``render_fps`` (opens it on first use)."""
        if self._pygame is None:
            try:
                import pygame
            except ImportError as e:
                raise ConfigError(
                    'render_mode="human" needs pygame: `pip install "gfsclik[render]"` '
                    "(or pygame>=2.5); rgb_array works without it"
                ) from e
            self._pygame = pygame
        pygame = self._pygame
        if self._window is None:
            pygame.init()
            pygame.display.init()
            self._window = pygame.display.set_mode((self.width, self.height))
            pygame.display.set_caption(caption)
            self._clock = pygame.time.Clock()
        surface = pygame.surfarray.make_surface(np.transpose(frame, (1, 0, 2)))
        self._window.blit(surface, (0, 0))
        pygame.event.pump()
        pygame.display.flip()
        self._clock.tick(self.render_fps)

    def close(self) -> None:
        """Closes the window, if open."""
        if self._window is not None and self._pygame is not None:
            self._pygame.display.quit()
            self._pygame.quit()
        self._window = None
        self._clock = None


def _stamp(radius: float) -> np.ndarray:
    """Integer offsets of a disk of ``radius`` pixels."""
    r = max(int(np.ceil(radius)), 0)
    d = np.arange(-r, r + 1)
    dx, dy = np.meshgrid(d, d)
    keep = dx * dx + dy * dy <= radius * radius + 0.25
    return np.column_stack((dx[keep], dy[keep]))


def _polyline(img: np.ndarray, points: np.ndarray, width: int, color: "tuple[int, int, int]") -> None:
    """Draws the polyline through ``points`` (pixel coordinates x, y), ``width`` pixels wide."""
    pts = np.asarray(points, dtype=np.float64)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        return
    if len(pts) == 1:
        samples = pts
    else:
        a, b = pts[:-1], pts[1:]
        lengths = np.hypot(*(b - a).T)
        counts = np.maximum(np.ceil(lengths / 0.5).astype(np.int64), 1)
        seg = np.repeat(np.arange(len(a)), counts)
        starts = np.cumsum(counts) - counts
        frac = (np.arange(counts.sum()) - np.repeat(starts, counts)) / np.repeat(counts, counts)
        samples = a[seg] + (b[seg] - a[seg]) * frac[:, None]
        samples = np.vstack((samples, pts[-1:]))
    centres = np.rint(samples).astype(np.int64)
    centres = np.unique(centres, axis=0)
    offsets = _stamp(0.5 * width if width > 1 else 0.0)
    pix = (centres[:, None, :] + offsets[None, :, :]).reshape(-1, 2)
    h, w = img.shape[:2]
    ok = (pix[:, 0] >= 0) & (pix[:, 0] < w) & (pix[:, 1] >= 0) & (pix[:, 1] < h)
    pix = pix[ok]
    img[pix[:, 1], pix[:, 0]] = color


def _disk(img: np.ndarray, centre: np.ndarray, radius: float, color: "tuple[int, int, int]") -> None:
    """Fills a disk of ``radius`` pixels at ``centre`` (x, y)."""
    cx, cy = float(centre[0]), float(centre[1])
    if not (np.isfinite(cx) and np.isfinite(cy)):
        return
    h, w = img.shape[:2]
    x0, x1 = max(int(cx - radius) - 1, 0), min(int(cx + radius) + 2, w)
    y0, y1 = max(int(cy - radius) - 1, 0), min(int(cy + radius) + 2, h)
    if x0 >= x1 or y0 >= y1:
        return
    ys, xs = np.mgrid[y0:y1, x0:x1]
    mask = (xs - cx) ** 2 + (ys - cy) ** 2 <= radius * radius
    img[y0:y1, x0:x1][mask] = color
