#!/usr/bin/env python3
"""Parses a Prometheus text exposition (format 0.0.4) with a real parser and checks it.

    parse_metrics.py FILE [--expect EXPECT.json] [--require NAME ...]
    parse_metrics.py --url http://127.0.0.1:PORT/metrics [--require NAME ...]

The parser is the Prometheus Python client's, prometheus_client.parser
.text_string_to_metric_families (Debian: python3-prometheus-client; scripts/setup.sh --tests
installs it). Without the module this exits 1: a check that cannot run has not passed.

That parser is lax, so the rules it lets through are checked here too: the text is UTF-8
ending in a line feed; "# HELP" and "# TYPE" at most once per family, TYPE before the
family's samples; each family's samples in one group; metric and label names in the grammar;
every histogram series with ascending le bounds ending in +Inf, cumulative counts, and _sum
and _count (_count equal to the +Inf bucket).

--require NAME: a family NAME (as written in its # TYPE line) must be present.
--expect EXPECT.json (tests/support/metrics_exposition.cpp writes one): families with their
type and help, samples with their labels and value, histogram series with their bounds and
counts, all of which must be read back exactly; label values and help as hex bytes, so
"exactly" means byte-identical.

On success prints each family as the parser names it (counters without "_total"), its type and
its number of samples, and exits 0. On any failure prints the reason (the parser's own error
for a bad exposition) to stderr and exits 1.
"""

import argparse
import json
import math
import re
import sys
import urllib.request

METRIC_NAME = re.compile(r"[a-zA-Z_:][a-zA-Z0-9_:]*\Z")
LABEL_NAME = re.compile(r"[a-zA-Z_][a-zA-Z0-9_]*\Z")
TYPES = {"counter", "gauge", "histogram", "summary", "untyped"}


class Failure(Exception):
    pass


def read_source(args):
    if args.url:
        try:
            with urllib.request.urlopen(args.url, timeout=args.timeout) as r:
                content_type = r.headers.get("Content-Type", "")
                data = r.read()
        except Exception as e:  # noqa: BLE001 - any failure to fetch is the answer
            raise Failure(f"cannot fetch: {e}")
        if not content_type.startswith("text/plain"):
            raise Failure(f"Content-Type is {content_type!r}, not text/plain; version=0.0.4")
        return data
    try:
        with open(args.file, "rb") as f:
            return f.read()
    except OSError as e:
        raise Failure(f"cannot read: {e}")


def check_lines(text):
    """The format's line rules the Python parser does not enforce. Returns the TYPE names."""
    if text and not text.endswith("\n"):
        raise Failure("the last line does not end with a line feed")
    helped, typed, sampled = set(), {}, set()
    current, closed = None, set()  # the family whose lines these are; families already ended

    def enter(family, where):
        nonlocal current
        if family == current:
            return
        if family in closed:
            raise Failure(f"{where}: more of {family} after other families: not one group")
        if current is not None:
            closed.add(current)
        current = family
    for number, line in enumerate(text.split("\n")[:-1], 1):
        where = f"line {number}"
        if line.startswith("#"):
            parts = line.split(None, 3)
            if len(parts) >= 2 and parts[1] in ("HELP", "TYPE"):
                if len(parts) < 3 or not METRIC_NAME.match(parts[2]):
                    raise Failure(f"{where}: # {parts[1]} without a valid metric name: {line!r}")
                name = parts[2]
                if parts[1] == "HELP":
                    if name in helped:
                        raise Failure(f"{where}: a second # HELP for {name}")
                    helped.add(name)
                else:
                    if name in typed:
                        raise Failure(f"{where}: a second # TYPE for {name}")
                    if len(parts) < 4 or parts[3] not in TYPES:
                        raise Failure(f"{where}: # TYPE {name} without a known type: {line!r}")
                    if name in sampled:
                        raise Failure(f"{where}: # TYPE {name} after samples of it")
                    typed[name] = parts[3]
                    enter(name, where)
            continue
        if not line.strip():
            continue
        name = re.match(r"[^{ \t]*", line).group(0)
        if not METRIC_NAME.match(name):
            raise Failure(f"{where}: a sample without a valid metric name: {line!r}")
        base = re.sub(r"_(bucket|sum|count)\Z", "", name)
        family = base if name not in typed and typed.get(base) in ("histogram", "summary") else name
        sampled.update((name, base))
        enter(family, where)
    return typed


