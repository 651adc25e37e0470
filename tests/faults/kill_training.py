"""`freemo train --checkpoint-every 1` killed with SIGKILL at random moments, then resumed, ends with the same file.

    kill_training.py FREEMO WORKDIR [--steps N] [--kills K] [--seed S] -- TRAIN_OPTIONS...

Trains N steps uninterrupted (WORKDIR/straight/model.freemo), then runs the same training in WORKDIR/killed and
kills it K times at seeded random moments, each time starting it again (with --resume once a model file exists).
After every kill the model file, when there is one, must pass `freemo inspect` (its checksums verify). A last
--resume runs to N steps; its file must equal the uninterrupted one byte for byte.

Temporary files: a killed write leaves ".model.freemo.tmp-PID-..." behind, and the next write of the model removes
those of processes that no longer exist once they are over a minute old (io/atomic_file.hpp). Before the last
resume the test ages every leftover by two minutes and adds three of its own (dead process and old; dead process
and new; living process and old); afterwards only the last two may remain.
"""
import argparse
import os
import random
import shutil
import subprocess
import sys
import time
from pathlib import Path

MODEL = "model.freemo"
TEMP_PREFIX = "." + MODEL + ".tmp-"


def fail(message):
    print("FAIL: " + message)
    sys.exit(1)


def run(cmd):
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def temporaries(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.startswith(TEMP_PREFIX))


def check_model(freemo, model, when):
    if not model.exists():
        return "no model file yet"
    r = run([freemo, "inspect", str(model)])
    if r.returncode != 0 or "checksums ok" not in r.stdout:
        fail(f"{when}: the model file does not verify:\n{r.stdout}")
    return "model file verifies"


def train_command(freemo, options, steps, model):
    resume = ["--resume"] if model.exists() else []
    return [freemo, "train", *options, *resume, "--steps", str(steps), "--checkpoint-every", "1", "-o", str(model)]


def dead_pid():
    """The id of a process that has ended (and was reaped)."""
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("freemo")
    ap.add_argument("workdir", type=Path)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--kills", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    a = ap.parse_args(argv[:split])
    options = argv[split + 1:]
    if a.kills * 2.5 > a.steps - 3:
        fail(f"--steps {a.steps} is too few for --kills {a.kills}: give at least {int(a.kills * 2.5) + 3}")
    rng = random.Random(a.seed)

    shutil.rmtree(a.workdir, ignore_errors=True)
    straight_dir, killed_dir = a.workdir / "straight", a.workdir / "killed"
    straight_dir.mkdir(parents=True)
    killed_dir.mkdir()
    straight, model = straight_dir / MODEL, killed_dir / MODEL

    # The uninterrupted run, timed: how long until its first model file, and in all.
    start = time.monotonic()
    proc = subprocess.Popen(train_command(a.freemo, options, a.steps, straight), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    first_file = None
    while proc.poll() is None:
        if first_file is None and straight.exists():
            first_file = time.monotonic() - start
        time.sleep(0.005)
    total = time.monotonic() - start
    if proc.returncode != 0 or first_file is None:
        fail("the uninterrupted run failed:\n" + proc.stdout.read())
    if temporaries(straight_dir):
        fail(f"the uninterrupted run left temporaries: {temporaries(straight_dir)}")
    per_step = max(total - first_file, 0.0) / max(a.steps - 1, 1)
    print(f"uninterrupted: {a.steps} steps in {total:.2f} s (first model file after {first_file:.2f} s)")

    # The kills: each at a random moment from the start to one and a half steps past the first model file, so that
    # every run is killed (a run does at most about 2.5 steps) and the last resume still has steps to write.
    latest = first_file + 1.5 * per_step
    killed_pids = []
    for k in range(1, a.kills + 1):
        delay = rng.uniform(0.0, latest)
        proc = subprocess.Popen(train_command(a.freemo, options, a.steps, model), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(delay)
        if proc.poll() is not None:
            fail(f"kill {k}: the run ended (status {proc.returncode}) before the kill at {delay:.3f} s (this machine ran "
                 "faster than during the uninterrupted run)")
        proc.kill()
        proc.wait()
        killed_pids.append(proc.pid)
        print(f"kill {k} at {delay:.3f} s: {check_model(a.freemo, model, f'after kill {k}')}")
    if not model.exists():
        fail("no kill came after the first model file: raise --kills or --steps")

    # Left by the kills: temporaries of killed processes only. Aged past the minute, they must all go.
    left = temporaries(killed_dir)
    for name in left:
        pid = int(name[len(TEMP_PREFIX):].split("-")[0])
        if pid not in killed_pids:
            fail(f"temporary {name} is not of a killed run")
    two_minutes_ago = time.time() - 120
    for name in left:
        os.utime(killed_dir / name, (two_minutes_ago, two_minutes_ago))
    gone = dead_pid()
    planted = {"old_dead": f"{TEMP_PREFIX}{gone}-00000000000000a1", "new_dead": f"{TEMP_PREFIX}{gone}-00000000000000a2",
               "old_alive": f"{TEMP_PREFIX}{os.getpid()}-00000000000000a3"}
    for key, name in planted.items():
        (killed_dir / name).write_bytes(b"partial")
        if key.startswith("old"):
            os.utime(killed_dir / name, (two_minutes_ago, two_minutes_ago))
    print(f"temporaries left by the kills: {len(left)}; planted: {len(planted)}")

    r = run(train_command(a.freemo, options, a.steps, model))
    if r.returncode != 0 or f"(step {a.steps})" not in r.stdout:
        fail("the last resume did not finish the run:\n" + r.stdout)
    check_model(a.freemo, model, "after the last resume")
    if model.read_bytes() != straight.read_bytes():
        fail("the resumed model differs from the uninterrupted one")
    expected = sorted([planted["new_dead"], planted["old_alive"]])
    if temporaries(killed_dir) != expected:
        fail(f"temporaries after the last resume: {temporaries(killed_dir)}, expected {expected} (kept: a new one "
             "of a dead process and an old one of a living process)")
    print(f"resumed to step {a.steps}: same bytes as the uninterrupted run; stale temporaries removed, "
          "the others kept")


if __name__ == "__main__":
    main()
