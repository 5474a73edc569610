#!/usr/bin/env bash
# Installs pbn's build and run dependencies from Debian's packages (idempotent).
# Quiet when everything is present; as root it uses apt-get, otherwise it names what is missing.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev            # Eigen 3.4: fixed-size linear algebra on every hot path
  libnlopt-dev libnlopt-cxx-dev  # NLopt 2.7: SLSQP reference solver for the offset QP
  libccd-dev               # libccd 2: GJK/MPR collision checks (no-go zones)
  libgtest-dev libgmock-dev googletest  # unit tests
  libbenchmark-dev         # pbn-bench
  libtomlplusplus-dev      # toml++ 3: scenario files (with line/column for errors)
  python3 python3-matplotlib  # plots of simulator runs (scripts/plot_run.py)
  liblcm-dev liblcm-bin liblcm-java  # LCM 1.3.1: telemetry, lcm-gen, lcm-logger, lcm-spy
  default-jdk-headless libjchart2d-java  # the Java jar of pbn's LCM types for lcm-spy
  can-utils libsocketcan-dev  # candump in the vcan tests; bus restart through libsocketcan
  libopenigtlink-dev       # OpenIGTLink 1.11: pbn-igtl, the server 3D Slicer connects to
  rt-tests                 # cyclictest, beside the executive's own latency figures
  clang libclang-rt-14-dev # libFuzzer and clang's sanitizer runtimes (scripts/fuzz.sh)
  clang-format clang-tidy cppcheck  # scripts/pbn lint
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -ne 0 ]; then
  echo "pbn setup: missing Debian packages: ${missing[*]}" >&2
  echo "pbn setup: run as root, or: sudo apt-get install ${missing[*]}" >&2
  exit 1
fi
echo "pbn setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y -qq --no-install-recommends "${missing[@]}" >/tmp/pbn-apt.log 2>&1; then
  apt-get update -qq >>/tmp/pbn-apt.log 2>&1
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >>/tmp/pbn-apt.log 2>&1 || {
    echo "pbn setup: apt-get failed; see /tmp/pbn-apt.log" >&2; tail -20 /tmp/pbn-apt.log >&2; exit 1; }
fi
