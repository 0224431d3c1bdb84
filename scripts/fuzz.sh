#!/usr/bin/env bash
# Fuzzes phyllo's parsers with libFuzzer (stable toolchain: the coverage flags of
# `cargo fuzz build -s none`, no sanitizer; debug assertions and overflow checks in phyllo's
# crates, fuzz/Cargo.toml; memory is bounded by the binaries' counting allocator,
# fuzz/src/lib.rs, and by -rss_limit_mb).
#
#   scripts/fuzz.sh list                 the targets
#   scripts/fuzz.sh TARGET SECONDS [libFuzzer options...]
#   scripts/fuzz.sh all SECONDS          every target in turn, SECONDS each
#   scripts/fuzz.sh replay TARGET FILE   runs one input (a crash) through a target
#
# Seeds are read from fuzz/corpus/TARGET (committed); what the fuzzer finds goes to
# target/fuzz/corpus/TARGET, crashes to target/fuzz/artifacts/TARGET/. A crash worth keeping
# goes to fuzz/regressions/TARGET/ with a test named after it (the workspace's tests replay
# that folder). The last line of each run's log is libFuzzer's summary (executions, coverage).
set -euo pipefail
cd "$(dirname "$0")/.."

# The host triple: with --target, RUSTFLAGS reach the targets but not build scripts.
host=$(rustc -vV | sed -n 's/^host: //p')
bin=fuzz/target/$host/release

targets() { sed -n 's/^name = "\([a-z0-9_]*\)"$/\1/p' fuzz/Cargo.toml | grep -v '^phyllo-fuzz-targets$'; }

build() {
    RUSTFLAGS="-Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing" \
        cargo build --release --locked --manifest-path fuzz/Cargo.toml --target "$host" "$@" >&2
}

dict_for() {
    case "$1" in
        image_png) echo fuzz/dict/png.dict ;;
        image_jpeg) echo fuzz/dict/jpeg.dict ;;
        image_tiff) echo fuzz/dict/tiff.dict ;;
        rig_toml | scene | settings_* | rules | screen_settings) echo fuzz/dict/toml.dict ;;
        rig_opencv) echo fuzz/dict/opencv.dict ;;
        csv_*) echo fuzz/dict/csv.dict ;;
        ply) echo fuzz/dict/ply.dict ;;
        *) echo "" ;;
    esac
}

run_one() {
    local t=$1 secs=$2
    shift 2
    local work=target/fuzz/corpus/$t art=target/fuzz/artifacts/$t/
    mkdir -p "$work" "$art" target/fuzz/logs
    local dict
    dict=$(dict_for "$t")
    local opts=(-max_total_time="$secs" -rss_limit_mb=1024 -timeout=10 -max_len=65536
        -print_final_stats=1 -artifact_prefix="$art")
    if [ -n "$dict" ]; then opts+=(-dict="$dict"); fi
    echo "== $t: ${secs} s" >&2
    "$bin/$t" "${opts[@]}" "$@" "$work" "fuzz/corpus/$t" \
        2>&1 | tee "target/fuzz/logs/$t.log" | grep -E '^(#[0-9]+ +DONE|==|stat::|.*(panicked|ERROR|SUMMARY))' >&2 || true
    if grep -qE 'ERROR: libFuzzer|panicked|deadly signal' "target/fuzz/logs/$t.log"; then
        echo "$t: a crash; the input is in $art" >&2
        return 1
    fi
}

case "${1:-}" in
    list) targets ;;
    all)
        build --bins
        status=0
        for t in $(targets); do run_one "$t" "${2:?seconds}" || status=1; done
        exit $status
        ;;
    replay)
        build --bin "${2:?target}"
        "$bin/$2" "${3:?file}"
        ;;
    "" | -h | --help) sed -n '2,16p' "$0" ;;
    *)
        t=$1
        targets | grep -qx "$t" || { echo "unknown target '$t' (scripts/fuzz.sh list)" >&2; exit 1; }
        build --bin "$t"
        run_one "$t" "${2:?seconds}" "${@:3}"
        ;;
esac
