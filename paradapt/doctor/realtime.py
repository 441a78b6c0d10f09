"""Real-time checks: SCHED_FIFO and mlockall permitted, kernel preemption, CPU governor."""

from __future__ import annotations

import resource

from paradapt.doctor.config import REQUIRED_RTPRIO, DoctorConfig
from paradapt.doctor.facts import SystemFacts
from paradapt.doctor.findings import FAIL, PASS, WARN, Finding

RLIM_INFINITY = resource.RLIM_INFINITY


def check_rt_priority(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """SCHED_FIFO at the loop's priority is permitted (RLIMIT_RTPRIO, or root)."""
    name = "rt-priority"
    if facts.geteuid() == 0:
        return [_root_capability(facts, name, CAP_SYS_NICE, "CAP_SYS_NICE", "SCHED_FIFO")]
    soft, hard = facts.getrlimit("RTPRIO")
    fix = (
        "install deploy/limits.d/99-paradapt-rt.conf in /etc/security/limits.d/ and log in "
        "again (or run under deploy/systemd/paradapt@.service, which sets LimitRTPRIO=95)"
    )
    if soft == RLIM_INFINITY or soft >= REQUIRED_RTPRIO:
        return [Finding(PASS, name, f"RLIMIT_RTPRIO {_rlim(soft)} >= {REQUIRED_RTPRIO}")]
    if soft > 0:
        return [
            Finding(
                WARN,
                name,
                f"RLIMIT_RTPRIO {soft} allows SCHED_FIFO only below the loop's "
                f"priority {REQUIRED_RTPRIO}",
                fix,
            )
        ]
    return [
        Finding(
            FAIL,
            name,
            f"RLIMIT_RTPRIO soft {soft} (hard {_rlim(hard)}): SCHED_FIFO not permitted, "
            "the 1 kHz loop would run at normal priority",
            fix,
        )
    ]


def check_memlock(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """mlockall of the whole process is permitted (RLIMIT_MEMLOCK unlimited, or root)."""
    name = "memlock"
    if facts.geteuid() == 0:
        return [_root_capability(facts, name, CAP_IPC_LOCK, "CAP_IPC_LOCK", "mlockall")]
    soft, _hard = facts.getrlimit("MEMLOCK")
    if soft == RLIM_INFINITY:
        return [Finding(PASS, name, "RLIMIT_MEMLOCK unlimited")]
    return [
        Finding(
            FAIL,
            name,
            f"RLIMIT_MEMLOCK {soft // 1024} KiB: mlockall of a Python process with numpy "
            "and OpenCV (hundreds of MiB) fails, page faults can stall the loop",
            "install deploy/limits.d/99-paradapt-rt.conf (memlock unlimited) or run under "
            "the service (LimitMEMLOCK=infinity)",
        )
    ]


CAP_IPC_LOCK = 14
CAP_SYS_NICE = 23


def _root_capability(facts: SystemFacts, name: str, bit: int, cap: str, what: str) -> Finding:
    """Root bypasses the limits only with the capability (a container may drop it)."""
    status = facts.read_file("/proc/self/status") or ""
    for line in status.splitlines():
        if line.startswith("CapEff:"):
            if int(line.split()[1], 16) >> bit & 1:
                return Finding(PASS, name, f"running as root with {cap}: {what} not limited")
            return Finding(
                FAIL,
                name,
                f"running as root but without {cap} (a container?): {what} refused",
                f"grant {cap} (docker: --cap-add {cap.removeprefix('CAP_')}) or run on the host",
            )
    return Finding(PASS, name, f"running as root: {what} not limited")


def check_preemption(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The kernel preempts fully (PREEMPT_RT best; PREEMPT or PREEMPT_DYNAMIC in full mode)."""
    name = "kernel-preemption"
    rt_fix = "install a PREEMPT_RT kernel (Debian/Ubuntu: linux-image-rt-amd64 / linux-realtime)"
    if facts.read_file("/sys/kernel/realtime") == "1":
        return [Finding(PASS, name, "PREEMPT_RT (/sys/kernel/realtime = 1)")]
    version = facts.kernel_version()
    if "PREEMPT_RT" in version:
        return [Finding(PASS, name, f"PREEMPT_RT (uname -v: {version})")]
    if "PREEMPT_DYNAMIC" in version:
        mode = _preempt_mode(facts)
        if mode is None:
            return [
                Finding(
                    WARN,
                    name,
                    "PREEMPT_DYNAMIC, mode unknown (/sys/kernel/debug/sched/preempt "
                    "unreadable, no preempt= on the kernel command line)",
                    f"mount debugfs to read the mode, boot with preempt=full, or {rt_fix}",
                )
            ]
        if mode == "full":
            return [
                Finding(
                    WARN,
                    name,
                    "PREEMPT_DYNAMIC in full mode: usable at 1 kHz, but not PREEMPT_RT",
                    rt_fix,
                )
            ]
        return [
            Finding(
                FAIL,
                name,
                f"PREEMPT_DYNAMIC in {mode} mode: kernel sections run unpreempted for "
                "milliseconds",
                f"boot with preempt=full (add it to GRUB_CMDLINE_LINUX) or {rt_fix}",
            )
        ]
    if "PREEMPT" in version.split():
        return [Finding(WARN, name, "PREEMPT (full preemption), not PREEMPT_RT", rt_fix)]
    return [
        Finding(
            FAIL,
            name,
            f"no kernel preemption (uname -v: {version}): latencies of milliseconds",
            rt_fix,
        )
    ]


def _preempt_mode(facts: SystemFacts) -> str | None:
    """Selected PREEMPT_DYNAMIC mode from debugfs ("none voluntary (full)") or the cmdline."""
    text = facts.read_file("/sys/kernel/debug/sched/preempt")
    if text:
        for word in text.split():
            if word.startswith("(") and word.endswith(")"):
                return word[1:-1]
    cmdline = facts.read_file("/proc/cmdline") or ""
    for word in cmdline.split():
        if word.startswith("preempt="):
            return word.split("=", 1)[1]
    return None


def check_governor(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Every CPU runs the ``performance`` frequency governor (no wake-up ramp)."""
    name = "cpu-governor"
    paths = facts.glob("/sys/devices/system/cpu/cpu*/cpufreq/scaling_governor")
    if not paths:
        return [
            Finding(
                WARN,
                name,
                "no cpufreq interface (virtual machine, or scaling off in firmware)",
                "check the BIOS power profile is 'maximum performance' on the lab PC",
            )
        ]
    governors = {p.split("/")[5]: facts.read_file(p) or "?" for p in paths}
    slow = {cpu: g for cpu, g in governors.items() if g != "performance"}
    if not slow:
        return [Finding(PASS, name, f"performance on all {len(governors)} CPUs")]
    listed = ", ".join(f"{cpu}={g}" for cpu, g in sorted(slow.items()))
    return [
        Finding(
            FAIL,
            name,
            f"{listed}: frequency ramps add latency after each idle period",
            "sudo cpupower frequency-set -g performance (or echo performance | sudo tee "
            "/sys/devices/system/cpu/cpu*/cpufreq/scaling_governor)",
        )
    ]


def _rlim(value: int) -> str:
    return "unlimited" if value == RLIM_INFINITY else str(value)
