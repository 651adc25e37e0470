"""`mpirun -np N freemo train` against the one-process run, on this machine's loopback.

    mpi_training.py CHECK FREEMO WORKDIR [--shim LIB] -- TRAIN_OPTIONS...

CHECK is one of
  same-file     N = 2 ranks write the byte-identical model file of one process with the same --shards (2, and 3:
                one shard on rank 0 and two on rank 1), at 1 and 2 threads per rank, and over TCP alone
  resume        a one-process run of 2 steps resumed to 4 on 2 ranks, and a 2-rank run resumed on one process, both
                equal the uninterrupted one-process run of 4 steps
  killed-rank   rank 1 SIGKILLed during training with --checkpoint-every 1: every rank stops within seconds, the
                launcher names the rank, the model file verifies and a one-process --resume ends with the file of an
                uninterrupted run
  failing-rank  rank 0's checkpoint write fails (a read-only directory, SHIM via LD_PRELOAD): it names itself and
                the reason, every rank stops within seconds, the previous file is left as it was
  non-finite    a learning rate that makes the loss infinite: every rank stops at the same step, rank 0 says so
                once, the file keeps the last good checkpoint
  start         a rank that cannot read its data, ranks that start from different options, more ranks than shards:
                the run stops before step 1 with a message naming the rank(s) and why
TRAIN_OPTIONS are the options every run shares (the manifest, preset, batch, seed); the checks add --shards,
--threads, --steps and -o. Prints one "ok: ..." line per property; "FAIL: ..." and status 1 at the first failure.
"""
import argparse
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

STOP_SECONDS = 10  # "within seconds": from the failure to the launcher's exit


def fail(message):
    print("FAIL: " + message)
    sys.exit(1)


def ok(message):
    print("ok: " + message, flush=True)


def mpirun(ranks, env=None, transports="self,vader,tcp"):
    """The launcher on this machine alone: loopback TCP and shared memory (or the transports given: "self,tcp" is
    what ranks on different machines use), more ranks than cores allowed."""
    cmd = ["mpirun", "--oversubscribe", "--mca", "btl", transports, "--mca", "btl_tcp_if_include", "lo",
           "--mca", "oob_tcp_if_include", "lo"]
    if "vader" not in transports:
        cmd += ["--mca", "pml", "ob1"]  # the byte transfer layers above, not UCX's own choice
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    for name in env or []:
        cmd += ["-x", name]
    return cmd + ["-np", str(ranks)]


def run(cmd, env=None, timeout=300):
    t0 = time.monotonic()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, timeout=timeout)
    r.seconds = time.monotonic() - t0
    return r


def must(r, what):
    if r.returncode != 0:
        fail(f"{what} exited with {r.returncode}:\n{r.stdout}")
    return r


def same_bytes(a, b, what):
    if Path(a).read_bytes() != Path(b).read_bytes():
        fail(f"{what}: {a} and {b} differ")
    ok(f"{what}: same bytes as the one-process run")


def train(args, options, out, steps, shards, threads=1, ranks=None, extra=(), env=None, env_names=None,
          transports="self,vader,tcp"):
    cmd = ([] if ranks is None else mpirun(ranks, env_names, transports)) + [args.freemo, "train"] + options + [
        "--steps", str(steps), "--shards", str(shards), "--threads", str(threads), "-o", str(out)] + list(extra)
    return run(cmd, env=env)


def verify(args, model, what):
    r = run([args.freemo, "inspect", str(model)])
    if r.returncode != 0 or "checksums ok" not in r.stdout:
        fail(f"{what}: {model} does not verify:\n{r.stdout}")


def check_same_file(args, options, work):
    for shards in (2, 3):
        one = work / f"one_s{shards}.freemo"
        must(train(args, options, one, 3, shards), f"one process, --shards {shards}")
        for threads in (1, 2):
            two = work / f"two_s{shards}_t{threads}.freemo"
            r = must(train(args, options, two, 3, shards, threads, ranks=2), f"2 ranks, --shards {shards}")
            if "2 ranks, " + str(shards) + " shards" not in r.stdout:
                fail(f"2 ranks, --shards {shards}: rank 0 does not report the ranks:\n{r.stdout}")
            if r.stdout.count("train: wrote") != 1 or r.stdout.count("train: loading") != 1:
                fail(f"2 ranks: more than rank 0 reports the run:\n{r.stdout}")
            same_bytes(one, two, f"2 ranks x {threads} thread(s), --shards {shards}")
    # The ranks over TCP alone (no shared memory), as between machines.
    tcp = work / "two_tcp.freemo"
    must(train(args, options, tcp, 3, 2, ranks=2, transports="self,tcp"), "2 ranks over TCP")
    same_bytes(work / "one_s2.freemo", tcp, "2 ranks over loopback TCP only, --shards 2")


