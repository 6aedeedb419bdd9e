#!/usr/bin/python3
"""Accuracy and speed of `talkbench align` on speech with exact phone truth.

Two synthesisers give speech whose phone starts are known exactly:

  flite     `talkbench synth --layout vocaset --subjects 12 --sentences 40`
            (480 utterances of about 3-4 s; 3 voices, each subject its own
            pitch and rate): the corpus's own alignments/<id>.TextGrid are
            flite's segment times.
  espeak-ng libespeak-ng through ctypes (AUDIO_OUTPUT_SYNCHRONOUS, phoneme
            events): 120 utterances, voices en-us and en (British), rates 140,
            175 and 210 words per minute, written as an LJSpeech-layout corpus
            (22.05 kHz wavs + metadata.csv); the truth is each phoneme event's
            audio position (1 ms resolution), its phonemes mapped to ARPABET
            (ESPEAK_TO_ARPABET below). A phoneme that maps to two ARPABET
            phones (A@ -> AA R, @L -> AH L, ...) has a true start for its
            first phone only: the second is aligned but not counted.

The aligner is given the true phone sequence (the truth's phones grouped into
its words, `talkbench align --phones-from`), so that the error measures the
boundaries alone. For flite it is also run the normal way, with g2p's phones
of the transcript, when this build has speech/g2p.h (`talkbench g2p` works):
then the two phone sequences are matched by edit distance on the phones
without stress and only matched phones are compared (the share matched is
printed).

How a boundary error is counted: for every non-silence phone, truth and
alignment matched phone by phone in the same sequence, |aligned start - true
start|. Reported: mean, median, the share within 20 ms and within 50 ms. For
flite also: the share of true B, P, M phones whose centre the alignment
places within one 30 fps frame (1/30 s) of the true centre (closure events of
the d_close metrics, DESIGN.md section 5).

Speed (medians of --repeats runs, page cache warm):
  rtf         `align --dataset --threads 1` over the flite corpus: wall time /
              audio time, process start and model load included;
  one file    `align --audio` of one utterance of about 5 s (process start,
              model load, audio read and TextGrid write included);
  dataset     the 480-utterance flite corpus with --threads 2 (wall time).
Goals: mean <= 20 ms (flite), <= 25 ms (espeak-ng), >= 90 % within 50 ms on
both, >= 95 % of closures within one frame, rtf <= 0.04, one 5 s file under
0.2 s, the dataset within 120 s.

  /usr/bin/python3 bench/align_accuracy.py [--talkbench build/runners/talkbench]
      [--work DIR] [--repeats 3] [--espeak 120]
"""
import argparse
import array
import ctypes
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import wave

# --- TextGrid (the long format talkbench writes) -----------------------------


def read_textgrid(path):
    """{tier name: [(start, end, label)]} of a long-format TextGrid."""
    tiers, name, cur, iv = {}, None, None, {}
    with open(path, encoding="utf-8") as f:
        for line in f:
            s = line.strip()
            m = re.match(r'name = "(.*)"$', s)
            if m:
                name = m.group(1).replace('""', '"')
                cur = tiers.setdefault(name, [])
                continue
            m = re.match(r"(xmin|xmax) = (\S+)$", s)
            if m and cur is not None:
                iv[m.group(1)] = float(m.group(2))
                continue
            m = re.match(r'text = "(.*)"$', s)
            if m and cur is not None:
                cur.append((iv["xmin"], iv["xmax"], m.group(1).replace('""', '"')))
    return tiers


def write_textgrid(path, duration, words, phones):
    """A long-format TextGrid of (start, end, label) tiers that tile [0, duration]."""
    def tier(name, ivs):
        out = ['        class = "IntervalTier"', f'        name = "{name}"', "        xmin = 0",
               f"        xmax = {duration!r}", f"        intervals: size = {len(ivs)}"]
        for i, (a, b, lab) in enumerate(ivs, 1):
            out += [f"        intervals [{i}]:", f"            xmin = {a!r}", f"            xmax = {b!r}",
                    f'            text = "{lab}"']
        return out
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", f"xmax = {duration!r}",
             "tiers? <exists> ", "size = 2", "item []:"]
    for k, (name, ivs) in enumerate((("words", words), ("phones", phones)), 1):
        lines.append(f"    item [{k}]:")
        lines += tier(name, ivs)
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


