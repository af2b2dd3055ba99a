#!/usr/bin/env bash
# The shipped unit verifies and its offline security exposure stays at most 2.0.
#   systemd_unit_test.sh UNIT_FILE SCOOTERD_BINARY
set -euo pipefail
unit=$1 binary=$2
if ! command -v systemd-analyze >/dev/null; then
  echo "SKIP: systemd-analyze not installed"; exit 77
fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
# Point the unit at the binary just built so that verify can check the command lines.
sed "s|/usr/bin/scooterd|$binary|g" "$unit" >"$dir/scooterd.service"
out=$(systemd-analyze verify "$dir/scooterd.service" 2>&1 || true)
# The unit names groups and devices of the scooter that a build machine need not have.
problems=$(grep -v -e "Failed to resolve group" -e "Cannot add dependency" <<<"$out" | grep -v '^$' || true)
if [[ -n $problems ]]; then echo "FAIL: systemd-analyze verify:"; echo "$problems"; exit 1; fi
line=$(systemd-analyze security --offline=true "$dir/scooterd.service" 2>&1 | grep "Overall exposure level")
echo "$line"
exposure=$(sed -E 's/.*: ([0-9.]+).*/\1/' <<<"$line")
awk -v e="$exposure" 'BEGIN { exit !(e <= 2.0) }' || { echo "FAIL: exposure $exposure > 2.0"; exit 1; }
echo "PASS"
