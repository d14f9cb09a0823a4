#!/usr/bin/env python3
"""Trains twinvault's compact crack segmenter on CrackForest and exports it to ONNX.

A developer tool, not part of CI or the README's two commands: it needs PyTorch
(PyPI's `torch` runs on CPU; ~5 GB and ~7 minutes to install). Offline once installed;
the six models take about 20 minutes on 2 cores (1000 steps each).

    python3 -m venv ~/.cache/twinvault-train-venv
    ~/.cache/twinvault-train-venv/bin/pip install torch onnx onnxscript numpy pillow \
        onnxruntime==1.31.1
    twinvault synth --scene bridge --seed 11 --closeups 4 --out /tmp/crack-synth/bridge-11
    twinvault synth --scene tunnel --seed 12 --closeups 4 --out /tmp/crack-synth/tunnel-12
    nice -n 5 ~/.cache/twinvault-train-venv/bin/python tools/segment/train_crack_model.py \
        --synthetic /tmp/crack-synth/bridge-11 /tmp/crack-synth/tunnel-12

Data: the 70 training images of ../shared/data/crackforest/train (480x320 JPEG,
masks 255 = crack); the rest of CrackForest is a held-out test set and is never read.

Protocol (5-fold cross-validation): the images sorted by name get indices 0..69
and image i belongs to fold i mod 5 (001.jpg, 006.jpg, ... are fold 0). The fold-k
model trains on the other four folds; its probability threshold is the one that
maximises pooled F1 (2-pixel tolerance) on those training images, so the fold-k
images are never used to fit or tune it. A final model trains on all 70 the same way.

Synthetic defects (`--synthetic`): every frame of the given `twinvault synth` folders,
with the ground-truth crack instances as its mask, joins every model's training crops
(30 % of them, `--synthetic-share`). The seeds above are not the benchmark's (bench
diagnose scores the bridge of seed 3). They teach the model that formwork joints, element
edges and grass are not cracks; the thresholds and the cross-validation stay on
CrackForest images only.

Model: a three-level U-Net (8-16-32 channels, a 64-channel bottleneck, ~0.12 M
parameters; `--widths`). Input `image` float32 NCHW RGB, (pixel / 255 - mean) / std with the
manifest's `normalisation`, H and W multiples of 8 (the Rust backend pads by edge
replication); output `probability` N×1×H×W, the sigmoid of the crack logit.
Loss: BCE with a positive-class weight (cracks are ~3 % of pixels) plus soft Dice,
on random square crops with flips, 90-degree turns and brightness/contrast jitter;
AdamW with a one-cycle learning rate. Seeds are fixed per model.

Writes under diagnose/models/crack/: fold0.onnx .. fold4.onnx, all.onnx and
MANIFEST.json (data, split, versions, epochs, thresholds, sha256 and size of each
file, the Python-side F1 of each fold model on its held-out fold, training times);
and diagnose/tests/fixtures/crack_probe.{png,json}: a crop of one image that is not a
multiple of 8 and the final model's probabilities at probe pixels, computed by
onnxruntime in Python, for the Rust backend's agreement test.
"""

import argparse
import hashlib
import importlib.metadata as md
import json
import pathlib
import platform
import time

import numpy as np
import onnxruntime as ort
import torch
import torch.nn.functional as F
from PIL import Image
from torch import nn

ROOT = pathlib.Path(__file__).resolve().parents[2]
DATA = ROOT.parent / "shared" / "data" / "crackforest" / "train"
OUT = ROOT / "diagnose" / "models" / "crack"
FIXTURES = ROOT / "diagnose" / "tests" / "fixtures"
FOLDS = 5
MEAN = [0.5, 0.5, 0.5]
STD = [0.25, 0.25, 0.25]
TOLERANCE_PX = 2.0
THRESHOLDS = [round(t, 2) for t in np.arange(0.10, 0.91, 0.05)]
SEED = 20240607


def block(cin, cout):
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True),
    )


class CrackUNet(nn.Module):
    """Three 2x poolings, so H and W must be multiples of 8."""

    def __init__(self, widths=(8, 16, 32, 64)):
        super().__init__()
        a, b, c, d = widths
        self.enc = nn.ModuleList([block(3, a), block(a, b), block(b, c)])
        self.mid = block(c, d)
        self.up = nn.ModuleList([nn.ConvTranspose2d(d, c, 2, 2), nn.ConvTranspose2d(c, b, 2, 2),
                                 nn.ConvTranspose2d(b, a, 2, 2)])
        self.dec = nn.ModuleList([block(2 * c, c), block(2 * b, b), block(2 * a, a)])
        self.head = nn.Conv2d(a, 1, 1)

    def logits(self, x):
        skips = []
        for enc in self.enc:
            x = enc(x)
            skips.append(x)
            x = F.max_pool2d(x, 2)
        x = self.mid(x)
        for up, dec, skip in zip(self.up, self.dec, reversed(skips)):
            x = dec(torch.cat([up(x), skip], 1))
        return self.head(x)

    def forward(self, x):
        return torch.sigmoid(self.logits(x))


