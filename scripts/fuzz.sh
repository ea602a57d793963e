#!/usr/bin/env bash
# Runs every cargo-fuzz target for a bounded time: scripts/fuzz.sh [SECONDS] [TARGET...]
#
# SECONDS per target (default 60). cargo-fuzz needs nightly compiler flags
# (-Z sanitizer, -C passes=sancov); only the stable toolchain exists here, so
# RUSTC_BOOTSTRAP=1 lets stable accept them. Crashes land in
# fuzz/artifacts/TARGET/; reproduce one with
#   RUSTC_BOOTSTRAP=1 cargo fuzz run TARGET fuzz/artifacts/TARGET/crash-...
# Not part of `cargo test`: the fuzz crate is excluded from the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET="${1:-60}"
shift || true
export RUSTC_BOOTSTRAP=1
if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install cargo-fuzz --locked
fi
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then
    mapfile -t TARGETS < <(cargo fuzz list)
fi
# Seed corpora from small real files, once.
seed() {
    local t=$1 src=$2
    mkdir -p "fuzz/corpus/$t"
    [ -e "$src" ] && cp -n "$src" "fuzz/corpus/$t/" 2>/dev/null || true
}
DATA=../shared/data
if [ -d "$DATA" ]; then
    [ -e fuzz/corpus/cloud_ply/seed.ply ] || { mkdir -p fuzz/corpus/cloud_ply; head -c 6000 "$DATA/scenes/bun_zipper.ply" > fuzz/corpus/cloud_ply/seed.ply; }
    [ -e fuzz/corpus/cloud_pcd/seed.pcd ] || { mkdir -p fuzz/corpus/cloud_pcd; head -c 6000 "$DATA/scenes/lamppost.pcd" > fuzz/corpus/cloud_pcd/seed.pcd; }
    [ -e fuzz/corpus/cloud_las/seed.laz ] || { mkdir -p fuzz/corpus/cloud_las; { printf '\001'; head -c 20000 "$DATA/scenes/autzen_trim.laz"; } > fuzz/corpus/cloud_las/seed.laz; }
fi
for f in missions/*.toml; do seed mission_toml "$f"; done
mkdir -p fuzz/corpus/cloud_xyz fuzz/corpus/orlib
[ -e fuzz/corpus/cloud_xyz/seed.xyz ] || printf 'x y z\n0 0 0\n1 2 3 255 0 0\n' > fuzz/corpus/cloud_xyz/seed.xyz
[ -e fuzz/corpus/orlib/seed.txt ] || printf '3 4\n1 2 1 3\n2 1 2\n2 2 3\n2 3 4\n' > fuzz/corpus/orlib/seed.txt

status=0
for t in "${TARGETS[@]}"; do
    echo "=== fuzz $t for ${SECONDS_PER_TARGET} s"
    log="fuzz/$t.log"
    mkdir -p "fuzz/corpus/$t"
    if cargo fuzz run "$t" "fuzz/corpus/$t" -- -max_total_time="$SECONDS_PER_TARGET" \
        -max_len=65536 -rss_limit_mb=2048 -timeout=10 > "$log" 2>&1; then
        echo "    ok: $(grep -E '^Done|#[0-9]+.*DONE' "$log" | tail -1)"
    else
        echo "    FINDING (see $log and fuzz/artifacts/$t/)"
        tail -30 "$log"
        status=1
    fi
done
exit $status
