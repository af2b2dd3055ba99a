# Shared by the command-line usage tests (tests/*/..._usage_test.sh): run a program and check
# its exit status and what it says on stderr, count the failures, end with PASS or FAIL.
#   source tests/support/usage_expect.bash; usage_program=PATH
#   expect STATUS TEXT -- ARGS...   # stderr must contain TEXT and the status be STATUS
#   expect_help WORD...             # --help must mention every WORD
#   usage_result                    # prints PASS or FAIL and exits 0 or 1
failures=0

expect() {
  local status=$1 text=$2
  shift 3
  local err
  err=$("$usage_program" "$@" 2>&1 >/dev/null)
  local got=$?
  if [[ $got -eq $status && $err == *"$text"* ]]; then
    echo "ok  : $* -> $got: $err"
  else
    echo "FAIL: $* -> $got (expected $status with '$text'): $err"
    failures=$((failures + 1))
  fi
}

expect_help() {
  local help word
  help=$("$usage_program" --help)
  for word in "$@"; do
    [[ $help == *"$word"* ]] || { echo "FAIL: --help does not mention $word"; failures=$((failures + 1)); }
  done
}

usage_result() {
  if [[ $failures -eq 0 ]]; then
    echo PASS
    exit 0
  fi
  echo "FAIL ($failures)"
  exit 1
}
