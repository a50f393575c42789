"""Writes videos/dlc_compare_strip.png, the README's picture: three frames of
videos/dlc_compare.mp4 (baseline, learned compensator and MPC side by side, at 6, 10 and 14 s, i.e.
through the double lane change) stacked.
Run: `.venv/bin/python tools/make_strip.py` after re-rendering the video."""
import subprocess
from pathlib import Path

import imageio_ffmpeg

ROOT = Path(__file__).resolve().parent.parent
VIDEO, STRIP = ROOT / "videos" / "dlc_compare.mp4", ROOT / "videos" / "dlc_compare_strip.png"
FPS, TIMES_S = 20, (6.0, 10.0, 14.0)


def main() -> None:
    pick = "+".join(f"eq(n\\,{int(t * FPS)})" for t in TIMES_S)
    tmp = STRIP.with_suffix(".tmp.png")
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-y", "-i", str(VIDEO), "-vf",
                    f"select='{pick}',scale=1800:-1,tile=1x{len(TIMES_S)}", "-frames:v", "1", str(tmp)], check=True)
    tmp.replace(STRIP)
    print(f"wrote {STRIP}")


if __name__ == "__main__":
    main()
