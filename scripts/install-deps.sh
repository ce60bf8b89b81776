#!/usr/bin/env bash
# Installs every build, test and run-time dependency of the project from Debian 12 packages.
# Idempotent; run as root (or through sudo). Used by the README's Quick start and by CI.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git
  # Vulkan: loader + headers, Mesa lavapipe (CPU device), validation layers, shader compiler, SPIR-V to HLSL (btf-export)
  libvulkan-dev vulkan-tools mesa-vulkan-drivers vulkan-validationlayers glslang-tools spirv-cross
  # libraries
  libopenimageio-dev openimageio-tools libceres-dev libcpp-httplib-dev libsqlite3-dev libssl-dev
  nlohmann-json3-dev libgtest-dev libgmock-dev libglfw3-dev libglm-dev libzip-dev libxxhash-dev libimath-dev libeigen3-dev libcli11-dev libnanoflann-dev
  # tests: headless X server, Python for the shared-data decoder and end-to-end tests
  # (python3-venv: the API test installs Schemathesis from PyPI into a virtual environment)
  # (python3-dev: the UBO2014 cross-check builds btf-extractor, a C++ extension, from PyPI's sdist)
  xvfb python3 python3-numpy python3-pil python3-venv python3-matplotlib python3-dev
  # cluster scale (docs/CLUSTER.md): Slurm (slurm-wlm pulls slurmctld, slurmd and slurm-client) and
  # its authentication daemon munge, for the tile-sharded fit's test on a single-node cluster that
  # tests/slurm/cluster.py starts in a temporary folder (the packages' own services are not used);
  # PyYAML parses the Kubernetes manifests that scripts/btf-k8s-manifests writes, in its test
  slurm-wlm munge python3-yaml
  # the readers' fuzzing targets (tests/fuzz/run.sh): clang with libFuzzer and its sanitizers
  clang-14 libclang-rt-14-dev
  # the reverse proxy shipped for slow clients (docker/nginx.conf), tested in front of the server
  nginx-light
  # the dashboard's browser test (tests/dashboard_check.py): headless Chromium (WebGL2 through its own
  # SwiftShader) driven by Selenium, and a font for its pages
  chromium chromium-driver python3-selenium fonts-liberation
)

if [ "$(id -u)" -ne 0 ]; then
  exec sudo "$0" "$@"
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
