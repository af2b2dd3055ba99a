#!/usr/bin/env bash
# scooter-sim --serve refuses what it cannot use with exit 2 and a message naming the option,
# what was given and what is expected: a --can that is not unix:, a --camera that is not shm:,
# lockstep-only options, other scenarios, --can without --serve, a config whose can.uri is not
# unix:. And a bad config key is 78 (EX_CONFIG) as for scooterd.
#   serve_usage_test.sh SCOOTER_SIM SOURCE_DIR
set -uo pipefail
sim=$1 src=$2
world=$src/sim/worlds/lab.toml
usage_program=$sim
# shellcheck source=../support/usage_expect.bash
source "$(dirname "${BASH_SOURCE[0]}")/../support/usage_expect.bash"

expect 2 "--can 'socketcan:can0': expected unix:PATH" -- --serve --world "$world" --can socketcan:can0
expect 2 "--can 'unix:': expected unix:PATH" -- --serve --world "$world" --can unix:
expect 2 "--camera 'v4l2': expected shm:NAME" -- --serve --world "$world" --camera v4l2
expect 2 "--camera 'shm:a/b': shared memory name 'a/b'" -- --serve --world "$world" --camera shm:a/b
expect 2 "--report: lockstep options" -- --serve --world "$world" --report /tmp/r.json
expect 2 "--plot, --timing: lockstep options" -- --serve --world "$world" --plot p.png --timing real
expect 2 "--scenario 'repeat' with --serve: expected 'teach'" -- --serve --world "$world" --scenario repeat
expect 2 "--can and --camera apply only with --serve" -- --world "$world" --can unix:/tmp/x.sock
expect 2 "(can.uri from --set can.uri=socketcan:can1" -- --serve --world "$world" --set can.uri=socketcan:can1
expect 78 "no.such_key" -- --serve --world "$world" --set no.such_key=1
expect_help --serve --can --camera unix:PATH shm:NAME
usage_result
