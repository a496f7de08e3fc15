"""Relative-pose drawing (pure; tested without a browser): ReId colours per leader person, 3D
skeleton bones, each view's 2D skeletons in the colour of the leader person they were associated
with (`L<id>`, grey `?` = not associated), the ReId table and the refined correspondences."""

from __future__ import annotations

from typing import TypedDict

import numpy as np

PALETTE = np.array(
    [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
    ],
    np.uint8,
)


def person_color(i: int) -> tuple[int, int, int]:
    """The colour of leader person `i` (the same in 3D, on the images and in the ReId table)."""
    r, g, b = (int(v) for v in PALETTE[i % len(PALETTE)])
    return r, g, b


def skeleton_segments(points_3d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bones of every person whose two joints are reconstructed: `(S, 2, 3)` float32 and `(S, 2, 3)` uint8 colours."""
    from app.systems.relative_pose.keypoints import OPENPOSE_PAIRS

    segs, cols = [], []
    for i, person in enumerate(np.asarray(points_3d, float)):
        for a, b in OPENPOSE_PAIRS:
            if np.all(np.isfinite(person[a])) and np.all(np.isfinite(person[b])):
                segs.append([person[a], person[b]])
                cols.append([person_color(i)] * 2)
    if not segs:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8)
    return np.asarray(segs, np.float32), np.asarray(cols, np.uint8)


UNMATCHED = (150, 150, 150)


def annotate_view(img: np.ndarray, kps: np.ndarray, ids: list[int | None], thickness: int = 2) -> np.ndarray:
    """Copy of `img` with each person's 2D skeleton drawn in the colour of its associated leader
    person (`ids[i]`; None = not associated, grey) and labelled `L<id>` — the association made visible
    across views."""
    import cv2

    from app.systems.relative_pose.keypoints import OPENPOSE_PAIRS, valid_mask

    out = np.ascontiguousarray(img).copy()
    for kp, pid in zip(np.asarray(kps, float), ids):
        col = UNMATCHED if pid is None else person_color(int(pid))
        ok = valid_mask(kp)
        for a, b in OPENPOSE_PAIRS:
            if ok[a] and ok[b]:
                cv2.line(
                    out,
                    tuple(int(round(v)) for v in kp[a]),
                    tuple(int(round(v)) for v in kp[b]),
                    col,
                    thickness,
                    cv2.LINE_AA,
                )
        if ok.any():
            x, y = kp[ok].min(0)
            cv2.putText(
                out,
                "?" if pid is None else f"L{pid}",
                (int(x), max(12, int(y) - 4)),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                col,
                2,
                cv2.LINE_AA,
            )
    return out


class Association(TypedDict):
    """Leader-person id of every detected person per view (None: not associated)."""

    leader_left: list[int | None]
    leader_right: list[int | None]
    followers: list[list[int | None]]


def association_ids(result) -> Association:
    """Leader-person id of every detected person per view: `leader_left` (itself), `leader_right`
    (stereo association), `followers` (one list per follower image)."""
    ids_r = [m.leader for m in sorted(result.stereo_matches, key=lambda m: m.follower)]
    ids_f: list[list[int | None]] = []
    for k, f in enumerate(result.followers):
        n = len(result.keypoints_followers[k]) if k < len(result.keypoints_followers) else len(f.matches)
        by = {m.follower: m.leader for m in f.matches}
        ids_f.append([by.get(i) for i in range(n)])
    ids_l: list[int | None] = list(range(len(result.keypoints_left)))
    return {"leader_left": ids_l, "leader_right": ids_r, "followers": ids_f}


def reid_table_html(result) -> str:
    """HTML table: per follower, each follower person's leader match, SSIM score and parts."""
    rows = []
    for f in result.followers:
        for m in f.matches:
            parts = ", ".join(f"{k} {v:.2f}" for k, v in m.parts.items()) or "–"
            who = "–" if m.leader is None else f"<b style='color:rgb{person_color(m.leader)}'>L{m.leader}</b>"
            score = "–" if m.score is None else f"{m.score:.3f}"
            ver = {True: "✓", False: "✗", None: ""}[m.verified]
            rows.append(
                f"<tr><td>F{f.index}</td><td>P{m.follower}</td><td>{who}</td><td>{score}</td>"
                f"<td>{ver}</td><td style='font-size:0.8em'>{parts}</td></tr>"
            )
        status = "ok" if f.ok else (f.error or "failed")
        rmse = "" if not np.isfinite(f.rmse_px) else f" · reproj {f.rmse_px:.2f} px (raw {f.rmse_px_raw:.2f})"
        rows.append(
            f"<tr><td colspan=6 style='font-size:0.8em'>F{f.index}: {status} · {f.correspondences} corr, "
            f"{f.inliers} inliers{rmse}</td></tr>"
        )
    head = "<tr><th>cam</th><th>person</th><th>leader</th><th>SSIM</th><th>geo</th><th>parts</th></tr>"
    return f"<table style='font-size:0.85em;width:100%'>{head}{''.join(rows)}</table>"


def correspondences_markdown(result, max_rows: int = 12) -> str:
    lines = ["| cam | leader person, joint | raw (px) | refined (px) |", "|---|---|---|---|"]
    n = 0
    for f in result.followers:
        for (p, j), a, b in zip(f.point_ids, f.points_raw, f.points_refined):
            if n >= max_rows:
                break
            lines.append(f"| F{f.index} | L{p}, {j} | {a[0]:.1f}, {a[1]:.1f} | {b[0]:.1f}, {b[1]:.1f} |")
            n += 1
    return "\n".join(lines) if n else "_no correspondences_"


def status_markdown(result, gt: list[np.ndarray] | None = None) -> str:
    """The estimate in a few lines: 3D key-points, followers localised, time; with ground truth,
    each follower's rotation error and translation error (% of its distance)."""
    from app.systems.relative_pose.geometry import rotation_error_deg

    pts = result.points_3d
    lines = [
        f"**{int(np.isfinite(pts[..., 0]).sum())}** 3D key-points, "
        f"{sum(f.ok for f in result.followers)}/{len(result.followers)} followers localised · "
        f"{result.stage_ms.get('total', 0):.0f} ms"
    ]
    known = gt or []
    for f in result.followers:
        if f.T_leader_follower is not None and f.index < len(known):
            G = known[f.index]
            rot = rotation_error_deg(f.T_leader_follower[:3, :3], G[:3, :3])
            tr = np.linalg.norm(f.T_leader_follower[:3, 3] - G[:3, 3]) / np.linalg.norm(G[:3, 3]) * 100
            lines.append(f"F{f.index}: {rot:.2f}° · {tr:.1f} % of {np.linalg.norm(G[:3, 3]):.1f} m")
    return "  \n".join(lines)
