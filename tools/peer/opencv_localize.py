"""The OpenCV peer of `twinvault bench update` (seed Table 2): each new image's
SIFT features matched against the twin rendered at the prior pose, the render's
world points under the matched keypoints, cv2.solvePnPRansac from the prior and
a Levenberg-Marquardt polish on the inliers.

Usage: python opencv_localize.py JOB.json OUT.json

JOB.json: {"detector": "sift" | "orb", "images": [{"name", "image", "reference",
"coords" (npy, H*W x 3 float32, NaN where the twin shows nothing), "fx", "fy",
"cx", "cy" (twinvault's convention: pixel (i, j) is centred on (i + 0.5, j + 0.5)),
"prior_c2w" (4x4, OpenCV axes: right, down, forward)}]}.
OUT.json: per image {"name", "c2w"} or {"name", "failure"}, with match counts.
"""

import json
import sys

import cv2
import numpy as np

RATIO = 0.8
MIN_INLIERS = 12
REPROJECTION_PX = 2.0


def localize(item, detector):
    new = cv2.imread(item["image"], cv2.IMREAD_GRAYSCALE)
    ref = cv2.imread(item["reference"], cv2.IMREAD_GRAYSCALE)
    if new is None or ref is None:
        return {"failure": "unreadable image or reference"}
    h, w = ref.shape
    coords = np.load(item["coords"]).reshape(h, w, 3)
    # OpenCV puts pixel centres on integers; twinvault on half-integers.
    k = np.array(
        [[item["fx"], 0, item["cx"] - 0.5], [0, item["fy"], item["cy"] - 0.5], [0, 0, 1]],
        dtype=np.float64,
    )
    if detector == "sift":
        features, norm = cv2.SIFT_create(), cv2.NORM_L2
    else:
        features, norm = cv2.ORB_create(4000), cv2.NORM_HAMMING
    k1, d1 = features.detectAndCompute(new, None)
    k2, d2 = features.detectAndCompute(ref, None)
    if d1 is None or d2 is None or len(k1) < 2 or len(k2) < 2:
        return {"failure": "no features in the image or the render", "matches": 0}
    pairs = cv2.BFMatcher(norm).knnMatch(d1, d2, k=2)
    good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < RATIO * p[1].distance]
    world, pixels = [], []
    for m in good:
        u, v = k2[m.trainIdx].pt
        x, y = int(round(u)), int(round(v))
        if 0 <= x < w and 0 <= y < h and np.all(np.isfinite(coords[y, x])):
            world.append(coords[y, x])
            pixels.append(k1[m.queryIdx].pt)
    if len(world) < MIN_INLIERS:
        return {"failure": f"only {len(world)} matches on the twin, {MIN_INLIERS} needed",
                "matches": len(world)}
    world = np.array(world, dtype=np.float64)
    pixels = np.array(pixels, dtype=np.float64)
    prior = np.array(item["prior_c2w"], dtype=np.float64)
    r_w2c = prior[:3, :3].T
    rvec, _ = cv2.Rodrigues(r_w2c)
    tvec = -r_w2c @ prior[:3, 3]
    ok, rvec, tvec, inliers = cv2.solvePnPRansac(
        world, pixels, k, None, rvec, tvec.reshape(3, 1), useExtrinsicGuess=True,
        iterationsCount=1000, reprojectionError=REPROJECTION_PX, confidence=0.999,
        flags=cv2.SOLVEPNP_ITERATIVE)
    n_in = 0 if inliers is None else len(inliers)
    if not ok or n_in < MIN_INLIERS:
        return {"failure": f"only {n_in} of {len(world)} matches agree on one pose, "
                f"{MIN_INLIERS} needed", "matches": len(world), "inliers": n_in}
    idx = inliers[:, 0]
    rvec, tvec = cv2.solvePnPRefineLM(world[idx], pixels[idx], k, None, rvec, tvec)
    r, _ = cv2.Rodrigues(rvec)
    c2w = np.eye(4)
    c2w[:3, :3] = r.T
    c2w[:3, 3] = (-r.T @ tvec).ravel()
    return {"c2w": c2w.tolist(), "matches": len(world), "inliers": n_in}


def main(job_path, out_path):
    with open(job_path) as f:
        job = json.load(f)
    detector = job.get("detector", "sift")
    results = []
    for item in job["images"]:
        result = localize(item, detector)
        result["name"] = item["name"]
        results.append(result)
    with open(out_path, "w") as f:
        json.dump({"opencv": cv2.__version__, "detector": detector, "images": results}, f)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
