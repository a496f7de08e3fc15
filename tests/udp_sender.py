"""Send generated footage as H.264 in MPEG-TS over UDP: python udp_sender.py PORT SECONDS FPS."""

import sys
import time

import av
import numpy as np

port, seconds, fps = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
out = av.open(f"udp://127.0.0.1:{port}?pkt_size=1316", "w", format="mpegts")
st = out.add_stream("libx264", rate=int(fps))
st.width, st.height, st.pix_fmt = 320, 240, "yuv420p"
st.options = {"tune": "zerolatency", "preset": "ultrafast"}
st.codec_context.gop_size = int(fps)  # a keyframe every second: receivers can join any time
yy, xx = np.mgrid[0:240, 0:320]
t0 = time.monotonic()
i = 0
while time.monotonic() - t0 < seconds:
    img = np.zeros((240, 320, 3), np.uint8)
    img[..., 1] = (120 + 60 * np.sin(xx / 9.0 + i / 5.0)).astype(np.uint8)
    img[..., 2] = (150 + 50 * np.cos(yy / 7.0)).astype(np.uint8)
    img[-32:] = (10 * i) % 250
    for p in st.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
        out.mux(p)
    i += 1
    time.sleep(max(0.0, t0 + i / fps - time.monotonic()))
for p in st.encode():
    out.mux(p)
out.close()
