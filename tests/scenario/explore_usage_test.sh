#!/usr/bin/env bash
# scooter-sim --scenario explore's command line: a bad --policy is a usage error (exit 2) that
# names the six choices; --policy without --scenario explore and lockstep options that do not
# apply to it are refused; --help documents the option and its choices.
#   explore_usage_test.sh SCOOTER_SIM SOURCE_DIR
set -uo pipefail
sim=$1 src=$2
world=$src/sim/worlds/exploration_room.toml
usage_program=$sim
# shellcheck source=../support/usage_expect.bash
source "$(dirname "${BASH_SOURCE[0]}")/../support/usage_expect.bash"

choices="seedspreader, concentric, figureeight, random, triangle, star"
expect 2 "--policy 'spiral': expected one of $choices" -- --world "$world" --scenario explore --policy spiral
expect 2 "--policy 'Star': expected one of $choices" -- --world "$world" --scenario explore --policy Star
expect 2 "--policy applies only to --scenario explore" -- --world "$world" --scenario teach --policy star
expect 2 "--plot does not apply to --scenario explore" -- --world "$world" --scenario explore --plot /tmp/p.png
expect 2 "--policy: lockstep options" -- --serve --world "$world" --policy star
expect 78 "explore.step_m" -- --world "$world" --scenario explore --set explore.step_m=0
expect_help --policy seedspreader figureeight star
usage_result
