#!/usr/bin/env bash
# Flash and RAM of each firmware ELF against its chip's limits (`make size-firmware`).
# Usage: tools/size-firmware.sh FIRMWARE_BUILD_DIR
# Flash = .text + .data (initialised data is stored in flash); RAM = .data + .bss (static only:
# the stack comes on top, so the script also fails when less than a stack reserve is left).
set -euo pipefail
dir=${1:-build/firmware}
status=0
report() { # elf chip flash-limit ram-limit stack-reserve
  local elf=$1 chip=$2 flash_limit=$3 ram_limit=$4 reserve=$5
  read -r text data bss < <(avr-size -B "$elf" | awk 'NR == 2 {print $1, $2, $3}')
  local flash=$((text + data)) ram=$((data + bss))
  awk -v n="$(basename "$elf")" -v c="$chip" -v f="$flash" -v fl="$flash_limit" -v r="$ram" -v rl="$ram_limit" 'BEGIN {
    printf "%-12s %-10s flash %7d B of %7d (%5.1f %%)   RAM %5d B of %5d (%5.1f %%, static)\n", n, c, f, fl, 100 * f / fl, r, rl, 100 * r / rl }'
  if ((flash > flash_limit || ram + reserve > ram_limit)); then
    echo "size-firmware: $(basename "$elf") does not fit $chip (needs a $reserve B stack reserve)" >&2
    status=1
  fi
}
echo "firmware size per board (avr-gcc -O2, static RAM without the stack):"
report "$dir/slave.elf" atmega32 $((32 * 1024)) $((2 * 1024)) 512
report "$dir/master.elf" atmega2560 $((256 * 1024)) $((8 * 1024)) 1024
exit $status
