#!/usr/bin/env bash
# Run one command in a throw-away Linux guest that has SocketCAN (vcan0, vcan1 up).
#
#   tools/vcan_vm.sh [OPTIONS] [--] COMMAND [ARG...]
#   tools/vcan_vm.sh -- python -m pytest -m socketcan
#
# For machines whose own kernel has no AF_CAN (containers, sandboxes): boots the
# distribution's kernel (/boot/vmlinuz-*, its modules in /lib/modules) under QEMU
# with a small busybox initramfs built here, mounts this machine's root file
# system read-only over 9p, the checkout (and --share folders) read-write at the
# same paths, tmpfs on /tmp, /run and /dev/shm, loads can, can-raw, can-dev and
# vcan, chroots into the host's root, brings vcan0 and vcan1 up with
# tools/setup_vcan.sh, and runs COMMAND there from the current directory, with
# the current PATH and venv (so `python` is the host's venv's).  Nothing is
# downloaded: the packages come from apt (see "needs" below).
#
# Output: COMMAND's stdout and stderr, merged, as it runs (the guest's serial
# console).  Exit code: COMMAND's; 124 when the guest ran out of time; 125 when
# the guest could not be built or booted (a one-line reason on stderr).
#
# Options:
#   --timeout S     wall seconds for the whole guest, boot included (default 600;
#                   env VCAN_VM_TIMEOUT); the guest is killed after it
#   --accel A       auto | kvm | tcg (default auto, env VCAN_VM_ACCEL): auto tries
#                   KVM where /dev/kvm is usable, and falls back to TCG (software
#                   emulation, ~10x slower Python) when the guest has not started
#                   COMMAND within --kvm-wait seconds (default 20)
#   --share DIR     one more host folder shared read-write (repeatable); the
#                   checkout this script is in is always shared read-write.  The
#                   shares are cached in the guest (9p cache=loose): what the host
#                   changes in them while the guest runs may not be seen there
#   --env K=V       one more variable for COMMAND (repeatable)
#   --mem MB        guest memory (default 1024);  --smp N  guest CPUs (default 1:
#                   two emulated CPUs on a busy host made Python 3-4x slower still)
#   --kernel FILE   kernel image (default: newest /boot/vmlinuz-* whose modules
#                   have vcan); env VCAN_VM_KERNEL
#   --verbose       show the kernel's and the init's messages
#
# Needs: Linux x86-64; `apt-get install -y --no-install-recommends qemu-system-x86
# linux-image-amd64 busybox-static` (and can-utils, iproute2 for candump and ip
# inside: the guest runs the host's own programs).  Root is not required, but the
# kernel image must be readable (Debian's are 0644; some distributions make them
# 0600: run as root then), and inside the guest every file is seen with the
# permissions the caller has on the host.
set -euo pipefail
# modprobe, ip and friends live in sbin, which a non-login PATH may lack
for d in /usr/sbin /sbin; do case ":$PATH:" in *":$d:"*) ;; *) PATH="$PATH:$d" ;; esac; done
export PATH

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
checkout="$(cd "$here/.." && pwd)"

timeout_s="${VCAN_VM_TIMEOUT:-600}"
accel="${VCAN_VM_ACCEL:-auto}"
kvm_wait_s=20
mem_mb=1024
smp=1
kernel="${VCAN_VM_KERNEL:-}"
verbose=0
shares=("$checkout")
extra_env=()

die() { echo "vcan_vm: $*" >&2; exit 125; }
note() { [ "$verbose" = 1 ] && echo "vcan_vm: $*" >&2; return 0; }
usage() { sed -n '2,/^set -euo/p' "${BASH_SOURCE[0]}" | sed '$d; s/^# \{0,1\}//' >&2; }

