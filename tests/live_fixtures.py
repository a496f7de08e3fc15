"""Real local live sources for stream tests: an MJPEG HTTP server and an H.264/MPEG-TS UDP sender."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import cv2
import numpy as np
from conftest import underwater_image

SENDER = Path(__file__).with_name("udp_sender.py")


def band_frame(i: int, w: int = 320, h: int = 240) -> np.ndarray:
    """Frame i: textured scene with a bottom band of brightness (10·i) mod 250."""
    img = underwater_image(w, h, seed=i % 7)
    img[-32:] = (10 * i) % 250
    return img


class MjpegServer:
    """multipart/x-mixed-replace JPEG stream on 127.0.0.1:port at `fps`; stop() kills connections."""

    def __init__(self, port: int = 0, fps: float = 15.0) -> None:
        self.fps = fps
        self.port = port
        self._stop = threading.Event()
        self.httpd: ThreadingHTTPServer | None = None

    def start(self) -> MjpegServer:
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *a):  # quiet
                pass

            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                i = 0
                try:
                    while not outer._stop.is_set():
                        ok, buf = cv2.imencode(".jpg", cv2.cvtColor(band_frame(i), cv2.COLOR_RGB2BGR))
                        data = buf.tobytes()
                        self.wfile.write(
                            b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                            + str(len(data)).encode()
                            + b"\r\n\r\n"
                            + data
                            + b"\r\n"
                        )
                        self.wfile.flush()
                        i += 1
                        time.sleep(1.0 / outer.fps)
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self._stop.clear()
        self.httpd = ThreadingHTTPServer(("127.0.0.1", self.port), Handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()
        return self

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/stream.mjpg"

    def stop(self) -> None:
        self._stop.set()
        if self.httpd is not None:
            self.httpd.shutdown()
            self.httpd.server_close()


def start_udp_sender(port: int, seconds: float = 60.0, fps: float = 15.0) -> subprocess.Popen:
    """A separate process encoding H.264 into MPEG-TS over UDP (as BlueOS/ArduSub ROVs do)."""
    return subprocess.Popen(
        [sys.executable, str(SENDER), str(port), str(seconds), str(fps)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