def parsed_family_name(name, typ):
    return name[: -len("_total")] if typ == "counter" and name.endswith("_total") else name


def parsed_sample_name(name, typ):
    return name + "_total" if typ == "counter" and not name.endswith("_total") else name


def check_families(families):
    # (Families split into groups were refused by check_lines. The parser's names may repeat
    # legitimately: a gauge X and a counter X_total are both "X" to it.)
    for f in families:
        for s in f.samples:
            for label in s.labels:
                if not LABEL_NAME.match(label) or label.startswith("__"):
                    raise Failure(f"{s.name}: label name {label!r} is not in the grammar")
        if f.type == "histogram":
            check_histogram(f)


def series_key(labels):
    return tuple(sorted((k, v) for k, v in labels.items() if k != "le"))


def check_histogram(f):
    buckets, sums, counts = {}, {}, {}
    for s in f.samples:
        key = series_key(s.labels)
        if s.name == f.name + "_bucket":
            if "le" not in s.labels:
                raise Failure(f"{f.name}: a bucket without le: {s.labels}")
            buckets.setdefault(key, []).append((s.labels["le"], s.value))
        elif s.name == f.name + "_sum":
            sums[key] = s.value
        elif s.name == f.name + "_count":
            counts[key] = s.value
    if not buckets:
        return  # a histogram family with no series yet
    for key, series in buckets.items():
        where = f"{f.name}{dict(key)}"
        try:
            bounds = [float(le) for le, _ in series]
        except ValueError:
            raise Failure(f"{where}: an le that is not a number: {[le for le, _ in series]}")
        if bounds[-1] != math.inf:
            raise Failure(f'{where}: the last bucket is le="{series[-1][0]}", not +Inf')
        if any(a >= b for a, b in zip(bounds, bounds[1:])):
            raise Failure(f"{where}: le bounds not ascending: {[le for le, _ in series]}")
        values = [v for _, v in series]
        if any(a > b for a, b in zip(values, values[1:])):
            raise Failure(f"{where}: bucket counts not cumulative: {values}")
        if key not in sums or key not in counts:
            raise Failure(f"{where}: no _sum or no _count")
        if counts[key] != values[-1]:
            raise Failure(f"{where}: _count {counts[key]} != +Inf bucket {values[-1]}")
    if set(sums) != set(buckets) or set(counts) != set(buckets):
        raise Failure(f"{f.name}: a _sum or _count without buckets")


def same_value(parsed, expected):
    e = float(expected)
    return (math.isnan(parsed) and math.isnan(e)) or parsed == e


def decode_labels(hex_labels):
    return {k: bytes.fromhex(v) for k, v in hex_labels.items()}


def labels_equal(parsed, expected_bytes):
    return set(parsed) == set(expected_bytes) and all(
        parsed[k].encode("utf-8") == v for k, v in expected_bytes.items()
    )


