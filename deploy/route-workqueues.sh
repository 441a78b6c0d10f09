#!/bin/sh
# Lab PC only: run the kernel's unbound work queues on one CPU (the control loop's).
#
#   sudo deploy/route-workqueues.sh [--dry-run] [--mask-file PATH] CPU
#   sudo deploy/route-workqueues.sh [--dry-run] [--mask-file PATH] --restore MASK
#
# Why: the bytes a tty receives (the drives' USB-serial adapter) are handed to the
# reader by a worker of an unbound kernel work queue, and the scheduler may wake that
# worker on another, idle CPU; where idle CPUs wake slowly (deep C-states, VMs) the
# hand-over can take milliseconds, longer than the loop's encoder staleness limit.
# This writes the system-wide /sys/devices/virtual/workqueue/cpumask, so it is never
# done by paradapt unless asked: either run this script once per boot (e.g. as
# ExecStartPre=+ of the service), or set hardware.loop.route_workqueues: true in the
# configuration, which routes for one run and gives the mask back at its end. A
# simulation never needs it (`--port sim` uses a socketpair, not a tty).
#
# It prints the mask it replaced ("was MASK"): give that to --restore to undo.
# Exit status: 0 done (or printed); 2 bad usage or no such CPU; 1 the write failed.
set -eu

MASK_FILE=/sys/devices/virtual/workqueue/cpumask
DRY=0
RESTORE=""

usage() {
    sed -n '4,5p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
}

while [ $# -gt 0 ]; do
    case "$1" in
        --dry-run) DRY=1; shift ;;
        --mask-file) [ $# -ge 2 ] || usage; MASK_FILE=$2; shift 2 ;;
        --restore) [ $# -ge 2 ] || usage; RESTORE=$2; shift 2 ;;
        -h|--help) usage ;;
        -*) usage ;;
        *) break ;;
    esac
done

if [ -n "$RESTORE" ]; then
    [ $# -eq 0 ] || usage
    case "$RESTORE" in *[!0-9a-fA-F,]*|"") echo "route-workqueues: mask '$RESTORE' is not hex" >&2; exit 2 ;; esac
    WANT=$RESTORE
else
    [ $# -eq 1 ] || usage
    CPU=$1
    case "$CPU" in *[!0-9]*|"") echo "route-workqueues: CPU '$CPU' is not a number" >&2; exit 2 ;; esac
    NCPU=$(getconf _NPROCESSORS_ONLN)
    if [ "$CPU" -ge "$NCPU" ]; then
        echo "route-workqueues: CPU $CPU does not exist; allowed: 0..$((NCPU - 1))" >&2
        exit 2
    fi
    WANT=$(printf '%x' $((1 << CPU)))
fi

[ -r "$MASK_FILE" ] || { echo "route-workqueues: $MASK_FILE cannot be read" >&2; exit 2; }
WAS=$(cat "$MASK_FILE")
if [ "$DRY" -eq 1 ]; then
    echo "echo $WANT > $MASK_FILE   # was $WAS"
    exit 0
fi
if ! printf '%s' "$WANT" > "$MASK_FILE"; then
    echo "route-workqueues: cannot write $MASK_FILE (root only)" >&2
    exit 1
fi
echo "unbound work queues on mask $WANT (was $WAS)"
