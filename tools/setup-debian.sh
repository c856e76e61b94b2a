#!/usr/bin/env bash
# Install the Debian packages the project needs, only those missing (idempotent). Run as root on
# Debian 12. Used by `make setup` (and so by `make test` and `make demo`).
set -euo pipefail

packages=(
  build-essential cmake pkg-config libcmocka-dev valgrind
  python3 python3-venv python3-dev
  gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev
  gcc-arm-none-eabi libnewlib-arm-none-eabi
  clang libclang-rt-14-dev
  arduino-core-avr arduino-builder arduino-ctags
)

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null) || status="not installed"
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done

if ((${#missing[@]} == 0)); then
  exit 0
fi
if [[ $(id -u) -ne 0 ]]; then
  echo "setup: missing Debian packages: ${missing[*]}" >&2
  echo "setup: run as root (or: sudo apt-get install ${missing[*]})" >&2
  exit 1
fi
echo "setup: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get -o DPkg::Lock::Timeout=600 update -qq
apt-get -o DPkg::Lock::Timeout=600 install -y -qq "${missing[@]}"
