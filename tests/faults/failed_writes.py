"""A freemo command whose output goes to a full or a read-only file system fails cleanly.

    failed_writes.py {full,read-only} SHIM WORKDIR NAME -- FREEMO ARGS...

ARGS name the output as @OUT@, a file NAME. The command first runs normally (it must succeed: that gives the size of
its output); then, for each way of making the fault, it runs with a file NAME already in place, and must

  - exit with status 1,
  - print one line "freemo: ..." that names the output and the reason (no space left / read-only file system),
  - leave the old file byte for byte as it was, and no other file (no temporary) beside it.

The fault is made by SHIM (write_fault.cpp, through LD_PRELOAD) always, and also by a small or read-only tmpfs
mounted in WORKDIR when this process may mount one (root with CAP_SYS_ADMIN, not in most containers); the output
says which ran.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

PAGE = 4096
REASONS = {"full": "No space left on device", "read-only": "Read-only file system"}
OLD = b"the previous contents of the output, which a failed write leaves as they are\n"


def fail(message):
    print("FAIL: " + message)
    sys.exit(1)


def command(args, out):
    return [str(out) if a == "@OUT@" else a for a in args]


def try_mount(directory, options):
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(directory)], stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    return None if r.returncode == 0 else (r.stdout.strip() or f"mount exited with {r.returncode}")


def unmount(directory):
    if subprocess.run(["umount", str(directory)], stderr=subprocess.DEVNULL).returncode != 0:
        subprocess.run(["umount", "-l", str(directory)], stderr=subprocess.DEVNULL)


def check(variant, fault, directory, name, run):
    """Runs the command (run(out) -> CompletedProcess) with the old file in place and checks what it left."""
    out = directory / name
    r = run(out)
    lines = [line for line in r.stderr.splitlines() if line.startswith("freemo: ")]
    where = f"{variant}: "
    if r.returncode != 1:
        fail(where + f"exit status {r.returncode}, expected 1; standard error:\n{r.stderr}")
    if len(lines) != 1:
        fail(where + f"expected one line 'freemo: ...', got:\n{r.stderr}")
    message = lines[0]
    if str(out) not in message or REASONS[fault] not in message:
        fail(where + f"the message does not name '{out}' and '{REASONS[fault]}': {message}")
    if out.read_bytes() != OLD:
        fail(where + "the old file was changed")
    left = sorted(p.name for p in directory.iterdir())
    if left != [name]:
        fail(where + f"files left beside the output: {left}")
    print(f"{variant}: ok: {message}")


def shim_variant(fault, shim, directory, name, args, new_size):
    directory.mkdir()
    (directory / name).write_bytes(OLD)
    env = dict(os.environ, LD_PRELOAD=shim, FREEMO_FAULT_DIR=str(directory),
               FREEMO_FAULT=f"nospace:{new_size // 2}" if fault == "full" else "readonly")
    # A sanitizer build's runtime wants to be the first library loaded; the preloaded one comes before it.
    env["ASAN_OPTIONS"] = ":".join(filter(None, [os.environ.get("ASAN_OPTIONS"), "verify_asan_link_order=0"]))
    check("shim (LD_PRELOAD)", fault, directory, name,
          lambda out: subprocess.run(command(args, out), env=env, capture_output=True, text=True))


def mount_variant(fault, directory, name, args, new_size):
    """Runs the check on a tmpfs; returns why it could not mount one, or None."""
    directory.mkdir()
    # Full: one page for the old file and half the new file's pages, so the new file cannot fit.
    size = PAGE + (new_size // 2 // PAGE) * PAGE if fault == "full" else 16 * PAGE
    why = try_mount(directory, f"size={size},mode=0755")
    if why:
        return why
    try:
        (directory / name).write_bytes(OLD)
        if fault == "read-only" and subprocess.run(["mount", "-o", "remount,ro", str(directory)]).returncode != 0:
            fail("tmpfs mount: could not remount it read-only")
        label = f"tmpfs mount ({size // 1024} KiB)" if fault == "full" else "tmpfs mount (read-only)"
        check(label, fault, directory, name,
              lambda out: subprocess.run(command(args, out), capture_output=True, text=True))
    finally:
        unmount(directory)
    return None


def main():
    if len(sys.argv) < 7 or sys.argv[5] != "--" or sys.argv[1] not in REASONS:
        fail("usage: failed_writes.py {full,read-only} SHIM WORKDIR NAME -- FREEMO ARGS...")
    fault, shim, workdir, name, args = sys.argv[1], sys.argv[2], Path(sys.argv[3]), sys.argv[4], sys.argv[6:]
    if not Path(shim).is_file():
        fail(f"the fault library '{shim}' is missing (build the target freemo_write_fault)")
    shutil.rmtree(workdir, ignore_errors=True)
    (workdir / "reference").mkdir(parents=True)

    reference = workdir / "reference" / name
    r = subprocess.run(command(args, reference), capture_output=True, text=True)
    if r.returncode != 0 or not reference.is_file():
        fail(f"the command fails without a fault:\n{r.stderr}")
    new_size = reference.stat().st_size
    if fault == "full" and new_size < 3 * PAGE:
        fail(f"the output is {new_size} bytes: too small to overflow a tmpfs of whole pages (need >= {3 * PAGE})")

    shim_variant(fault, shim, workdir / "shim", name, args, new_size)
    why = mount_variant(fault, workdir / "mount", name, args, new_size) if os.geteuid() == 0 else "not root"
    if why:
        print(f"tmpfs mount not permitted here ({why}): checked with the shim only")
    shutil.rmtree(workdir, ignore_errors=True)


if __name__ == "__main__":
    main()
