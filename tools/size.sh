#!/usr/bin/env bash
# Build the portable core for each microcontroller target with -Werror and print its flash and RAM.
# Usage: tools/size.sh OUTDIR
# Flash = .text + .data (initialised data is stored in flash), RAM = .data + .bss of the core alone
# (the firmware's own totals come from `make firmware` / firmware/Makefile).
set -euo pipefail
out=${1:-build/size}
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
# The core's one build definition (core/core.mk): its sources and warnings, read from the files.
mapfile -t warn < "$root/core/warnings.txt"
mapfile -t names < "$root/core/sources.txt"
cflags=(-std=c11 -Os "${warn[@]}" -ffunction-sections -fdata-sections -I "$root/core/include" -I "$root/core/src")
srcs=("${names[@]/#/$root/core/src/}")

build_target() { # name cc ar size-tool flash-limit ram-limit extra-flags...
  local name=$1 cc=$2 ar=$3 sz=$4 flash_limit=$5 ram_limit=$6
  shift 6
  local dir="$out/$name" objs=()
  mkdir -p "$dir"
  for s in "${srcs[@]}"; do
    local o="$dir/$(basename "${s%.c}").o"
    "$cc" "${cflags[@]}" "$@" -c "$s" -o "$o"
    objs+=("$o")
  done
  rm -f "$dir/libmecanav_core.a"
  "$ar" rcs "$dir/libmecanav_core.a" "${objs[@]}"
  # Berkeley totals over all objects: text data bss
  read -r text data bss < <("$sz" -t "$dir/libmecanav_core.a" | awk 'END {print $1, $2, $3}')
  local flash=$((text + data)) ram=$((data + bss))
  awk -v n="$name" -v f="$flash" -v fl="$flash_limit" -v r="$ram" -v rl="$ram_limit" 'BEGIN {
    printf "%-12s all modules: flash %7d B of %7d (%5.1f %%)   static RAM %5d B of %6d (%5.1f %%)\n", n, f, fl, 100 * f / fl, r, rl, 100 * r / rl }'
  # Per module (object file), flash = text + data; a board links only the modules it calls.
  "$sz" "${objs[@]}" | awk 'NR > 1 { n = $6; sub(/.*\//, "", n); sub(/\.o$/, "", n); line = line sprintf(" %s %d", n, $1 + $2) }
    END { print "             per module (flash B):" line }'
}

echo "core size per target (-Os, core/warnings.txt; the core keeps no static state, so its static RAM is 0 and"
echo "its RAM use is stack only; the boards' linked totals are printed above by 'make size-firmware'):"
build_target atmega2560 avr-gcc avr-ar avr-size $((256 * 1024)) $((8 * 1024)) -mmcu=atmega2560 -DF_CPU=16000000UL
build_target atmega32 avr-gcc avr-ar avr-size $((32 * 1024)) $((2 * 1024)) -mmcu=atmega32 -DF_CPU=16000000UL
build_target cortex-m4 arm-none-eabi-gcc arm-none-eabi-ar arm-none-eabi-size $((1024 * 1024)) $((192 * 1024)) \
  -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