def load_data():
    names = sorted(p.stem for p in (DATA / "images").glob("*.jpg"))
    assert len(names) == 70, f"expected the 70 CrackForest training images, found {len(names)}"
    images = [np.asarray(Image.open(DATA / "images" / f"{n}.jpg").convert("RGB")) for n in names]
    masks = [np.asarray(Image.open(DATA / "masks" / f"{n}.png").convert("L")) >= 128 for n in names]
    return names, images, masks


def load_synthetic(dirs):
    """Every frame of each `twinvault synth` folder with its crack mask (the
    ground-truth instances whose class is crack), and what each folder is."""
    images, masks, sources = [], [], []
    for d in map(pathlib.Path, dirs):
        if not (d / "scene.json").is_file():
            raise SystemExit(f"{d / 'scene.json'}: missing; --synthetic takes folders written by twinvault synth")
        config = json.loads((d / "scene.json").read_text())["config"]
        frames = 0
        for epoch in sorted(d.glob("epoch_*")):
            defects = json.loads((epoch / "gt" / "defects.json").read_text())["defects"]
            cracks = [x["id"] for x in defects if x["class"] == "crack"]
            for f in sorted((epoch / "images").glob("*.png")):
                instances = np.asarray(Image.open(epoch / "gt" / "instances" / f.name))
                images.append(np.asarray(Image.open(f).convert("RGB")))
                masks.append(np.isin(instances, cracks))
                frames += 1
        sources.append({"scene": config["scene"], "seed": config["seed"], "views": config["views"],
                        "closeups": config["closeups"], "epochs": config["epochs"],
                        "size": [config["width"], config["height"]], "frames": frames})
    return images, masks, sources


def normalise(rgb):
    """uint8 HxWx3 -> float32 3xHxW as the ONNX model expects."""
    x = rgb.astype(np.float32) / 255.0
    x = (x - np.array(MEAN, np.float32)) / np.array(STD, np.float32)
    return np.ascontiguousarray(x.transpose(2, 0, 1))


def batches(sets, rng, crop, batch, steps):
    """Random augmented crops: `steps` batches of (x, y); `sets` are (images,
    masks, share) and each crop comes from a set with probability `share`."""
    shares = np.array([share for _, _, share in sets], np.float64)
    for _ in range(steps):
        xs, ys = [], []
        for _ in range(batch):
            images, masks, _ = sets[rng.choice(len(sets), p=shares / shares.sum())]
            i = rng.integers(len(images))
            img, m = images[i], masks[i]
            h, w = m.shape
            y0, x0 = rng.integers(h - crop + 1), rng.integers(w - crop + 1)
            im = img[y0:y0 + crop, x0:x0 + crop].astype(np.float32)
            mk = m[y0:y0 + crop, x0:x0 + crop]
            k = rng.integers(4)
            im, mk = np.rot90(im, k), np.rot90(mk, k)
            if rng.random() < 0.5:
                im, mk = im[:, ::-1], mk[:, ::-1]
            # Photometric jitter: contrast about the crop's mean, then brightness.
            mean = im.mean()
            im = (im - mean) * rng.uniform(0.75, 1.3) + mean + rng.uniform(-25, 25)
            xs.append(normalise(np.clip(im, 0, 255)))
            ys.append(np.ascontiguousarray(mk)[None].astype(np.float32))
        yield torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(ys))


def loss_fn(logits, y, pos_weight):
    bce = F.binary_cross_entropy_with_logits(logits, y, pos_weight=pos_weight)
    p = torch.sigmoid(logits)
    dice = 1 - (2 * (p * y).sum() + 1) / (p.sum() + y.sum() + 1)
    return bce + dice


