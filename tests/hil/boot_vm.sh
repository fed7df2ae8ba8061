#!/usr/bin/env bash
# Proof of concept for the HIL VM (../shared/design/HIL.md): boots Debian's own kernel under qemu
# (TCG) with a busybox initramfs carrying the CAN modules, brings up vcan0 (and vcan1), shows it,
# optionally runs extra static binaries inside the guest, and prints a marker line. The host
# parses the serial console.
#
#   tests/hil/boot_vm.sh [--install] [--probe <static-binary>] [--timeout <s>]
#
# --install   apt-get install the packages when missing (qemu-system-x86 linux-image-amd64
#             busybox-static can-utils)
# --probe B   copy B into the guest as /bin/probe and run `probe vcan0` after vcan is up
#             (e.g. the statically linked rt-runner example can_probe)
# Exit status: 0 when the guest printed `HIL-VM vcan0 UP` (and, with --probe, `CAN-PROBE PASS`),
# 1 otherwise, with the reason on stderr.
set -euo pipefail

TIMEOUT_S=120
PROBE=""
INSTALL=0
while [ $# -gt 0 ]; do
  case "$1" in
    --install) INSTALL=1 ;;
    --probe) PROBE="$2"; shift ;;
    --timeout) TIMEOUT_S="$2"; shift ;;
    *) echo "usage: $0 [--install] [--probe BIN] [--timeout S]" >&2; exit 2 ;;
  esac
  shift
done

need_pkgs=()
command -v qemu-system-x86_64 >/dev/null || need_pkgs+=(qemu-system-x86)
ls /boot/vmlinuz-*-amd64 >/dev/null 2>&1 || need_pkgs+=(linux-image-amd64)
[ -x /bin/busybox ] || need_pkgs+=(busybox-static)
command -v candump >/dev/null || need_pkgs+=(can-utils)
if [ ${#need_pkgs[@]} -gt 0 ]; then
  if [ "$INSTALL" = 1 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_pkgs[@]}" >/dev/null
  else
    echo "HIL VM: missing packages: ${need_pkgs[*]} (rerun with --install)" >&2
    exit 1
  fi
fi

KVER=$(ls /lib/modules | grep -- '-amd64$' | sort -V | tail -1)
KERNEL=/boot/vmlinuz-$KVER
MODDIR=/lib/modules/$KVER/kernel
[ -r "$KERNEL" ] || { echo "HIL VM: no kernel image $KERNEL" >&2; exit 1; }

WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
ROOT=$WORK/root
mkdir -p "$ROOT"/{bin,sbin,proc,sys,dev,tmp,lib/modules,lib64,lib/x86_64-linux-gnu,usr/bin}
cp /bin/busybox "$ROOT/bin/busybox"
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  src="$MODDIR/$m"
  if [ -r "$src" ]; then cp "$src" "$ROOT/lib/modules/"
  elif [ -r "$src.xz" ]; then xz -dc "$src.xz" > "$ROOT/lib/modules/$(basename "$m")"
  else echo "HIL VM: module $m missing in $MODDIR" >&2; exit 1; fi
done
# can-utils (dynamically linked): copy them with their libraries
for b in candump cansend; do
  p=$(command -v "$b")
  cp "$p" "$ROOT/usr/bin/"
  for lib in $(ldd "$p" | grep -o '/[^ ]*'); do cp -n "$lib" "$ROOT$lib" 2>/dev/null || cp -n "$lib" "$ROOT/lib/x86_64-linux-gnu/"; done
done
if [ -n "$PROBE" ]; then cp "$PROBE" "$ROOT/bin/probe"; chmod +x "$ROOT/bin/probe"; fi

cat > "$ROOT/init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin:/usr/bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev
echo "HIL-VM booted: $(uname -r)"
for m in can can-raw can-dev vcan; do insmod /lib/modules/$m.ko || echo "HIL-VM insmod $m failed"; done
if ip link add dev vcan0 type vcan && ip link set up vcan0 && ip link add dev vcan1 type vcan && ip link set up vcan1; then
  ip -d link show vcan0 2>/dev/null || ip link show vcan0
  echo "HIL-VM vcan0 mtu $(cat /sys/class/net/vcan0/mtu)"
  candump -L -n 1 vcan0 > /tmp/dump & sleep 0.2; cansend vcan0 123#DEADBEEF; wait
  echo "HIL-VM candump: $(cat /tmp/dump)"
  echo "HIL-VM vcan0 UP"
  [ -x /bin/probe ] && /bin/probe vcan0
else
  echo "HIL-VM vcan FAILED"
fi
echo "HIL-VM DONE"
poweroff -f
EOF
chmod +x "$ROOT/init"
(cd "$ROOT" && find . | cpio -o -H newc --quiet | gzip -1) > "$WORK/initrd.gz"

LOG=$WORK/console.log
t0=$(date +%s.%N)
set +e
timeout "$TIMEOUT_S" qemu-system-x86_64 -accel tcg -smp 2 -m 512M -nographic -no-reboot \
  -kernel "$KERNEL" -initrd "$WORK/initrd.gz" -append "console=ttyS0 panic=-1 quiet" \
  </dev/null >"$LOG" 2>&1
rc=$?
set -e
t1=$(date +%s.%N)
tr -d '\r' < "$LOG" | grep -E '^(HIL-VM|CAN-PROBE|\{|[0-9]+: vcan|    link/can|    vcan)' || true
echo "HIL-VM wall time: $(echo "$t1 - $t0" | bc) s (qemu exit $rc)"
if [ $rc -eq 124 ]; then echo "HIL VM: timed out after ${TIMEOUT_S}s; console tail:" >&2; tail -20 "$LOG" >&2; exit 1; fi
grep -q 'HIL-VM vcan0 UP' "$LOG" || { echo "HIL VM: vcan did not come up; console tail:" >&2; tail -20 "$LOG" >&2; exit 1; }
if [ -n "$PROBE" ]; then grep -q 'CAN-PROBE PASS' "$LOG" || { echo "HIL VM: probe failed" >&2; exit 1; }; fi
echo "HIL-VM PASS"
