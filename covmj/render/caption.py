"""The caption band and the legend: text drawn into the frame from Pillow's font, glyph by glyph (MuJoCo's
own overlay text has one fixed font and no colour swatches)."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from covmj.render.layers import paint
from covmj.render.palette import RGB

_FONTS: dict[int, ImageFont.FreeTypeFont | ImageFont.ImageFont] = {}


def font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """Pillow's bundled font at ``size`` px (cached)."""
    if size not in _FONTS:
        _FONTS[size] = ImageFont.load_default(size=size)
    return _FONTS[size]


def _darken(strip: np.ndarray) -> np.ndarray:
    """A darkened copy of a strip of the frame (still see-through) to write on."""
    out = strip.astype(np.uint16)
    out *= 2
    out //= 7  # in place: a third of the time of the same arithmetic making new arrays
    return out.astype(np.uint8)


_LEGENDS: dict[tuple, np.ndarray] = {}
_LEGEND_PIXELS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _legend_pixels(legend: tuple[tuple[str, RGB], ...], width: int, size: int, pad: int) -> tuple[np.ndarray, ...]:
    """The legend sprite's drawn pixels: flat indices into its strip, colours (k, 3), opacities (k,); cached."""
    key = (legend, width, size, pad)
    if key not in _LEGEND_PIXELS:
        sprite = _legend_sprite(legend, width, size, pad)
        k = np.flatnonzero(sprite[..., 3])
        flat = sprite.reshape(-1, 4)
        _LEGEND_PIXELS[key] = (k, flat[k, :3].copy(), flat[k, 3].copy())
    return _LEGEND_PIXELS[key]


def _legend_sprite(legend: tuple[tuple[str, RGB], ...], width: int, size: int, pad: int) -> np.ndarray:
    """The legend line as an RGBA strip (drawn once per legend and frame size; cached)."""
    key = (legend, width, size, pad)
    if key not in _LEGENDS:
        sprite = Image.new("RGBA", (width, size + 2 * pad), (0, 0, 0, 0))
        draw = ImageDraw.Draw(sprite)
        x = pad
        for label, colour in legend:
            step = size + pad + int(draw.textlength(label, font=font(size))) + 2 * pad
            if x + step > width:
                break
            draw.rectangle((x, pad + 1, x + size - 2, pad + size - 1), fill=(*colour, 255))
            draw.text((x + size + pad, pad), label, fill=(230, 230, 230, 255), font=font(size))
            x += step
        _LEGENDS[key] = np.asarray(sprite)
    return _LEGENDS[key]


_GLYPHS: dict[tuple[str, int], tuple[np.ndarray, float]] = {}
_WORDS: dict[tuple[str, int], tuple[np.ndarray, float]] = {}


def _glyph(ch: str, size: int) -> tuple[np.ndarray, float]:
    """A character's coverage mask (size + size // 2, w) uint8 and its advance (px); cached."""
    key = (ch, size)
    if key not in _GLYPHS:
        f = font(size)
        advance = float(f.getlength(ch))
        image = Image.new("L", (int(math.ceil(advance)) + 2, size + size // 2), 0)
        ImageDraw.Draw(image).text((0, 0), ch, fill=255, font=f)
        _GLYPHS[key] = (np.asarray(image), advance)
    return _GLYPHS[key]


def _word(word: str, size: int) -> tuple[np.ndarray, float]:
    """A word's coverage mask, composed from its glyphs, and its advance (px); cached (numbers change, the
    words around them do not)."""
    key = (word, size)
    if key not in _WORDS:
        if len(_WORDS) > 4096:
            _WORDS.clear()
        glyphs = [_glyph(ch, size) for ch in word]
        advance = sum(g[1] for g in glyphs)
        mask = np.zeros((size + size // 2, int(math.ceil(advance)) + 2), dtype=np.uint8)
        x = 0.0
        for g, a in glyphs:
            x0 = int(round(x))
            np.maximum(mask[:, x0:x0 + g.shape[1]], g[:, :mask.shape[1] - x0], out=mask[:, x0:x0 + g.shape[1]])
            x += a
        _WORDS[key] = (mask, advance)
    return _WORDS[key]


def _write(strip: np.ndarray, text: str, x: float, y: int, size: int, colour: RGB) -> None:
    """Write ``text`` into ``strip`` (h, w, 3) in place at (x, y), word by word from the cache.

    Rendering a whole caption line with FreeType every frame costs more than the frame's other overlays;
    the words' masks are put side by side into one mask (words do not overlap: a space parts them), blended
    in once.
    """
    h, w = strip.shape[:2]
    gh = min(size + size // 2, h - y)
    if gh <= 0:
        return
    line = np.zeros((gh, w), dtype=np.uint8)
    space = _glyph(" ", size)[1]
    start, end = w, 0
    for k, word in enumerate(text.split(" ")):
        if k:
            x += space
        if not word:
            continue
        mask, advance = _word(word, size)
        x0 = int(round(x))
        gw = min(mask.shape[1], w - x0)
        if gw <= 0:
            break
        np.maximum(line[:, x0:x0 + gw], mask[:gh, :gw], out=line[:, x0:x0 + gw])
        start, end = min(start, x0), max(end, x0 + gw)
        x += advance
    if end <= start:
        return
    a = line[:, start:end, None].astype(np.uint16)
    box = strip[y:y + gh, start:end]
    out = box.astype(np.uint16)
    out *= 255 - a
    out += np.array(colour, dtype=np.uint16) * a
    out += 127
    out //= 255
    box[...] = out


def draw_caption(frame: np.ndarray, text: str, legend: Sequence[tuple[str, RGB]] = ()) -> np.ndarray:
    """Draw ``text`` in a dark band at the top of ``frame`` (h, w, 3) and ``legend`` swatches at the bottom.

    Changes ``frame`` in place and returns it.
    """
    h, w = frame.shape[:2]
    size = max(9, h // 30)
    pad = max(2, size // 4)
    height = size + 2 * pad
    frame[:height] = _darken(frame[:height])
    _write(frame[:height], text, pad, pad, size, (255, 255, 255))
    if legend:
        strip = _darken(frame[h - height:])
        k, colour, alpha = _legend_pixels(tuple(legend), w, size, pad)
        paint(strip.reshape(-1, 3), k, colour, alpha)
        frame[h - height:] = strip
    return frame


def caption(cast: Any, pb: Any) -> str:
    """The caption line: scenario and case (and the paper's kinematic physics, where it ran), simulated time,
    H / bound, collisions so far by kind."""
    s = cast.scenario
    row = pb.row
    ratio = pb.ratio()
    total = sum(pb.counts.values())
    kinds = ", ".join(f"{k} {v}" for k, v in sorted(pb.counts.items()))
    plant = " (kinematic)" if s.physics.plant == "kinematic" else ""
    return (f"{s.name}{f' case {s.case}' if s.case else ''}{plant}   t {row.t:6.2f} s   "
            f"H/bound {'n/a' if not math.isfinite(ratio) else f'{ratio:.3f}'}   "
            f"collisions {total}{f' ({kinds})' if kinds else ''}")
