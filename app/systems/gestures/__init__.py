"""RoboChatGest (dissertation Ch. 4): hand-gesture tokens, left/right pairing, FSM instruction decoder.

Modules: `tokens` (landmarks → token, pure), `handmodel` (synthetic landmarks), `landmarks`
(MediaPipe Hands, lazy), `classical` (skin/contour front end), `pairing`, `fsm` (decoder),
`instructions` (+ `instructions.toml`), `models` (registry), `stage` / `pipelines`, `cli`, `bench`.
Importing this package does not import mediapipe.
"""
