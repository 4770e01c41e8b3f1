#!/usr/bin/env bash
# Release builds of `hevmpc` for embedded Linux boards, from Debian 12 packages only:
#   scripts/cross-build.sh [aarch64|armv7|all] [dynamic|static|both]
# Binaries land in target/cross/<triple>/release/hevmpc (dynamic) and
# target/cross-static/<triple>/release/hevmpc (fully static, glibc crt-static).
#
# How: Debian's rustc-web/cargo-web 1.96 (put first on PATH: the rustup toolchain's rustc rejects
# Debian's target std with E0514), the target standard library from libstd-rust-web-dev for
# arm64/armhf fetched with `apt-get download` and unpacked with `dpkg -x` into a private sysroot
# (installing it through multiarch would upgrade host libraries), gcc cross compilers as linkers
# and for the C code in dependencies (zstd, lz4) via the cc crate. RUSTFLAGS replaces the config's
# rustflags, so --sysroot is passed there. No binfmt here: run target binaries with qemu-*-static.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
arches="${1:-all}"
kinds="${2:-dynamic}"
[ "$arches" = all ] && arches="aarch64 armv7"
[ "$kinds" = both ] && kinds="dynamic static"

need=()
for p in rustc-web cargo-web gcc-aarch64-linux-gnu gcc-arm-linux-gnueabihf libc6-dev-arm64-cross libc6-dev-armhf-cross qemu-user-static file; do
  dpkg -s "$p" >/dev/null 2>&1 || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

sysroot="$root/target/cross/sysroot"
debs="$root/target/cross/debs"
mkdir -p "$sysroot" "$debs"
fetch_std() { # $1 = Debian arch, $2 = rust triple
  if [ ! -d "$sysroot/usr/lib/rustlib/$2" ]; then
    if ! dpkg --print-foreign-architectures | grep -qx "$1"; then
      dpkg --add-architecture "$1"
      apt-get update -qq
    fi
    (cd "$debs" && apt-get download -qq "libstd-rust-web-dev:$1")
    dpkg -x "$debs"/libstd-rust-web-dev_*_"$1".deb "$sysroot"
  fi
}

export PATH="/usr/bin:$PATH"   # Debian's cargo/rustc 1.96 first
rustc --version | grep -q '^rustc 1\.96' || { echo "error: Debian's rustc 1.96 is not first on PATH" >&2; exit 1; }

for arch in $arches; do
  case "$arch" in
    aarch64) triple=aarch64-unknown-linux-gnu; deb=arm64; gcc=aarch64-linux-gnu-gcc ;;
    armv7) triple=armv7-unknown-linux-gnueabihf; deb=armhf; gcc=arm-linux-gnueabihf-gcc ;;
    *) echo "error: unknown arch $arch (aarch64, armv7)" >&2; exit 2 ;;
  esac
  fetch_std "$deb" "$triple"
  up=$(echo "$triple" | tr 'a-z-' 'A-Z_')
  for kind in $kinds; do
    flags="--sysroot $sysroot/usr"
    dir="$root/target/cross"
    if [ "$kind" = static ]; then flags="$flags -C target-feature=+crt-static"; dir="$root/target/cross-static"; fi
    echo "== $triple ($kind)"
    env "CARGO_TARGET_${up}_LINKER=$gcc" "CC_${triple//-/_}=$gcc" "AR_${triple//-/_}=${gcc%gcc}ar" \
        "CARGO_TARGET_${up}_RUSTFLAGS=$flags" CARGO_TARGET_DIR="$dir" \
        cargo build --release --locked -p hevmpc --target "$triple"
    file "$dir/$triple/release/hevmpc" || true
  done
done
