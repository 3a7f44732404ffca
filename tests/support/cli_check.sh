# Sourced by the command-line tests (tests/*/cli_test.sh): a scratch folder $work removed at exit, and
# check NAME CONDITION, which prints ok/FAIL and remembers a failure for cli_done.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail=0
check() { if ! eval "$2"; then echo "FAIL: $1"; fail=1; else echo "ok: $1"; fi; }
# cli_done NAME: the summary line and the exit status (0 when every check passed).
cli_done() {
  ((fail == 0)) && echo "$1 cli: all passed"
  exit $fail
}
