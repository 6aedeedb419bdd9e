#!/usr/bin/python3
"""talkbench score end to end against the bytes it reads and the peers' numpy scripts.

Builds two splits with the synthetic corpus (talkbench synth), each sequence's
ground truth tiled in time to the target length (the synthetic sentences are
about 3 s; the audio is left as it is, and score does not read it):

  vocaset: 40 sequences x 150 frames at 30 fps (300 at 60 fps on disk) x 5023 vertices
  biwi:    24 sequences x 200 frames at 25 fps x 23370 vertices

and one method's predictions (the ground truth plus seeded noise, FaceFormer's
files). Then, with the page cache warm, medians of REPEATS runs of:

  talkbench   talkbench score --metrics lve_sq,fdd,mve --pool frames (2 threads, and 1)
  cat         cat of the files score reads, to /dev/null (every byte of them: the
              ground truth whole, although score reads every other row of VOCAset's)
  pread       exactly the bytes score needs (every other ground-truth row of
              VOCAset's), one pread per row into one reused buffer
  peer numpy  lve_sq, fdd and mve in the structure of CodeTalker's cal_metric.py
              (per-vertex list comprehensions, frames pooled in lists)
  vectorised  the same three with numpy fancy indexing

and prints the ratios and whether the goals hold: talkbench within 1.5x of cat
(and of the pread of the bytes needed),
at least 5x the peer script and 2x the vectorised one. With --rss it also
measures talkbench's peak RSS on the vocaset split and on ten times as many
sequences (the same files linked under more subject names).

  /usr/bin/python3 bench/score_speed.py [--repeats 5] [--keep DIR] [--rss]
"""
import argparse
import glob
import os
import pickle
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TALKBENCH = os.environ.get("TALKBENCH", os.path.join(ROOT, "build", "runners", "talkbench"))
SIZES = {
    "vocaset": dict(layout="vocaset", subjects=8, sentences=5, frames_disk=300, step=2, fps=30),
    "biwi": dict(layout="biwi", subjects=6, sentences=4, frames_disk=200, step=1, fps=25),
}


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)


