#!/usr/bin/env python3
"""TLS handshake times against a handcast-server TLS port (scripts/tls-bench.sh runs it).

  tls-handshakes.py HOST PORT CA [--sequential N] [--concurrent C] [--resume] [--server-pid PID]

Sequential: N handshakes one after another (TCP connect + TLS handshake, certificate verified
against CA, each timed on its own); with --resume each one offers the previous connection's
session ticket (a reconnecting viewer). Concurrent: C connections opened at once (threads behind
a barrier), each timed from the barrier. With --server-pid, the server's CPU time per sequential
handshake (user + system, from /proc, less its rate in the second before: its streams). Prints one line per part and, with --json FILE, the figures.
"""
import argparse
import json
import os
import socket
import ssl
import threading
import time


def quantile(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("host")
    ap.add_argument("port", type=int)
    ap.add_argument("ca")
    ap.add_argument("--sequential", type=int, default=500)
    ap.add_argument("--concurrent", type=int, default=0)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--server-pid", type=int)
    ap.add_argument("--json")
    ap.add_argument("--label", default="")
    a = ap.parse_args()
    ctx = ssl.create_default_context(cafile=a.ca)

    def connect(session=None):
        start = time.perf_counter()
        s = socket.create_connection((a.host, a.port))
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        t = ctx.wrap_socket(s, server_hostname=a.host, session=session)
        return t, (time.perf_counter() - start) * 1e3

    out = {"label": a.label}
    if a.sequential:
        times, resumed, session, version = [], 0, None, ""
        idle = 0.0  # the server's own CPU rate without handshakes (its streams), subtracted
        if a.server_pid:
            c, w = cpu_seconds(a.server_pid), time.perf_counter()
            time.sleep(1)
            idle = (cpu_seconds(a.server_pid) - c) / (time.perf_counter() - w)
        cpu0, wall0 = (cpu_seconds(a.server_pid) if a.server_pid else 0), time.perf_counter()
        for _ in range(a.sequential):
            t, ms = connect(session if a.resume else None)
            times.append(ms)
            version = t.version()
            if a.resume:
                # A TLS 1.3 ticket comes after the handshake: wait for it (not timed).
                t.settimeout(0.02)
                try:
                    t.recv(1)
                except (socket.timeout, ssl.SSLError, OSError):
                    pass
                resumed += 1 if t.session_reused else 0
                session = t.session
            t.close()
        cpu = None
        if a.server_pid:
            busy = cpu_seconds(a.server_pid) - cpu0 - idle * (time.perf_counter() - wall0)
            cpu = busy / a.sequential * 1e3
        out["sequential"] = {"n": a.sequential, "p50_ms": quantile(times, 0.5),
                             "p99_ms": quantile(times, 0.99), "max_ms": max(times),
                             "resumed": resumed, "version": version, "server_cpu_ms": cpu}
        print("%s%s %d sequential%s: p50 %.2f ms, p99 %.2f ms, max %.2f ms%s%s" % (
            a.label, " " if a.label else "", a.sequential, " resuming" if a.resume else "",
            quantile(times, 0.5), quantile(times, 0.99), max(times),
            f", {resumed} resumed" if a.resume else "",
            f"; server CPU {cpu:.3f} ms a handshake" if cpu is not None else ""))
    if a.concurrent:
        times, lock, barrier, held = [], threading.Lock(), threading.Barrier(a.concurrent), []

        def one():
            barrier.wait()
            try:
                t, ms = connect()
            except OSError as e:
                print("handshake failed:", e)
                return
            with lock:
                times.append(ms)
                held.append(t)

        start = time.perf_counter()
        threads = [threading.Thread(target=one) for _ in range(a.concurrent)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        within = (time.perf_counter() - start) * 1e3
        for t in held:
            t.close()
        out["concurrent"] = {"n": a.concurrent, "done": len(times), "p50_ms": quantile(times, 0.5),
                             "p99_ms": quantile(times, 0.99), "all_within_ms": within}
        print("%s%s %d at once: p50 %.1f ms, p99 %.1f ms, all %d within %.0f ms" % (
            a.label, " " if a.label else "", a.concurrent, quantile(times, 0.5),
            quantile(times, 0.99), len(times), within))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
