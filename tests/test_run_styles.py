"""One name and one colour per comparison run: every run has both, no two runs share a colour, and
the video paints a comparison run in its own colour whatever its position."""
from simcar.experiments.compare import PLUGINS, RUNS
from simcar.logs import read_log, write_log
from simcar.render.replay import _load_runs
from simcar.output.run_styles import PALETTE_RGB, RUN_LABELS, RUN_RGB, run_rgb

from test_render import synthetic_log


def test_every_run_has_a_name_and_its_own_colour():
    names = (*RUNS, "learned_paper")
    assert set(names) <= set(RUN_LABELS)
    assert set(names) | set(PLUGINS) <= set(RUN_RGB)
    assert len(set(RUN_RGB.values())) == len(RUN_RGB)
    assert run_rgb("a user's log", 1) == PALETTE_RGB[1]


def test_the_video_paints_a_comparison_run_in_its_colour_in_any_order(tmp_path):
    paths = {}
    for run in ("baseline", "learned"):
        log = read_log(synthetic_log(tmp_path / f"raw_{run}.parquet"))
        paths[run] = write_log(tmp_path / f"{run}.parquet", log.columns, {**log.meta, "compare_run": run})
    for order in (("baseline", "learned"), ("learned", "baseline")):
        _, runs = _load_runs([paths[r] for r in order], None, [])
        assert [r.rgb for r in runs] == [RUN_RGB[r] for r in order]
    assert RUN_RGB["baseline"][0] > 200 and RUN_RGB["learned"][2] > 150   # red and blue, as the README says