def build_split(name, cfg, base):
    corpus = os.path.join(base, name, "corpus")
    preds = os.path.join(base, name, "pred")
    if os.path.exists(os.path.join(base, name, "ready")):
        return corpus, preds
    shutil.rmtree(os.path.join(base, name), ignore_errors=True)
    run([TALKBENCH, "synth", "--layout", cfg["layout"], "--subjects", str(cfg["subjects"]), "--sentences",
         str(cfg["sentences"]), "--seed", "3", "--quiet", "--out", corpus])
    os.makedirs(preds)
    rng = np.random.default_rng(1)
    for f in sorted(glob.glob(os.path.join(corpus, "vertices_npy", "*.npy"))):
        v = np.load(f)
        v = v.reshape(v.shape[0], -1)
        reps = -(-cfg["frames_disk"] // v.shape[0])
        v = np.concatenate([v, v[::-1]] * reps)[: cfg["frames_disk"]].astype(np.float32)
        np.save(f, v)
        seq = os.path.basename(f)[:-4]
        subject = seq.rsplit("_", 1)[0]
        p = v[:: cfg["step"]] + rng.normal(0, 1e-3 if name == "vocaset" else 1e-2, v[:: cfg["step"]].shape).astype(np.float32)
        np.save(os.path.join(preds, f"{seq}_condition_{subject}.npy"), p.astype(np.float32))
    open(os.path.join(base, name, "ready"), "w").close()
    return corpus, preds


def timed(fn, repeats):
    fn()  # warm the page cache and the code
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def has_threads():
    return "--threads" in subprocess.run([TALKBENCH, "score", "--help"], capture_output=True, text=True).stdout


def talkbench_score(corpus, preds, out, threads, layout):
    shutil.rmtree(out, ignore_errors=True)  # no resume: every sequence is scored
    extra = ["--threads", str(threads)] if has_threads() else []  # an older binary has none
    run([TALKBENCH, "score", "--dataset", f"{layout}:{corpus}", "--pred", f"faceformer:{preds}=M", "--metrics",
         "lve_sq,fdd,mve", "--pool", "frames", "--bootstrap", "200", "--out", out] + extra)


def files_read(corpus, preds):
    return (sorted(glob.glob(os.path.join(preds, "*.npy"))) + sorted(glob.glob(os.path.join(corpus, "vertices_npy", "*.npy")))
            + [os.path.join(corpus, "templates.pkl")])


def cat(files):
    with open(os.devnull, "wb") as null:
        subprocess.run(["cat"] + files, stdout=null, check=True)


def npy_data_offset(path):
    """Where an npy file's array starts (after its header)."""
    with open(path, "rb") as f:
        head = f.read(12)
        major = head[6]
        n = int.from_bytes(head[8:10], "little") if major == 1 else int.from_bytes(head[8:12], "little")
        return (10 if major == 1 else 12) + n


def exact_read(corpus, preds, cfg, buf):
    """Reads exactly the bytes score needs, into one reused buffer: each
    prediction whole, and of each ground truth its header and the rows used
    (every `step`-th of `frames_disk`), one pread per row."""
    mv = memoryview(buf)
    for _, _, pf, gf in pairs(corpus, preds, cfg):
        for path, step in ((pf, 1), (gf, cfg["step"])):
            fd = os.open(path, os.O_RDONLY)
            try:
                size = os.fstat(fd).st_size
                start = npy_data_offset(path)
                os.preadv(fd, [mv[:start]], 0)
                if step == 1:
                    got = 0
                    while got < size - start:
                        got += os.preadv(fd, [mv[: size - start - got]], start + got)
                else:
                    row = (size - start) // cfg["frames_disk"]
                    for r in range(0, cfg["frames_disk"], step):
                        os.preadv(fd, [mv[:row]], start + r * row)
            finally:
                os.close(fd)
    with open(os.path.join(corpus, "templates.pkl"), "rb") as f:
        f.read()


def regions(corpus):
    def ids(path):
        with open(path) as f:
            return [int(x) for x in f.read().replace(",", " ").split()]
    return ids(os.path.join(corpus, "regions", "lips.txt")), ids(os.path.join(corpus, "regions", "upper_face.txt"))


def pairs(corpus, preds, cfg):
    for f in sorted(glob.glob(os.path.join(preds, "*.npy"))):
        seq = os.path.basename(f).split("_condition_")[0]
        yield seq, seq.rsplit("_", 1)[0], f, os.path.join(corpus, "vertices_npy", seq + ".npy")


def peer_script(corpus, preds, cfg):
    """lve_sq, fdd, mve as CodeTalker's main/cal_metric.py computes them."""
    mouth_map, upper_map = regions(corpus)
    with open(os.path.join(corpus, "templates.pkl"), "rb") as fin:
        templates = pickle.load(fin, encoding="latin1")
    nv = 5023 if cfg["layout"] == "vocaset" else 23370
    vertices_gt_all, vertices_pred_all, motion_std_difference = [], [], []
    for seq, subject, pf, gf in pairs(corpus, preds, cfg):
        vertices_gt = np.load(gf)[:: cfg["step"]].reshape(-1, nv, 3)
        vertices_pred = np.load(pf).reshape(-1, nv, 3)
        vertices_pred = vertices_pred[: vertices_gt.shape[0], :, :]
        vertices_gt = vertices_gt[: vertices_pred.shape[0], :, :]
        motion_pred = vertices_pred - templates[subject].reshape(1, nv, 3)
        motion_gt = vertices_gt - templates[subject].reshape(1, nv, 3)
        vertices_gt_all.extend(list(vertices_gt))
        vertices_pred_all.extend(list(vertices_pred))
        L2_dis_upper = np.array([np.square(motion_gt[:, v, :]) for v in upper_map])
        L2_dis_upper = np.transpose(L2_dis_upper, (1, 0, 2))
        L2_dis_upper = np.sum(L2_dis_upper, axis=2)
        L2_dis_upper = np.std(L2_dis_upper, axis=0)
        gt_motion_std = np.mean(L2_dis_upper)
        L2_dis_upper = np.array([np.square(motion_pred[:, v, :]) for v in upper_map])
        L2_dis_upper = np.transpose(L2_dis_upper, (1, 0, 2))
        L2_dis_upper = np.sum(L2_dis_upper, axis=2)
        L2_dis_upper = np.std(L2_dis_upper, axis=0)
        pred_motion_std = np.mean(L2_dis_upper)
        motion_std_difference.append(gt_motion_std - pred_motion_std)
    vertices_gt_all = np.array(vertices_gt_all)
    vertices_pred_all = np.array(vertices_pred_all)
    mve = np.mean(np.linalg.norm(vertices_gt_all - vertices_pred_all, axis=2))
    L2_dis_mouth_max = np.array([np.square(vertices_gt_all[:, v, :] - vertices_pred_all[:, v, :]) for v in mouth_map])
    L2_dis_mouth_max = np.transpose(L2_dis_mouth_max, (1, 0, 2))
    L2_dis_mouth_max = np.sum(L2_dis_mouth_max, axis=2)
    L2_dis_mouth_max = np.max(L2_dis_mouth_max, axis=1)
    return np.mean(L2_dis_mouth_max), sum(motion_std_difference) / len(motion_std_difference), mve


def vectorised(corpus, preds, cfg):
    """The same three with fancy indexing, frames pooled by running sums."""
    mouth, upper = (np.array(x) for x in regions(corpus))
    with open(os.path.join(corpus, "templates.pkl"), "rb") as fin:
        templates = pickle.load(fin, encoding="latin1")
    nv = 5023 if cfg["layout"] == "vocaset" else 23370
    lve_sum = mve_sum = 0.0
    frames = 0
    fdd = []
    for seq, subject, pf, gf in pairs(corpus, preds, cfg):
        g = np.load(gf)[:: cfg["step"]].reshape(-1, nv, 3)
        p = np.load(pf).reshape(-1, nv, 3)
        t = min(len(g), len(p))
        g, p = g[:t], p[:t]
        d = g - p
        mve_sum += np.sqrt((d * d).sum(axis=2)).mean(axis=1).sum()
        lve_sum += (d[:, mouth] ** 2).sum(axis=2).max(axis=1).sum()
        frames += t
        tmpl = templates[subject].reshape(1, nv, 3)[:, upper]
        fdd.append(((g[:, upper] - tmpl) ** 2).sum(axis=2).std(axis=0).mean()
                   - ((p[:, upper] - tmpl) ** 2).sum(axis=2).std(axis=0).mean())
    return lve_sum / frames, float(np.mean(fdd)), mve_sum / frames


def peak_rss(cmd):
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, before


def widen(corpus, preds, base, copies):
    """The split `copies` times over: the same files linked under more subject names."""
    wide = os.path.join(base, f"wide{copies}")
    if os.path.exists(os.path.join(wide, "ready")):
        return os.path.join(wide, "corpus"), os.path.join(wide, "pred")
    shutil.rmtree(wide, ignore_errors=True)
    c, p = os.path.join(wide, "corpus"), os.path.join(wide, "pred")
    os.makedirs(os.path.join(c, "vertices_npy"))
    os.makedirs(p)
    with open(os.path.join(corpus, "templates.pkl"), "rb") as fin:
        templates = pickle.load(fin, encoding="latin1")
    wider = {}
    for k in range(copies):
        for f in sorted(glob.glob(os.path.join(corpus, "vertices_npy", "*.npy"))):
            seq = os.path.basename(f)[:-4]
            subject, sentence = seq.rsplit("_", 1)
            name = f"{subject}x{k}"
            wider[name] = templates[subject]
            os.symlink(f, os.path.join(c, "vertices_npy", f"{name}_{sentence}.npy"))
            os.symlink(os.path.join(preds, f"{seq}_condition_{subject}.npy"),
                       os.path.join(p, f"{name}_{sentence}_condition_{name}.npy"))
    with open(os.path.join(c, "templates.pkl"), "wb") as fout:
        pickle.dump(wider, fout, protocol=2)
    for d in ("regions",):
        shutil.copytree(os.path.join(corpus, d), os.path.join(c, d))
    open(os.path.join(wide, "ready"), "w").close()
    return c, p


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--keep", help="folder for the splits (kept between runs); default a temporary one")
    ap.add_argument("--rss", action="store_true", help="also peak RSS on 40 and 400 sequences")
    ap.add_argument("--only", choices=sorted(SIZES), help="one size only")
    args = ap.parse_args()
    base = args.keep or tempfile.mkdtemp(prefix="tb_score_speed_")
    os.makedirs(base, exist_ok=True)
    print(f"talkbench: {TALKBENCH}; splits in {base}; medians of {args.repeats}")
    for name, cfg in SIZES.items():
        if args.only and name != args.only:
            continue
        corpus, preds = build_split(name, cfg, base)
        files = files_read(corpus, preds)
        mb = sum(os.path.getsize(f) for f in files) / 1e6
        gt_bytes = sum(os.path.getsize(g) for _, _, _, g in pairs(corpus, preds, cfg))
        exact_mb = mb - gt_bytes * (1 - 1 / cfg["step"]) / 1e6
        out = os.path.join(base, name, "run")
        t_tb2, all2 = timed(lambda: talkbench_score(corpus, preds, out, 2, cfg["layout"]), args.repeats)
        t_tb1, _ = timed(lambda: talkbench_score(corpus, preds, out, 1, cfg["layout"]), args.repeats)
        t_cat, _ = timed(lambda: cat(files), args.repeats)
        buf = bytearray(max(os.path.getsize(f) for f in files))
        t_exact, _ = timed(lambda: exact_read(corpus, preds, cfg, buf), args.repeats)
        t_peer, _ = timed(lambda: peer_script(corpus, preds, cfg), max(1, args.repeats // 2))
        t_vec, _ = timed(lambda: vectorised(corpus, preds, cfg), args.repeats)
        # The numbers agree (the scripts' against the run's summary).
        import json
        s = json.load(open(os.path.join(out, "summary.json")))["methods"]["M"]["metrics"]
        lve, fdd, mve = vectorised(corpus, preds, cfg)
        agree = all(abs(a - b) <= 1e-5 * max(abs(a), abs(b), 1e-30) for a, b in
                    ((s["lve_sq"]["mean"], lve), (s["fdd"]["mean"], fdd), (s["mve"]["mean"], mve)))
        n = len(glob.glob(os.path.join(preds, "*.npy")))
        print(f"\n{name}: {n} sequences, {mb:.0f} MB read by cat; the numbers agree with numpy: {agree}")
        print(f"  talkbench score, 2 threads  {t_tb2 * 1e3:8.1f} ms  (runs: {', '.join(f'{x * 1e3:.0f}' for x in all2)})")
        print(f"  talkbench score, 1 thread   {t_tb1 * 1e3:8.1f} ms")
        print(f"  cat of the files            {t_cat * 1e3:8.1f} ms  (every byte, {mb:.0f} MB)")
        print(f"  pread of the bytes needed   {t_exact * 1e3:8.1f} ms  ({exact_mb:.0f} MB, one reused buffer)")
        print(f"  peer-structured numpy       {t_peer * 1e3:8.1f} ms")
        print(f"  vectorised numpy            {t_vec * 1e3:8.1f} ms")
        print(f"  talkbench / cat             {t_tb2 / t_cat:8.2f}x   goal <= 1.5x: {'met' if t_tb2 <= 1.5 * t_cat else 'not met'}")
        print(f"  talkbench / pread needed    {t_tb2 / t_exact:8.2f}x   goal <= 1.5x: {'met' if t_tb2 <= 1.5 * t_exact else 'not met'}")
        print(f"  peer numpy / talkbench      {t_peer / t_tb2:8.2f}x   goal >= 5x:   {'met' if t_peer >= 5 * t_tb2 else 'not met'}")
        print(f"  vectorised / talkbench      {t_vec / t_tb2:8.2f}x   goal >= 2x:   {'met' if t_vec >= 2 * t_tb2 else 'not met'}")
    if args.rss:
        cfg = SIZES["vocaset"]
        corpus, preds = build_split("vocaset", cfg, base)
        for copies in (1, 10):
            c, p = (corpus, preds) if copies == 1 else widen(corpus, preds, base, copies)
            out = os.path.join(base, f"rss{copies}")
            shutil.rmtree(out, ignore_errors=True)
            cmd = ["/usr/bin/time", "-f", "%M", TALKBENCH, "score", "--dataset", f"vocaset:{c}", "--pred",
                   f"faceformer:{p}=M", "--metrics", "d_ver,mve,lve_sq,lip_max_mm,d_sigma,fdd", "--bootstrap", "200",
                   "--out", out]
            r = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, check=True)
            kb = int(r.stderr.strip().splitlines()[-1])
            print(f"\npeak RSS, vocaset, {40 * copies} sequences, 6 metrics: {kb / 1024:.0f} MB")
    if not args.keep:
        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
