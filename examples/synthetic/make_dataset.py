#!/usr/bin/python3
"""A licence-clean synthetic training set for FreeMo: espeak-ng speech of the project's own sentences, its word
alignment, and 2D motion in FreeMo's 54-point layout made by a documented process (docs/synthetic-data.md).

    /usr/bin/python3 examples/synthetic/make_dataset.py OUT_DIR [--clips N] [--seconds S] [--seed K] [--quick]
    /usr/bin/python3 examples/synthetic/make_dataset.py OUT_DIR --bundled     # the held-out clip of examples/bundled

Writes OUT_DIR/manifest.txt (freemo/motion/dataset.hpp format) and, per clip, OUT_DIR/clips/synthNNN.wav (16 kHz
mono int16), .TextGrid (Praat long text format, tier 1 "words"), .npy (float32 (frames, 108), 25 fps, localised
units: neck (0, 0), y down, nose at (0, -1)) and .switches.txt (the pose-mode transitions: start, end, modes, word).

The motion has the two components FreeMo's model assumes (paper sec. 3): pose modes, held and changed by a smooth
transition that starts at a connective word of the official switch list (model/switch_keyword.hpp), and rhythmic
beats of the arms, hands and head driven by the onsets of the speech envelope, plus a little smooth noise. The arms
and hands are 2D kinematic chains, so every bone keeps its length.

Determinism: clip k depends only on (seed, k); the same seed gives byte-identical files for the same versions of
espeak-ng, sox and numpy. Needs /usr/bin/python3 with numpy, espeak-ng and sox (install-deps.sh).
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile

import numpy as np

# ---- text ------------------------------------------------------------------------------------------------------------

# The project's own sentences (training clips). Plain words only: no digits, no apostrophes.
SENTENCES = [
    "The idea is simple, but the details matter a lot.",
    "We started with a question that nobody could answer.",
    "If you look at the numbers, you see a clear pattern.",
    "So we built a small model and tested it on real speech.",
    "Most people think that learning is slow, and they are right.",
    "The river runs through the valley and into the sea.",
    "Because the weather changed, we moved the meeting indoors.",
    "This is the part of the story where things get interesting.",
    "Now imagine a city without any cars at all.",
    "The teacher explained the problem with a simple drawing.",
    "Which road should we take to reach the mountain before dark?",
    "What matters most is how you use the time you have.",
    "Actually, the first version was much faster than this one.",
    "We tried it again, and then it worked perfectly.",
    "She said that the garden looked better than ever.",
    "Between the two options, the second one is cheaper.",
    "Even a small change can make a big difference.",
    "When the lights went out, everyone started to laugh.",
    "Where do good ideas come from, and how do they grow?",
    "Today we know much more about the brain than before.",
    "Well, it is not as easy as it sounds.",
    "He walked slowly across the bridge, like an old friend.",
    "The machine listens to your voice and moves its hands.",
    "For a long time, nobody believed the results.",
    "Also, the data showed something we did not expect.",
    "It is very hard to measure happiness in a laboratory.",
    "Just think about the last time you changed your mind.",
    "The children built a tower from boxes and paper.",
    "Or maybe the answer was right in front of us.",
    "Who decides what counts as a good explanation?",
    "From the top of the hill you can see the whole town.",
    "The engineers tested every part by hand.",
    "My grandmother kept a notebook of every recipe she loved.",
    "Light travels faster than sound, so we see the storm first.",
    "The market opens early and closes late in summer.",
    "A good story has a beginning, a middle and an end.",
    "We measured the speed of the wind with a simple tool.",
    "Music can change the way we feel within seconds.",
    "The library was quiet except for the sound of rain.",
    "Our team worked through the night to finish the report.",
    "Then the doors opened and the crowd walked in.",
    "You can learn a new language if you practice every day.",
    "The old map showed a path that no longer exists.",
    "Birds follow the coast when they fly south in autumn.",
    "Nobody knew how the bridge would handle the storm.",
    "The result surprised us, but it also made sense.",
    "People remember stories better than lists of facts.",
    "The robot picked up the cup and placed it on the table.",
    "We need better tools to understand complex systems.",
    "By the end of the year, the project was finished.",
    "The painter mixed blue and yellow to make green.",
    "Every morning the baker starts work before sunrise.",
    "Good questions are often more useful than quick answers.",
    "The train was late, so we walked to the station.",
    "Plants turn sunlight into energy with remarkable skill.",
    "That was the moment when everything started to change.",
    "The students asked about the history of the building.",
    "A simple rule can produce surprisingly rich behaviour.",
    "The ocean covers most of the surface of our planet.",
    "She opened the window to let the fresh air in.",
    "The number of visitors doubled in just one month.",
    "If the plan fails, we will try something else.",
    "Our brains are always predicting what comes next.",
    "The recipe calls for flour, water and a pinch of salt.",
]

# Held out of training: the bundled clip of examples/bundled.
HELD_OUT_SENTENCES = [
    "Imagine a lighthouse that speaks to the ships at night.",
    "When the fog rolls in, the signal changes its rhythm.",
    "So every sailor knows the way home.",
]

# The official switch words (official src/nets/utils.py `parse_audio`; include/freemo/model/switch_keyword.hpp).
SWITCH_WORDS = frozenset(
    "but as to that with of the and or not which what this for because if so just about like by how from whats "
    "now very also actually who then well where even today between than when".split())

# Voices: espeak-ng's own formant voices and variants (no MBROLA voices).
VOICES = ["en-us", "en-gb", "en-gb-scotland", "en-gb-x-rp", "en-029", "en-us+f2", "en-gb+f3", "en-us+m3"]

SR_ESPEAK = 22050      # espeak-ng's output rate
SR = 16000             # the clips' rate
FPS = 25               # motion frame rate (FreeMo)
HOP = SR // FPS        # 640 samples per motion frame (40 ms)


def words_of(sentence):
    """The sentence's words as written for synthesis, and as written in the TextGrid (lower case, no punctuation)."""
    raw = sentence.split()
    spoken = [w.strip(",.?!;:") for w in raw]
    marks = [w.lower() for w in spoken]
    pauses = [w[-1] in ",.?!;:" for w in raw]  # a punctuation mark after the word
    return spoken, marks, pauses


