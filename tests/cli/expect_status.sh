#!/bin/bash
# Runs a command and passes its output on; then checks its exit status against the expected
# one ("ok": 0, "fail": not 0, or a number). A mismatch prints UNEXPECTED EXIT STATUS, which
# every cli.* test's FAIL_REGULAR_EXPRESSION catches: a test passes only when the command
# printed what it should (PASS_REGULAR_EXPRESSION) *and* exited as it should.
#   expect_status.sh ok|fail|N COMMAND [ARG...]
expected=$1
shift
"$@" 2>&1
status=$?
case "$expected" in
  ok) [ "$status" -eq 0 ] ;;
  fail) [ "$status" -ne 0 ] ;;
  *) [ "$status" -eq "$expected" ] ;;
esac || echo "UNEXPECTED EXIT STATUS $status (expected $expected): $*"
exit 0
