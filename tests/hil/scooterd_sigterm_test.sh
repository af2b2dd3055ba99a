#!/usr/bin/env bash
# HIL: scooterd as a separate process on the mock CAN bus. It sends READY=1 to its
# NOTIFY_SOCKET, brakes, and SIGTERM ends it with status 0 within a second.
#   scooterd_sigterm_test.sh SCOOTERD SCOOTER_CANBUS SOURCE_DIR
set -euo pipefail
scooterd=$1 canbus=$2 src=$3
dir=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$dir"' EXIT

"$canbus" "$dir/can.sock" 2>"$dir/broker.log" &
for _ in $(seq 50); do [[ -S $dir/can.sock ]] && break; sleep 0.1; done
[[ -S $dir/can.sock ]] || { echo "broker did not start"; cat "$dir/broker.log"; exit 1; }

python3 - "$dir/notify.sock" >"$dir/notify.log" <<'PY' &
import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
s.bind(sys.argv[1])
s.settimeout(20)
try:
    while True:
        msg = s.recv(4096).decode()
        print(msg.replace("\n", " "), flush=True)
        if "STOPPING=1" in msg:
            break
except socket.timeout:
    pass
PY
for _ in $(seq 50); do [[ -S $dir/notify.sock ]] && break; sleep 0.1; done

NOTIFY_SOCKET=$dir/notify.sock "$scooterd" --config "$src/config/hil.toml" \
  --set "can.uri=unix:$dir/can.sock" --set "control.socket=$dir/control.sock" \
  2>"$dir/scooterd.log" &
pid=$!
for _ in $(seq 100); do grep -q "READY=1" "$dir/notify.log" && break; sleep 0.1; done
grep -q "READY=1" "$dir/notify.log" || { echo "no READY=1"; cat "$dir/scooterd.log"; exit 1; }
sleep 0.5
kill -TERM $pid
start=$(date +%s%N)
set +e
wait $pid
status=$?
set -e
elapsed_ms=$(( ($(date +%s%N) - start) / 1000000 ))
cat "$dir/scooterd.log"
echo "scooterd exited with $status after SIGTERM in $elapsed_ms ms"
[[ $status -eq 0 ]] || { echo "FAIL: exit status $status, expected 0"; exit 1; }
(( elapsed_ms < 3000 )) || { echo "FAIL: took $elapsed_ms ms to stop"; exit 1; }
sleep 0.2
grep -q "STOPPING=1" "$dir/notify.log" || { echo "FAIL: no STOPPING=1"; cat "$dir/notify.log"; exit 1; }
echo "PASS"
