#!/bin/busybox sh
# /init of the vcan test VM (copied into the initramfs by prepare.sh; runs under busybox).
# Loads the CAN + virtio-9p modules, creates vcan0..vcanN-1, mounts the host's / read-only
# (9p tag "hostroot") and the writable result folder (tag "outdir") at its host path, chroots
# into the host root and runs the job script that run.sh wrote into the result folder.
# Reports the job's exit status three ways: a file (exact code), a console marker, and the
# isa-debug-exit port 0xf4 (qemu exits with (byte<<1)|1), then powers off.
# Parameters come from the kernel command line: nldo.ifaces= nldo.txqlen= nldo.mtu=
# nldo.out=<abs path of the result folder> nldo.keep=<colon-separated /tmp/X paths to keep>
# nldo.bitrate=<b0,b1,...> (bit/s per interface, the last repeats; 0 = no limit).
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
exec </dev/console >/dev/console 2>&1
T_INIT=$(cut -d' ' -f1 /proc/uptime)

fail() {
  echo "nldo-vm: SETUP-FAILED: $*"
  [ -n "$STATUS_DIR" ] && [ -d "$STATUS_DIR" ] && echo "setup-failed: $*" > "$STATUS_DIR/status" && sync
  poweroff -f
  sleep 10
}

IFACES=1 TXQLEN=1000 MTU=72 OUT="" KEEP="" STATUS_DIR="" BITRATE=0
for w in $(cat /proc/cmdline); do
  case "$w" in
    nldo.ifaces=*) IFACES="${w#*=}" ;;
    nldo.txqlen=*) TXQLEN="${w#*=}" ;;
    nldo.mtu=*) MTU="${w#*=}" ;;
    nldo.out=*) OUT="${w#*=}" ;;
    nldo.keep=*) KEEP="${w#*=}" ;;
    nldo.bitrate=*) BITRATE="${w#*=}" ;;
  esac
done
[ -n "$OUT" ] || fail "no nldo.out= on the kernel command line"

for m in $(cat /lib/modules/load-order); do
  insmod "/lib/modules/$m" || fail "insmod $m"
done

ip link set lo up
i=0
while [ "$i" -lt "$IFACES" ]; do
  ip link add dev "vcan$i" type vcan || fail "ip link add vcan$i"
  # 72 = CANFD_MTU: the interface then carries CAN FD as well as classic frames.
  ip link set "vcan$i" mtu "$MTU" || fail "mtu $MTU on vcan$i"
  echo "$TXQLEN" > "/sys/class/net/vcan$i/tx_queue_len" || fail "txqueuelen $TXQLEN on vcan$i"
  ip link set "vcan$i" up || fail "ip link set up vcan$i"
  i=$((i + 1))
done

H=/mnt/host
# msize 256 KiB: fewer 9p round trips when the host binaries are paged in; cache=loose is safe
# for the read-only host tree (nothing in it changes while the VM runs).
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144,cache=loose hostroot "$H" \
  || fail "mount of the host root (9p tag hostroot)"
mount -t proc proc "$H/proc" || fail "proc in chroot"
mount -t sysfs sysfs "$H/sys" || fail "sysfs in chroot"
mount -t devtmpfs devtmpfs "$H/dev" || fail "devtmpfs in chroot"
mkdir -p "$H/dev/pts" "$H/dev/shm"
mount -t devpts devpts "$H/dev/pts" || true
mount -t tmpfs tmpfs "$H/dev/shm" || fail "/dev/shm"
# A writable /tmp; host folders under /tmp that the job needs (its cwd, its binary) are moved
# back on top of it (read-only, from the host share).
n=0
for k in $(echo "$KEEP" | tr ':' ' '); do
  mkdir -p "/keep/$n" && mount --bind "$H$k" "/keep/$n" || fail "keep $k"
  n=$((n + 1))
done
mount -t tmpfs tmpfs "$H/tmp" || fail "tmpfs /tmp"
n=0
for k in $(echo "$KEEP" | tr ':' ' '); do
  mkdir -p "$H$k" && mount --move "/keep/$n" "$H$k" || fail "restore $k"
  n=$((n + 1))
done
[ -d "$H/run" ] && mount -t tmpfs tmpfs "$H/run"
# The result folder, writable, at the same path as on the host (cache=none: every write reaches
# the host before the VM powers off).
mkdir -p "$H$OUT" 2>/dev/null
mount -t 9p -o trans=virtio,version=9p2000.L,rw,msize=262144 outdir "$H$OUT" \
  || fail "mount of the result folder $OUT (9p tag outdir)"
STATUS_DIR="$H$OUT/.nldo-vm"

# vcan has no bus: frames loop back at once and the default qdisc is noqueue, so a full tx
# queue (ENOBUFS) never happens. A token bucket at the bus bit rate (a classic frame is 16 bytes
# = 128 bits in the skb, close to its 111-135 bits on the wire) holding txqueuelen frames
# behaves like a controller on a busy bus. Uses the host's tc (iproute2) through the chroot.
i=0
rate=0
while [ "$i" -lt "$IFACES" ]; do
  r=$(echo "$BITRATE" | cut -d, -f$((i + 1)))
  [ -n "$r" ] && rate=$r
  if [ "$rate" != 0 ]; then
    # An absolute path: busybox's chroot would otherwise run its own (limited) tc applet.
    tc=""
    for t in /usr/sbin/tc /sbin/tc /usr/bin/tc; do [ -x "$H$t" ] && tc=$t && break; done
    [ -n "$tc" ] || fail "--bitrate needs tc on the host (apt-get install iproute2)"
    chroot "$H" "$tc" qdisc add dev "vcan$i" root tbf rate "${rate}bit" burst 256 limit $((TXQLEN * 16)) \
      || fail "tc tbf on vcan$i (needs iproute2 on the host)"
  fi
  i=$((i + 1))
done
[ -f "$STATUS_DIR/job.sh" ] || fail "no job script $OUT/.nldo-vm/job.sh"

echo "nldo-vm: ready after $(cut -d' ' -f1 /proc/uptime) s (uptime; kernel boot to /init $T_INIT s), running the job"
env -i PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
  chroot "$H" /bin/sh "$OUT/.nldo-vm/job.sh"
rc=$?
echo "$rc" > "$STATUS_DIR/status"
sync
umount "$H$OUT" 2>/dev/null
echo "nldo-vm: EXIT $rc after $(cut -d' ' -f1 /proc/uptime) s (uptime)"
# One byte: codes above 127 would wrap to look like a pass in qemu's 8-bit exit status.
b=$rc
[ "$b" -gt 127 ] && b=127
printf "\\$(printf %o "$b")" | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null
# Only reached without isa-debug-exit: qemu then exits 0, which run.sh treats as a failure.
poweroff -f
