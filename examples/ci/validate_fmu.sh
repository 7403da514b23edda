#!/bin/sh
# Validate a released FMU against the reference results it ships, for a CI job.
#
#   examples/ci/validate_fmu.sh FMU [REPORT_DIR] [ehss validate options ...]
#
# Writes REPORT_DIR/<Model>.xml (JUnit, one test case per variable), REPORT_DIR/<Model>.json and,
# for each failing variable, REPORT_DIR/plots/<Model>_<variable>.png. Exit status: that of
# `ehss validate`: 0 pass, 1 a variable left its band, 2 bad input (one line on stderr).
set -eu
if [ $# -lt 1 ]; then
    echo "usage: $0 FMU [REPORT_DIR] [ehss validate options ...]" >&2
    exit 2
fi
fmu=$1
shift
reports=${1:-validation}
if [ $# -gt 0 ]; then shift; fi
model=$(basename "$fmu" .fmu)
mkdir -p "$reports"
exec ehss validate "$fmu" \
    --junit "$reports/$model.xml" \
    --json "$reports/$model.json" \
    --plot "$reports/plots" \
    "$@"