def tile(ivs, duration):
    """Fills gaps with empty labels so the intervals tile [0, duration]."""
    out, t = [], 0.0
    for a, b, lab in ivs:
        if a > t + 1e-9:
            out.append((t, a, ""))
        out.append((a, b, lab))
        t = b
    if t < duration - 1e-9:
        out.append((t, duration, ""))
    return out


def base(p):
    return p.rstrip("012").upper()


# --- espeak-ng ------------------------------------------------------------------

# espeak-ng's English phoneme mnemonics (phsource/ph_english*) to ARPABET.
ESPEAK_TO_ARPABET = {
    "a": ["AE"], "aa": ["AE"], "a#": ["AH"], "A:": ["AA"], "A@": ["AA", "R"], "A": ["AA"], "0": ["AA"], "0#": ["AA"],
    "O:": ["AO"], "O": ["AO"], "O2": ["AA"], "O@": ["AO", "R"], "o@": ["AO", "R"], "e": ["EH"], "E": ["EH"], "e@": ["EH", "R"],
    "E2": ["EH"], "i": ["IY"], "i:": ["IY"], "I": ["IH"], "I2": ["IH"], "I#": ["IH"], "i@": ["IH", "R"],
    "i@3": ["IH", "R"], "IR": ["IH", "R"], "u:": ["UW"], "U": ["UH"], "U@": ["UH", "R"], "V": ["AH"], "@": ["AH"],
    "@2": ["AH"], "@5": ["AH"], "@#": ["AH"], "3": ["ER"], "3:": ["ER"], "@L": ["AH", "L"], "aI": ["AY"],
    "aI@": ["AY", "ER"], "aI3": ["AY", "ER"], "aU": ["AW"], "aU@": ["AW", "ER"], "eI": ["EY"], "oU": ["OW"],
    "oU#": ["OW"], "OI": ["OY"], "u": ["UW"], "y": ["UW"], "ju:": ["Y", "UW"],
    "p": ["P"], "b": ["B"], "t": ["T"], "d": ["D"], "k": ["K"], "g": ["G"], "f": ["F"], "v": ["V"], "T": ["TH"],
    "D": ["DH"], "s": ["S"], "z": ["Z"], "S": ["SH"], "Z": ["ZH"], "tS": ["CH"], "dZ": ["JH"], "h": ["HH"],
    "m": ["M"], "n": ["N"], "N": ["NG"], "l": ["L"], "r": ["R"], "w": ["W"], "j": ["Y"], "t#": ["T"], "d#": ["D"],
    "n-": ["N"], "m-": ["M"], "l/": ["L"], "L": ["L"], "r-": ["R"], "?": ["T"], "x": ["K"], "t2": ["T"], "d2": ["D"],
    "z/": ["Z"], "s/": ["S"],
}
MODIFIERS = {"'", ",", "%", ";", "=", ":"}
VOWELS = {"AA", "AE", "AH", "AO", "AW", "AY", "EH", "ER", "EY", "IH", "IY", "OW", "OY", "UH", "UW"}