while [ $# -gt 0 ]; do
  case "$1" in
    --timeout) timeout_s="$2"; shift 2 ;;
    --accel) accel="$2"; shift 2 ;;
    --kvm-wait) kvm_wait_s="$2"; shift 2 ;;
    --share) shares+=("$(cd "$2" && pwd)"); shift 2 ;;
    --env) extra_env+=("$2"); shift 2 ;;
    --mem) mem_mb="$2"; shift 2 ;;
    --smp) smp="$2"; shift 2 ;;
    --kernel) kernel="$2"; shift 2 ;;
    --verbose) verbose=1; shift ;;
    -h|--help) usage; exit 0 ;;
    --) shift; break ;;
    -*) usage; die "unknown option $1" ;;
    *) break ;;
  esac
done
[ $# -gt 0 ] || { usage; die "no command given"; }
case "$accel" in auto|kvm|tcg) ;; *) die "--accel must be auto, kvm or tcg" ;; esac

# ---- what the host must have -------------------------------------------------
missing=()
[ "$(uname -s)" = Linux ] && [ "$(uname -m)" = x86_64 ] || die "needs a Linux x86-64 host"
command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
busybox=""
for b in /bin/busybox /usr/bin/busybox; do
  if [ -x "$b" ] && ! ldd "$b" >/dev/null 2>&1; then busybox="$b"; break; fi  # static only
done
[ -n "$busybox" ] || missing+=(busybox-static)
if [ -z "$kernel" ]; then
  for k in $(ls -1 /boot/vmlinuz-* 2>/dev/null | sort -V -r); do
    v="${k#/boot/vmlinuz-}"
    if [ -n "$(find "/lib/modules/$v" -name 'vcan.ko*' -print -quit 2>/dev/null)" ]; then
      kernel="$k"; break
    fi
  done
  [ -n "$kernel" ] || missing+=(linux-image-amd64)
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "vcan_vm: missing: ${missing[*]}" >&2
  echo "vcan_vm: install with: apt-get install -y --no-install-recommends ${missing[*]}" >&2
  exit 125
fi
[ -r "$kernel" ] || die "cannot read $kernel (run as root, or pass a readable copy with --kernel)"
kver="${kernel##*/vmlinuz-}"
moddir="/lib/modules/$kver"
[ -d "$moddir" ] || die "no modules for $kver in $moddir (pass --kernel /boot/vmlinuz-VERSION)"
command -v cpio >/dev/null || die "cpio missing: apt-get install -y cpio"

# ---- the initramfs -----------------------------------------------------------
run="$(mktemp -d "${TMPDIR:-/tmp}/vcan_vm.XXXXXX")"
qemu_pid=""
cleanup() {
  if [ -n "$qemu_pid" ] && kill -0 "$qemu_pid" 2>/dev/null; then
    kill "$qemu_pid" 2>/dev/null || true
    sleep 0.5
    kill -9 "$qemu_pid" 2>/dev/null || true
  fi
  rm -rf "$run"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
io="$run/io"             # shared read-write: the guest's stage two, its exit code
root="$run/initramfs"
mkdir -p "$io" "$root"/{bin,dev,proc,sys,newroot,lib/modules}
shares+=("$io")

cp "$busybox" "$root/bin/busybox"
for a in sh mount umount insmod mkdir chroot cat echo sleep poweroff sync ip cut; do
  ln -s busybox "$root/bin/$a"
done

# modules in insmod order (modprobe --show-depends), each once; the CAN ones are
# loaded here because a chrooted modprobe is not the kernel's module helper
: > "$root/modules.order"
for m in virtio_pci 9pnet_virtio 9p can can_raw can_dev vcan; do
  deps="$(modprobe -S "$kver" --show-depends "$m" 2>/dev/null)" \
    || die "kernel $kver has no module $m (modprobe -S $kver --show-depends $m)"
  while read -r kind path _; do
    [ "$kind" = insmod ] || continue
    name="$(basename "$path")"
    grep -qx "${name%%.ko*}.ko" "$root/modules.order" && continue
    case "$path" in
      *.ko.xz) xz -dc "$path" > "$root/lib/modules/${name%.xz}" ;;
      *.ko.zst) zstd -qdc "$path" > "$root/lib/modules/${name%.zst}" ;;
      *.ko.gz) gzip -dc "$path" > "$root/lib/modules/${name%.gz}" ;;
      *) cp "$path" "$root/lib/modules/$name" ;;
    esac
    echo "${name%%.ko*}.ko" >> "$root/modules.order"
  done <<< "$deps"
