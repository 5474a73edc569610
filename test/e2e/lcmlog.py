"""A reader of LCM log files and of the pbn messages the campaign and soak scripts check
(event_t, loop_stats_t), in plain Python (LCM's encoding: big-endian, an 8-byte fingerprint,
strings as int32 length including the NUL)."""
import struct


def records(path):
    """Yields (log time stamp [us], channel, payload bytes) of every event of an LCM log."""
    with open(path, "rb") as f:
        b = f.read()
    i = 0
    while i + 28 <= len(b):
        sync, _num, ts, clen, dlen = struct.unpack(">IqqII", b[i:i + 28])
        if sync != 0xEDA1DA01:
            raise ValueError("%s: bad sync word at byte %d" % (path, i))
        ch = b[i + 28:i + 28 + clen].decode()
        yield ts, ch, b[i + 28 + clen:i + 28 + clen + dlen]
        i += 28 + clen + dlen


def events(path):
    """Yields (channel, payload bytes) of every event of an LCM log."""
    for _, ch, data in records(path):
        yield ch, data


def span_s(path):
    """The time from the log's first event to its last [s] (what lcm-logplayer takes at 1x)."""
    t = [ts for ts, _, _ in records(path)]
    return (t[-1] - t[0]) / 1e6 if t else 0.0


class _Reader:
    def __init__(self, data):
        self.b, self.i = data, 8  # skip the fingerprint

    def take(self, fmt):
        v = struct.unpack_from(">" + fmt, self.b, self.i)
        self.i += struct.calcsize(">" + fmt)
        return v if len(v) > 1 else v[0]

    def string(self):
        n = self.take("i")
        s = self.b[self.i:self.i + n - 1].decode(errors="replace")
        self.i += n
        return s


def event_t(data):
    r = _Reader(data)
    utime, t_s, severity = r.take("q"), r.take("d"), r.take("b")
    return {"utime": utime, "t_s": t_s, "severity": severity, "code": r.string(), "state": r.string(), "text": r.string()}


def loop_stats_t(data):
    r = _Reader(data)
    out = {}
    for k, f in (("utime", "q"), ("t_s", "d"), ("rate_hz", "d"), ("cycles", "q"), ("overruns", "q"), ("p50", "q"), ("p99", "q"),
                 ("p999", "q"), ("max", "q"), ("max_cycle", "q")):
        out[k] = r.take(f)
    n = r.take("i")
    out["bins"] = list(r.take("%dq" % n)) if n > 1 else [r.take("q")] if n == 1 else []
    for k in ("dropped", "accepted", "invalid", "lost", "stale"):
        out[k] = r.take("q")
    return out


def window_quantile(before, after, q):
    """The q-quantile [us] of the wake-ups between two cumulative loop_stats_t histograms
    (1 us bins, the last bin everything beyond)."""
    d = [a - b for a, b in zip(after["bins"], before["bins"])]
    total = sum(d)
    if total == 0:
        return 0
    acc = 0
    for us, n in enumerate(d):
        acc += n
        if acc >= q * total:
            return us + 1
    return len(d)
