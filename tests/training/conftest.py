"""Training tests need the `train` extra (torch, onnx); CI installs only runtime + dev: skip cleanly."""

import importlib.util

collect_ignore_glob = [] if importlib.util.find_spec("torch") is not None else ["test_*.py"]
