"""Keep third-party native log noise (TFLite, absl, glog, protobuf warnings of MediaPipe) off a
CLI's output, so `--json` results and our own error messages are all a user sees.

glog and TensorFlow honour environment variables read when their library loads; TFLite's
"Created TensorFlow Lite XNNPACK delegate" and absl's pre-init notice are written straight to
file descriptor 2, so :func:`native_stderr_silenced` points fd 2 at /dev/null for the duration
while Python's ``sys.stderr`` keeps writing to the real stderr. ``SEASCOPE_NATIVE_LOGS=1`` keeps
the native logs (for debugging MediaPipe itself).
"""

from __future__ import annotations

import os
import sys
import warnings
from contextlib import contextmanager

QUIET_ENV = {"GLOG_minloglevel": "2", "TF_CPP_MIN_LOG_LEVEL": "3", "ABSL_MIN_LOG_LEVEL": "2"}


def quiet_environment() -> None:
    """Set the log-level variables (before the native libraries load) and drop protobuf's deprecation warning."""
    for k, v in QUIET_ENV.items():
        os.environ.setdefault(k, v)
    warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype\(\) is deprecated")
    try:
        from absl import logging as absl_logging

        absl_logging.set_verbosity(absl_logging.ERROR)
    except ImportError:
        pass


@contextmanager
def native_stderr_silenced():
    """fd 2 → /dev/null inside the block; ``sys.stderr`` still reaches the terminal."""
    quiet_environment()
    if os.environ.get("SEASCOPE_NATIVE_LOGS", "") not in ("", "0"):
        yield
        return
    try:
        real_is_fd2 = sys.stderr is sys.__stderr__ and sys.__stderr__.fileno() == 2
    except (AttributeError, OSError, ValueError):  # stderr replaced (tests) or closed
        real_is_fd2 = False
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)
    old = sys.stderr
    if real_is_fd2:
        sys.stderr = os.fdopen(os.dup(saved), "w", buffering=1, encoding=old.encoding, errors="backslashreplace")
    try:
        yield
    finally:
        try:
            sys.stderr.flush()
        finally:
            if sys.stderr is not old:
                sys.stderr.close()
                sys.stderr = old
            os.dup2(saved, 2)
            os.close(saved)
