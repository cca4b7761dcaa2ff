#!/usr/bin/env bash
# Bench only: Embree's rays/s per thread (Open3D RaycastingScene, open3d-cpu from PyPI in
# a throwaway venv) on the same grids as host-gen's cast_grid, printed beside host-gen's
# z-buffer cells/s per thread from `ig_bench --json` run in the same command.
# Usage: scripts/embree_bench.sh [TARGET] [RUNS]   (default avalon, 5)
set -euo pipefail
target=${1:-avalon}
runs=${2:-5}
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cargo run --quiet --release -p host-gen -- export-mesh --target "$target" --out "$tmp/$target.obj"
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/pip" install --quiet open3d-cpu numpy
# open3d's wheel links system libraries that a bare machine may lack: libusb-1.0 on
# Debian, installed here when run as root with apt-get (as the Slurm self-test does);
# otherwise say which, rather than a Python traceback after the build.
if ! "$tmp/venv/bin/python" -c "import open3d" >/dev/null 2>&1 && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null &&
    ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libusb-1.0-0 >/dev/null ||
        { apt-get update >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libusb-1.0-0 >/dev/null; } || true
fi
if ! err=$("$tmp/venv/bin/python" -c "import open3d" 2>&1); then
    echo "embree_bench: open3d-cpu from PyPI does not import: $(printf '%s\n' "$err" | tail -n 1)" >&2
    case $err in
    *libusb-1.0*) echo "embree_bench: on Debian, apt-get install libusb-1.0-0 provides libusb-1.0.so.0" >&2 ;;
    esac
    exit 1
fi
cargo run --quiet --release -p host-gen --example ig_bench -- "$runs" --json > "$tmp/ig_bench.json"
"$tmp/venv/bin/python" "$root/scripts/embree_bench.py" "$tmp/$target.obj" "$runs" "$tmp/ig_bench.json" "$target"
