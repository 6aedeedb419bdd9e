#!/usr/bin/python3
"""Compares two output trees of bench/outputs_unchanged.sh file by file.

Equal: the same bytes; or JSON equal once provenance and timing keys are
removed; or safetensors with the same tensors and metadata equal but for
provenance and times; or HTML and Markdown equal once the git hash, the start
time and durations are masked. Every other difference is printed; the last
line counts them. Exit status 1 when any file differs.
"""
import json
import os
import re
import struct
import sys

VOLATILE = re.compile(r"(_s$|^elapsed|^time|timing|^provenance$|^git$|^started|^finished|^written_utc|^date|^host|"
                      r"^wall|seconds|_per_second|throughput|^xxh3$|^request_digest$)")
# Digests of files that differ only in provenance (checked as files themselves).
DIGEST_KEYS = {"init"}
LOGS = {"log_score.txt", "log_train.txt", "log_styles.txt", "log_ablate.txt", "log_demo.txt"}


def strip(x):
    if isinstance(x, dict):
        return {k: strip(v) for k, v in x.items()
                if not VOLATILE.search(k) and not (k in DIGEST_KEYS and isinstance(v, str))}
    if isinstance(x, list):
        return [strip(v) for v in x]
    if isinstance(x, str) and x[:1] in "{[":
        try:
            return strip(json.loads(x))
        except ValueError:
            return x
    return x


def safetensors_equal(a, b):
    def load(data):
        n = struct.unpack("<Q", data[:8])[0]
        header = json.loads(data[8:8 + n])
        meta = header.pop("__metadata__", {})
        return header, data[8 + n:], meta
    ha, da, ma = load(a)
    hb, db, mb = load(b)
    return ha == hb and da == db and strip(ma) == strip(mb)


def text_equal(a, b):
    mask = [(rb"git [0-9a-f]+(-dirty)?", b"git G"), (rb"&quot;git&quot;: &quot;[0-9a-z-]+&quot;", b"G"),
            (rb"started [0-9TZ:-]+", b"started T"), (rb"&quot;started_utc&quot;: &quot;[0-9TZ:-]+&quot;", b"T"),
            (rb"[0-9.]+ ?(s|min|ms)\b", b"D")]
    for pattern, to in mask:
        a, b = re.sub(pattern, to, a), re.sub(pattern, to, b)
    return a == b


def equal(rel, a, b):
    if a == b:
        return True
    if rel.endswith(".json"):
        try:
            return strip(json.loads(a)) == strip(json.loads(b))
        except ValueError:
            return False
    if rel.endswith(".safetensors"):
        return safetensors_equal(a, b)
    if rel.endswith((".html", ".md", ".tex")):
        return text_equal(a, b)
    return False


def files(root):
    out = set()
    for d, _, names in os.walk(root):
        for n in names:
            if n not in LOGS and not n.endswith(".lock"):
                out.add(os.path.relpath(os.path.join(d, n), root))
    return out


def main(old, new):
    a, b = files(old), files(new)
    bad = [f"only in {old}: {f}" for f in sorted(a - b)] + [f"only in {new}: {f}" for f in sorted(b - a)]
    for rel in sorted(a & b):
        with open(os.path.join(old, rel), "rb") as fa, open(os.path.join(new, rel), "rb") as fb:
            if not equal(rel, fa.read(), fb.read()):
                bad.append(f"differs: {rel}")
    for line in bad:
        print(line)
    print(f"{len(a | b)} files, {len(bad)} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