def check_resume(args, options, work):
    straight = work / "straight.freemo"
    must(train(args, options, straight, 4, 2), "one process, 4 steps")
    a = work / "one_then_two.freemo"
    must(train(args, options, a, 2, 2), "one process, 2 steps")
    must(run(mpirun(2) + [args.freemo, "train", "--resume", "--steps", "4", "--threads", "1", "--no-progress", "-o",
                          str(a)]), "2 ranks resuming")
    same_bytes(straight, a, "2 steps on one process, resumed to 4 on 2 ranks")
    b = work / "two_then_one.freemo"
    must(train(args, options, b, 2, 2, ranks=2), "2 ranks, 2 steps")
    must(run([args.freemo, "train", "--resume", "--steps", "4", "--no-progress", "-o", str(b)]), "one process resuming")
    same_bytes(straight, b, "2 steps on 2 ranks, resumed to 4 on one process")


def parent_of(pid):
    try:
        return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return 0


def rank_pid(launcher_pid, rank):
    """The pid of rank `rank` among the processes `launcher_pid` started (Open MPI sets OMPI_COMM_WORLD_RANK)."""
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            env = (p / "environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"OMPI_COMM_WORLD_RANK={rank}".encode() not in env:
            continue
        pid = int(p.name)
        while pid > 1 and pid != launcher_pid:
            pid = parent_of(pid)
        if pid == launcher_pid:
            return int(p.name)
    return None


def check_killed_rank(args, options, work, steps=40):
    straight = work / "straight.freemo"
    must(train(args, options, straight, steps, 2), f"one process, {steps} steps")
    killed_dir = work / "killed"
    killed_dir.mkdir()
    model = killed_dir / "model.freemo"
    cmd = mpirun(2) + [args.freemo, "train"] + options + ["--steps", str(steps), "--shards", "2", "--threads", "1",
                                                          "--checkpoint-every", "1", "-o", str(model)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    t0 = time.monotonic()
    while not model.exists():
        if proc.poll() is not None:
            fail(f"the 2-rank run ended (status {proc.returncode}) before its first checkpoint:\n{proc.stdout.read()}")
        if time.monotonic() - t0 > 120:
            proc.kill()
            fail("no checkpoint after 120 s")
        time.sleep(0.02)
    time.sleep(0.3)  # a few steps later, in the middle of one
    pid = rank_pid(proc.pid, 1)
    if pid is None:
        proc.kill()
        fail("cannot find the process of rank 1")
    os.kill(pid, signal.SIGKILL)
    killed = time.monotonic()
    try:
        output, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        fail("the other rank did not stop within 60 s of rank 1's SIGKILL")
    stopped = time.monotonic() - killed
    if proc.returncode == 0:
        fail(f"the launcher exited with status 0 after rank 1 was killed:\n{output}")
    if stopped > STOP_SECONDS:
        fail(f"the run stopped {stopped:.1f} s after rank 1 was killed (over {STOP_SECONDS} s)")
    if "rank 1" not in output:
        fail(f"the launcher's message does not name rank 1:\n{output}")
    ok(f"rank 1 SIGKILLed: every rank stopped within {stopped:.1f} s, status {proc.returncode}, rank 1 named")
    verify(args, model, "after the kill")
    ok("the model file verifies")
    must(run([args.freemo, "train", "--resume", "--steps", str(steps), "--no-progress", "-o", str(model)]),
         "one process resuming the killed run")
    same_bytes(straight, model, f"the killed run resumed to step {steps}")


def check_failing_rank(args, options, work):
    if not args.shim:
        fail("failing-rank needs --shim (tests/faults/write_fault.cpp)")
    out_dir = work / "readonly"
    out_dir.mkdir()
    model = out_dir / "model.freemo"
    old = b"the previous model file, which a failed checkpoint leaves as it was\n"
    model.write_bytes(old)
    env = dict(os.environ, LD_PRELOAD=args.shim, FREEMO_FAULT_DIR=str(out_dir), FREEMO_FAULT="readonly")
    r = train(args, options, model, 50, 2, ranks=2, extra=["--checkpoint-every", "1"], env=env,
              env_names=["LD_PRELOAD", "FREEMO_FAULT_DIR", "FREEMO_FAULT"])
    if r.returncode == 0:
        fail(f"the run exited with status 0 though rank 0 cannot write:\n{r.stdout}")
    if "freemo: train: rank 0 of 2: " not in r.stdout or "Read-only file system" not in r.stdout:
        fail(f"rank 0's message does not name the rank and the reason:\n{r.stdout}")
    if r.seconds > 60:
        fail(f"the run took {r.seconds:.1f} s to stop")
    if model.read_bytes() != old:
        fail("the previous file was changed")
    left = sorted(p.name for p in out_dir.iterdir() if p.name != model.name)
    if left:
        fail(f"files left beside the output: {left}")
    line = next(line for line in r.stdout.splitlines() if "rank 0 of 2" in line)
    ok(f"rank 0's failed write stopped every rank in {r.seconds:.1f} s (the whole run): {line.strip()}")
    ok("the previous file is intact and no temporary is left")


def check_non_finite(args, options, work):
    model = work / "nan.freemo"
    r = train(args, options, model, 20, 2, ranks=2, extra=["--checkpoint-every", "1", "--lr", "1e30"])
    if r.returncode == 0:
        fail(f"a run with an infinite loss exited with status 0:\n{r.stdout}")
    if r.stdout.count("is not finite") != 1 or "keeps the last good checkpoint" not in r.stdout:
        fail(f"rank 0 does not report the non-finite loss exactly once:\n{r.stdout}")
    if r.seconds > 120:
        fail(f"the run took {r.seconds:.1f} s")
    verify(args, model, "after the non-finite loss")
    line = next(line for line in r.stdout.splitlines() if "is not finite" in line)
    ok(f"non-finite loss: every rank stopped, one message ({line.strip()[:100]}...), the file verifies")


def check_start(args, options, work):
    model = work / "start.freemo"
    common = ["--steps", "2", "--shards", "2", "--threads", "1", "-o", str(model)]
    launcher = mpirun(1)
    # Rank 1 reads a manifest that does not exist.
    missing = [o if not o.endswith("manifest.txt") else str(work / "no_such_manifest.txt") for o in options]
    r = run(launcher + [args.freemo, "train"] + options + common + [":", "-np", "1", args.freemo, "train"] + missing +
            common)
    if r.returncode == 0 or "the run stops before step 1: rank 1 of 2: " not in r.stdout or "no_such_manifest" not in r.stdout:
        fail(f"a rank without its data: no clear stop before step 1:\n{r.stdout}")
    if model.exists():
        fail("a run stopped before step 1 wrote a model file")
    ok("a rank that cannot read its data stops the run before step 1: " +
       next(line for line in r.stdout.splitlines() if "stops before step 1" in line).strip()[:160])
    # The ranks start from different seeds (so different models and data orders).
    other_seed = [o for o in options]
    if "--seed" in other_seed:
        i = other_seed.index("--seed")
        del other_seed[i:i + 2]
    other_seed += ["--seed", "11"]
    r = run(launcher + [args.freemo, "train"] + options + common + [":", "-np", "1", args.freemo, "train"] +
            other_seed + common)
    if r.returncode == 0 or "the ranks do not start from the same options, data and model" not in r.stdout:
        fail(f"ranks with different seeds: no clear stop:\n{r.stdout}")
    ok("ranks that do not agree on the run stop before step 1")
    # Three ranks for two shards.
    r = run(mpirun(3) + [args.freemo, "train"] + options + common)
    if r.returncode == 0 or "3 ranks need at least as many shards" not in r.stdout:
        fail(f"3 ranks, 2 shards: no clear stop:\n{r.stdout}")
    ok("more ranks than shards is refused before step 1")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("check", choices=["same-file", "resume", "killed-rank", "failing-rank", "non-finite", "start"])
    ap.add_argument("freemo")
    ap.add_argument("workdir", type=Path)
    ap.add_argument("--shim")
    argv = sys.argv[1:]
    split = argv.index("--") if "--" in argv else len(argv)
    args = ap.parse_args(argv[:split])
    options = argv[split + 1:]  # the training options, passed through untouched
    if shutil.which("mpirun") is None:
        fail("mpirun not found (Debian: openmpi-bin)")
    work = args.workdir
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    {"same-file": check_same_file, "resume": check_resume, "killed-rank": check_killed_rank,
     "failing-rank": check_failing_rank, "non-finite": check_non_finite, "start": check_start}[args.check](
        args, options, work)


if __name__ == "__main__":
    main()
