#!/usr/bin/python3
"""pbn-igtl under load (issue 13): 8 OpenIGTLink clients built from the library, needle shapes at
100 Hz on LCM for 60 s (test/igtl_load.cpp publishes them and runs the clients). Passes when every
client received every shape's TRANSFORM, POLYDATA and STRING with a good CRC-64, no message was
older than 50 ms on arrival (its header's time stamp is the shape's publication), pbn-igtl dropped
and refused nothing, and its resident memory did not grow: the largest resident set of the last
half of the run is within 256 kB of the largest of the first half after a 5 s warm-up (the
allocator's pages; a leak of one message per shape would be 60 MB). Under a sanitizer (scripts/pbn
sanitize) the run lasts 20 s and only the protocol is judged: the instrumentation slows every
message and AddressSanitizer's quarantine holds freed memory, so age and memory would measure the
sanitizer.

  igtl_load.py BUILD_DIR PORT_BASE [OUT_DIR] [SECONDS] [CLIENTS] [RATE_HZ] [POINTS]"""
import json
import os
import signal
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_e2e import rss_kb  # noqa: E402


def main():
    build, base = os.path.abspath(sys.argv[1]), int(sys.argv[2])
    out = sys.argv[3] if len(sys.argv) > 3 else os.path.join(build, "e2e", "igtl-load")
    seconds = float(sys.argv[4]) if len(sys.argv) > 4 else 60.0
    clients = int(sys.argv[5]) if len(sys.argv) > 5 else 8
    rate = float(sys.argv[6]) if len(sys.argv) > 6 else 100.0
    points = sys.argv[7] if len(sys.argv) > 7 else "481"
    sanitized = any(k in os.environ for k in ("ASAN_OPTIONS", "TSAN_OPTIONS", "UBSAN_OPTIONS"))
    if sanitized:
        seconds = min(seconds, 20.0)
    os.makedirs(out, exist_ok=True)
    port, url = base, "udpm://239.255.76.67:%d?ttl=0" % (base + 1)
    cfg = os.path.join(out, "igtl.toml")
    with open(cfg, "w") as f:
        f.write('[igtl]\nport = %d\nlcm_url = "%s"\n' % (port, url))
    server = subprocess.Popen([os.path.join(build, "apps", "pbn-igtl"), "--config", cfg, "--out", out, "--quiet"],
                              stdout=subprocess.PIPE, stderr=open(os.path.join(out, "igtl.err"), "w"), text=True)
    fails = []
    line = server.stdout.readline()
    if "OpenIGTLink on TCP port %d" % port not in line:
        print("igtl-load: pbn-igtl did not start: %s %s" % (line, open(os.path.join(out, "igtl.err")).read()))
        return 1
    result = os.path.join(out, "load.json")
    load = subprocess.Popen([os.path.join(build, "test", "igtl_load"), str(port), url, str(seconds), str(clients), str(rate), result,
                             points],
                            stdout=subprocess.DEVNULL, stderr=open(os.path.join(out, "load.err"), "w"))
    t0 = time.time()
    samples = []  # (seconds since start, VmRSS kB)
    while load.poll() is None:
        kb = rss_kb(server.pid)
        if kb is not None:
            samples.append((time.time() - t0, kb))
        time.sleep(0.5)
    server.send_signal(signal.SIGTERM)
    server.wait(timeout=10)
    r = json.load(open(result)) if os.path.exists(result) else {}
    m = json.load(open(os.path.join(out, "igtl_metrics.json")))
    if load.returncode != 0:
        fails.append("igtl_load exit %d: %d missing, %d bad CRC, %d unconnected; %s" % (
            load.returncode, r.get("missing", -1), r.get("bad", -1), r.get("unconnected", -1),
            open(os.path.join(out, "load.err")).read()[-300:]))
    if not sanitized and r.get("message_age_max_ms", 1e9) > 50.0:
        fails.append("a message was %.1f ms old on arrival (at most 50)" % r.get("message_age_max_ms", -1))
    refused = m["refused_crc"] + m["refused_size"] + m["refused_type"] + m["refused_device"]
    if m["clients_dropped_slow"] or refused or m["clients_accepted"] != clients:
        fails.append("pbn-igtl accepted %d clients, dropped %d as slow, refused %d messages" % (
            m["clients_accepted"], m["clients_dropped_slow"], refused))
    warm = [kb for t, kb in samples if 5.0 <= t < 5.0 + (seconds - 5.0) / 2]
    late = [kb for t, kb in samples if t >= 5.0 + (seconds - 5.0) / 2]
    growth = (max(late) - max(warm)) if warm and late else None
    if sanitized:
        pass
    elif growth is None:
        fails.append("pbn-igtl's memory was not sampled")
    elif growth > 256:
        fails.append("pbn-igtl's resident memory grew by %d kB in the second half" % growth)
    first = samples[0][1] if samples else 0
    print("igtl-load: %d clients, %d shapes of %s points at %.0f Hz for %.0f s; TRANSFORM age median %.2f ms, p99 %.2f ms, p99.9 %.2f ms, "
          "max %.2f ms; every message max %.2f ms; pbn-igtl sent %.1f MB, resident %d kB at start, %d kB most in the first half, "
          "%s kB growth in the second; %s" % (
              clients, r.get("published", 0), points, rate, seconds, r.get("age_median_ms", -1), r.get("age_p99_ms", -1),
              r.get("age_p999_ms", -1), r.get("transform_age_max_ms", -1), r.get("message_age_max_ms", -1),
              m["bytes_sent"] / 1e6, first, max(warm) if warm else 0, growth,
              "; ".join(fails) or ("ok (under a sanitizer: age and memory not judged)" if sanitized else "ok")))
    with open(os.path.join(out, "memory.json"), "w") as f:
        json.dump({"samples_s_kb": samples, "growth_kb": growth}, f)
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
