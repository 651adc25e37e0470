#!/usr/bin/env bash
# Installs every Debian package that freemo's build, tests and benchmarks need (Debian 12, as root).
# Usage: bash install-deps.sh        (safe to run again: packages already present are skipped quickly)
set -euo pipefail

packages=(
  build-essential cmake ninja-build pkg-config   # compiler and build tools
  libeigen3-dev xtensor-dev xtl-dev              # dense math and N-d tensors (.npy I/O)
  libfftw3-dev                                   # FFTs for the audio front end
  libsndfile1-dev libsoxr-dev                    # decoding and resampling audio
  nlohmann-json3-dev                             # JSON motion files (OpenPose, FreeMo's official layout)
  libcli11-dev                                   # command-line parsing of bin/freemo
  doctest-dev                                    # unit tests
  clang libclang-rt-14-dev                       # libFuzzer and its sanitizers (tests/fuzz/run_fuzzers.sh)
  libbenchmark-dev                               # micro-benchmarks
  python3 python3-numpy python3-torch python3-torchaudio  # benchmark peers, golden regeneration
  libopenblas0-pthread                           # the BLAS PyTorch's peers run on (Debian's libblas.so.3 then)
  libopenmpi-dev openmpi-bin                     # data-parallel training on MPI (mpirun ... freemo train)
  pybind11-dev python3-dev python3-pytest        # the Python module `freemo` (build/python) and its tests
  espeak-ng sox pocketsphinx-testdata            # license-clean speech fixtures and their checks
  libcairo2-dev ffmpeg chromium                  # freemo render: drawing, video encoding, checking the web page
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages are installed"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: run as root (or install sudo)" >&2; exit 1; }
  SUDO=sudo
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
