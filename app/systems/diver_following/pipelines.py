"""Pipelines `mdpm`, `follow` (detector param: best | a detect model id | mdpm), `follow-ddd` and
`follow-mdpm`.

`follow` runs the best measured diver detector (the `divers` pipeline's model, read from the cards:
`detector.py`); `follow-ddd` pins the dissertation's DDD (Ch. 4), the detector `follow` ran before
issue #17. Params as every named pipeline takes them, per stage name, e.g.
`{"detect": {"detector": "ddd", "mode": "multi"}, "servo": {"yaw_kp": 0.8, "lost_after": 27}}`.
"""

from __future__ import annotations

from app.pipeline.core import PipelineSpec, StageSpec


def _pinned(detector: str, name: str) -> PipelineSpec:
    """The `follow` pipeline with its detector pinned (`follow-<detector>`)."""
    return PipelineSpec(
        id=f"follow-{detector}",
        name=name,
        description=f"the `follow` pipeline with detector = {detector}",
        stages=[
            StageSpec(model="follow-detect", name="detect", params={"detector": detector}),
            StageSpec(model="follow-servo", name="servo"),
        ],
        stateful=True,
    )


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
        name="Diver following: best detector → BBox-reactive visual servo",
        description="stage `detect` (param detector: best = the `divers` pipeline's model, best validation "
        "score in the cards | a detect model id, e.g. ddd | mdpm) → stage `servo` (PID yaw / pitch / "
        "surge with lost-target handling; follows `diver` boxes only); per frame yaw, pitch, surge, "
        "state, detector",
        stages=[
            StageSpec(model="follow-detect", name="detect", params={"detector": "best"}),
            StageSpec(model="follow-servo", name="servo"),
        ],
        stateful=True,
    ),
    _pinned("ddd", "Diver following with DDD (the dissertation's deep diver detector)"),
    _pinned("mdpm", "Diver following with the MDPM tracker"),
]