def check_expectations(families, expect):
    by_name = {(f.name, f.type): f for f in families}
    types = {}
    for e in expect.get("families", []):
        name, typ = e["name"], e["type"]
        types[name] = typ
        f = by_name.get((parsed_family_name(name, typ), typ))
        if f is None:
            raise Failure(f"{typ} family {name} missing; found {sorted(by_name)}")
        if "help_hex" in e and f.documentation.encode("utf-8") != bytes.fromhex(e["help_hex"]):
            raise Failure(
                f"family {name}: help {f.documentation!r}, "
                f"expected {bytes.fromhex(e['help_hex']).decode('utf-8', 'replace')!r}"
            )
    for e in expect.get("samples", []):
        fam, typ = e["family"], types.get(e["family"], "untyped")
        f = by_name.get((parsed_family_name(fam, typ), typ))
        want_name = parsed_sample_name(e["name"], typ)
        want = decode_labels(e["labels"])
        found = [s for s in (f.samples if f else []) if s.name == want_name]
        match = [s for s in found if labels_equal(s.labels, want)]
        if not match:
            raise Failure(
                f"{e['name']}: no sample with labels {want} (as bytes); "
                f"the parser read {[s.labels for s in found]}"
            )
        if len(match) > 1:
            raise Failure(f"{e['name']}: {len(match)} samples with labels {want}")
        if not same_value(match[0].value, e["value"]):
            raise Failure(f"{e['name']}{want}: value {match[0].value}, expected {e['value']}")
    for e in expect.get("histograms", []):
        fam = e["family"]
        f = by_name.get((fam, "histogram"))
        want = decode_labels(e["labels"])
        where = f"{fam}{want}"
        if f is None:
            raise Failure(f"histogram {fam} missing")

        def of(suffix):
            return [
                s
                for s in f.samples
                if s.name == fam + suffix
                and labels_equal({k: v for k, v in s.labels.items() if k != "le"}, want)
            ]

        buckets = of("_bucket")
        les = [float(s.labels["le"]) for s in buckets]
        if les != [float(b) for b in e["bounds"]] + [math.inf]:
            raise Failure(f"{where}: le {les}, expected {e['bounds']} and +Inf")
        counts = [s.value for s in buckets]
        if counts != [float(c) for c in e["cumulative"]] + [float(e["count"])]:
            raise Failure(f"{where}: bucket counts {counts}, expected {e['cumulative']}")
        sums, totals = of("_sum"), of("_count")
        if len(sums) != 1 or not same_value(sums[0].value, e["sum"]):
            raise Failure(f"{where}: _sum {[s.value for s in sums]}, expected {e['sum']}")
        if len(totals) != 1 or totals[0].value != float(e["count"]):
            raise Failure(f"{where}: _count {[s.value for s in totals]}, expected {e['count']}")


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("file", nargs="?", help="an exposition file")
    p.add_argument("--url", help="fetch the exposition from here (e.g. a server's /metrics)")
    p.add_argument("--timeout", type=float, default=10.0, help="for --url, seconds")
    p.add_argument("--expect", help="JSON of what must be read back (see above)")
    p.add_argument("--require", action="append", default=[], metavar="NAME",
                   help="a family that must be present (repeatable)")
    args = p.parse_args()
    if bool(args.file) == bool(args.url):
        p.error("give one exposition: FILE or --url URL")
    source = args.url or args.file
    try:
        from prometheus_client.parser import text_string_to_metric_families
    except ImportError as e:
        print(f"parse_metrics: the Prometheus Python client is missing ({e}); "
              f"install python3-prometheus-client (scripts/setup.sh --tests) for {sys.executable}",
              file=sys.stderr)
        return 1
    try:
        data = read_source(args)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise Failure(f"not UTF-8 at byte {e.start}")
        typed = check_lines(text)
        try:
            families = list(text_string_to_metric_families(text))
        except Exception as e:  # noqa: BLE001 - the parser's error is the answer
            raise Failure(f"the Prometheus parser refused it: {type(e).__name__}: {e}")
        check_families(families)
        names = {f.name for f in families}
        for name in args.require:
            if name not in typed and name not in names:
                raise Failure(f"required family {name} missing; found {sorted(typed)}")
        if args.expect:
            with open(args.expect, encoding="utf-8") as f:
                check_expectations(families, json.load(f))
    except Failure as e:
        print(f"parse_metrics: {source}: {e}", file=sys.stderr)
        return 1
    for f in families:
        print(f"{f.name} {f.type} {len(f.samples)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
