"""The learning-curve picture of one sweep point (an MLflow artifact): rewards per episode, the
mean over trials as a line and one standard deviation as a band.

Drawn with Pillow rather than matplotlib: a picture per point of a sweep of thousands of short
points must cost little (about 3 ms of CPU here, against 40-50 ms for a matplotlib figure and
about 10 ms for the same picture as an RGB PNG, whose encoding dominated). It is drawn straight
into a palette image: white, the three inks, the band as the colour the line's blue at alpha
64/255 makes over white, and a ramp of text shades; text (all of it on white, outside the plot
area) is rasterised antialiased into a mask whose levels pick the ramp's entries. The thesis
figures themselves come from pipelines/.
"""

from __future__ import annotations

import functools
import io

import numpy as np

WIDTH, HEIGHT = 420, 270
LEFT, RIGHT, TOP, BOTTOM = 58, 410, 30, 232  # the plot area, pixels
WHITE, LINE, AXIS, TEXT = (255, 255, 255), (31, 119, 180), (90, 90, 90), (30, 30, 30)
BAND = tuple(round(c + (255 - c) * (1 - 64 / 255)) for c in LINE)  # LINE at alpha 64/255 on white
SHADES = 16  # text antialiasing levels: palette entries SHADE0 + 1 (faintest) .. SHADE0 + SHADES
I_WHITE, I_LINE, I_BAND, I_AXIS = 0, 1, 2, 3
SHADE0 = I_AXIS  # the shades follow the inks


def _palette() -> list[int]:
    colours = [WHITE, LINE, BAND, AXIS]
    colours += [tuple(round(w + (t - w) * k / SHADES) for w, t in zip(WHITE, TEXT, strict=True))
                for k in range(1, SHADES + 1)]
    return [c for rgb in colours for c in rgb]


PALETTE = _palette()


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
    img = Image.new("P", (WIDTH, HEIGHT), I_WHITE)
    img.putpalette(PALETTE)
    text = Image.new("L", (WIDTH, HEIGHT), 0)  # coverage of the text, 0..255
    draw, write = ImageDraw.Draw(img), ImageDraw.Draw(text)
    if np.any(sd > 0):
        draw.polygon(px(x, mean + sd) + px(x[::-1], (mean - sd)[::-1]), fill=I_BAND)
    draw.rectangle((LEFT, TOP, RIGHT, BOTTOM), outline=I_AXIS)
    for t in _ticks(lo, hi, 5):
        (_, v), = px([x0], [t])
        draw.line((LEFT - 4, v, LEFT, v), fill=I_AXIS)
        write.text((LEFT - 6, v), f"{t:g}", fill=255, font=font, anchor="rm")
    for t in _ticks(x0, x1, 6):
        if t == int(t):
            (u, _), = px([t], [lo])
            draw.line((u, BOTTOM, u, BOTTOM + 4), fill=I_AXIS)
            write.text((u, BOTTOM + 6), f"{int(t)}", fill=255, font=font, anchor="mt")
    if len(x) == 1:
        (u, v), = px(x, mean)
        draw.ellipse((u - 2, v - 2, u + 2, v + 2), fill=I_LINE)
    else:
        draw.line(px(x, mean), fill=I_LINE, width=2)
    write.text((LEFT, TOP - 6), f"rewards per episode: {title}", fill=255, font=font,
               anchor="lb")
    write.text(((LEFT + RIGHT) / 2, HEIGHT - 4), "episode", fill=255, font=font, anchor="mb")
    pixels, cover = np.array(img), np.asarray(text)
    inked = cover > 0
    pixels[inked] = SHADE0 + (cover[inked].astype(np.int32) * SHADES + 254) // 255
    out = Image.fromarray(pixels, "P")
    out.putpalette(PALETTE)
    buf = io.BytesIO()
    out.save(buf, format="PNG", compress_level=3)
    return buf.getvalue()
