"""Who used the machine's CPU over an interval of a browser test (Linux ``/proc``; no dependency).

The explorer's frame rate is set by the whole pipeline -- browser, JupyterLab server, kernel, and
the test driving the mouse -- sharing the machine's cores.  ``snapshot()`` before and after a drag,
``usage(a, b, frames)`` then gives each part's CPU time per frame and how busy the machine was
(``steal``: time the hypervisor gave the virtual CPUs to someone else), and the busiest thread of
the browser and of the kernel with the fraction of the interval it ran (near 1: that one thread
sets the pace, however idle the other core is).  Reported, not asserted:
clock ticks are 10 ms, so a part's figure is good to about 10 ms over the interval.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
ROLES = ("browser", "kernel", "server", "driver", "other")


def _role(pid, cmd, server_pid, me):
    if pid == server_pid:
        return "server"
    if "ipykernel" in cmd:
        return "kernel"
    exe = cmd.split(" ", 1)[0]
    if "chrom" in exe or "headless_shell" in exe:
        return "browser"
    if pid == me or "playwright" in cmd:
        return "driver"
    return "other"


def _machine():
    """(busy, steal, total) ticks of all CPUs since boot (/proc/stat's first line)."""
    f = Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]
    user, nice, system, idle, iowait, irq, softirq, steal = (int(x) for x in f[:8])
    busy = user + nice + system + irq + softirq
    return busy, steal, busy + steal + idle + iowait


def snapshot(server_pid=None):
    """CPU ticks (user + system) of every process, with its role; the machine's counters; the time."""
    me, procs, threads = os.getpid(), {}, {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:         # gone meanwhile
            continue
        fields = stat.rsplit(")", 1)[1].split()
        # after "pid (comm)": state ppid ... utime (14th field of the line) stime (15th)
        ticks = int(fields[11]) + int(fields[12])
        pid = int(d.name)
        role = _role(pid, cmd, server_pid, me)
        procs[pid] = (role, ticks)
        if role in ("browser", "kernel"):
            threads.update(_threads(d, role))
    return {"t": time.monotonic(), "machine": _machine(), "procs": procs, "threads": threads,
            "ncpu": os.cpu_count() or 1}


def _threads(d, role):
    """``{(role, tid): (thread name, ticks)}`` of process directory ``d``."""
    out = {}
    try:
        tasks = list((d / "task").iterdir())
    except OSError:
        return out
    for t in tasks:
        try:
            stat = (t / "stat").read_text()
        except OSError:
            continue
        name = stat[stat.index("(") + 1:stat.rindex(")")]
        fields = stat.rsplit(")", 1)[1].split()
        out[(role, int(t.name))] = (name, int(fields[11]) + int(fields[12]))
    return out


def usage(a, b, frames):
    """Between snapshots ``a`` and ``b``: CPU ms per frame of each role, the machine's busy and steal
    fractions (of all its CPUs), and the wall time."""
    per = dict.fromkeys(ROLES, 0)
    for pid, (role, ticks) in b["procs"].items():
        before = a["procs"].get(pid)
        per[role] += ticks - (before[1] if before and before[0] == role else 0)
    # the busiest thread of the browser and of the kernel: a thread busy all the time sets the pace by itself
    wall_ticks = max((b["t"] - a["t"]) * TICK, 1e-9)
    busiest = {}
    for key, (name, ticks) in b["threads"].items():
        before = a["threads"].get(key)
        used = ticks - (before[1] if before and before[0] == name else 0)
        if used > busiest.get(key[0], ("", -1))[1]:
            busiest[key[0]] = (name, used)
    (b0, s0, t0), (b1, s1, t1) = a["machine"], b["machine"]
    total = max(t1 - t0, 1)
    n = max(frames, 1)
    return {"wall_s": b["t"] - a["t"], "machine_busy": (b1 - b0) / total, "steal": (s1 - s0) / total,
            "busiest_thread": {role: {"name": name, "busy": used / wall_ticks} for role, (name, used) in busiest.items()},
            "cpu_s": {r: per[r] / TICK for r in ROLES},
            "ms_per_frame": {r: 1e3 * per[r] / TICK / n for r in ROLES}}