# ---- speech ----------------------------------------------------------------------------------------------------------

def read_wav_bytes(data, what):
    """int16 samples of a canonical PCM WAV stream (espeak-ng --stdout writes placeholder sizes)."""
    if data[:4] != b"RIFF" or data[8:12] != b"WAVE":
        raise RuntimeError(f"{what}: not a WAV stream")
    pos = 12
    while pos + 8 <= len(data):
        cid, size = data[pos:pos + 4], int.from_bytes(data[pos + 4:pos + 8], "little")
        if cid == b"fmt ":
            channels = int.from_bytes(data[pos + 10:pos + 12], "little")
            rate = int.from_bytes(data[pos + 12:pos + 16], "little")
            bits = int.from_bytes(data[pos + 22:pos + 24], "little")
            if channels != 1 or bits != 16:
                raise RuntimeError(f"{what}: expected mono 16-bit, got {channels} channels, {bits} bits")
        if cid == b"data":
            body = data[pos + 8:]
            if size < len(body):
                body = body[:size]
            body = body[:len(body) // 2 * 2]
            return np.frombuffer(body, dtype="<i2").astype(np.int16), rate
        pos += 8 + size + (size & 1)
    raise RuntimeError(f"{what}: no data chunk")


def espeak(text, voice, speed, pitch, ssml=False):
    args = ["espeak-ng", "-v", voice, "-s", str(speed), "-p", str(pitch), "--stdout"]
    if ssml:
        args.append("-m")
    out = subprocess.run(args + [text], check=True, capture_output=True).stdout
    x, rate = read_wav_bytes(out, f"espeak-ng {voice}")
    if rate != SR_ESPEAK:
        raise RuntimeError(f"espeak-ng wrote {rate} Hz, expected {SR_ESPEAK}")
    return x


def trim(x, floor):
    """[first, last) samples of x whose magnitude exceeds `floor`, widened by 5 ms (within x)."""
    idx = np.flatnonzero(np.abs(x.astype(np.int32)) > floor)
    if idx.size == 0:
        return 0, 0
    m = SR_ESPEAK // 200
    return max(0, int(idx[0]) - m), min(len(x), int(idx[-1]) + 1 + m)


def split_words(x, count):
    """Splits a synthesis of `count` words separated by long breaks at its silences; None when the count differs."""
    frame = SR_ESPEAK // 200  # 5 ms
    n = len(x) // frame
    peak = np.abs(x[:n * frame].astype(np.int32)).reshape(n, frame).max(axis=1)
    active = peak > 0.02 * max(1, int(peak.max()))
    segments, start, silent = [], None, 0
    for i, a in enumerate(active):
        if a:
            if start is None:
                start = i
            silent = 0
            end = i + 1
        elif start is not None:
            silent += 1
            if silent * frame >= 0.25 * SR_ESPEAK:  # a gap of >= 250 ms ends a word
                segments.append((start * frame, end * frame))
                start = None
    if start is not None:
        segments.append((start * frame, end * frame))
    if len(segments) != count:
        return None
    return segments


def synth_sentence_words(sentence, voice, speed, pitch, cache):
    """Each word of the sentence as int16 samples at 22050 Hz, trimmed of silence."""
    spoken, _, _ = words_of(sentence)
    key = (sentence, voice, speed, pitch)
    if key in cache:
        return cache[key]
    # One call for the sentence, words separated by long breaks, then split at the silences; word by word when the
    # split does not find exactly one segment per word.
    text = "<speak>" + ' <break time="600ms"/> '.join(spoken) + "</speak>"
    x = espeak(text, voice, speed, pitch, ssml=True)
    segs = split_words(x, len(spoken))
    words = []
    if segs is not None:
        floor = 0.01 * max(1, int(np.abs(x.astype(np.int32)).max()))
        for a, b in segs:
            lo = max(0, a - SR_ESPEAK // 20)
            hi = min(len(x), b + SR_ESPEAK // 20)
            s, e = trim(x[lo:hi], floor)
            words.append(x[lo + s:lo + e])
    else:
        for w in spoken:
            y = espeak(w, voice, speed, pitch)
            s, e = trim(y, 0.01 * max(1, int(np.abs(y.astype(np.int32)).max())))
            words.append(y[s:e])
    cache[key] = words
    return words


def resample_to_16k(x22, tmpdir):
    """22050 Hz int16 -> 16 kHz int16 with sox (no dither, repeatable)."""
    src, dst = os.path.join(tmpdir, "in.wav"), os.path.join(tmpdir, "out.raw")
    write_wav(src, x22, SR_ESPEAK)
    subprocess.run(["sox", "-V1", "-D", "-R", src, "-t", "raw", "-e", "signed-integer", "-b", "16", "-c", "1",
                    "-r", str(SR), dst], check=True)
    with open(dst, "rb") as f:
        return np.frombuffer(f.read(), dtype="<i2").astype(np.int16)


def write_atomically(path, data):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def wav_bytes(x, rate):
    data = x.astype("<i2").tobytes()
    hdr = b"RIFF" + (36 + len(data)).to_bytes(4, "little") + b"WAVE"
    hdr += b"fmt " + (16).to_bytes(4, "little") + (1).to_bytes(2, "little") + (1).to_bytes(2, "little")
    hdr += rate.to_bytes(4, "little") + (2 * rate).to_bytes(4, "little") + (2).to_bytes(2, "little")
    hdr += (16).to_bytes(2, "little") + b"data" + len(data).to_bytes(4, "little")
    return hdr + data


def write_wav(path, x, rate):
    write_atomically(path, wav_bytes(x, rate))


def fmt_time(t):
    return f"{t:.4f}".rstrip("0").rstrip(".") if t != 0 else "0"


def textgrid_text(words, duration):
    """Praat long text format, one interval tier "words"; gaps between words are empty intervals."""
    iv, t = [], 0.0
    for start, end, mark in words:
        if start > t:
            iv.append((t, start, ""))
        iv.append((start, end, mark))
        t = end
    if duration > t:
        iv.append((t, duration, ""))
    out = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", f"xmax = {fmt_time(duration)}",
           "tiers? <exists>", "size = 1", "item []:", "    item [1]:", '        class = "IntervalTier"',
           '        name = "words"', "        xmin = 0", f"        xmax = {fmt_time(duration)}",
           f"        intervals: size = {len(iv)}"]
    for i, (a, b, m) in enumerate(iv, 1):
        out += [f"        intervals [{i}]:", f"            xmin = {fmt_time(a)}", f"            xmax = {fmt_time(b)}",
                f'            text = "{m}"']
    return "\n".join(out) + "\n"


def make_speech(sentences, voice, speed, pitch, rng, min_seconds, cache, tmpdir):
    """Concatenates trimmed words with pauses. Returns 16 kHz samples and [(start, end, mark)] in seconds."""
    pieces, words, n = [], [], 0
    lead = int(0.3 * SR_ESPEAK)
    pieces.append(np.zeros(lead, np.int16))
    n = lead
    for si, sentence in enumerate(sentences):
        if si > 0 and n / SR_ESPEAK >= min_seconds:
            break
        _, marks, pauses = words_of(sentence)
        audio = synth_sentence_words(sentence, voice, speed, pitch, cache)
        for wi, (w, mark, pause) in enumerate(zip(audio, marks, pauses)):
            words.append((n, n + len(w), mark))
            pieces.append(w)
            n += len(w)
            last = wi == len(audio) - 1
            gap = rng.uniform(0.35, 0.55) if last else rng.uniform(0.18, 0.28) if pause else rng.uniform(0.03, 0.09)
            g = int(round(gap * SR_ESPEAK))
            pieces.append(np.zeros(g, np.int16))
            n += g
    x22 = np.concatenate(pieces)
    x = resample_to_16k(x22, tmpdir)
    return x, [(a / SR_ESPEAK, b / SR_ESPEAK, m) for a, b, m in words]


# ---- motion ----------------------------------------------------------------------------------------------------------

L_UPPER, L_FORE = 1.70, 1.55          # upper arm and forearm, in neck-nose units
SHOULDER = np.array([1.59, 0.70])     # outward coordinates (x away from the midline, y down)
HEAD = np.array([[0.0, -1.0], [-0.22, -1.28], [0.22, -1.28], [-0.55, -1.12], [0.55, -1.12]])  # Nose REye LEye REar LEar
# Hand (u along the hand, v across toward the thumb). Fingers index, middle, ring, pinky: palm bone (length, fan
# angle), then three phalanges; the thumb: CMC bone then three bones.
FINGER_PALM = [(0.50, 0.28), (0.52, 0.08), (0.50, -0.10), (0.46, -0.27)]
FINGER_BONES = [(0.25, 0.16, 0.13), (0.28, 0.18, 0.14), (0.26, 0.17, 0.13), (0.20, 0.13, 0.11)]
FINGER_CURL = (0.5, 1.0, 1.4)         # share of the curl angle at each finger joint
THUMB_CMC = (0.18, 1.00)
THUMB_BONES = ((0.22, 0.80, 0.4), (0.17, 0.60, 0.8), (0.14, 0.45, 1.1))  # (length, angle, curl share)

# Arm key poses: wrist target (x outward, y), hand direction (radians from straight down, toward outward), finger
# curl, finger spread.
POSES = {
    "rest": (1.30, 4.10, -0.25, 0.6, 0.0),
    "low_front": (0.90, 3.30, -0.90, 0.4, 0.2),
    "chest": (0.45, 2.30, -1.90, 0.3, 0.2),
    "front_high": (0.80, 1.40, -2.60, 0.2, 0.3),
    "raise": (1.40, 0.90, 2.90, 0.1, 0.5),
    "wide": (3.40, 2.40, 1.40, 0.1, 0.6),
    "cross": (-0.40, 2.10, -1.60, 0.5, 0.1),
}
# Pose modes: (right arm, left arm).
MODES = [("rest", "rest"), ("chest", "chest"), ("raise", "rest"), ("rest", "raise"), ("wide", "wide"),
         ("cross", "low_front"), ("low_front", "cross"), ("front_high", "front_high"), ("wide", "low_front")]

CUE_MARGIN = 1.2          # successors(): margin over auto_label's thresholds
HOLD_MIN = 2.2            # s: a switch needs this much time since the previous one started
FIRST_SWITCH = 0.8        # s: no switch before this
TRANSITION = (0.4, 0.6)   # s: transition length, uniform
JITTER = 0.06             # rad: per-occurrence jitter of a mode's arm angles (uniform +-)
ONSET_MIN = 0.15          # an onset: a local maximum of the 80 ms envelope rise of at least this
ONSET_GAP = 5             # frames: onsets at least this far apart (200 ms)
BEAT_TAU = 2.5            # frames: peak time of the beat impulse response
BEAT_GAIN = {"alpha": 0.06, "beta": 0.35, "omega": 0.30, "curl": 0.30}  # per unit beat, right arm
LEFT_BEAT = 0.7           # left arm's share of the beat
ACTIVITY_BETA = 0.15      # rad of elbow flex per unit speech activity
HEAD_BEAT, SHRUG_BEAT = 0.05, 0.03   # rad per unit beat (head roll about the neck, shoulder raise)
NOISE_SIGMA_FRAMES = 8.0
NOISE = {"alpha": 0.03, "beta": 0.03, "omega": 0.04, "curl": 0.05, "spread": 0.03, "head": 0.02, "shrug": 0.01}
PARAMS = ("alpha", "beta", "omega", "curl", "spread")


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def arm_angles(pose):
    """Inverse kinematics of a key pose: (alpha, beta, omega, curl, spread), elbow outward."""
    wx, wy, delta, curl, spread = pose
    d = np.array([wx, wy]) - SHOULDER
    r = float(np.clip(np.hypot(*d), abs(L_UPPER - L_FORE) + 0.05, L_UPPER + L_FORE - 0.05))
    psi = math.atan2(d[0], d[1])
    a = math.acos((L_UPPER ** 2 + r ** 2 - L_FORE ** 2) / (2 * L_UPPER * r))
    alpha = psi + a
    elbow = SHOULDER + L_UPPER * np.array([math.sin(alpha), math.cos(alpha)])
    w = SHOULDER + r * np.array([math.sin(psi), math.cos(psi)])
    gamma = math.atan2(*(w - elbow))
    return np.array([alpha, wrap(alpha - gamma), wrap(gamma - delta), curl, spread])


def hand_points(wrist, delta, curl, spread):
    """21 OpenPose hand points (outward coordinates) of a hand at `wrist` pointing along `delta`."""
    u = np.array([math.sin(delta), math.cos(delta)])
    v = np.array([-math.cos(delta), math.sin(delta)])

    def at(p, length, ang):
        return p + length * (math.cos(ang) * u + math.sin(ang) * v)

    pts = [wrist]
    p = at(wrist, *THUMB_CMC)
    pts.append(p)
    for length, ang, share in THUMB_BONES:
        p = at(p, length, ang - share * curl)
        pts.append(p)
    for (palm, fan), bones in zip(FINGER_PALM, FINGER_BONES):
        theta = fan * (1 + spread)
        p = at(wrist, palm, theta)
        pts.append(p)
        bend = 0.0
        for length, share in zip(bones, FINGER_CURL):
            bend += share * curl
            p = at(p, length, theta - bend)
            pts.append(p)
    return np.array(pts)


def arm_points(q, shrug):
    """Shoulder, elbow, wrist and the 21 hand points of an arm with angles q (outward coordinates)."""
    alpha, beta, omega, curl, spread = q
    c, s = math.cos(shrug), math.sin(shrug)
    sh = np.array([c * SHOULDER[0] + s * SHOULDER[1], -s * SHOULDER[0] + c * SHOULDER[1]])  # raised by `shrug`
    elbow = sh + L_UPPER * np.array([math.sin(alpha), math.cos(alpha)])
    gamma = alpha - beta
    wrist = elbow + L_FORE * np.array([math.sin(gamma), math.cos(gamma)])
    return sh, elbow, wrist, hand_points(wrist, gamma - omega, curl, spread)


def frame_vector(qr, ql, head, shrug):
    """One frame in the freemo54 layout, flattened (x0, y0, x1, y1, ...)."""
    out = np.zeros((54, 2))
    c, s = math.cos(head), math.sin(head)
    out[[0, 8, 9, 10, 11]] = HEAD @ np.array([[c, s], [-s, c]])  # rigid roll about the neck
    for q, side in ((qr, -1.0), (ql, 1.0)):
        sh, el, wr, hand = arm_points(q, shrug)
        flip = np.array([side, 1.0])
        if side < 0:
            out[2], out[3], out[4], out[33:54] = sh * flip, el * flip, wr * flip, hand * flip
        else:
            out[5], out[6], out[7], out[12:33] = sh * flip, el * flip, wr * flip, hand * flip
    return out.reshape(-1)


def static_cues(mode_a, mode_b, flex=0.0, margin=1.0):
    """auto_label's four position cues between two static modes, each arm's elbow flexed by `flex` more, with the
    thresholds times `margin`: (distance, angle, offset, position) positive."""
    def hands(mode):
        qr, ql = arm_angles(POSES[mode[0]]), arm_angles(POSES[mode[1]])
        qr[1] += flex
        ql[1] += flex
        f = frame_vector(qr, ql, 0.0, 0.0).reshape(54, 2)
        return f[12:33], f[33:54]
    (la, ra), (lb, rb) = hands(mode_a), hands(mode_b)

    def feats(l, r):
        d = np.abs(r - l)
        return (np.mean(np.hypot(*(l - r).T)), np.mean(np.arctan(d[:, 1] / (d[:, 0] + 1e-9))), d[:, 1].mean(),
                d[:, 0].mean(), np.concatenate([l.mean(0), r.mean(0)]))
    fa, fb = feats(la, ra), feats(lb, rb)
    return (abs(fa[0] - fb[0]) > 0.9 * margin, abs(fa[1] - fb[1]) > 0.3 * margin,
            abs(fa[2] - fb[2]) > 1.5 * margin or abs(fa[3] - fb[3]) > 1.5 * margin,
            bool(np.any(np.abs(fa[4] - fb[4]) > 1.5 * margin)))


def successors():
    """Allowed transitions: pairs of modes whose static hands pass at least 3 of auto_label's 4 position cues with
    thresholds CUE_MARGIN times the official ones, with the elbows as they are and flexed by the most speech activity
    adds (ACTIVITY_BETA), so that a transition between the two is seen as a pose-mode change."""
    return {i: [j for j in range(len(MODES)) if j != i and
                all(sum(static_cues(MODES[i], MODES[j], f, CUE_MARGIN)) >= 3 for f in (0.0, ACTIVITY_BETA))]
            for i in range(len(MODES))}


def gaussian_smooth(x, sigma):
    r = int(math.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    xp = np.pad(x, (r, r), mode="edge")
    return np.convolve(xp, k, mode="valid")


def smooth_noise(rng, n, std):
    """Gaussian noise smoothed by a Gaussian kernel (sigma NOISE_SIGMA_FRAMES), rescaled to standard deviation std."""
    sigma = NOISE_SIGMA_FRAMES
    r = int(math.ceil(3 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= math.sqrt((k ** 2).sum())  # unit variance for white input
    w = rng.standard_normal(n + 2 * r)
    return std * np.convolve(w, k, mode="valid")


def speech_drives(x, frames):
    """Per motion frame: envelope e (0..1), beat b (onset impulses through an impulse response), activity a."""
    xs = x[:frames * HOP].astype(np.float64) / 32768.0
    rms = np.sqrt(np.mean(xs.reshape(frames, HOP) ** 2, axis=1))
    db = 20 * np.log10(rms + 1e-5)
    e = np.clip((db - (db.max() - 40.0)) / 40.0, 0.0, 1.0)
    rise = np.maximum(0.0, e - np.concatenate([e[:2], e[:-2]]))  # rise over 80 ms
    impulses = np.zeros(frames)
    last = -ONSET_GAP
    for k in range(1, frames - 1):
        if rise[k] >= ONSET_MIN and rise[k] >= rise[k - 1] and rise[k] > rise[k + 1] and k - last >= ONSET_GAP:
            impulses[k] = rise[k]
            last = k
    j = np.arange(0, int(4 * BEAT_TAU) + 1, dtype=np.float64)
    h = (j / BEAT_TAU) * np.exp(1 - j / BEAT_TAU)  # peak 1 at BEAT_TAU frames
    b = np.convolve(impulses, h)[:frames]
    a = gaussian_smooth(e, 8.0)
    return e, b, a


def min_jerk(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10 - 15 * u + 6 * u * u)


def make_motion(x, words, rng):
    """The clip's motion (frames, 108) float32 and its transitions [(start, end, from, to, word)]."""
    frames = len(x) // HOP
    t = np.arange(frames) / FPS
    succ = successors()
    base = {name: arm_angles(p) for name, p in POSES.items()}

    def occurrence(mode):
        jit = np.array([JITTER, JITTER, JITTER, 0.0, 0.0])
        return (base[MODES[mode][0]] + rng.uniform(-1, 1, 5) * jit, base[MODES[mode][1]] + rng.uniform(-1, 1, 5) * jit)

    mode = int(rng.integers(len(MODES)))
    cur = occurrence(mode)
    qr = np.tile(cur[0], (frames, 1))
    ql = np.tile(cur[1], (frames, 1))
    transitions, last = [], -1e9
    duration = frames / FPS
    for start, _, mark in words:
        if mark not in SWITCH_WORDS or start < FIRST_SWITCH or start - last < HOLD_MIN:
            continue
        length = rng.uniform(*TRANSITION)
        if start + length > duration:
            break
        nxt = int(rng.choice(succ[mode]))
        new = occurrence(nxt)
        s = min_jerk((t - start) / length)[:, None]
        sel = t >= start
        qr[sel] = (cur[0] + (new[0] - cur[0]) * s)[sel]
        ql[sel] = (cur[1] + (new[1] - cur[1]) * s)[sel]
        transitions.append((start, start + length, mode, nxt, mark))
        mode, cur, last = nxt, new, start
    _, b, a = speech_drives(x, frames)
    b_left = np.concatenate([[0.0], b[:-1]])  # one frame later
    for k, name in enumerate(PARAMS):
        g = BEAT_GAIN.get(name, 0.0)
        qr[:, k] += g * b + smooth_noise(rng, frames, NOISE[name])
        ql[:, k] += LEFT_BEAT * g * b_left + smooth_noise(rng, frames, NOISE[name])
    qr[:, 1] += ACTIVITY_BETA * a
    ql[:, 1] += ACTIVITY_BETA * a
    head = HEAD_BEAT * b_left + smooth_noise(rng, frames, NOISE["head"])
    shrug = SHRUG_BEAT * b + smooth_noise(rng, frames, NOISE["shrug"])
    motion = np.stack([frame_vector(qr[i], ql[i], head[i], shrug[i]) for i in range(frames)]).astype(np.float32)
    return motion, transitions


def npy_bytes(a):
    import io
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a, dtype="<f4"))
    return buf.getvalue()


# ---- clips -----------------------------------------------------------------------------------------------------------

def clip_rng(seed, index):
    return np.random.Generator(np.random.PCG64([seed, index]))


def make_clip(index, seed, seconds, sentences, cache, tmpdir, voice=None):
    """A clip's speech: voice, speed (words per minute) and pitch drawn from the clip's generator, sentences in a
    drawn order; `voice` = (voice, speed, pitch) fixes them and keeps the sentences in order (the bundled clip)."""
    rng = clip_rng(seed, index)
    v = VOICES[int(rng.integers(len(VOICES)))]
    speed = int(rng.integers(140, 176))
    pitch = int(rng.integers(35, 66))
    if voice:
        v, speed, pitch = voice
    order = list(sentences) if voice else [sentences[i] for i in rng.permutation(len(sentences))]
    x, words = make_speech(order, v, speed, pitch, rng, seconds, cache, tmpdir)
    return rng, x, words, (v, speed, pitch)


def write_clip(stem, x, words, motion=None, transitions=None):
    duration = len(x) / SR
    write_wav(stem + ".wav", x, SR)
    write_atomically(stem + ".TextGrid", textgrid_text(words, duration).encode())
    if motion is not None:
        write_atomically(stem + ".npy", npy_bytes(motion))
        lines = ["# start_s end_s from_mode to_mode word (modes: " +
                 ", ".join(f"{i} {r}/{l}" for i, (r, l) in enumerate(MODES)) + ")"]
        lines += [f"{a:.4f} {b:.4f} {m} {n} {w}" for a, b, m, n, w in transitions]
        write_atomically(stem + ".switches.txt", ("\n".join(lines) + "\n").encode())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir")
    ap.add_argument("--clips", type=int, default=40, help="number of clips (default 40)")
    ap.add_argument("--seconds", type=float, default=12.0, help="minimum speech per clip, seconds (default 12)")
    ap.add_argument("--seed", type=int, default=1, help="seed (default 1)")
    ap.add_argument("--quick", action="store_true", help="3 clips of at least 8 s (for tests)")
    ap.add_argument("--bundled", action="store_true",
                    help="write only the held-out clip speech.wav and speech.TextGrid into OUT_DIR")
    args = ap.parse_args(argv)
    if args.quick:
        args.clips, args.seconds = 3, 8.0
    if args.clips < 1 or not (args.seconds > 0) or args.seed < 0:
        ap.error("--clips must be >= 1, --seconds > 0 and --seed >= 0")
    if set(SENTENCES) & set(HELD_OUT_SENTENCES):
        raise RuntimeError("a held-out sentence is also a training sentence")
    os.makedirs(args.out_dir, exist_ok=True)
    cache = {}
    with tempfile.TemporaryDirectory() as tmpdir:
        if args.bundled:
            _, x, words, _ = make_clip(0, 0, 1e9, HELD_OUT_SENTENCES, cache, tmpdir, voice=("en-us", 170, 50))
            write_clip(os.path.join(args.out_dir, "speech"), x, words)
            print(f"wrote {args.out_dir}/speech.wav ({len(x) / SR:.2f} s) and speech.TextGrid ({len(words)} words)")
            return 0
        clip_dir = os.path.join(args.out_dir, "clips")
        os.makedirs(clip_dir, exist_ok=True)
        n_val = max(1, (args.clips + 9) // 10) if args.clips > 1 else 0
        manifest = ["# Synthetic FreeMo training set: examples/synthetic/make_dataset.py "
                    f"--clips {args.clips} --seconds {args.seconds:g} --seed {args.seed}",
                    "# <audio> <motion> <split> speaker=<name>; voice, speed (words/min), pitch per clip in the comment"]
        total = 0.0
        for k in range(args.clips):
            rng, x, words, (v, speed, pitch) = make_clip(k, args.seed, args.seconds, SENTENCES, cache, tmpdir)
            motion, transitions = make_motion(x, words, rng)
            stem = f"synth{k:03d}"
            write_clip(os.path.join(clip_dir, stem), x, words, motion, transitions)
            split = "val" if k >= args.clips - n_val else "train"
            manifest.append(f"clips/{stem}.wav clips/{stem}.npy {split} speaker=synthetic  "
                            f"# {v} -s {speed} -p {pitch}, {len(x) / SR:.2f} s, {len(transitions)} switches")
            total += len(x) / SR
        write_atomically(os.path.join(args.out_dir, "manifest.txt"), ("\n".join(manifest) + "\n").encode())
    print(f"wrote {args.clips} clips ({total:.1f} s of speech) and {args.out_dir}/manifest.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