def train(sets, seed, args):
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = CrackUNet(tuple(args.widths))
    crack_share = float(sum(share * np.mean([m.mean() for m in masks]) for _, masks, share in sets)
                        / sum(share for _, _, share in sets))
    pos_weight = torch.tensor([min(args.pos_weight, (1 - crack_share) / crack_share)])
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps = args.epochs * args.steps_per_epoch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps)
    model.train()
    for step, (x, y) in enumerate(batches(sets, rng, args.crop, args.batch, steps)):
        loss = loss_fn(model.logits(x), y, pos_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if (step + 1) % args.steps_per_epoch == 0 and (step + 1) // args.steps_per_epoch % 5 == 0:
            print(f"    epoch {(step + 1) // args.steps_per_epoch}: loss {loss.item():.4f}", flush=True)
    return model.eval()


DISK = torch.tensor([[1.0 if dx * dx + dy * dy <= TOLERANCE_PX ** 2 else 0.0 for dx in range(-2, 3)]
                     for dy in range(-2, 3)])[None, None]


def near(on):
    """Pixels within the tolerance of an `on` pixel (the Rust eval's Euclidean rule)."""
    return F.conv2d(torch.from_numpy(on.astype(np.float32))[None, None], DISK, padding=2)[0, 0].numpy() > 0


def counts(pred, gt):
    return np.array([(pred & near(gt)).sum(), pred.sum(), (gt & near(pred)).sum(), gt.sum()], np.int64)


def f1(c):
    p = c[0] / c[1] if c[1] else 1.0
    r = c[2] / c[3] if c[3] else 1.0
    return (0.0 if p + r == 0 else 2 * p * r / (p + r)), p, r


def probabilities(model, images):
    with torch.no_grad():
        return [model(torch.from_numpy(normalise(im))[None])[0, 0].numpy() for im in images]


def best_threshold(probs, masks):
    scored = [(f1(sum(counts(p >= t, m) for p, m in zip(probs, masks)))[0], t) for t in THRESHOLDS]
    return max(scored)[1], max(scored)[0]


def export(model, path):
    x = torch.from_numpy(normalise(np.zeros((64, 96, 3), np.uint8)))[None]
    h8, w8 = torch.export.Dim("h8", min=1, max=512), torch.export.Dim("w8", min=1, max=512)
    program = torch.onnx.export(model, (x,), dynamo=True, input_names=["image"],
                                output_names=["probability"],
                                dynamic_shapes={"x": {2: 8 * h8, 3: 8 * w8}})
    program.save(str(path), external_data=False)


def onnx_probability(path, rgb):
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return session.run(["probability"], {"image": normalise(rgb)[None]})[0][0, 0]


def sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_probe(names, images, all_model_path):
    """A crop whose sides are not multiples of 8, padded by edge replication as Rust does."""
    i = names.index("003")
    crop = images[i][100:170, 150:250]
    Image.fromarray(crop).save(FIXTURES / "crack_probe.png")
    h, w = crop.shape[:2]
    padded = np.pad(crop, ((0, -h % 8), (0, -w % 8), (0, 0)), mode="edge")
    prob = onnx_probability(all_model_path, padded)[:h, :w]
    rng = np.random.default_rng(SEED)
    ys, xs = np.nonzero(prob > 0.5)
    picks = [(int(y), int(x)) for y, x in zip(ys, xs)][:: max(1, len(ys) // 8)][:8]
    picks += [(int(rng.integers(h)), int(rng.integers(w))) for _ in range(8)]
    probes = [{"x": x, "y": y, "probability": float(prob[y, x])} for y, x in picks]
    (FIXTURES / "crack_probe.json").write_text(json.dumps({
        "source": "crackforest train 003.jpg, rows 100..170, columns 150..250",
        "model": "all.onnx", "width": w, "height": h, "padding": "edge, to multiples of 8",
        "pixels_over_0_5": int((prob > 0.5).sum()), "probes": probes}, indent=1) + "\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--epochs", type=int, default=50)
    ap.add_argument("--steps-per-epoch", type=int, default=20)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--crop", type=int, default=128)
    ap.add_argument("--lr", type=float, default=4e-3)
    ap.add_argument("--pos-weight", type=float, default=10.0)
    ap.add_argument("--widths", type=int, nargs=4, default=[8, 16, 32, 64])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--models", default="0,1,2,3,4,all", help="which of fold0..4 and all to train")
    ap.add_argument("--synthetic", nargs="*", default=[],
                    help="folders written by `twinvault synth`, added to every model's training crops")
    ap.add_argument("--synthetic-share", type=float, default=0.3,
                    help="the share of training crops drawn from the synthetic frames")
    args = ap.parse_args()
    if not 0.0 < args.synthetic_share < 1.0:
        raise SystemExit(f"--synthetic-share {args.synthetic_share}: must lie between 0 and 1")
    torch.set_num_threads(args.threads)
    torch.use_deterministic_algorithms(True)
    OUT.mkdir(parents=True, exist_ok=True)
    names, images, masks = load_data()
    synth_images, synth_masks, synth_sources = load_synthetic(args.synthetic)
    fold_of = [i % FOLDS for i in range(len(names))]
    manifest_path = OUT / "MANIFEST.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {"models": {}}
    for which in args.models.split(","):
        held = None if which == "all" else int(which)
        train_idx = [i for i in range(len(names)) if fold_of[i] != held]
        test_idx = [i for i in range(len(names)) if fold_of[i] == held]
        name = "all.onnx" if held is None else f"fold{held}.onnx"
        print(f"{name}: training on {len(train_idx)} images", flush=True)
        start = time.time()
        sets = [([images[i] for i in train_idx], [masks[i] for i in train_idx], 1.0)]
        if synth_images:
            share = args.synthetic_share
            sets = [(sets[0][0], sets[0][1], 1.0 - share), (synth_images, synth_masks, share)]
        model = train(sets, SEED + (FOLDS if held is None else held), args)
        seconds = time.time() - start
        t, train_f1 = best_threshold(probabilities(model, [images[i] for i in train_idx]),
                                     [masks[i] for i in train_idx])
        export(model, OUT / name)
        entry = {"trained_on_folds": sorted({fold_of[i] for i in train_idx}),
                 "threshold": t, "train_f1_at_threshold": round(train_f1, 4),
                 "train_seconds": round(seconds, 1), "seed": SEED + (FOLDS if held is None else held),
                 "sha256": sha256(OUT / name), "bytes": (OUT / name).stat().st_size}
        if held is not None:
            # Scored through onnxruntime, i.e. the exported file, on images it never saw.
            c = sum(counts(onnx_probability(OUT / name, images[i]) >= t, masks[i]) for i in test_idx)
            fold_f1, p, r = f1(c)
            entry.update({"held_out_fold": held, "held_out_images": [names[i] for i in test_idx],
                          "held_out_precision": round(p, 4), "held_out_recall": round(r, 4),
                          "held_out_f1": round(fold_f1, 4)})
        print(f"  {json.dumps(entry)}", flush=True)
        manifest["models"][name] = entry
        if held is None:
            write_probe(names, images, OUT / name)
        params = sum(p.numel() for p in model.parameters())
        manifest.update(describe(args, names, fold_of, params, synth_sources))
        manifest_path.write_text(json.dumps(manifest, indent=1) + "\n")


def describe(args, names, fold_of, params, synth_sources):
    return {
        "task": "crack segmentation (binary, per pixel)",
        "source_data": "CrackForest training images 001-070 (../shared/data/crackforest/train); "
                       "Shi et al., IEEE T-ITS 17(12), 2016; non-commercial research use only",
        "script": "tools/segment/train_crack_model.py",
        "fold_split": "images sorted by name, index i in 0..69, fold = i mod 5",
        "folds": {str(k): [n for n, f in zip(names, fold_of) if f == k] for k in range(FOLDS)},
        "architecture": f"U-Net, widths {args.widths[0]}-{args.widths[1]}-{args.widths[2]} + {args.widths[3]} bottleneck, 3 poolings", "parameters": params,
        "input": {"name": "image", "layout": "NCHW float32 RGB", "size_multiple": 8,
                  "padding": "edge replication, output cropped back"},
        "normalisation": {"scale": 1.0 / 255.0, "mean": MEAN, "std": STD},
        "output": {"name": "probability", "meaning": "sigmoid of the per-pixel crack logit"},
        "threshold_rule": f"best pooled F1 ({TOLERANCE_PX:g} px tolerance) over {THRESHOLDS[0]}..{THRESHOLDS[-1]} "
                          "step 0.05 on the model's own training images",
        "training": {"epochs": args.epochs, "steps_per_epoch": args.steps_per_epoch, "batch": args.batch,
                     "crop": args.crop, "lr_max": args.lr, "optimizer": "AdamW + one-cycle",
                     "loss": f"BCE (pos_weight <= {args.pos_weight}) + soft Dice",
                     "augmentation": "random crop, 90-degree turns, flips, brightness/contrast",
                     "threads": args.threads,
                     "synthetic_defects": {"share_of_crops": args.synthetic_share, "sources": synth_sources}
                     if synth_sources else False},
        "exporter": "torch.onnx.export(dynamo=True), dynamic H and W (multiples of 8)",
        "versions": {p: md.version(p) for p in ["torch", "onnx", "onnxscript", "onnxruntime", "numpy", "pillow"]},
        "python": platform.python_version(),
    }


if __name__ == "__main__":
    main()
