"""The learning-curve picture of one sweep point (an MLflow artifact): rewards per episode, the
mean over trials as a line and one standard deviation as a band.

Drawn with Pillow rather than matplotlib: a picture per point of a sweep of thousands of short
points must cost little (about 2 ms here, against 40-50 ms for a matplotlib figure, which would
be most of the driver's work per point). The thesis figures themselves come from pipelines/.
"""

from __future__ import annotations

import functools
import io

import numpy as np

WIDTH, HEIGHT = 420, 270
LEFT, RIGHT, TOP, BOTTOM = 58, 410, 30, 232  # the plot area, pixels
LINE, BAND, AXIS, TEXT = (31, 119, 180), (31, 119, 180, 64), (90, 90, 90), (30, 30, 30)


def _ticks(lo: float, hi: float, n: int) -> np.ndarray:
    """About ``n`` round tick values covering [lo, hi]."""
    if hi <= lo:
        return np.array([lo])
    raw = (hi - lo) / max(n - 1, 1)
    mag = 10 ** np.floor(np.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    return np.arange(np.ceil(lo / step) * step, hi + step * 1e-9, step)


@functools.cache
def _font():
    from PIL import ImageFont

    return ImageFont.load_default(11)


def learning_curve_png(episode: np.ndarray, mean: np.ndarray, sd: np.ndarray | None,
                       title: str) -> bytes:
    """PNG bytes (420 x 270) of ``mean`` +- ``sd`` against the 1-based episode number."""
    from PIL import Image, ImageDraw

    x = np.asarray(episode, dtype=float) + 1
    mean = np.asarray(mean, dtype=float)
    sd = np.zeros_like(mean) if sd is None else np.nan_to_num(np.asarray(sd, dtype=float))
    lo, hi = float(np.min(mean - sd)), float(np.max(mean + sd))
    pad = 0.05 * (hi - lo) if hi > lo else max(1.0, abs(hi) * 0.05)
    lo, hi = lo - pad, hi + pad
    x0, x1 = (x[0] - 0.5, x[0] + 0.5) if len(x) == 1 else (x[0], x[-1])

    def px(xs, ys):
        u = LEFT + (np.asarray(xs) - x0) / (x1 - x0) * (RIGHT - LEFT)
        v = BOTTOM - (np.asarray(ys) - lo) / (hi - lo) * (BOTTOM - TOP)
        return list(zip(u.tolist(), v.tolist(), strict=True))

    font = _font()
    img = Image.new("RGB", (WIDTH, HEIGHT), "white")
    band = Image.new("RGBA", (WIDTH, HEIGHT), (0, 0, 0, 0))
    if np.any(sd > 0):
        ImageDraw.Draw(band).polygon(px(x, mean + sd) + px(x[::-1], (mean - sd)[::-1]),
                                     fill=BAND)
    img.paste(band, (0, 0), band)
    draw = ImageDraw.Draw(img)
    draw.rectangle((LEFT, TOP, RIGHT, BOTTOM), outline=AXIS)
    for t in _ticks(lo, hi, 5):
        (_, v), = px([x0], [t])
        draw.line((LEFT - 4, v, LEFT, v), fill=AXIS)
        draw.text((LEFT - 6, v), f"{t:g}", fill=TEXT, font=font, anchor="rm")
    for t in _ticks(x0, x1, 6):
        if t == int(t):
            (u, _), = px([t], [lo])
            draw.line((u, BOTTOM, u, BOTTOM + 4), fill=AXIS)
            draw.text((u, BOTTOM + 6), f"{int(t)}", fill=TEXT, font=font, anchor="mt")
    if len(x) == 1:
        (u, v), = px(x, mean)
        draw.ellipse((u - 2, v - 2, u + 2, v + 2), fill=LINE)
    else:
        draw.line(px(x, mean), fill=LINE, width=2)
    draw.text((LEFT, TOP - 6), f"rewards per episode: {title}", fill=TEXT, font=font,
              anchor="lb")
    draw.text(((LEFT + RIGHT) / 2, HEIGHT - 4), "episode", fill=TEXT, font=font, anchor="mb")
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()
