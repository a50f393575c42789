"""What the video draws over and under the 3D panels: the heads-up display
(label, time, speed, steering-wheel angle command and measurement, lateral
error) and the strip chart of lateral error over time with a moving cursor.

Text is drawn with Pillow in matplotlib's bundled DejaVu Sans Mono; the
strip chart is drawn once with matplotlib and only its cursor is drawn per
frame, so both cost about a millisecond a frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image, ImageDraw, ImageFont

FONT_DIR = Path(matplotlib.get_data_path()) / "fonts" / "ttf"
HUD_SHADE = 0.35
"""Brightness left of the picture behind the HUD text."""
CHART_BG = (0.09, 0.09, 0.11)
CURSOR_RGB = (255, 255, 255)
TEXT_RGB = (235, 235, 235)


@dataclass
class HudCar:
    """One car's line in a HUD; angles in rad, speed in m/s."""

    label: str
    rgb: tuple[int, int, int]
    speed_m_s: float
    swa_cmd_rad: float
    swa_rad: float
    lateral_error_m: float
    note: str = ""


COMPACT_BELOW_PX = 360
"""Panels lower than this get the compact HUD (four short lines), so it covers a small corner."""
COMPACT_LABEL_CHARS = 16


def chart_height_px(panel_height_px: int) -> int:
    """Height of the strip chart under panels of the given height (even, at least 48 px)."""
    return max(48, 2 * round(panel_height_px * 0.125))


class Hud:
    """Draws the HUD box into the top-left corner of a panel."""

    def __init__(self, panel_height_px: int) -> None:
        scale = panel_height_px / 720
        self.size_px = max(9, round(21 * scale))
        self.font = ImageFont.truetype(str(FONT_DIR / "DejaVuSansMono.ttf"), self.size_px)
        self.bold = ImageFont.truetype(str(FONT_DIR / "DejaVuSansMono-Bold.ttf"), self.size_px)
        self.margin_px = max(4, round(14 * scale))
        self.line_px = round(self.size_px * 1.3)
        self.compact = panel_height_px < COMPACT_BELOW_PX

    def _lines(self, t_s: float, cars: list[HudCar]) -> list[list[tuple[str, tuple[int, int, int], bool]]]:
        """Lines of (text, rgb, bold) pieces: one car gets a block of named values, several get a line each."""
        grey = TEXT_RGB
        time_line = [(f"t        {t_s:6.2f} s", grey, False)]
        if len(cars) == 1 and self.compact:   # small panels: four short lines, the label cut to fit
            c = cars[0]
            return [[((c.note or c.label)[:COMPACT_LABEL_CHARS], c.rgb, True)],
                    [(f"{t_s:5.1f} s {c.speed_m_s * 3.6:4.0f} km/h", grey, False)],
                    [(f"swa {math.degrees(c.swa_cmd_rad):+4.0f}/{math.degrees(c.swa_rad):+4.0f} deg", grey, False)],
                    [(f"e {c.lateral_error_m:+6.3f} m", grey, False)]]
        if len(cars) == 1:
            c = cars[0]
            return [[(c.label + (f"  ({c.note})" if c.note else ""), c.rgb, True)], time_line,
                    [(f"speed    {c.speed_m_s * 3.6:6.1f} km/h", grey, False)],
                    [(f"swa cmd  {math.degrees(c.swa_cmd_rad):+6.1f} deg", grey, False)],
                    [(f"swa meas {math.degrees(c.swa_rad):+6.1f} deg", grey, False)],
                    [(f"lat err  {c.lateral_error_m:+6.3f} m", grey, False)]]
        width = max(len(c.label) for c in cars)
        lines = [time_line]
        for c in cars:
            values = (f" {c.speed_m_s * 3.6:5.1f} km/h  swa {math.degrees(c.swa_cmd_rad):+6.1f}"
                      f" {math.degrees(c.swa_rad):+6.1f} deg  e {c.lateral_error_m:+6.3f} m"
                      + (f"  ({c.note})" if c.note else ""))
            lines.append([(c.label.ljust(width), c.rgb, True), (values, grey, False)])
        return lines

    def draw(self, panel: np.ndarray, t_s: float, cars: list[HudCar]) -> None:
        """Draw time and each car's signals into `panel` ((H, W, 3) uint8, modified in place)."""
        lines = self._lines(t_s, cars)
        pad = self.margin_px // 2
        width = max(sum((self.bold if bold else self.font).getlength(text) for text, _, bold in line)
                    for line in lines)
        x0 = y0 = self.margin_px
        x1 = min(panel.shape[1], x0 + int(math.ceil(width)) + 2 * pad)
        y1 = min(panel.shape[0], y0 + len(lines) * self.line_px + 2 * pad)
        region = panel[y0:y1, x0:x1]
        box = Image.fromarray((region * HUD_SHADE).astype(np.uint8))
        draw = ImageDraw.Draw(box)
        for k, line in enumerate(lines):
            x = pad
            for text, rgb, bold in line:
                font = self.bold if bold else self.font
                draw.text((x, pad + k * self.line_px), text, fill=rgb, font=font)
                x += font.getlength(text)
        region[...] = np.asarray(box)


