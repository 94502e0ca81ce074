#!/usr/bin/env bash
# The pristine sources of the vendored crates: rustdds 0.15.1 and ros2-client 0.12.1 as
# published on crates.io, the base of vendor/patches/ (vendor/PATCHES.md). Cargo never
# downloads them for kohonav ([patch.crates-io] replaces them with vendor/), so this puts
# their .crate files into cargo's registry cache through a throwaway manifest and
# `cargo fetch`, and checks them against the checksums crates.io's index gives (the
# Cargo.lock of that manifest) and against vendor/patches/pristine.sha256.
# tests/tests/vendor_patches.rs reads them from there, offline. Needs crates.io unless the
# files are cached already; quick then.
#
#   launch_scripts/fetch_pristine.sh      prints the path of each .crate file
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

sums=vendor/patches/pristine.sha256
cache_glob="${CARGO_HOME:-$HOME/.cargo}/registry/cache/*"

die() {
    echo "fetch_pristine.sh: error: $*" >&2
    exit 1
}

# The cached file of a crate ("name-version.crate"), or nothing.
cached() {
    local f
    for f in $cache_glob/"$1"; do
        [[ -f "$f" ]] && { echo "$f"; return; }
    done
}

# Whether every crate of $sums is cached with the expected checksum.
all_cached() {
    local sum file path
    while read -r sum file; do
        path="$(cached "$file")"
        [[ -n "$path" ]] || return 1
        [[ "$(sha256sum "$path" | cut -d' ' -f1)" == "$sum" ]] || return 1
    done <"$sums"
}

if ! all_cached; then
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    mkdir "$tmp/src"
    echo 'fn main() {}' >"$tmp/src/main.rs"
    cat >"$tmp/Cargo.toml" <<'TOML'
[package]
name = "fetch-pristine"
version = "0.0.0"
edition = "2021"
publish = false

[dependencies]
rustdds = { version = "=0.15.1", default-features = false }
ros2-client = { version = "=0.12.1", default-features = false }
TOML
    cargo generate-lockfile --quiet --manifest-path "$tmp/Cargo.toml"
    # The index's checksums, as the lock file records them.
    while read -r sum file; do
        name="${file%-*}"
        version="${file##*-}"
        version="${version%.crate}"
        index_sum="$(awk -v n="$name" -v v="$version" '
            $1 == "name" && $3 == "\"" n "\"" { found = 1; next }
            found && $1 == "version" { if ($3 != "\"" v "\"") found = 0; next }
            found && $1 == "checksum" { gsub(/"/, "", $3); print $3; exit }
            /^\[\[package\]\]/ { found = 0 }' "$tmp/Cargo.lock")"
        [[ "$index_sum" == "$sum" ]] \
            || die "crates.io's checksum of $file is '$index_sum', $sums says $sum"
    done <"$sums"
    cargo fetch --quiet --manifest-path "$tmp/Cargo.toml" --target x86_64-unknown-linux-gnu
fi

while read -r sum file; do
    path="$(cached "$file")"
    [[ -n "$path" ]] || die "$file is not in cargo's registry cache ($cache_glob) after cargo fetch"
    actual="$(sha256sum "$path" | cut -d' ' -f1)"
    [[ "$actual" == "$sum" ]] || die "$path: sha256 $actual, expected $sum ($sums)"
    echo "$path"
done <"$sums"
