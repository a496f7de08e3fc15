"""Diver following (dissertation Ch. 2): the MDPM tracker, the deep diver detector (DDD) and the
BBox-reactive visual servo.

- `mdpm.py` — Mixed-Domain Periodic Motion tracker (pure numpy);
- `ddd.py` — CNN diver/robot detector: the `ddd` decoder `OnnxModel` calls for `app/models/ddd/card.json`
  (region proposals for the multi-object mode; boxes as `app.core.values.Boxes`);
- `detector.py` — which detector following runs: `best` (the `divers` pipeline's model, from the
  cards) or a pinned id such as `ddd`;
- `servo.py` — per-axis PID visual servo with confidence / lost-target handling;
- `stage.py` — pipeline stage types `mdpm`, `follow-detect`, `follow-servo`;
- `pipelines.py` — pipelines `mdpm`, `follow`, `follow-ddd`, `follow-mdpm`;
- `bench.py` — `seascope bench follow --json` (synthetic evaluation);
- `timeline.py` — servo-command timeline lanes.
"""
