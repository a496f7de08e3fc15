"""Relative-pose endpoints (dissertation chapter 3).

- `POST /v1/pose/relative` — multipart: `leader_left`, `leader_right` (or `leader_depth`, a 16-bit
  PNG of camera Z scaled by `calibration.depth_scale`, default 0.001 = millimetres), one or more
  `follower` files, a `calibration` JSON field (`K`, `baseline` | `extrinsics` {R, t} |
  `T_left_right`, optional `K_right`, `K_follower` / `K_followers`), optional `keypoints` JSON
  (`{"leader_left": N×18×2, "leader_right": …, "followers": [...]}` — skips detection) and `params`
  JSON (`delta_min`, `refine`, `association`, `smooth_sigma`, `joint_ba`). → follower poses `T_leader_follower`,
  ReId matches with SSIM scores, refined correspondences, leader 3D key-points, per-stage ms.
- `POST /v1/pose/sfm` — multipart `images` ×N (≥ 2) + `K` JSON (one 3×3 or one per image), optional
  `keypoints` JSON (list per image) → camera poses + 3D points (unit first baseline).

Errors are 422 problem+json with the reason (bad calibration, no person found, too few
correspondences); 503 when detection is needed and mediapipe is missing.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from fastapi import APIRouter, HTTPException, Request
from pydantic import BaseModel

from app.api.deps import ServicesDep, WriteGuard
from app.api.heavy import HeavyDep
from app.api.openapi_bodies import multipart_body
from app.api.upload import read_form
from app.inference.base import ParamError
from app.media import decode_image

router = APIRouter(prefix="/v1/pose", tags=["pose"])

MAX_FILES = 32
PARAMS = {"delta_min": float, "refine": bool, "association": str, "smooth_sigma": float, "joint_ba": bool}


class RelativePosePublic(BaseModel):
    persons_leader: int
    stereo_matches: list[dict[str, Any]]
    points_3d: list[dict[str, Any]]
    followers: list[dict[str, Any]]
    stage_ms: dict[str, float]
    detector: str


class SfMPublic(BaseModel):
    cameras: list[dict[str, Any]]
    points_3d: list[dict[str, Any]]
    matches: list[list[dict[str, Any]]]
    fundamental_inliers: int
    reprojection_rmse_px: dict[str, float | None]
    scale: str
    stage_ms: dict[str, float]


def _json_field(form, name: str, required: bool = False) -> Any:
    raw = form.get(name)
    if raw is None or (isinstance(raw, str) and not raw.strip()):
        if required:
            raise ParamError(f"missing form field {name!r} (JSON)")
        return None
    if not isinstance(raw, str):
        raise ParamError(f"form field {name!r} must be a JSON text field, not a file")
    try:
        return json.loads(raw)
    except json.JSONDecodeError as exc:
        raise ParamError(f"form field {name!r} is not valid JSON: {exc}") from None


async def _blobs(form, name: str, required: bool = True) -> list[bytes]:
    files = [f for f in form.getlist(name) if not isinstance(f, str)]
    if not files and required:
        raise ParamError(f"missing image file field {name!r}")
    return [await f.read() for f in files]


async def _form(request: Request, svc) -> dict[str, Any]:
    """The form's JSON fields and file bytes (files spooled under the data dir while parsing)."""
    form = await read_form(
        request, svc.settings.max_upload_bytes, svc.settings.data_dir / "tmp", max_files=MAX_FILES, max_fields=64
    )
    try:
        out: dict[str, Any] = {k: _json_field(form, k) for k in ("calibration", "keypoints", "params", "K")}
        for k in ("leader_left", "leader_right", "leader_depth", "follower", "images"):
            out[k] = await _blobs(form, k, required=False)
        return out
    finally:
        await form.close()


def _detector():
    from app.systems.relative_pose.keypoints import MediapipeMissing
    from app.systems.relative_pose.models import _detector as cached

    try:
        return cached(5, 1, 0.5)
    except MediapipeMissing as exc:
        raise HTTPException(503, str(exc)) from None


def _params(raw: Any) -> dict[str, Any]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ParamError("params must be a JSON object")
    bad = sorted(set(raw) - set(PARAMS))
    if bad:
        raise ParamError(f"unknown params {bad}; known: {sorted(PARAMS)}")
    out = {}
    for k, v in raw.items():
        try:
            out[k] = PARAMS[k](v)
        except (TypeError, ValueError):
            raise ParamError(f"params.{k} must be {PARAMS[k].__name__}") from None
    if "association" in out and out["association"] not in ("multi-cue", "reid", "reid+geometry"):
        raise ParamError("params.association must be 'multi-cue', 'reid' or 'reid+geometry'")
    return out


def _kp_list(value: Any, what: str) -> np.ndarray:
    try:
        a = np.asarray(value, np.float32)
    except (TypeError, ValueError):
        raise ParamError(f"keypoints.{what} must be an N×18×2 array") from None
    if a.size == 0:
        return np.zeros((0, 18, 2), np.float32)
    if a.ndim != 3 or a.shape[1:] != (18, 2):
        raise ParamError(f"keypoints.{what} must be N×18×2 (OpenPose-18), got shape {list(a.shape)}")
    return a


@router.post(
    "/relative",
    summary="Follower poses relative to a stereo (or RGB-D) leader from body-pose key-points",
    response_model=RelativePosePublic,
    dependencies=[WriteGuard],
    openapi_extra=multipart_body(
        {
            "leader_left": "leader's left image",
            "leader_right": "leader's right image (stereo)",
            "leader_depth": "16-bit depth PNG (RGB-D)",
            "follower": "one or more follower images",
        },
        {"calibration": "JSON calibration", "keypoints": "JSON key-points", "params": "JSON params"},
        required=("leader_left", "follower"),
        many=("follower",),
    ),
)
async def relative(request: Request, svc: ServicesDep, heavy: HeavyDep) -> RelativePosePublic:
    form = await _form(request, svc)
    return await heavy.run(_relative, form)


