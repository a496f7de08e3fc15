"""Robot-to-robot relative pose from human body-pose (Islam 2021, chapter 3).

Data flow (one estimate): body-pose key-points (`keypoints`) → person ReId by hierarchical SSIM
(`reid`) → key-point refinement by SSIM gradient descent (`refine`) → leader 3D by stereo
triangulation or RGB-D (`geometry`) → follower 6-DOF pose by PnP + RANSAC + LM (`geometry`).
`pipeline.RelativePoseEstimator` runs it all and times each stage; `geometry` also holds the
structure-from-motion mode (8-point F + RANSAC, E, cheirality, DLT, sparse bundle adjustment);
`sync` pairs leader/follower frames of two streams by timestamp.

Conventions (OpenCV): camera x right, y down, z forward; `T_a_b` (4×4) maps frame-b coordinates
to frame-a coordinates, i.e. it is camera b's pose in frame a. Key-points are `(N, 18, 2)` float
pixel coordinates in OpenPose-18 order with `(-1, -1)` for a missing joint.
"""
