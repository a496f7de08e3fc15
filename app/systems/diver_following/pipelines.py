"""Pipelines `mdpm`, `follow` (detector param: ddd | mdpm) and `follow-mdpm`.

Params as every named pipeline takes them, per stage name, e.g.
`{"detect": {"detector": "mdpm", "delta": 60}, "servo": {"yaw_kp": 0.8, "lost_after": 27}}`.
"""

from __future__ import annotations

from app.pipeline.core import PipelineSpec, StageSpec

PIPELINES = [
    PipelineSpec(
        id="mdpm",
        name="MDPM diver tracker (flipper periodic motion)",
        description="Mixed-Domain Periodic Motion tracker: HMM-pruned trajectories over 30×30 windows, FFT "
                    "validation in the 1–2 Hz band (per frame: detected, box, score, trajectory, spectrum)",
        stages=[StageSpec(model="mdpm", name="mdpm")],
        stateful=True,
    ),
    PipelineSpec(
        id="follow",
        name="Diver following: detector → BBox-reactive visual servo",
        description="stage `detect` (param detector: ddd | mdpm) → stage `servo` (PID yaw / pitch / surge with "
                    "lost-target handling); per frame yaw, pitch, surge, state",
        stages=[StageSpec(model="follow-detect", name="detect", params={"detector": "ddd"}),
                StageSpec(model="follow-servo", name="servo")],
        stateful=True,
    ),
    PipelineSpec(
        id="follow-mdpm",
        name="Diver following with the MDPM tracker",
        description="the `follow` pipeline with detector = mdpm",
        stages=[StageSpec(model="follow-detect", name="detect", params={"detector": "mdpm"}),
                StageSpec(model="follow-servo", name="servo")],
        stateful=True,
    ),
]
