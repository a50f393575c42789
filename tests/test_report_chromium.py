"""The HTML report in headless Chromium: the page loads, every figure decodes, the inline video plays
for as long as the log lasts. Skips where Chromium is absent (Debian package chromium)."""
import json
import re
import shutil
import subprocess

import pytest

from simcar.cli import main
from simcar.experiments.compare import markdown_table
from simcar.experiments.report import write_report
from simcar.logs import read_log

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

PROBE = """<!doctype html><html><body><pre id="result">pending</pre>
<iframe id="r" src="report.html" width="1200" height="800"></iframe>
<script>
document.getElementById("r").addEventListener("load", () => {
  const doc = document.getElementById("r").contentDocument;
  const imgs = [...doc.images].map(i => ({ok: i.complete && i.naturalWidth > 0, w: i.naturalWidth}));
  const v = doc.querySelector("video");
  const report = d => { document.getElementById("result").textContent = JSON.stringify(
    {title: doc.title, tables: doc.querySelectorAll("table").length, imgs: imgs, video: d}); };
  if (!v) { report(null); return; }
  if (v.readyState >= 1) { report({duration: v.duration, w: v.videoWidth, controls: v.controls}); return; }
  v.addEventListener("loadedmetadata", () => report({duration: v.duration, w: v.videoWidth, controls: v.controls}));
  v.addEventListener("error", () => report({error: v.error && v.error.code}));
});
</script></body></html>"""


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian package chromium)")
def test_report_renders_in_headless_chromium_with_figures_and_a_video_as_long_as_the_log(tmp_path):
    cmp = tmp_path / "compare"
    assert main(["compare", "--track", "dlc", "--out", str(cmp), "--json"]) == 0
    fps = 10
    assert main(["render", str(cmp / "baseline.parquet"), "-o", str(tmp_path / "run.mp4"), "--size", "320x180",
                 "--fps", str(fps)]) == 0
    summary = json.loads((cmp / "compare.json").read_text())
    md = "\n".join(["# report", "", markdown_table(summary["median"], "dlc", summary["scenario"]["seeds"]), "![Fig 11](compare/fig11_path.png)", "",
                    "![Fig 12](compare/fig12_steering.png)", "", "![video](run.mp4)", ""])
    _, html_path = write_report(tmp_path, md, "test report")
    assert "<video controls" in html_path.read_text()
    (tmp_path / "probe.html").write_text(PROBE)
    proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--allow-file-access-from-files",
                           "--autoplay-policy=no-user-gesture-required", "--virtual-time-budget=15000",
                           "--dump-dom", (tmp_path / "probe.html").as_uri()],
                          capture_output=True, text=True, timeout=120)
    m = re.search(r'<pre id="result">(.*?)</pre>', proc.stdout, re.S)
    assert m, proc.stderr[-2000:]
    result = json.loads(m.group(1).replace("&quot;", '"'))
    assert result["title"] == "test report" and result["tables"] == 1
    assert len(result["imgs"]) == 2 and all(i["ok"] and i["w"] > 100 for i in result["imgs"])
    video = result["video"]
    assert video and "error" not in video, video
    log_s = float(read_log(cmp / "baseline.parquet")["t"][-1])
    assert video["controls"] and video["w"] == 320
    assert abs(video["duration"] - log_s) <= 1.5 / fps, (video["duration"], log_s)