class StripChart:
    """Lateral error of every run over time, drawn once; `draw` adds the cursor at time t."""

    def __init__(self, width_px: int, height_px: int, t_end_s: float,
                 series: list[tuple[np.ndarray, np.ndarray, tuple[int, int, int], str, bool]]) -> None:
        """`series`: (t_s, lateral_error_m, rgb, label, dashed) per run."""
        fig = Figure(figsize=(width_px / 100, height_px / 100), dpi=100, facecolor=CHART_BG, layout="constrained")
        fig.get_layout_engine().set(w_pad=2 / 72, h_pad=2 / 72)
        FigureCanvasAgg(fig)
        font_pt = float(np.clip(height_px / 180 * 10, 5, 12))
        ax = fig.add_subplot()
        ax.set_facecolor(CHART_BG)
        peak = max([float(np.nanmax(np.abs(e))) for _, e, *_ in series if len(e)] + [0.05])
        for t, e, rgb, label, dashed in series:
            ax.plot(t, e, color=np.array(rgb) / 255, lw=max(0.8, font_pt / 7), ls="--" if dashed else "-",
                    label=label)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.set_xlim(0.0, max(t_end_s, 1e-3))
        ax.set_ylim(-1.15 * peak, 1.15 * peak)
        ax.grid(color="0.3", lw=0.5)
        ax.tick_params(colors="0.8", labelsize=font_pt, length=2, pad=1)
        for side in ax.spines.values():
            side.set_color("0.45")
        ax.set_ylabel("lat. err [m]", color="0.8", fontsize=font_pt, labelpad=1)
        ax.set_xlabel("time [s]", color="0.8", fontsize=font_pt, labelpad=1)
        ax.legend(loc="upper right", fontsize=font_pt, ncol=len(series), frameon=False, labelcolor="0.9",
                  borderaxespad=0.1, handlelength=1.5)
        fig.canvas.draw()
        self.image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        assert self.image.shape[:2] == (height_px, width_px), self.image.shape
        (x0, y0), (x1, y1) = ax.transData.transform([(0.0, -peak), (max(t_end_s, 1e-3), peak)])
        self._x = (x0, (x1 - x0) / max(t_end_s, 1e-3))      # column = x0 + slope * t
        self._y = (height_px - y0, -(y1 - y0) / (2 * peak), peak)   # row = r0 + slope * (e + peak)
        box = ax.get_window_extent()
        self._rows = slice(int(height_px - box.y1) + 1, int(height_px - box.y0))
        self._dot_px = max(2, height_px // 60)

    def draw(self, out: np.ndarray, t_s: float, values: list[tuple[float, tuple[int, int, int]]]) -> None:
        """Copy the chart into `out` and draw the cursor at `t_s` with a dot per (lateral error, rgb)."""
        np.copyto(out, self.image)
        col = int(round(self._x[0] + self._x[1] * t_s))
        col = min(max(col, 1), out.shape[1] - 2)
        out[self._rows, col - 1:col + 1] = CURSOR_RGB
        r0, slope, peak = self._y
        d = self._dot_px
        for e, rgb in values:
            if not math.isfinite(e):
                continue
            row = int(round(r0 + slope * (float(np.clip(e, -peak, peak)) + peak)))
            out[max(row - d, 0):row + d + 1, max(col - d, 0):col + d + 1] = rgb
