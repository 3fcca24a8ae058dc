#!/usr/bin/env bash
# Builds and tests the package on another Debian release, as a fresh machine of that release would:
#   bash scripts/test_debian_release.sh RELEASE [ROOT]     RELEASE: bullseye (11), bookworm (12) or trixie (13)
# 1. debootstrap --variant=minbase RELEASE into ROOT (default /var/tmp/btrf-RELEASE; reused when it is there),
#    with g++, make, cmake, git and GoogleTest, from the mirror this machine's apt uses; the hostname is in the
#    chroot's /etc/hosts (resolvable, as on a normal machine);
# 2. a clean clone of this repository's HEAD in ROOT/root/btrf/main (a clone from an earlier run is brought to
#    HEAD and its build/ reused, unless FRESH=1) and ../shared bind-mounted (read-only) beside it, /proc, /sys
#    and /dev mounted;
# 3. bash scripts/run_tests.sh there (which installs the Debian packages of that release), its log in
#    ROOT/root/btrf/run_tests.log and the last lines printed. Exit status: run_tests.sh's.
#    RUN=demo: bash scripts/demo.sh instead (the README's first command on a fresh machine: its last line splits
#    its time into installing, building and running), log in ROOT/root/btrf/demo.log. With FRESH=1 and a new ROOT
#    (ROOT=/var/tmp/btrf-demo-bookworm, say) that is the demo from nothing but g++, make, cmake and git.
# Root only (debootstrap, chroot, mounts); about 1.5 GB of packages and 20-30 min on 2 cores per release.
set -euo pipefail
cd "$(dirname "$0")/.."
release=${1:?"usage: $0 bullseye|bookworm|trixie [ROOT]"}
root=${2:-/var/tmp/btrf-$release}
[ "$(id -u)" -eq 0 ] || { echo "test_debian_release: run as root (debootstrap, chroot)"; exit 1; }
command -v debootstrap >/dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends debootstrap >/dev/null

# The Debian mirror of this machine's apt sources (deb822 .sources or sources.list), not the security archive.
mirror=$(cat /etc/apt/sources.list.d/*.sources 2>/dev/null | awk '/^URIs:/ { for (i = 2; i <= NF; i++) print $i }' |
  grep -v security | head -1)
[ -n "$mirror" ] || mirror=$(awk '/^deb / { print $2 }' /etc/apt/sources.list 2>/dev/null | grep -v security | head -1)
[ -n "$mirror" ] || { echo "test_debian_release: no Debian mirror found in /etc/apt"; exit 1; }

if [ ! -x "$root/usr/bin/g++" ]; then
  echo "test_debian_release: debootstrap $release into $root ($(date +%T))"
  debootstrap --variant=minbase --include=g++,make,cmake,git,ca-certificates,googletest,libgtest-dev \
    "$release" "$root" "$mirror" >"/var/tmp/debootstrap-$release.log" 2>&1 ||
    { tail -20 "/var/tmp/debootstrap-$release.log"; exit 1; }
fi
# The chroot shares this machine's hostname (gethostname): resolvable there, as on a normal machine.
host=$(hostname)
echo "$host" >"$root/etc/hostname"
printf '127.0.0.1 localhost\n127.0.1.1 %s\n::1 localhost\n' "$host" >"$root/etc/hosts"

mounts=()
cleanup() {
  for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do umount -l "${mounts[i]}" 2>/dev/null || true; done
}
trap cleanup EXIT
bind() {  # source target [ro]
  mkdir -p "$2"
  mount --bind "$1" "$2"
  mounts+=("$2")
  [ "${3:-}" = ro ] && mount -o remount,bind,ro "$2"
  return 0
}
mount -t proc proc "$root/proc" && mounts+=("$root/proc")
bind /sys "$root/sys"
bind /dev "$root/dev"
bind /dev/pts "$root/dev/pts"  # catkin-tools runs its jobs on ptys
mount -t tmpfs tmpfs "$root/dev/shm" && mounts+=("$root/dev/shm")
mkdir -p "$root/root/btrf"
if [ -d "$root/root/btrf/main/.git" ] && [ "${FRESH:-0}" != 1 ]; then
  # Reused (its build/ too: an incremental build), brought to this HEAD; FRESH=1 clones anew.
  git -C "$root/root/btrf/main" fetch -q "$PWD" HEAD
  git -C "$root/root/btrf/main" reset -q --hard FETCH_HEAD
else
  rm -rf "$root/root/btrf/main"
  git clone -q . "$root/root/btrf/main"
fi
[ -d ../shared ] && bind "$(cd ../shared && pwd)" "$root/root/btrf/shared" ro

run=${RUN:-run_tests}
case "$run" in run_tests | demo) ;; *) echo "test_debian_release: RUN must be run_tests or demo"; exit 1 ;; esac
echo "test_debian_release: scripts/$run.sh on $release ($(date +%T)); log: $root/root/btrf/$run.log"
start=$(date +%s)
rc=0
chroot "$root" /usr/bin/env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
  LANG=C.UTF-8 HOSTNAME="$host" bash -c "cd /root/btrf/main && bash scripts/$run.sh" \
  >"$root/root/btrf/$run.log" 2>&1 || rc=$?
tail -25 "$root/root/btrf/$run.log"
echo "test_debian_release: $release: $run.sh exit status $rc after $(( $(date +%s) - start )) s" \
  "(gcc $(chroot "$root" g++ -dumpfullversion 2>/dev/null), cmake $(chroot "$root" cmake --version | head -1 | awk '{ print $3 }'))"
exit $rc
