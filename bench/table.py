"""The table `make bench` prints."""
from __future__ import annotations

from typing import Any

from common import COLLECT_RATIO_TARGET, RATIO_TARGET, RTF_TARGET, SECTIONS


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:.4g}{unit}"
    return f"{v}{unit}"


def table(results: dict[str, Any]) -> str:
    rows: list[tuple[str, str, str]] = []
    s = results.get("simulation", {})
    if "simulate_rtf" in s:
        rows += [("simulation", f"simulate({s['track']}) real-time factor, 1 core", _fmt(s["simulate_rtf"], "x")),
                 ("", "bare stepSimulation real-time factor (steps only)", _fmt(s["bare_rtf"], "x")),
                 ("", "bare, with connect/world/car set-up", _fmt(s["bare_rtf_with_setup"], "x")),
                 ("", f"simulate / bare wall time (target <= {RATIO_TARGET})",
                  f"{_fmt(s['ratio_to_bare'])} ({_fmt(s['meets_ratio_target'])})"),
                 ("", "control loop / bare stepping (set-up excluded)", _fmt(s["loop_ratio_to_bare"])),
                 ("", "simulate / bare CPU time (less sensitive to load)", _fmt(s["cpu_ratio_to_bare"])),
                 ("", f"RTF >= {RTF_TARGET:.0f}x", _fmt(s["meets_rtf_target"])),
                 ("", "Python per control tick", _fmt(s["python_us_per_tick"], " us")),
                 ("", "simulate / its own stepSimulation calls", _fmt(s["ratio_to_own_stepping"])),
                 ("", "Python per control tick, measured outside stepping", _fmt(s["python_us_per_tick_measured"], " us"))]
        if "previous_default_rtf" in s:
            rows.append(("", "real-time factor at the previous default (240 Hz, one Bullet step), same run",
                         f"{_fmt(s['previous_default_rtf'], 'x')} (now {_fmt(s['speedup_vs_previous_default'], 'x')} faster)"))
        cli = s.get("cli", {})
        if "wall_s" in cli:
            rows.append(("", "`simcar drive --track dlc` wall (process start incl.)", _fmt(cli["wall_s"], " s")))
    pl = results.get("plant", {})
    if "full_over_contact" in pl:
        for name in ("contact", "fiala+dead_time", "fiala+eps"):
            r = pl[name]
            rows.append(("plant" if name == "contact" else "", f"DLC, {name}: real-time factor, 1 core; / bare stepping",
                         f"{_fmt(r['real_time_factor'], 'x')}; {_fmt(r['ratio_to_bare_stepping'])}"))
        tg, full = pl["targets"], pl["fiala+eps"]
        if "api_floor_ratio_to_bare_stepping" in full:
            rows.append(("", f"full plant per physics step; its PyBullet calls alone (the floor) / bare stepping "
                             f"(target <= {tg.get('full_over_bare_issue_27', 1.6)})",
                         f"{_fmt(full['us_per_physics_step'], ' us')}; {_fmt(full['api_floor_us_per_physics_step'], ' us')}"
                         f" / {_fmt(full['api_floor_ratio_to_bare_stepping'])}"))
        rows.append(("", f"full plant wall / contact car (target <= {tg['full_over_contact']}; "
                         f"full plant RTF target >= {tg['real_time_factor_full']:.0f}x)", _fmt(pl["full_over_contact"])))
        rows.append(("", "full plant's time: " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in
                                                          pl["full_plant_time_shares"].items()), ""))
    c = results.get("collect", {})
    if "throughput_ratio" in c:
        rows += [("collect", "--workers 1", f"{_fmt(c['workers_1']['samples_per_s'])} samples/s, "
                                            f"{_fmt(c['workers_1']['runs_per_s'])} runs/s"),
                 ("", "--workers 2", f"{_fmt(c['workers_2']['samples_per_s'])} samples/s, "
                                     f"{_fmt(c['workers_2']['runs_per_s'])} runs/s"),
                 ("", f"ratio (target >= {COLLECT_RATIO_TARGET})",
                  f"{_fmt(c['throughput_ratio'])} ({_fmt(c['meets_target'])})")]
    t = results.get("training", {})
    if "vectorised_s" in t:
        rows += [("training", f"{t.get('members')}-member ensemble, {t.get('fixed_epochs')} epochs, vectorised",
                  _fmt(t["vectorised_s"], " s")),
                 ("", "looped over members", _fmt(t["loop_s"], " s")),
                 ("", "loop / vectorised", _fmt(t.get("loop_over_vectorised"), "x")),
                 ("", f"default `simcar train` (batch {t.get('batch_size')}, lr {t.get('lr')}, "
                      f"{t.get('default_epochs_run')} epochs; target <= 10 s)", _fmt(t.get("default_train_s"), " s")),
                 ("", "samples x epochs per second", _fmt(t.get("samples_epochs_per_s"))),
                 ("", "held-out CC / CE", f"{_fmt(t.get('heldout_cc'))} / {_fmt(t.get('heldout_ce'))}")]
    pr = results.get("predictor", {})
    if "numpy_median_us" in pr:
        rows += [("predictor", "NumPy per tick with the spread (median, target <= 10 us)",
                  _fmt(pr["numpy_median_us"], " us")),
                 ("", "NumPy per tick without the spread", _fmt(pr.get("numpy_no_spread_median_us"), " us")),
                 ("", "torch per tick (median)", _fmt(pr["torch_median_us"], " us")),
                 ("", "torch / NumPy", _fmt(pr.get("torch_over_numpy"), "x"))]
    mp = results.get("mpc", {})
    if "median_us" in mp:
        rows += [("mpc", "per tick on the DLC (median, target <= 2000 us)", _fmt(mp["median_us"], " us")),
                 ("", "per tick, 99th percentile", _fmt(mp["p99_us"], " us"))]
    r = results.get("rendering", {})
    if "tiny_fps_1280x720" in r:
        rows += [("rendering", "EGL fps, 1280x720", _fmt(r.get("egl_fps_1280x720"))),
                 ("", "TinyRenderer fps, 1280x720", _fmt(r.get("tiny_fps_1280x720")))]
        if "dlc_compare_seconds" in r:
            rows.append(("", "DLC comparison video (2 panels, 24 s)", _fmt(r["dlc_compare_seconds"], " s")))
    for section in ("sweep", "world"):
        sw = results.get(section, {})
        rows += [(section if i == 0 else "", k, _fmt(v)) for i, (k, v) in enumerate(
            (k, v) for k, v in sw.items() if k.endswith(("_s", "_per_s", "speedup")) or k.startswith("ray_over"))]
    d = results.get("demo", {})
    if "stages_s" in d:
        for i, (stage, sec) in enumerate(d["stages_s"].items()):
            rows.append(("demo" if i == 0 else "", stage, _fmt(float(sec), " s")))
        rows.append(("", "total" + (" (--fast)" if d.get("fast") else ""), _fmt(float(d["total_s"]), " s")))
    for name in SECTIONS:
        sec = results.get(name, {})
        if "skipped" in sec or "error" in sec:
            rows.append((name, "skipped" if "skipped" in sec else "ERROR", sec.get("skipped") or sec.get("error")))
    w = [max(len(r[i]) for r in rows) for i in range(2)] if rows else [0, 0]
    return "\n".join(f"{a:<{w[0]}}  {b:<{w[1]}}  {c}" for a, b, c in rows)
