#!/usr/bin/env bash
# HIL: scooterd's camera at start-up (camera.uri). A V4L2 device that cannot be opened is an
# error naming the URI and the device (exit 70); 'sim' belongs to scooter-sim (exit 78); an
# unknown scheme is a configuration error (exit 78); 'none' runs without a camera.
#   scooterd_camera_test.sh SCOOTERD SOURCE_DIR
set -uo pipefail
scooterd=$1 src=$2
dir=$(mktemp -d /tmp/scooterd-camera-XXXXXX)
trap 'rm -rf "$dir"' EXIT
failures=0

run() {  # expected-status expected-text camera-uri
  local expected=$1 text=$2 uri=$3
  "$scooterd" --config "$src/config/hil.toml" --set "can.uri=unix:$dir/can.sock" \
    --set "control.socket=$dir/control.sock" --set "camera.uri=$uri" --duration 0.5 \
    >"$dir/out" 2>"$dir/err"
  local status=$?
  if [[ $status -ne $expected ]] || ! grep -qF -- "$text" "$dir/out" "$dir/err"; then
    echo "FAIL: camera.uri=$uri: exit $status (expected $expected), expected text: $text"
    cat "$dir/out" "$dir/err"
    failures=$((failures + 1))
  else
    echo "ok  : camera.uri=$uri -> exit $status, '$text'"
  fi
}

run 70 "camera 'v4l2:$dir/left,$dir/right' (camera.uri): camera $dir/left: cannot open" \
  "v4l2:$dir/left,$dir/right"
run 78 "camera.uri 'sim' is the in-process simulator's renderer" sim
run 78 "key 'camera.uri' = \"usb:0\" is not allowed" usb:0
run 0 "camera none" none
run 0 "camera shm:absent-$$" "shm:absent-$$"   # a ring not there yet is waited for

[[ $failures -eq 0 ]] && echo PASS || { echo FAIL; exit 1; }