def _relative(form: dict[str, Any]) -> RelativePosePublic:
    """Decode, detect (when key-points are missing) and estimate; on a heavy worker."""
    from app.systems.relative_pose.pipeline import (
        CalibrationError,
        NoPersonError,
        RelativePoseEstimator,
        StereoCalibration,
    )

    cal_raw = form["calibration"]
    if cal_raw is None:
        raise ParamError("missing form field 'calibration' (JSON)")
    if not form["leader_left"]:
        raise ParamError("missing image file field 'leader_left'")
    if not form["follower"]:
        raise ParamError("missing image file field 'follower'")
    left = [decode_image(b) for b in form["leader_left"]]
    right = [decode_image(b) for b in form["leader_right"]]
    depth_files = form["leader_depth"]
    followers = [decode_image(b) for b in form["follower"]]
    if not right and not depth_files:
        raise ParamError("give 'leader_right' (stereo) or 'leader_depth' (RGB-D)")
    try:
        cal = StereoCalibration.from_dict(cal_raw, stereo=bool(right))
    except CalibrationError as exc:
        raise ParamError(f"bad calibration: {exc}") from None
    depth = None
    if depth_files and not right:
        import cv2

        from app.media.images import check_pixels
        from app.media.sniff import image_size

        size = image_size(depth_files[0])
        if size is None:
            raise ParamError("leader_depth must be a single-channel (16-bit) PNG")
        check_pixels(*size, what="leader_depth")
        depth = cv2.imdecode(np.frombuffer(depth_files[0], np.uint8), cv2.IMREAD_UNCHANGED)
        if depth is None or depth.ndim != 2:
            raise ParamError("leader_depth must be a single-channel (16-bit) PNG")
        if "depth_scale" not in (cal_raw if isinstance(cal_raw, dict) else {}):
            cal.depth_scale = 0.001 if depth.dtype == np.uint16 else 1.0
    shapes = {im.shape[:2] for im in left + right}
    if len(shapes) > 1:
        raise ParamError("leader_left and leader_right must have the same size")
    kp_raw = form["keypoints"]
    kps: dict[str, Any] | None = None
    if kp_raw is not None:
        if not isinstance(kp_raw, dict):
            raise ParamError("keypoints must be a JSON object")
        kps = {}
        for k in ("leader_left", "leader_right"):
            if k in kp_raw:
                kps[k] = _kp_list(kp_raw[k], k)
        if "followers" in kp_raw:
            if not isinstance(kp_raw["followers"], list) or len(kp_raw["followers"]) != len(followers):
                raise ParamError(f"keypoints.followers needs one entry per follower image ({len(followers)})")
            kps["followers"] = [_kp_list(v, f"followers[{i}]") for i, v in enumerate(kp_raw["followers"])]
    need_det = (
        kps is None or "leader_left" not in kps or (right and "leader_right" not in kps) or "followers" not in kps
    )
    det = _detector() if need_det else None
    if det is not None and kps:  # partial key-points: detect the rest
        kps.setdefault("leader_left", det(left[0]))
        if right:
            kps.setdefault("leader_right", det(right[0]))
        kps.setdefault("followers", [det(f) for f in followers])
    p = _params(form["params"])
    est = RelativePoseEstimator(det, **p)
    try:
        res = est.estimate(left[0], cal, followers, right[0] if right else None, depth, kps)
    except (NoPersonError, CalibrationError) as exc:
        raise ParamError(str(exc)) from None
    return RelativePosePublic(
        **res.as_dict(), detector="caller key-points" if det is None else "body-pose-18 (BlazePose)"
    )


@router.post(
    "/sfm",
    summary="Structure from motion from body-pose key-points of an image set",
    response_model=SfMPublic,
    dependencies=[WriteGuard],
    openapi_extra=multipart_body(
        {"images": "two or more images"},
        {"K": "JSON intrinsics", "keypoints": "JSON key-points per image"},
        many=("images",),
    ),
)
async def sfm(request: Request, svc: ServicesDep, heavy: HeavyDep) -> SfMPublic:
    form = await _form(request, svc)
    return await heavy.run(_sfm, form)


def _sfm(form: dict[str, Any]) -> SfMPublic:
    from app.systems.relative_pose.pipeline import CalibrationError, NoPersonError, sfm_from_images

    K = form["K"]
    if K is None:
        raise ParamError("missing form field 'K' (JSON)")
    if not form["images"]:
        raise ParamError("missing image file field 'images'")
    images = [decode_image(b) for b in form["images"]]
    if len(images) < 2:
        raise ParamError(f"SfM needs at least 2 'images', got {len(images)}")
    kp_raw = form["keypoints"]
    kps = None
    if kp_raw is not None:
        if not isinstance(kp_raw, list) or len(kp_raw) != len(images):
            raise ParamError(f"keypoints must be a list with one N×18×2 entry per image ({len(images)})")
        kps = [_kp_list(v, f"[{i}]") for i, v in enumerate(kp_raw)]
    det = None if kps is not None else _detector()
    try:
        out = sfm_from_images(images, K, det, kps)
    except (NoPersonError, CalibrationError, ValueError) as exc:
        raise ParamError(str(exc)) from None
    return SfMPublic(**out)
