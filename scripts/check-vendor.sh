#!/usr/bin/env bash
# Checks that vendor/rustdds (the tree cargo builds through [patch.crates-io]) is exactly the
# RustDDS release plus the patch series vendor/patches/rustdds/NNNN-*.patch applied in order,
# byte for byte (vendor/README.md). The release's .crate comes from cargo's registry cache
# (cargo fetches it there if missing) and must have the sha256 pinned below.
#   bash scripts/check-vendor.sh           check (part of scripts/test.sh; about a second)
#   bash scripts/check-vendor.sh --write   rebuild vendor/rustdds from release + patches
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD

crate=rustdds
version=0.15.1
# sha256 of rustdds-0.15.1.crate, as published (the registry index's cksum for 0.15.1).
sha256=42683a88b9dc025d7d45771b88d20846443b4901ec4b045ca78b8dd316ab616f
vendored=vendor/$crate
patches=vendor/patches/$crate

mode=check
case "${1:-}" in
  "") ;;
  --write) mode=write ;;
  *) echo "check-vendor: unknown argument '$1' (use no argument to check, --write to rebuild $vendored)" >&2; exit 2 ;;
esac

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo_home=${CARGO_HOME:-$HOME/.cargo}

cached() { compgen -G "$cargo_home/registry/cache/*/$crate-$version.crate" | head -n 1 || true; }

file=$(cached)
if [ -z "$file" ]; then
  # The workspace never downloads the release (it is patched), so ask cargo for it through a
  # throw-away package that depends on it. The workspace's lock file keeps every other
  # dependency at a version already in the cache: only the one .crate is downloaded.
  mkdir -p "$work/fetch/src"
  : >"$work/fetch/src/lib.rs"
  printf '[package]\nname = "fetch-%s-release"\nversion = "0.0.0"\nedition = "2021"\npublish = false\n\n[dependencies]\n%s = { version = "=%s", default-features = false }\n' \
    "$crate" "$crate" "$version" >"$work/fetch/Cargo.toml"
  cp Cargo.lock "$work/fetch/"
  host=$(rustc -vV | sed -n 's/^host: //p')
  if ! (cd "$work/fetch" && cargo fetch -q --target "$host"); then
    echo "check-vendor: cargo could not fetch $crate $version (offline?); fetch it once with network access" >&2
    exit 1
  fi
  file=$(cached)
  [ -n "$file" ] || { echo "check-vendor: cargo fetched $crate $version but its .crate is not in $cargo_home/registry/cache" >&2; exit 1; }
fi

got=$(sha256sum "$file" | cut -d' ' -f1)
if [ "$got" != "$sha256" ]; then
  echo "check-vendor: $file has sha256 $got, expected $sha256 (a corrupt cache or not the published release); delete it and rerun" >&2
  exit 1
fi

tar -xzf "$file" -C "$work"
tree=$work/$crate-$version
shopt -s nullglob
series=("$patches"/[0-9][0-9][0-9][0-9]-*.patch)
# git apply without a repository around the tree: strict, no fuzz.
for p in "${series[@]}"; do
  if ! (cd "$tree" && GIT_CEILING_DIRECTORIES="$work" git apply --whitespace=nowarn "$root/$p"); then
    echo "check-vendor: $p does not apply to $crate $version + the patches before it" >&2
    exit 1
  fi
done

if [ "$mode" = write ]; then
  rm -rf "$vendored"
  cp -a "$tree" "$vendored"
  echo "check-vendor: wrote $vendored = $crate $version + ${#series[@]} patches; commit it with 'git add -f $vendored' (its .gitignore ignores release files)"
  exit 0
fi

if ! diff -r "$tree" "$vendored" >"$work/diff"; then
  sed -e "s|$tree|<release+patches>|g" "$work/diff" | head -n 60 >&2
  echo "check-vendor: $vendored differs from $crate $version + ${#series[@]} patches in $patches (above, first 60 lines); change it only through a patch (vendor/README.md)" >&2
  exit 1
fi
echo "check-vendor: $vendored = $crate $version (sha256 ok) + ${#series[@]} patches, byte for byte"
