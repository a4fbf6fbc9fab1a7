#!/usr/bin/env bash
# Runs every cargo-fuzz target for SECONDS seconds each (default 600), one
# after the other, seeded from fuzz/seeds/<target>. Needs a nightly
# toolchain and cargo-fuzz (`cargo install cargo-fuzz`). Crashes land in
# fuzz/artifacts/<target>/; a log per target in fuzz/logs/.
#
#   bash scripts/fuzz.sh            # all targets, 10 minutes each
#   bash scripts/fuzz.sh 60 nrrd    # one target, one minute
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(mhd nrrd nifti npy tiff dicom raw scene)
fi
mkdir -p fuzz/logs
for t in "${targets[@]}"; do
  mkdir -p "fuzz/corpus/$t"
  echo "== $t: ${secs}s"
  # rss limit: a reader may legitimately hold a volume of a few hundred MB
  # decoded from a small gzip stream; 4 GiB flags anything unbounded.
  cargo +nightly fuzz run -O "$t" "fuzz/corpus/$t" "fuzz/seeds/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=4096 -timeout=60 -print_final_stats=1 \
    > "fuzz/logs/$t.log" 2>&1 || echo "   $t stopped with a finding: see fuzz/logs/$t.log"
  grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb)|SUMMARY|Done [0-9]+ runs" "fuzz/logs/$t.log" || true
done
