#!/usr/bin/env python3
"""Checks that the kit's headers split cleanly into its CMake targets.

Usage: check_target_headers.py KIT_SOURCE_DIR --target NAME=LINKS [--target NAME=LINKS ...]

Each --target gives one of the kit's INTERFACE targets (nn, audio, motion, freemo, render, mpi, bench) and what it
links, as `|`-separated entries of its INTERFACE_LINK_LIBRARIES (the test package.component_headers passes them from
the configured targets). The headers of each target are read from the table "Headers by target" in CMakeLists.txt, which
must equal the one in cmake/freemoConfig.cmake.in. Then, for every header under include/freemo/, everything it
includes, all the way down, must belong to its own target or to one the target builds on, and every library header
it reaches (<fftw3.h>, <nlohmann/json.hpp>, ...) must come from a library that one of those targets links.
freemo::freemo must cover every header but those of freemo::render, freemo::mpi and freemo::bench.
"""

import argparse
import pathlib
import re
import sys

# The library headers each linked target provides. A header in <> that is neither one of these nor part of the C++
# standard library, the POSIX system headers or the compiler's own headers below is an unknown dependency.
LIBRARY_HEADERS = {
    "Eigen3::Eigen": ["Eigen/", "unsupported/Eigen/"],
    "xtensor": ["xtensor/", "xtl/"],
    "FFTW3::fftw3": ["fftw3.h"],
    "FFTW3::fftw3f": ["fftw3.h"],
    "SndFile::sndfile": ["sndfile.h", "sndfile.hh"],
    "Soxr::soxr": ["soxr.h"],
    "nlohmann_json::nlohmann_json": ["nlohmann/"],
    "Cairo::cairo": ["cairo.h", "cairo/"],
    "Threads::Threads": ["pthread.h"],
    "MPI::MPI_CXX": ["mpi.h"],
    "benchmark::benchmark": ["benchmark/"],
}
SYSTEM_HEADERS = {
    "assert.h", "dirent.h", "dlfcn.h", "errno.h", "fcntl.h", "limits.h", "math.h", "poll.h", "sched.h",
    "signal.h", "spawn.h", "stddef.h", "stdint.h", "stdio.h", "stdlib.h", "string.h", "strings.h", "termios.h",
    "time.h", "unistd.h",
    "immintrin.h",  # the compiler's x86 intrinsics (GCC and Clang ship it; nn/bf16_gemm.hpp), no library
}
SYSTEM_PREFIXES = ("sys/", "arpa/", "netinet/")
TABLE_TITLE = "Headers by target"
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)


def read_table(path):
    """The table under the line with TABLE_TITLE: rows `#   freemo::<target>  <entry> ...`, entries continued on
    further comment lines indented past the target name."""
    lines = path.read_text().splitlines()
    start = next((i for i, line in enumerate(lines) if TABLE_TITLE in line), None)
    if start is None:
        sys.exit(f"{path}: no table '{TABLE_TITLE}'")
    table, target = {}, None
    for line in lines[start + 1:]:
        row = re.match(r"#\s+freemo::(\w+)\s+(\S.*)$", line)
        more = re.match(r"#\s{8,}(\S.*)$", line)
        if row and all(e.endswith((".hpp", "/")) for e in row.group(2).split()):
            target = row.group(1)
            table.setdefault(target, []).extend(row.group(2).split())
        elif target and more and all(e.endswith((".hpp", "/")) for e in more.group(1).split()):
            table[target].extend(more.group(1).split())
        else:
            break
    if not table:
        sys.exit(f"{path}: the table '{TABLE_TITLE}' has no rows")
    return table


def owner(header, table):
    """The target of a header (relative to include/freemo/): a file named in full, else the longest folder."""
    best, best_len = None, -1
    for target, entries in table.items():
        for e in entries:
            if e == header:
                return target
            if e.endswith("/") and header.startswith(e) and len(e) > best_len:
                best, best_len = target, len(e)
    return best