class Espeak:
    """libespeak-ng in synchronous mode with phoneme events (mnemonic names)."""

    class Event(ctypes.Structure):
        _fields_ = [("type", ctypes.c_int), ("uid", ctypes.c_uint), ("text_position", ctypes.c_int),
                    ("length", ctypes.c_int), ("audio_position", ctypes.c_int), ("sample", ctypes.c_int),
                    ("user_data", ctypes.c_void_p), ("id", ctypes.c_char * 8)]

    def __init__(self):
        self.lib = ctypes.CDLL("libespeak-ng.so.1")
        cb_type = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_short), ctypes.c_int,
                                   ctypes.POINTER(Espeak.Event))
        self.rate = self.lib.espeak_Initialize(2, 0, None, 1)  # AUDIO_OUTPUT_SYNCHRONOUS, phoneme events
        if self.rate <= 0:
            raise RuntimeError("espeak_Initialize failed")
        self.cb = cb_type(self._callback)
        self.lib.espeak_SetSynthCallback(self.cb)

    def _callback(self, wav, n, ev):
        if wav and n > 0:
            self.samples.extend(wav[:n])
        i = 0
        while ev[i].type != 0:
            e = ev[i]
            self.events.append((e.type, e.audio_position / 1000.0, e.text_position, e.length,
                                e.id.decode("utf-8", "replace") if e.type == 7 else ""))
            i += 1
        return 0

    def synth(self, text, voice, wpm):
        """(int16 samples, rate, words [(s, e, w)], phones [(s, e, arpabet, counted)], unmapped)."""
        self.samples, self.events = [], []
        self.lib.espeak_SetVoiceByName(voice.encode())
        self.lib.espeak_SetParameter(1, wpm, 0)
        b = text.encode()
        self.lib.espeak_Synth(b, len(b) + 1, 0, 1, 0, 0, None, None)
        self.lib.espeak_Synchronize()
        duration = len(self.samples) / self.rate
        # Phoneme starts; a phoneme ends where the next event (phoneme, pause, end) starts.
        marks = []  # (time, label or None for a pause/end, word index)
        word = -1
        word_spans = []
        for typ, t, pos, length, name in self.events:
            if typ == 1:  # WORD
                word += 1
                word_spans.append([text[pos - 1:pos - 1 + length], None, None])
            elif typ == 7 and name in MODIFIERS:
                continue  # a mark on the phoneme before, not a phoneme of its own
            elif typ == 7:
                marks.append((t, None if name.startswith("_") else name, word))
            elif typ in (5, 6):  # END, MSG_TERMINATED
                marks.append((t, None, word))
        phones, unmapped = [], set()
        for k, (t, name, w) in enumerate(marks):
            if name is None:
                continue
            end = marks[k + 1][0] if k + 1 < len(marks) else duration
            end = min(end, duration)
            if end <= t:
                continue
            arpa = ESPEAK_TO_ARPABET.get(name)
            if arpa is None:
                unmapped.add(name)
                arpa = None
            if arpa is None:
                phones.append([t, end, None, False, w])
                continue
            step = (end - t) / len(arpa)
            for j, p in enumerate(arpa):
                lab = p + ("1" if p in VOWELS else "")
                phones.append([t + j * step, t + (j + 1) * step, lab, j == 0, w])
        for p in phones:
            ws = word_spans[p[4]] if 0 <= p[4] < len(word_spans) else None
            if ws is not None:
                ws[1] = p[0] if ws[1] is None else ws[1]
                ws[2] = p[1]
        return duration, phones, word_spans, unmapped


