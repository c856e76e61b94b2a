#!/usr/bin/env bash
# Guard: reading the makefiles must not run any tool that set-up installs.
#
# `make test` and `make demo` install the Debian packages (tools/setup-debian.sh) as their first
# recipe, but GNU make reads every makefile before it runs any recipe. A `$(shell pkg-config ...)`
# in a `:=` assignment, a conditional or a rule's target/prerequisite line runs at read time, on a
# fresh machine before pkg-config or libsimavr-dev exist, and silently yields nothing: the first
# `make test` then fails with "sim_avr.h: No such file or directory" and the second passes.
#
# How it checks: make is run in question mode (-q: no recipe runs, none is expanded) with SHELL set
# on the command line to a wrapper that logs every command make hands to the shell. All that runs
# is then what make runs while reading. Each logged command's program must be in ALLOWED, tools of
# a Debian minbase root (coreutils and the like, present before set-up).
#
#   tools/check-makefiles.sh            check this checkout's Makefile (and everything it includes)
#   tools/check-makefiles.sh --self-test  also prove the check fails on read-time pkg-config
#                                         (a copy of the tree with mk/pil.mk's flags made :=, and
#                                         three small fixtures) and passes on recipe-time use
set -euo pipefail

ALLOWED=" nproc uname pwd date id basename dirname cat echo printf test true ls "

top=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/mecanav-mkcheck.XXXXXX")
trap 'rm -rf "$work"' EXIT

# check DIR: prints the offending read-time commands and returns 1 if there are any (2: make could not read DIR).
check() {
  local dir=$1 log wrapper bad=0 cmd prog
  log=$(mktemp "$work/log.XXXXXX")
  wrapper=$(mktemp "$work/sh.XXXXXX")
  # make calls "$(SHELL) $(.SHELLFLAGS) CMD", i.e. "wrapper -c CMD": log CMD, then run it.
  printf '#!/bin/bash\nprintf "%%s\\n" "${@: -1}" >> %q\nexec /bin/bash "$@"\n' "$log" > "$wrapper"
  chmod +x "$wrapper"
  # -q exits 1 when the (phony) goal is out of date; only a read error (exit 2) is a failure here.
  local rc=0
  make --no-print-directory -C "$dir" -q SHELL="$wrapper" help >/dev/null 2>"$work/err" || rc=$?
  if [ "$rc" -eq 2 ]; then
    echo "check-makefiles: make could not read $dir/Makefile:" >&2; cat "$work/err" >&2; return 2
  fi
  while IFS= read -r cmd; do
    [ -n "$cmd" ] || continue
    prog=${cmd%% *}; prog=${prog##*/}
    case "$ALLOWED" in
      *" $prog "*) ;;
      *) echo "check-makefiles: runs at read time (before set-up has installed it): $cmd" >&2; bad=1 ;;
    esac
  done < "$log"
  return $bad
}

# expect fail|pass NAME DIR: the check's verdict on DIR must be WANT, else the self-test stops.
expect() {
  local want=$1 name=$2 dir=$3 rc=0
  check "$dir" 2>"$work/why" || rc=$?
  if [ "$want" = fail ] && [ "$rc" -ne 1 ]; then
    echo "check-makefiles: self-test '$name': the check passed (rc $rc) but must fail" >&2; cat "$work/why" >&2; exit 1
  fi
  if [ "$want" = pass ] && [ "$rc" -ne 0 ]; then
    echo "check-makefiles: self-test '$name': the check failed (rc $rc) but must pass" >&2; cat "$work/why" >&2; exit 1
  fi
  echo "check-makefiles: self-test '$name': $want as expected"
}

fixture() {  # fixture NAME LINES...: a one-file makefile tree with a help target
  local d="$work/fx-$1"; shift
  mkdir -p "$d"
  { printf '%s\n' "$@"; printf 'help:\n\t@echo help\n'; } > "$d/Makefile"
  echo "$d"
}

if [ "${1:-}" = "--self-test" ]; then
  # The real tree with mk/pil.mk's simavr flags back to read-time := (the bug this guards).
  tree="$work/tree"
  mkdir -p "$tree"
  cp "$top/Makefile" "$tree/"
  cp -r "$top/mk" "$tree/"
  # what the makefiles include besides mk/ (the core's build definition, the firmware's flags)
  (cd "$top" && cp --parents core/core.mk core/sources.txt core/warnings.txt firmware/flags.mk "$tree/")
  sed -i -E 's/^(PIL_CFLAGS|PIL_LDLIBS)( +)= /\1\2:= /' "$tree/mk/pil.mk"
  grep -qE '^PIL_LDLIBS +:= \$\(shell pkg-config' "$tree/mk/pil.mk" \
    || { echo "check-makefiles: self-test could not rebuild the old mk/pil.mk" >&2; exit 1; }
  expect fail "mk/pil.mk with PIL_LDLIBS := \$(shell pkg-config ...)" "$tree"
  expect fail "simple := assignment" "$(fixture assign 'F := $(shell pkg-config --cflags simavr)')"
  expect fail "conditional" "$(fixture cond 'ifeq ($(shell command -v avr-gcc),)' 'X = 1' 'endif')"
  expect fail "prerequisite line" "$(fixture prereq 'P = $(shell avr-gcc -print-file-name=libc.a)' 'all: $(P)')"
  expect pass "recursive variable used in a recipe" \
    "$(fixture recipe 'F = $(shell pkg-config --cflags simavr)' 'all:' '	cc $(F) -c x.c')"
  expect pass "allowed base tool" "$(fixture base 'J := $(shell nproc)')"
fi

check "$top"
echo "check-makefiles: reading the makefiles runs no tool that set-up installs"