def library_of(name):
    """The linked targets that provide the library header `name` (an empty list: none; None: a system header)."""
    hits = [lib for lib, prefixes in LIBRARY_HEADERS.items()
            if any(name == p or (p.endswith("/") and name.startswith(p)) for p in prefixes)]
    if hits:
        return hits
    if "/" not in name and "." not in name:  # <vector>, <cmath>: the C++ standard library
        return None
    if name in SYSTEM_HEADERS or name.startswith(SYSTEM_PREFIXES):
        return None
    return []


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("source_dir", type=pathlib.Path)
    ap.add_argument("--target", action="append", default=[], metavar="NAME=LINKS")
    args = ap.parse_args()
    root = args.source_dir / "include" / "freemo"

    # The targets: which kit targets each builds on and which libraries it links.
    direct_kit, direct_libs = {}, {}
    for spec in args.target:
        name, _, links = spec.partition("=")
        direct_kit[name], direct_libs[name] = [], []
        for link in filter(None, links.split("|")):
            kit = re.fullmatch(r"freemo(?:_|::)(\w+)", link) or re.fullmatch(r"(freemo)", link)
            if kit:
                direct_kit[name].append(kit.group(1))
            elif link in LIBRARY_HEADERS:
                direct_libs[name].append(link)
            else:
                sys.exit(f"freemo::{name} links {link}, which this check does not know: add it to LIBRARY_HEADERS")
    if "nn" not in direct_kit or "freemo" not in direct_kit:
        sys.exit("give at least --target nn=... and --target freemo=...")

    def below(name, seen=()):
        if name in seen:
            sys.exit(f"the targets build on each other in a cycle through freemo::{name}")
        if name not in direct_kit:
            sys.exit(f"a target builds on freemo::{name}, which was not given")
        out = {name}
        for k in direct_kit[name]:
            out |= below(k, seen + (name,))
        return out

    closure = {t: below(t) for t in direct_kit}
    libs = {t: {lib for k in closure[t] for lib in direct_libs[k]} for t in direct_kit}

    # The table, the same in CMakeLists.txt and in the package config.
    table = read_table(args.source_dir / "CMakeLists.txt")
    config_table = read_table(args.source_dir / "cmake" / "freemoConfig.cmake.in")
    errors = []
    if config_table != table:
        errors.append("the table in cmake/freemoConfig.cmake.in differs from the one in CMakeLists.txt")
    headers = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.hpp"))
    for target, entries in list(table.items()) + list(config_table.items()):
        if target == "freemo":
            errors.append("freemo::freemo has no headers of its own in the table (it covers the targets below it)")
        elif target not in direct_kit:
            if target not in ("render", "mpi", "bench"):  # only where Cairo, MPI, Google Benchmark are found
                errors.append(f"the table names freemo::{target}, which is not a target")
        for e in entries:
            if not any(h == e or (e.endswith("/") and h.startswith(e)) for h in headers):
                errors.append(f"the table's entry {e} (freemo::{target}) matches no header")

    # What each header includes, directly: ("kit", header under include/freemo/) or ("lib", name in <>).
    includes = {}
    for h in headers:
        includes[h] = []
        for kind, name in INCLUDE.findall((root / h).read_text()):
            if name.startswith("freemo/"):
                includes[h].append(("kit", name[len("freemo/"):]))
            elif kind == "<":
                includes[h].append(("lib", name))
            else:
                errors.append(f'{h} includes "{name}", which is not a kit header')
    for h, incs in includes.items():
        for kind, name in incs:
            if kind == "kit" and name not in includes:
                errors.append(f"{h} includes freemo/{name}, which does not exist")
            elif kind == "lib" and library_of(name) == []:
                errors.append(f"{h} includes <{name}>, which no target's libraries provide: add it to LIBRARY_HEADERS")

    members = {}
    for h in headers:
        t = owner(h, table)
        if t is None:
            errors.append(f"{h} belongs to no target: add it to the table '{TABLE_TITLE}'")
        else:
            members.setdefault(t, []).append(h)

    def allowed(t, kind, name):
        if kind == "kit":
            return name not in includes or owner(name, table) in closure[t] | {None}
        where = library_of(name)
        return not where or bool(set(where) & libs[t])

    # Every header of a target, and all it includes down to the first include that leaves the target: such an
    # include (the header that makes it, what it includes) is reported once per target, with the headers that reach it.
    order = [t for t in ("nn", "audio", "motion", "render", "mpi", "bench") if t in direct_kit]
    for t in order:
        bad = {}  # (includer, kind, name) -> headers of t that reach it
        for h in members.get(t, []):
            stack, seen = [h], {h}
            while stack:
                cur = stack.pop()
                for kind, name in includes[cur]:
                    if not allowed(t, kind, name):
                        bad.setdefault((cur, kind, name), []).append(h)
                    elif kind == "kit" and name in includes and name not in seen:
                        seen.add(name)
                        stack.append(name)
        for (cur, kind, name), roots in bad.items():
            if kind == "kit":
                what = f"freemo/{name} (freemo::{owner(name, table)})"
            else:
                what = f"<{name}> ({', '.join(library_of(name))})"
            shown = ", ".join(roots[:3]) + (f" and {len(roots) - 3} more" if len(roots) > 3 else "")
            errors.append(f"freemo::{t} reaches {what}: {cur} includes it; reached from {shown}")

    # The smallest target each header would need (shown in the listing).
    least = {}
    for h in headers:
        stack, seen, reached = [h], {h}, []
        while stack:
            cur = stack.pop()
            for kind, name in includes[cur]:
                reached.append((kind, name))
                if kind == "kit" and name in includes and name not in seen:
                    seen.add(name)
                    stack.append(name)
        least[h] = next((c for c in order if all(allowed(c, k, n) for k, n in reached)), None)

    # freemo::freemo covers everything but freemo::render's, freemo::mpi's and freemo::bench's own headers.
    for t, hs in members.items():
        if t not in ("render", "mpi", "bench") and t in direct_kit and t not in closure["freemo"]:
            errors.append(f"freemo::freemo does not build on freemo::{t} ({len(hs)} headers)")

    for t in order + [t for t in members if t not in order]:
        hs = members.get(t, [])
        state = "" if t in direct_kit else " (not configured here: not checked)"
        print(f"freemo::{t}{state}: {len(hs)} headers; builds on "
              f"{', '.join(f'freemo::{k}' for k in sorted(closure.get(t, {t}) - {t})) or 'no other target'}; "
              f"libraries {', '.join(sorted(libs.get(t, []))) or '-'}")
        for h in hs:
            note = f"  (needs only freemo::{least[h]})" if h in least and least[h] not in (t, None) else ""
            print(f"    {h}{note}")
    errors = list(dict.fromkeys(errors))
    if errors:
        print(f"\n{len(errors)} problem(s):", file=sys.stderr)
        for e in errors:
            print(f"  {e}", file=sys.stderr)
        return 1
    print("\nevery header reaches only its own target, the targets it builds on and their libraries")
    return 0


if __name__ == "__main__":
    sys.exit(main())