done

# 9p shares: tag -> same path in the guest
: > "$root/shares"
qemu_shares=()
i=0
for s in "${shares[@]}"; do
  echo "share$i $s" >> "$root/shares"
  qemu_shares+=(-virtfs "local,path=$s,mount_tag=share$i,security_model=none,multidevs=remap")
  i=$((i + 1))
done
echo "$io" > "$root/io"

cat > "$root/init" <<'EOF'
#!/bin/sh
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
say() { [ -e /verbose ] && echo "vcan_vm guest: $*"; return 0; }
for m in $(cat /modules.order); do insmod "/lib/modules/$m" || echo "vcan_vm guest: insmod $m failed"; done
R=/newroot
opts=trans=virtio,version=9p2000.L,msize=262144
mount -t 9p -o "$opts,ro,cache=loose" hostroot $R || echo "vcan_vm guest: cannot mount the host root"
mount -t proc proc $R/proc
mount -t sysfs sys $R/sys
mount -t devtmpfs dev $R/dev
mkdir -p $R/dev/pts $R/dev/shm 2>/dev/null
mount -t devpts devpts $R/dev/pts
mount -t tmpfs tmpfs $R/dev/shm
mount -t tmpfs -o mode=1777 tmpfs $R/tmp
mount -t tmpfs tmpfs $R/run
# cache=loose on the shares too: the host does not change them while the guest runs,
# and every import of the venv (inside the checkout) otherwise asked the host for
# each file's metadata again; measured under TCG: `import tools.logio.recorder`
# 23-29 s uncached, 15-16 s cached, and the socketcan tests 273 s -> 164 s
while read -r tag path; do
  mkdir -p "$R$path" 2>/dev/null
  mount -t 9p -o "$opts,rw,cache=loose" "$tag" "$R$path" || echo "vcan_vm guest: cannot mount $path"
done < /shares
ip link set lo up
IO=$(cat /io)
say "booted; running stage two"
chroot $R /bin/bash "$IO/stage2.sh"
sync
poweroff -f
EOF
chmod +x "$root/init"
[ "$verbose" = 1 ] && touch "$root/verbose"

# ---- stage two: inside the chroot ----------------------------------------------
envfile="$io/env"
: > "$envfile"
for v in PATH VIRTUAL_ENV PYTHONPATH PYTHONHASHSEED LANG LC_ALL TZ CI $(compgen -e | grep -E '^(NUMBA_|CVTBENCH_|PYTEST_)' || true); do
  [ -n "${!v+x}" ] && printf 'export %s=%q\n' "$v" "${!v}" >> "$envfile"
done
for kv in "${extra_env[@]+"${extra_env[@]}"}"; do
  printf 'export %s=%q\n' "${kv%%=*}" "${kv#*=}" >> "$envfile"
done
{
  echo "export HOME=/tmp/home TMPDIR=/tmp XDG_CACHE_HOME=/tmp/.cache TERM=dumb"
  echo "export VCAN_VM_GUEST=1 CVTBENCH_REQUIRE_SOCKETCAN=1"
  # kernels compiled for numba's generic CPU: the same cache entries in every guest
  # and on a host that compiled them with NUMBA_CPU_NAME=generic
  [ -n "${NUMBA_CPU_NAME+x}" ] || echo "export NUMBA_CPU_NAME=generic"
} >> "$envfile"

