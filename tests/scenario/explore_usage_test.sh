#!/usr/bin/env bash
# scooter-sim --scenario explore's command line: a bad --policy is a usage error (exit 2) that
# names the six choices; --policy without --scenario explore and lockstep options that do not
# apply to it are refused; --help documents the option and its choices.
#   explore_usage_test.sh SCOOTER_SIM SOURCE_DIR
set -uo pipefail
sim=$1 src=$2
world=$src/sim/worlds/exploration_room.toml
failures=0

expect() {  # expect STATUS TEXT -- ARGS...
  local status=$1 text=$2
  shift 3
  local err
  err=$("$sim" "$@" 2>&1 >/dev/null)
  local got=$?
  if [[ $got -eq $status && $err == *"$text"* ]]; then
    echo "ok  : $* -> $got: $err"
  else
    echo "FAIL: $* -> $got (expected $status with '$text'): $err"
    failures=$((failures + 1))
  fi
}

choices="seedspreader, concentric, figureeight, random, triangle, star"
expect 2 "--policy 'spiral': expected one of $choices" -- --world "$world" --scenario explore --policy spiral
expect 2 "--policy 'Star': expected one of $choices" -- --world "$world" --scenario explore --policy Star
expect 2 "--policy applies only to --scenario explore" -- --world "$world" --scenario teach --policy star
expect 2 "--plot does not apply to --scenario explore" -- --world "$world" --scenario explore --plot /tmp/p.png
expect 2 "--policy: lockstep options" -- --serve --world "$world" --policy star
expect 78 "explore.step_m" -- --world "$world" --scenario explore --set explore.step_m=0
help=$("$sim" --help)
for word in --policy seedspreader figureeight star; do
  [[ $help == *"$word"* ]] || { echo "FAIL: --help does not mention $word"; failures=$((failures + 1)); }
done
[[ $failures -eq 0 ]] && echo PASS || { echo FAIL; exit 1; }
