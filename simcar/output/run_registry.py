"""Every run a comparison can hold, in one table: its name, words, colour, how it is built (tracker,
actuator, compensator, the `[mpc]` and `[sensors]` choices it makes), its no-delay partner (the gap's end)
and where it is shown. `simcar compare` drives RUN_SPECS' compare runs in this order; every output that
shows runs (tables, Figs 11-12, the video, the demo, the MCAP scene, the sweep's report) reads its name,
label and colour here. A new row is one entry (and, for a new kind of compensator, its builder in
simcar.experiments.compare).
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RunSpec:
    """One run of a comparison (see the module docstring).

    tracker: "baseline" (the preview tracker of `[control]`), "retuned" (the tracker rule's retune for the
    delay), "mpc" (the delay-aware MPC at the rule's weights). actuator: "delayed", "ideal", "no_dead_time"
    (the EPS without the dead time). compensator: None or the kind compare builds ("learned", "learned_arx",
    "learned_paper", "learned_mpc", "model_based", "model_based_dead_time", "model_based_learned_actuator"),
    `adaptive` adding the online correction of its prediction. mpc_residual: the MPC with the learned actuator
    residual; mpc_adapting: the MPC refitting its models online, its estimator with a side-force state;
    reidentified: the MPC told what identify finds on the run's own plant; mpc_gains: eq. (5)'s gains the
    rule chose on top of the MPC. no_delay: the run whose figures are the gap's end (None: no gap)."""

    name: str
    label: str
    """What the run is, in words (table rows, legends, video labels); a plug-in's comes from the plug-in."""
    rgb: tuple[int, int, int]
    """Its colour, 0-255 RGB (matplotlib's tab10/tab20: the delayed baseline red, the learned compensator
    blue, a reference's ideal-actuator run the light shade of its colour)."""
    short: str = ""
    """The name in the sweep's narrow table (empty: not a sweep reference)."""
    tracker: str = "baseline"
    actuator: str = "delayed"
    compensator: str | None = None
    adaptive: bool = False
    mpc_residual: bool = False
    mpc_adapting: bool = False
    reidentified: bool = False
    mpc_gains: bool = False
    no_delay: str | None = "no_delay"
    figures: bool = False
    """Drawn in Figs 11-12 (every run is in the table)."""
    video: bool = False
    """One of `--video`'s side-by-side cars."""
    in_compare: bool = True
    """One of compare's own runs (the paper-faithful run is the demo's, the plug-ins the user's)."""


_SPECS = (
    RunSpec("no_delay", "no delay (baseline tracker, ideal actuator)", (127, 127, 127), actuator="ideal",
            no_delay=None, figures=True),
    RunSpec("eps_no_dead_time", "EPS without dead time (baseline tracker)", (199, 199, 199),
            actuator="no_dead_time", no_delay=None),
    RunSpec("baseline", "delayed baseline", (214, 39, 40), figures=True, video=True),
    RunSpec("retuned_no_delay", "tracker retuned for the delay, ideal actuator", (255, 187, 120), tracker="retuned",
            actuator="ideal", no_delay=None),
    RunSpec("retuned", "delayed, tracker retuned for the delay", (255, 127, 14), "retuned tracker", tracker="retuned",
            no_delay="retuned_no_delay", figures=True),
    RunSpec("learned", "delayed + learned compensator", (31, 119, 180), "learned", compensator="learned",
            figures=True, video=True),
    RunSpec("learned_adaptive", "delayed + learned compensator, adapting online", (57, 59, 121),
            compensator="learned", adaptive=True),
    RunSpec("learned_arx", "delayed + compensator on a linear ARX predictor", (23, 76, 120), compensator="learned_arx"),
    RunSpec("model_based_dead_time", "delayed + model-based compensator told the dead time", (152, 223, 138),
            compensator="model_based_dead_time"),
    RunSpec("model_based", "delayed + model-based compensator told the identified actuator", (44, 160, 44),
            "model-based", compensator="model_based", figures=True),
    RunSpec("model_based_learned_actuator", "delayed + model-based compensator with a learned actuator residual",
            (0, 100, 0), compensator="model_based_learned_actuator"),
    RunSpec("mpc_no_delay", "MPC, ideal actuator", (197, 176, 213), tracker="mpc", actuator="ideal", no_delay=None),
    RunSpec("mpc", "delayed, MPC told the identified actuator", (148, 103, 189), "MPC", tracker="mpc",
            no_delay="mpc_no_delay", figures=True, video=True),
    RunSpec("mpc_reidentified", "delayed, MPC re-identified on this plant", (99, 58, 138), tracker="mpc",
            reidentified=True, no_delay="mpc_no_delay"),
    RunSpec("mpc_adaptive", "delayed, MPC adapting its car and actuator model online", (123, 65, 115), tracker="mpc",
            mpc_adapting=True, no_delay="mpc_no_delay"),
    RunSpec("mpc_learned_actuator", "delayed, MPC with a learned actuator residual", (188, 189, 34), tracker="mpc",
            mpc_residual=True, no_delay="mpc_no_delay", figures=True),
    RunSpec("mpc_learned", "delayed, MPC + learned compensator", (23, 190, 207), "MPC + learned", tracker="mpc",
            compensator="learned_mpc", mpc_gains=True, no_delay="mpc_no_delay", figures=True),
    RunSpec("mpc_learned_adaptive", "delayed, MPC + learned compensator, adapting online", (107, 174, 214),
            tracker="mpc", compensator="learned_mpc", adaptive=True, mpc_gains=True, no_delay="mpc_no_delay"),
    RunSpec("mpc_adaptive_learned", "delayed, MPC adapting online + learned compensator, adapting online",
            (206, 109, 189), tracker="mpc", compensator="learned_mpc", adaptive=True, mpc_adapting=True,
            mpc_gains=True, no_delay="mpc_no_delay"),
    RunSpec("learned_paper", "delayed + learned, paper-faithful (swa, torque, vx)", (174, 199, 232),
            compensator="learned_paper", in_compare=False),
    RunSpec("plugin", "", (227, 119, 194), in_compare=False),
    RunSpec("tracker_plugin", "", (140, 86, 75), in_compare=False),
)
RUN_SPECS: dict[str, RunSpec] = {s.name: s for s in _SPECS}
"""Every run by name, in compare's order."""
