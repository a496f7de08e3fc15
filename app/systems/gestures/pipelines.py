"""The `gestures` pipeline: recognizer → instruction decoder (stateful: one run per video/stream).

Params (per stage, as every named pipeline takes them):
`{"recognize": {"pairing": "diver", …}, "decode": {"consecutive": 3}}`; swap the recognizer for
the classical one with a pipeline of your own or `{"recognize": …}` on `robochatgest-classical`.
"""

from __future__ import annotations

from app.pipeline.core import PipelineSpec, StageSpec

PIPELINES = [
    PipelineSpec(
        id="gestures",
        name="RoboChatGest: hand-gesture tokens → instructions",
        description="MediaPipe hand landmarks → left/right gesture tokens (stage `recognize`) → FSM instruction "
        "decoder (stage `decode`, param `consecutive` = frames per transition, default 10)",
        stages=[
            StageSpec(model="robochatgest", name="recognize"),
            StageSpec(model="gesture-fsm", name="decode"),
        ],
        stateful=True,
    ),
    PipelineSpec(
        id="gestures-classical",
        name="RoboChatGest (classical front end) → instructions",
        description="skin-colour contours + templates (stage `recognize`) → FSM decoder (stage `decode`)",
        stages=[
            StageSpec(model="robochatgest-classical", name="recognize"),
            StageSpec(model="gesture-fsm", name="decode"),
        ],
        stateful=True,
    ),
]
