#!/usr/bin/env bash
# Fuzz the readers and the Welch options: fuzz/run.sh SECONDS [TARGET...]
#
# Builds the targets (cargo +nightly fuzz build: release, debug assertions, AddressSanitizer),
# runs each for SECONDS, one after another, and prints one line per target: executions,
# corpus size, crashes (0, or the file holding the input). Exits 1 if any target crashed
# (a panic, an abort, a sanitizer report, more than 2 GB of memory or more than 10 s on one
# input), 2 on a usage or build error.
#
# The committed seeds (fuzz/corpus/TARGET) are read, never written: inputs found to be new
# go to fuzz/scratch/TARGET/corpus, crashing inputs to fuzz/scratch/TARGET/artifacts, and
# libFuzzer's log to fuzz/scratch/TARGET/log. fuzz/scratch is emptied for each target at
# the start of its run unless FUZZ_KEEP=1 (then the corpus found so far is fuzzed further).
#
# One target at a time, one process each (the machine is shared). Environment:
# CARGO_TARGET_DIR (default fuzz/target), FUZZ_KEEP=1, FUZZ_RSS_LIMIT_MB (default 2048).
# Installs cargo-fuzz from crates.io if `cargo fuzz` is missing; needs the nightly
# toolchain (rustup toolchain install nightly).
set -euo pipefail

CARGO_FUZZ_VERSION=0.13.2
RSS_LIMIT_MB="${FUZZ_RSS_LIMIT_MB:-2048}"
TIMEOUT_S=10

usage() {
    echo "usage: fuzz/run.sh SECONDS [TARGET...]" >&2
    echo "targets: $(targets | tr '\n' ' ')" >&2
    exit 2
}

fuzz_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$fuzz_dir")"
cd "$root"

targets() {
    for file in "$fuzz_dir"/fuzz_targets/*.rs; do
        basename "$file" .rs
    done
}

[[ $# -ge 1 && $1 =~ ^[1-9][0-9]*$ ]] || usage
seconds=$1
shift
if [[ $# -gt 0 ]]; then
    selected=("$@")
else
    mapfile -t selected < <(targets)
fi
for target in "${selected[@]}"; do
    [[ -f "$fuzz_dir/fuzz_targets/$target.rs" ]] || {
        echo "fuzz/run.sh: no target '$target'" >&2
        usage
    }
done

if ! cargo +nightly --version >/dev/null 2>&1; then
    echo "fuzz/run.sh: the nightly toolchain is missing: rustup toolchain install nightly" >&2
    exit 2
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "fuzz/run.sh: installing cargo-fuzz $CARGO_FUZZ_VERSION from crates.io" >&2
    # Its own target dir, so that the fuzz build does not share (and rebuild) it.
    CARGO_TARGET_DIR="${TMPDIR:-/tmp}/cargo-fuzz-install" \
        cargo install cargo-fuzz --version "$CARGO_FUZZ_VERSION" --locked >&2
fi

target_dir="${CARGO_TARGET_DIR:-$fuzz_dir/target}"
triple="$(rustc +nightly -vV | sed -n 's/^host: //p')"
for target in "${selected[@]}"; do
    cargo +nightly fuzz build --target-dir "$target_dir" "$target" >&2 || exit 2
done

failed=0
for target in "${selected[@]}"; do
    binary="$target_dir/$triple/release/$target"
    scratch="$fuzz_dir/scratch/$target"
    if [[ "${FUZZ_KEEP:-0}" != 1 ]]; then
        rm -rf "$scratch"
    fi
    mkdir -p "$scratch/corpus" "$scratch/artifacts"
    seeds="$fuzz_dir/corpus/$target"
    mkdir -p "$seeds"
    status=0
    started=$(date +%s)
    # New inputs go to the first corpus directory (the scratch one); the seeds are only read.
    "$binary" "$scratch/corpus" "$seeds" \
        -max_total_time="$seconds" \
        -rss_limit_mb="$RSS_LIMIT_MB" \
        -timeout="$TIMEOUT_S" \
        -artifact_prefix="$scratch/artifacts/" \
        -print_final_stats=1 \
        >"$scratch/log" 2>&1 || status=$?
    elapsed=$(($(date +%s) - started))
    executions="$(sed -n 's/^stat::number_of_executed_units: *//p' "$scratch/log" | tail -1)"
    # libFuzzer's last status line: "corp: INPUTS/SIZE".
    corpus="$(grep -o 'corp: [0-9]*/[0-9]*[a-zA-Z]*' "$scratch/log" | tail -1 |
        sed 's|corp: \([0-9]*\)/\(.*\)|\1 inputs (\2)|')"
    crashes=()
    for file in "$scratch/artifacts"/*; do
        [[ -e "$file" ]] || continue
        case "$(basename "$file")" in
            slow-unit-*) ;;
            *) crashes+=("${file#"$root"/}") ;;
        esac
    done
    if [[ $status -ne 0 || ${#crashes[@]} -gt 0 ]]; then
        failed=1
        found="${crashes[*]:-none written, exit status $status}"
        summary="$(grep -m1 -E "panicked at|ERROR: (libFuzzer|AddressSanitizer)" "$scratch/log" || true)"
        printf '%-8s executions %s in %s s, corpus %s, crashes 1: %s\n' \
            "$target" "${executions:-?}" "$elapsed" "${corpus:-?}" "$found"
        [[ -n "$summary" ]] && printf '         %s (log: %s)\n' "$summary" "${scratch#"$root"/}/log"
    else
        printf '%-8s executions %s in %s s, corpus %s, crashes 0\n' \
            "$target" "${executions:-?}" "$elapsed" "${corpus:-?}"
    fi
done
exit "$failed"
