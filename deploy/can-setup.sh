#!/bin/sh
# Set up the robot's SocketCAN interface: bitrate, bus-off auto-restart, transmit queue.
#
#   sudo deploy/can-setup.sh [--dry-run] [--rate-hz HZ] [--drives N] [--restart-ms MS]
#                            [--txqueuelen N] [IFACE [BITRATE]]
#
# Defaults: can0 at 1000000 bit/s, 3 drives at 1000 Hz, restart-ms 100, txqueuelen 32
# (same as deploy/systemd/80-paradapt-can.network and .link).
#
# Before touching the interface it asks the bus-load model
# (python -m firmware_bridge.busload) whether the message set of N drives at HZ fits
# BITRATE, and refuses when it does not. --dry-run prints the `ip` commands instead of
# running them. The Python that has paradapt installed is $PARADAPT_PYTHON (default:
# the python beside the `paradapt` command, else python3 on PATH).
#
# Exit status: 0 done (or printed); 1 refused, the message set does not fit the bitrate;
# 2 bad usage, or the bus-load model or the interface is missing; other: `ip` failed.
set -eu

usage() {
    sed -n '4,5p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
}

die() {
    echo "can-setup: $*" >&2
    exit 2
}

is_uint() {
    case "$1" in
        '' | *[!0-9]*) return 1 ;;
        *) return 0 ;;
    esac
}

dry_run=0
rate_hz=1000
drives=3
restart_ms=100
txqueuelen=32
iface=can0
bitrate=1000000
positional=0

while [ $# -gt 0 ]; do
    case "$1" in
        --dry-run) dry_run=1 ;;
        --rate-hz) [ $# -ge 2 ] || usage; rate_hz=$2; shift ;;
        --drives) [ $# -ge 2 ] || usage; drives=$2; shift ;;
        --restart-ms) [ $# -ge 2 ] || usage; restart_ms=$2; shift ;;
        --txqueuelen) [ $# -ge 2 ] || usage; txqueuelen=$2; shift ;;
        -h | --help) usage ;;
        -*) echo "can-setup: unknown option $1" >&2; usage ;;
        *)
            case $positional in
                0) iface=$1 ;;
                1) bitrate=$1 ;;
                *) echo "can-setup: too many arguments: $1" >&2; usage ;;
            esac
            positional=$((positional + 1))
            ;;
    esac
    shift
done

case "$iface" in
    '' | *[!A-Za-z0-9_.-]*) die "interface name '$iface' must be letters, digits, '_', '.', '-'" ;;
esac
is_uint "$bitrate" && [ "$bitrate" -ge 10000 ] && [ "$bitrate" -le 1000000 ] \
    || die "bitrate '$bitrate' must be an integer in [10000, 1000000] bit/s"
is_uint "$rate_hz" && [ "$rate_hz" -ge 1 ] && [ "$rate_hz" -le 10000 ] \
    || die "--rate-hz '$rate_hz' must be an integer in [1, 10000] Hz"
is_uint "$drives" && [ "$drives" -ge 1 ] && [ "$drives" -le 8 ] \
    || die "--drives '$drives' must be an integer in [1, 8]"
is_uint "$restart_ms" && [ "$restart_ms" -le 60000 ] \
    || die "--restart-ms '$restart_ms' must be an integer in [0, 60000] ms"
is_uint "$txqueuelen" && [ "$txqueuelen" -ge 1 ] && [ "$txqueuelen" -le 10000 ] \
    || die "--txqueuelen '$txqueuelen' must be an integer in [1, 10000] frames"

# 1. Refuse a bitrate the message set cannot fit, before anything is touched.
# The Python that has paradapt: $PARADAPT_PYTHON, else the one beside the `paradapt`
# command (its virtualenv, through a /usr/local/bin symlink too), else python3.
python=${PARADAPT_PYTHON:-}
if [ -z "$python" ]; then
    python=python3
    entry=$(command -v paradapt 2>/dev/null || true)
    if [ -n "$entry" ]; then
        beside="$(dirname "$(readlink -f "$entry")")/python"
        [ -x "$beside" ] && python=$beside
    fi
fi
command -v "$python" >/dev/null 2>&1 || die "no Python '$python' (set PARADAPT_PYTHON)"
set +e
"$python" -m firmware_bridge.busload --bitrate "$bitrate" --rate-hz "$rate_hz" --drives "$drives" >&2
status=$?
set -e
case $status in
    0) ;;
    1)
        echo "can-setup: refused: $drives drives at $rate_hz Hz do not fit $bitrate bit/s;" \
            "$iface left untouched (use 1000000 bit/s)" >&2
        exit 1
        ;;
    *) die "the bus-load model failed (exit $status): is paradapt installed for '$python'?" ;;
esac

# 2. Configure the interface (down, bit timing and restart, queue, up).
run() {
    if [ "$dry_run" -eq 1 ]; then
        echo "$*"
    else
        "$@"
    fi
}

if [ "$dry_run" -eq 0 ]; then
    [ -e "/sys/class/net/$iface" ] || die "$iface not present: plug in the adapter (dmesg | grep -i can)"
    [ "$(id -u)" -eq 0 ] || die "configuring $iface needs root: sudo $0 ..."
fi
run ip link set "$iface" down
run ip link set "$iface" type can bitrate "$bitrate" restart-ms "$restart_ms"
run ip link set "$iface" txqueuelen "$txqueuelen"
run ip link set "$iface" up
if [ "$dry_run" -eq 0 ]; then
    ip -details link show "$iface"
fi
