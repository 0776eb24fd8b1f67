#!/usr/bin/env bash
# Runs phrenic's libFuzzer targets (fuzz/, docs/robustness.md), each for SECONDS.
#   tools/fuzz.sh [--seconds S] [--seed N] [--build DIR] [--jobs J] [TARGET...]
# Configures and builds DIR (default build-checked: clang, ASan + UBSan + libFuzzer) when it has no
# fuzzers yet. Each target starts from its seeds (tests/data, samples, fuzz/corpus) and keeps what
# it learns in DIR/fuzz-corpus/TARGET. A crash, leak, hang (10 s) or sanitizer report stops with
# status 1 and names the input, saved in DIR/fuzz-artifacts/TARGET/: fix it, and keep it as a
# regression test in fuzz/regressions/TARGET/ with the target's extension. --seed fixes libFuzzer's
# seed (CI: 1, so that a run can be repeated); without it each run explores anew.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=60 build=build-checked jobs=2 seed=0 targets=()
while (($#)); do
  case "$1" in
    --seconds) seconds=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
if [[ ! -f $build/fuzz-targets.txt ]] || ! grep -q PHRENIC_FUZZ:BOOL=ON "$build/CMakeCache.txt" 2>/dev/null; then
  CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DPHRENIC_FUZZ=ON -DPHRENIC_BUILD_BENCH=OFF
fi
all=()
while read -r name _; do all+=("$name"); done < "$build/fuzz-targets.txt"
((${#targets[@]})) || targets=("${all[@]}")
cmake --build "$build" -j"$jobs" --target "${targets[@]/#/fuzz_}"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
failed=()
for t in "${targets[@]}"; do
  line=$(grep "^$t " "$build/fuzz-targets.txt") || { echo "fuzz.sh: no target $t (have: ${all[*]})" >&2; exit 2; }
  read -r _ extensions seeds <<<"$line"
  corpus=$build/fuzz-corpus/$t artifacts=$build/fuzz-artifacts/$t/
  mkdir -p "$corpus" "$artifacts"
  IFS=';' read -r -a folders <<<"$seeds"
  IFS=',' read -r -a exts <<<"$extensions"
  for f in "${folders[@]}"; do
    [[ -d $f ]] || continue
    for e in "${exts[@]}"; do
      find "$f" -type f -iname "*$e" -size -256k -exec cp -n {} "$corpus"/ \;
    done
  done
  echo "== $t: $seconds s from $(ls "$corpus" | wc -l) inputs"
  if ! "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -seed="$seed" -timeout=10 -rss_limit_mb=4096 -max_len=65536 \
        -print_final_stats=1 -artifact_prefix="$artifacts" "$corpus" > "$build/fuzz-$t.log" 2>&1; then
    tail -40 "$build/fuzz-$t.log"
    echo "== $t FAILED: the input is in $artifacts" >&2
    failed+=("$t")
  else
    grep -E "stat::number_of_executed_units|cov:" "$build/fuzz-$t.log" | tail -2
  fi
done
((${#failed[@]} == 0)) || { echo "fuzz.sh: failed: ${failed[*]}" >&2; exit 1; }
echo "fuzz.sh: ${#targets[@]} targets, $seconds s each, no failure"
