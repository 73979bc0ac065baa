#!/usr/bin/env bash
# The real-GPU checks of issue 9, prepared so that a session lent a GPU machine (the `device`
# tool, which has no Rust) spends its few minutes measuring, not building.
#
#   bash benches/gpu_device.sh prepare   # here: release build, the GPU test binary, loaders
#   bash benches/gpu_device.sh run       # there, with carry [".gl", ".device"]
#
# `prepare` puts the release `ridepop` and the compiled tests/gpu.rs into .device/ and
# Debian's Vulkan/EGL loader packages into .gl/ (both git-ignored). `run` unpacks the
# loaders, lists the adapters, runs the GPU parity tests on the real GPU, then
# `ridepop bench` on the GPU at 10^5 and 10^6 runs with the CPU backend beside it, and
# writes every output under $OUT (or ./device-out without one). The binaries need glibc
# 2.36 or newer there (`ldd --version` here says what they were built against).
set -uo pipefail
cd "$(dirname "$0")/.."

prepare() {
    set -e
    cargo build --release
    mkdir -p .device
    cp target/release/ridepop .device/ridepop
    # The test executable cargo builds for tests/gpu.rs (its file name carries a hash).
    local tests
    tests=$(cargo test --release --test gpu --no-run --message-format=json 2>/dev/null |
        python3 -c 'import json,sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "gpu" and m.get("executable"):
        print(m["executable"])')
    cp "$tests" .device/gpu-tests
    mkdir -p .gl /tmp/amd64/partial
    local o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
    # shellcheck disable=SC2086
    apt-get $o update >/dev/null
    # shellcheck disable=SC2086
    (cd .gl && apt-get $o download libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2)
    du -sh .device .gl
    echo "ready: device run with carry [\".gl\", \".device\"] and command: bash benches/gpu_device.sh run"
}

run() {
    local out=${OUT:-device-out}
    mkdir -p "$out"
    # The loaders, where the machine has none (the device image has the driver, not them).
    if ! ldconfig -p | grep -q libvulkan.so.1; then
        for f in .gl/*.deb; do dpkg -x "$f" /; done
        ldconfig
    fi
    local icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
    if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$icd" ]; then
        export VK_DRIVER_FILES=$icd
        export __EGL_VENDOR_LIBRARY_FILENAMES=/usr/local/nvidia/share/glvnd/egl_vendor.d/10_nvidia.json
    fi
    {
        ldd --version | head -1
        nvidia-smi --query-gpu=name,driver_version,clocks.max.sm,memory.total --format=csv
        nproc
    } 2>&1 | tee "$out/host.txt"
    ./.device/ridepop devices 2>&1 | tee "$out/devices.txt"
    # Parity on the real GPU; CI=true makes a missing adapter a failure, not a skip.
    CI=true timeout 240 ./.device/gpu-tests --test-threads 1 2>&1 | tee "$out/gpu-tests.txt"
    timeout 240 ./.device/ridepop bench --backend gpu,cpu --designs 100000,1000000 \
        --out "$out/bench.csv" 2>&1 | tee "$out/bench.txt"
}

case "${1:-}" in
prepare) prepare ;;
run) run ;;
*)
    echo "usage: bash benches/gpu_device.sh prepare|run" >&2
    exit 2
    ;;
esac