def make_espeak_corpus(root, truth_dir, n, sentences):
    """An LJSpeech-layout corpus of n espeak-ng utterances and their truth TextGrids.
    Returns {id: set of uncounted phone indices} and the unmapped phoneme names."""
    es = Espeak()
    os.makedirs(os.path.join(root, "wavs"), exist_ok=True)
    os.makedirs(truth_dir, exist_ok=True)
    uncounted, unmapped_all, meta = {}, set(), []
    voices, rates = ["en-us", "en"], [140, 175, 210]
    made = 0
    i = 0
    while made < n and i < 4 * n:
        text = sentences[i % len(sentences)]
        voice, wpm = voices[i % 2], rates[(i // 2) % 3]
        i += 1
        duration, phones, words, unmapped = es.synth(text, voice, wpm)
        unmapped_all |= unmapped
        if any(p[2] is None for p in phones):
            continue  # a phoneme without an ARPABET counterpart: leave the utterance out
        uid = f"LJ001-{made + 1:04d}"
        with wave.open(os.path.join(root, "wavs", uid + ".wav"), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(es.rate)
            w.writeframes(array.array("h", es.samples).tobytes())
        ph = tile([(a, b, lab) for a, b, lab, _, _ in phones], duration)
        wd = tile([(a, b, w.lower().strip(".,;:!?")) for w, a, b in words if a is not None], duration)
        write_textgrid(os.path.join(truth_dir, uid + ".TextGrid"), duration, wd, ph)
        uncounted[uid] = {k for k, p in enumerate(phones) if not p[3]}
        meta.append(f"{uid}|{text}|{text}")
        made += 1
    with open(os.path.join(root, "metadata.csv"), "w") as f:
        f.write("\n".join(meta) + "\n")
    return uncounted, unmapped_all


# --- scoring --------------------------------------------------------------------


def speech_phones(tiers):
    return [iv for iv in tiers["phones"] if iv[2] not in ("", "sil", "sp")]


def match(truth, aligned):
    """Index pairs of phones matched by edit distance on their base labels."""
    n, m = len(truth), len(aligned)
    if [base(p[2]) for p in truth] == [base(p[2]) for p in aligned]:
        return [(i, i) for i in range(n)]
    d = [[0] * (m + 1) for _ in range(n + 1)]
    for i in range(n + 1):
        d[i][0] = i
    for j in range(m + 1):
        d[0][j] = j
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1,
                          d[i - 1][j - 1] + (0 if base(truth[i - 1][2]) == base(aligned[j - 1][2]) else 1))
    pairs, i, j = [], n, m
    while i > 0 and j > 0:
        if d[i][j] == d[i - 1][j - 1] + (0 if base(truth[i - 1][2]) == base(aligned[j - 1][2]) else 1):
            if base(truth[i - 1][2]) == base(aligned[j - 1][2]):
                pairs.append((i - 1, j - 1))
            i, j = i - 1, j - 1
        elif d[i][j] == d[i - 1][j] + 1:
            i -= 1
        else:
            j -= 1
    return pairs[::-1]


def score(truth_dir, aligned_dir, ids, uncounted=None, closures=False):
    errs, per_utt, n_truth, n_matched = [], [], 0, 0
    clos_n, clos_ok, missing, identical = 0, 0, [], 0
    for uid in ids:
        ap = os.path.join(aligned_dir, uid + ".TextGrid")
        if not os.path.exists(ap):
            missing.append(uid)
            continue
        t = speech_phones(read_textgrid(os.path.join(truth_dir, uid + ".TextGrid")))
        a = speech_phones(read_textgrid(ap))
        skip = uncounted.get(uid, set()) if uncounted else set()
        pairs = match(t, a)
        identical += [base(p[2]) for p in t] == [base(p[2]) for p in a]
        n_truth += len(t) - len(skip)
        e_utt = []
        for i, j in pairs:
            if i in skip:
                continue
            n_matched += 1
            e = abs(a[j][0] - t[i][0])
            errs.append(e)
            e_utt.append((e, i))
            if closures and base(t[i][2]) in ("B", "P", "M"):
                clos_n += 1
                clos_ok += abs((a[j][0] + a[j][1]) / 2 - (t[i][0] + t[i][1]) / 2) <= 1 / 30
        if e_utt:
            worst = max(e_utt)
            i = worst[1]
            ctx = " ".join(base(p[2]) for p in t[max(0, i - 2):i + 3])
            per_utt.append((statistics.mean(e for e, _ in e_utt), uid, worst[0], t[i][2], t[i][0], ctx))
    r = {"utterances": len(ids) - len(missing), "missing": missing, "phones": len(errs),
         "matched_share": n_matched / n_truth if n_truth else float("nan"), "identical": identical}
    if errs:
        r.update(mean_ms=1000 * statistics.mean(errs), median_ms=1000 * statistics.median(errs),
                 within_20ms=sum(e <= 0.020 for e in errs) / len(errs),
                 within_50ms=sum(e <= 0.050 for e in errs) / len(errs))
    if closures:
        r["closures"] = clos_n
        r["closures_within_frame"] = clos_ok / clos_n if clos_n else float("nan")
    r["worst"] = sorted(per_utt, reverse=True)[:5]
    return r


def show(title, r):
    print(f"\n{title}: {r['utterances']} utterances, {r['phones']} phone starts compared"
          f" ({100 * r['matched_share']:.1f} % of the true phones matched;"
          f" {r['identical']} utterances with the true phone sequence exactly)")
    if r["missing"]:
        print(f"  not aligned: {len(r['missing'])} ({', '.join(r['missing'][:5])} ...)")
    if "mean_ms" in r:
        print(f"  mean {r['mean_ms']:.1f} ms, median {r['median_ms']:.1f} ms, within 20 ms {100 * r['within_20ms']:.1f} %,"
              f" within 50 ms {100 * r['within_50ms']:.1f} %")
    if "closures" in r:
        print(f"  B/P/M closure centres within one 30 fps frame: {100 * r['closures_within_frame']:.1f} % of {r['closures']}")
    print("  worst utterances (mean error; its largest error, at which true phone and start, context):")
    for mean, uid, e, lab, t0, ctx in r["worst"]:
        print(f"    {uid}: mean {1000 * mean:.1f} ms; {1000 * e:.0f} ms at {lab} ({t0:.2f} s) in [{ctx}]")


def cpu_of_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run(cmd, quiet=False, cpu=None):
    """Wall time of a command (and, with cpu=[], its CPU time appended to cpu)."""
    c0 = cpu_of_children()
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if cpu is not None:
        cpu.append(cpu_of_children() - c0)
    if not quiet:
        print("  $ " + " ".join(cmd) + f"   ({dt:.2f} s, exit {p.returncode})")
    if p.returncode not in (0, 1):
        sys.stderr.write(p.stdout + p.stderr)
        raise SystemExit(f"{cmd[0]} failed with exit {p.returncode}")
    return dt, p


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--talkbench", default=os.path.join("build", "runners", "talkbench"))
    ap.add_argument("--work", default="", help="working folder (default a temporary one, removed)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--espeak", type=int, default=120, help="espeak-ng utterances")
    ap.add_argument("--seed", default="1")
    args = ap.parse_args()
    tb = os.path.abspath(args.talkbench)
    work = args.work or tempfile.mkdtemp(prefix="tb_align_bench_")
    os.makedirs(work, exist_ok=True)
    print(f"talkbench: {tb}\nwork: {work}")
    try:
        # flite corpus (vertices at 30 fps only to keep the disk use down; align reads the wavs).
        flite = os.path.join(work, "flite")
        if not os.path.exists(os.path.join(flite, "synth.json")):
            run([tb, "synth", "--layout", "vocaset", "--subjects", "12", "--sentences", "40", "--seed", args.seed,
                 "--fps", "30", "--quiet", "--out", flite])
        truth = os.path.join(flite, "alignments")
        ids = sorted(f[:-9] for f in os.listdir(truth) if f.endswith(".TextGrid"))
        audio_s = 0.0
        for uid in ids:
            with wave.open(os.path.join(flite, "wav", uid + ".wav")) as w:
                audio_s += w.getnframes() / w.getframerate()
        print(f"flite corpus: {len(ids)} utterances, {audio_s:.1f} s of audio")

        out = os.path.join(work, "flite_aligned")
        base_cmd = [tb, "align", "--dataset", "vocaset:" + flite, "--phones-from", truth, "--out-dir", out,
                    "--force", "--quiet"]
        t2 = [run(base_cmd + ["--threads", "2"])[0] for _ in range(args.repeats)]
        c1 = []
        t1 = [run(base_cmd + ["--threads", "1"], cpu=c1)[0] for _ in range(args.repeats)]
        show("flite, true phones", score(truth, out, ids, closures=True))

        # The normal use: g2p's phones of the transcript (the words of the corpus's TextGrids).
        have_g2p = subprocess.run([tb, "g2p", "bob"], capture_output=True).returncode == 0
        if have_g2p:
            out_g2p = os.path.join(work, "flite_g2p")
            run([tb, "align", "--dataset", "vocaset:" + flite, "--out-dir", out_g2p, "--force", "--quiet",
                 "--threads", "2"])
            show("flite, g2p phones of the transcript", score(truth, out_g2p, ids, closures=True))
        else:
            print("\nflite, g2p phones: skipped (this build has no working `talkbench g2p`)")

        # One file of about 5 s.
        lengths = []
        for uid in ids:
            with wave.open(os.path.join(flite, "wav", uid + ".wav")) as w:
                lengths.append((abs(w.getnframes() / w.getframerate() - 5.0), w.getnframes() / w.getframerate(), uid))
        _, one_s, one = min(lengths)
        one_cmd = [tb, "align", "--audio", os.path.join(flite, "wav", one + ".wav"), "--phones-from",
                   os.path.join(truth, one + ".TextGrid"), "--out", os.path.join(work, "one.TextGrid")]
        t_one = [run(one_cmd, quiet=k > 0)[0] for k in range(max(args.repeats, 5))]

        # espeak-ng corpus.
        sentences = SENTENCES
        es_root = os.path.join(work, "espeak")
        es_truth = os.path.join(work, "espeak_truth")
        shutil.rmtree(es_root, ignore_errors=True)
        shutil.rmtree(es_truth, ignore_errors=True)
        uncounted, unmapped = make_espeak_corpus(es_root, es_truth, args.espeak, sentences)
        es_ids = sorted(uncounted)
        if unmapped:
            print(f"\nespeak-ng phonemes without an ARPABET counterpart (their utterances left out): {sorted(unmapped)}")
        es_out = os.path.join(work, "espeak_aligned")
        run([tb, "align", "--dataset", "ljspeech:" + es_root, "--phones-from", es_truth, "--out-dir", es_out,
             "--force", "--quiet", "--threads", "2"])
        show("espeak-ng, true phones", score(es_truth, es_out, es_ids, uncounted=uncounted))

        print("\nspeed (medians of the runs above; process start and model load included):")
        print(f"  {len(ids)} utterances ({audio_s:.0f} s) with --threads 2: {statistics.median(t2):.1f} s"
              f" (runs {', '.join(f'{t:.1f}' for t in t2)}; goal <= 120 s)")
        print(f"  one core (--threads 1): {statistics.median(t1):.1f} s wall, {statistics.median(c1):.1f} s CPU;"
              f" real-time factor {statistics.median(t1) / audio_s:.4f} by wall time,"
              f" {statistics.median(c1) / audio_s:.4f} by CPU time (goal <= 0.04)")
        scale = 480 * 4.0 / audio_s
        print(f"  (a VOCAset-size set of 480 x 4 s = 1920 s at that rate: about"
              f" {statistics.median(t2) * scale:.0f} s with --threads 2)")
        print(f"  load average during the run: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        print(f"  one file of {one_s:.2f} s (`align --audio`): {statistics.median(t_one):.3f} s (goal < 0.2 s)")
    finally:
        if not args.work:
            shutil.rmtree(work, ignore_errors=True)


# Texts for espeak-ng: the synthetic corpus's sentences are flite's; these are
# others, so the two corpora do not share their words.
SENTENCES = [
    "the quick brown fox jumps over the lazy dog",
    "she sells sea shells by the sea shore",
    "a big black bug bit a big black bear",
    "peter piper picked a peck of pickled peppers",
    "my mother makes marvellous muffins every morning",
    "the boat floated past the pebble beach",
    "please put the empty bottles in the box",
    "we watched the bright moon above the mountains",
    "bring a blanket and a pillow for the trip",
    "the pilot parked the plane beside the hangar",
    "maybe we can meet for lunch at the museum",
    "the puppy chewed my brand new slippers",
    "a bumble bee landed on the purple flower",
    "the map shows every path through the park",
    "my brother bought a bicycle from a neighbour",
    "the band played music until midnight",
    "please pass the butter and the bread",
    "the baby smiled when she saw the balloon",
    "the river bends before it meets the bay",
    "many people prefer to travel by bus",
    "the problem was simpler than we imagined",
    "a small boy climbed up the apple tree",
    "the members of the club met in the basement",
    "bob made a big mistake with the budget",
    "the painter mixed blue and white paint",
    "the football team practised in the rain",
    "mom baked a pumpkin pie for the party",
    "the library opens at nine on monday",
    "the birds began to sing before dawn",
    "the plumber fixed the pipe beneath the sink",
    "my best friend moved to another city",
    "the ambulance stopped beside the bridge",
    "a warm bath helps me sleep better",
    "the computer program printed the report",
    "the bakery sells bagels and muffins",
    "the campers built a fire by the lake",
    "his umbrella blew away in the storm",
    "the museum bought a famous painting",
    "the prime minister spoke about the economy",
    "please remember to bring your passport",
    "the old man walked slowly to the market",
    "the tiny mouse ran under the cupboard",
]

if __name__ == "__main__":
    main()