{
  echo 'set -u'
  echo "io=$(printf %q "$io")"
  echo 'mkdir -p /tmp/home'
  echo ". \"\$io/env\""
  echo 'export VCAN_VM_ACCEL="$(cat "$io/accel")"'
  echo 'date +%s.%N > "$io/started"'
  echo 'for n in vcan0 vcan1; do'
  echo "  $(printf %q "$checkout/tools/setup_vcan.sh") \"\$n\" 2>/dev/null || echo \"vcan_vm: \$n could not be brought up\" >&2"
  echo 'done'
  echo "cd $(printf %q "$PWD") || exit 125"
  printf '%q ' "$@"; echo
  echo 'rc=$?'
  echo 'echo "$rc" > "$io/rc"'
} > "$io/stage2.sh"

(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) > "$run/initrd.gz"

# ---- boot ----------------------------------------------------------------------------
append="console=ttyS0 panic=-1 edd=off"
[ "$verbose" = 1 ] || append="$append quiet loglevel=1"

boot() {  # boot ACCEL SECONDS_TO_START (0: no limit): 0 ran, 1 did not start, 124 timeout
  local acc="$1" start_limit="$2" t0 now
  local accel_args=(-accel tcg,thread=multi -cpu max)
  [ "$acc" = kvm ] && accel_args=(-accel kvm -cpu host)
  rm -f "$io/started" "$io/rc"
  echo "$acc" > "$io/accel"
  note "booting $kernel with $acc"
  qemu-system-x86_64 "${accel_args[@]}" -m "$mem_mb" -smp "$smp" \
    -nodefaults -display none -vga none -nic none -no-reboot \
    -serial stdio -monitor none \
    -kernel "$kernel" -initrd "$run/initrd.gz" -append "$append" \
    -virtfs "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap" \
    "${qemu_shares[@]}" < /dev/null 2>"$run/qemu.err" > >(sed -u -e 's/\r$//' -e '/^\[ *[0-9.]*\] reboot: Power down$/d') &
  qemu_pid=$!
  t0=$SECONDS
  while :; do
    if ! kill -0 "$qemu_pid" 2>/dev/null; then wait || true; return 0; fi
    now=$((SECONDS - t0))
    if [ "$start_limit" -gt 0 ] && [ ! -e "$io/started" ] && [ "$now" -ge "$start_limit" ]; then
      kill "$qemu_pid" 2>/dev/null || true; wait || true; return 1
    fi
    if [ $((SECONDS - t_begin)) -ge "$timeout_s" ]; then
      kill "$qemu_pid" 2>/dev/null || true; wait || true; return 124
    fi
    sleep 0.2
  done
}

t_begin=$SECONDS
status=0
if [ "$accel" != tcg ] && [ -w /dev/kvm ]; then
  limit=0; [ "$accel" = auto ] && limit="$kvm_wait_s"
  boot kvm "$limit" || status=$?
  if [ "$status" = 1 ]; then
    echo "vcan_vm: the guest did not start under KVM within ${kvm_wait_s} s; falling back to TCG" >&2
    status=0
    boot tcg 0 || status=$?
  fi
elif [ "$accel" = kvm ]; then
  die "--accel kvm: /dev/kvm is not usable here"
else
  boot tcg 0 || status=$?
fi
qemu_pid=""
if [ "$status" = 124 ]; then
  echo "vcan_vm: the guest ran out of time (${timeout_s} s) and was stopped" >&2
  exit 124
fi
if [ ! -e "$io/rc" ]; then
  [ -s "$run/qemu.err" ] && sed 's/^/vcan_vm: qemu: /' "$run/qemu.err" >&2
  if [ -e "$io/started" ]; then die "the guest stopped before the command finished"; fi
  die "the guest did not boot (try --verbose)"
fi
rc="$(cat "$io/rc")"
note "guest done in $((SECONDS - t_begin)) s, exit code $rc"
exit "$rc"
