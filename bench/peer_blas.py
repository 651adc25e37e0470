"""The BLAS the PyTorch peers run on, set up as a user would run it: Debian's PyTorch calls libblas.so.3, which is
OpenBLAS once `libopenblas0-pthread` is installed (install-deps.sh installs it) and the reference (netlib) BLAS
otherwise. OpenBLAS picks its kernels from OPENBLAS_CORETYPE; the environment may name a kernel set slower than the
CPU allows (Haswell on an AVX-512 machine), so the runners try each candidate in a fresh interpreter, check its
float32 product against a float64 one (the same inputs, products of the same size), time it, and hand the fastest
correct one to the peer.

  choose_environment()  -> (env, report): the environment for the peer process and what was found, for the tables
  loaded_blas()         the BLAS library mapped into this process (call after importing torch)
"""
import json
import os
import subprocess
import sys

PEER_PYTHON = "/usr/bin/python3"
CANDIDATES = ("SkylakeX", "Haswell", "Sandybridge", "")  # "" = OpenBLAS's own detection (OPENBLAS_CORETYPE unset)
MAX_RELATIVE_ERROR = 1e-4  # float32 accumulation over k = 1024: ~1e-6 measured; a wrong kernel is off by O(1)

PROBE = r"""
import json, os, time, torch
torch.set_num_threads(1)
n = 1024
g = torch.Generator().manual_seed(0)
a = torch.randn(n, n, generator=g)
b = torch.randn(n, n, generator=g)
c = a @ b
ref = a.double() @ b.double()
err = float((c.double() - ref).abs().max() / ref.abs().max())
for _ in range(2):
    a @ b
best = float("inf")
for _ in range(5):
    t0 = time.perf_counter()
    a @ b
    best = min(best, time.perf_counter() - t0)
libs = sorted({line.split()[-1] for line in open("/proc/self/maps") if "blas" in line.split()[-1].lower()})
core = ""
for lib in libs:
    if "openblas" in lib.lower():
        try:
            import ctypes
            f = ctypes.CDLL(lib).openblas_get_corename
            f.restype = ctypes.c_char_p
            core = f().decode()
        except (OSError, AttributeError):
            pass
print(json.dumps({"gflops": 2 * n ** 3 / best * 1e-9, "relative_error": err, "libraries": libs, "core": core}))
"""


def libblas_target():
    """The file Debian's libblas.so.3 alternative resolves to."""
    for path in ("/usr/lib/x86_64-linux-gnu/libblas.so.3", "/usr/lib/aarch64-linux-gnu/libblas.so.3"):
        if os.path.exists(path):
            return os.path.realpath(path)
    return "not found"


def blas_name(path):
    p = path.lower()
    if "openblas" in p:
        return "OpenBLAS" + (" (pthread)" if "pthread" in p else "")
    if "/blas/" in p or "netlib" in p:
        return "reference BLAS (netlib)"
    if "mkl" in p:
        return "MKL"
    return path


def loaded_blas():
    """The BLAS libraries mapped into this process (after `import torch`)."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as f:
            return sorted({line.split()[-1] for line in f if "blas" in line.split()[-1].lower()})
    except OSError:
        return []


def probe(coretype):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("OPENBLAS_CORETYPE", None)
    if coretype:
        env["OPENBLAS_CORETYPE"] = coretype
    proc = subprocess.run([PEER_PYTHON, "-c", PROBE], env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        return None, env
    return json.loads(proc.stdout.strip().splitlines()[-1]), env


def choose_environment(log=lambda m: print(m, file=sys.stderr, flush=True)):
    """The peer's environment: OpenBLAS at its fastest correct kernel set, one thread. The report says which BLAS,
    which kernel set, its probe results, and a warning when the BLAS is not one a user would run."""
    target = libblas_target()
    report = {"libblas.so.3": target, "blas": blas_name(target), "probes": {}, "coretype": None, "warning": ""}
    base = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    if "openblas" not in target.lower():
        report["warning"] = (f"PyTorch's BLAS is {report['blas']} ({target}), not OpenBLAS: its times are not those "
                             "a user gets. Install libopenblas0-pthread (install-deps.sh does) and run again.")
        log("WARNING: " + report["warning"])
        return base, report
    best = None
    for coretype in CANDIDATES:
        result, env = probe(coretype)
        name = coretype or "auto"
        report["probes"][name] = result
        if result is None:
            log(f"  OpenBLAS kernels {name}: the probe failed")
            continue
        ok = result["relative_error"] <= MAX_RELATIVE_ERROR
        if result.get("core"):
            name = f"{name} ({result['core']})" if coretype == "" else name
        log(f"  OpenBLAS kernels {name}: 1024^3 SGEMM {result['gflops']:.1f} GFLOP/s, relative error "
            f"{result['relative_error']:.1e} against float64 ({'correct' if ok else 'WRONG: not used'})")
        if ok and (best is None or result["gflops"] > 1.02 * best[1]["gflops"]):  # a tie keeps the earlier, named one
            best = (name, result, env)
    if best is None:
        report["warning"] = "no OpenBLAS kernel set gave a correct product: the peer runs with the environment as is"
        log("WARNING: " + report["warning"])
        return base, report
    report["coretype"] = best[0]
    report["sgemm_gflops"] = best[1]["gflops"]
    report["relative_error"] = best[1]["relative_error"]
    log(f"PyTorch peer: OpenBLAS kernels {best[0]} ({best[1]['gflops']:.1f} GFLOP/s)")
    return best[2], report


def describe(report):
    """One line for a table's header."""
    if not report:
        return "BLAS: not checked"
    if report.get("coretype"):
        return (f"BLAS: {report['blas']} ({report['libblas.so.3']}), kernels OPENBLAS_CORETYPE={report['coretype']} "
                f"(fastest correct: 1024³ SGEMM {report['sgemm_gflops']:.1f} GFLOP/s, relative error "
                f"{report['relative_error']:.1e} against float64), OPENBLAS_NUM_THREADS=1")
    return f"BLAS: {report['blas']} ({report['libblas.so.3']}). {report.get('warning', '')}"
