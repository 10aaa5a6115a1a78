#!/bin/busybox sh
# /init of the vcan test VM (tests/vcan/setup-vm.sh puts it into the initramfs; run-in-vm.sh
# boots it). Loads the CAN / vcan / 9p / overlay modules, creates vcan0 and vcan1, mounts the
# host's root read-only over 9p (tag hostroot), the host's /tmp under an overlay whose writes
# stay in the VM's memory, the run's work dir read-write (tag work) at the same path, chroots
# there and runs the command script named on the kernel command line. The serial console
# then carries, besides the command's own output, these lines for run-in-vm.sh:
#   FUELTWIN_VM_BOOTED uptime=<s>   the command starts (guest seconds since the kernel started)
#   FUELTWIN_VM_EXIT=<code>         the command's exit status
#   FUELTWIN_VM_ERROR=<what>        the VM could not be set up (then no EXIT line)
# and the VM powers off.
#
# Kernel command line: fueltwin.cmd=/abs/cmd.sh fueltwin.work=/abs/dir [fueltwin.verbose=1]

/bin/busybox mkdir -p /usr/bin /usr/sbin
/bin/busybox --install -s
export PATH=/bin:/sbin:/usr/bin:/usr/sbin
mount -t devtmpfs devtmpfs /dev
exec </dev/console >/dev/console 2>&1
mount -t proc proc /proc
mount -t sysfs sysfs /sys

off() {
    sync
    poweroff -f
    sleep 5
    echo o >/proc/sysrq-trigger
}
fail() {
    echo "FUELTWIN_VM_ERROR=$*"
    off
}

CMD=
WORK=
MSIZE=262144
for arg in $(cat /proc/cmdline); do
    case "$arg" in
    fueltwin.cmd=*) CMD="${arg#fueltwin.cmd=}" ;;
    fueltwin.work=*) WORK="${arg#fueltwin.work=}" ;;
    fueltwin.verbose=1) set -x ;;
    esac
done
[ -n "$CMD" ] || fail "no fueltwin.cmd= on the kernel command line"

for m in $(cat /modules/order); do
    insmod "/modules/$m" || fail "insmod $m"
done

R=/newroot
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=$MSIZE hostroot $R ||
    fail "mount of the host root over 9p (tag hostroot)"
mount -t proc proc $R/proc || fail "mount /proc"
mount -t sysfs sysfs $R/sys || fail "mount /sys"
mount -t devtmpfs devtmpfs $R/dev || fail "mount /dev"
mkdir -p $R/dev/pts $R/dev/shm
mount -t devpts devpts $R/dev/pts
mount -t tmpfs tmpfs $R/dev/shm
# /tmp: the host's, seen through an overlay whose writes go to a fresh tmpfs. A checkout under
# /tmp (its target/ binaries, the run's command script under target/vcan-vm/runs/, its data,
# a ../shared beside it) is there at its path as everywhere else on the host, and what the VM
# writes to /tmp never reaches the host. (A plain tmpfs here hid such a checkout: the command
# script was not found, exit 127.) /run stays a plain fresh tmpfs: nobody checks out there.
mkdir -p /fresh
mount -t tmpfs -o mode=755 tmpfs /fresh || fail "mount the tmpfs for /tmp"
mkdir -p /fresh/upper /fresh/work
chmod 1777 /fresh/upper
mount -t overlay overlay -o lowerdir=$R/tmp,upperdir=/fresh/upper,workdir=/fresh/work $R/tmp ||
    fail "mount of the host's /tmp under an overlay (no overlay module? rerun tests/vcan/setup-vm.sh)"
[ -d $R/run ] && mount -t tmpfs tmpfs $R/run
if [ -n "$WORK" ]; then
    # The work dir exists on the host, so under /tmp its mount point is there already; under
    # /run (fresh) it is made.
    mkdir -p "$R$WORK" 2>/dev/null
    mount -t 9p -o trans=virtio,version=9p2000.L,msize=$MSIZE work "$R$WORK" ||
        fail "mount of the work dir $WORK over 9p (tag work)"
fi

hostname fueltwin-vm
ip link set lo up
# The host's iproute2 (in the chroot) knows `type vcan`; busybox's ip is the fallback.
for i in vcan0 vcan1; do
    chroot $R ip link add dev $i type vcan 2>/dev/null || ip link add dev $i type vcan ||
        fail "ip link add dev $i type vcan"
    ip link set $i up || fail "ip link set $i up"
done

# The command script is a host file: if it cannot be seen here, say so (not a bare 127).
[ -f "$R$CMD" ] || fail "the command script $CMD is not visible in the VM"

read -r up _ </proc/uptime
echo "FUELTWIN_VM_BOOTED uptime=$up"
if [ -x $R/bin/bash ]; then shell=/bin/bash; else shell=/bin/sh; fi
chroot $R $shell "$CMD" </dev/null
rc=$?
echo "FUELTWIN_VM_EXIT=$rc"
[ -n "$WORK" ] && umount "$R$WORK"
off
