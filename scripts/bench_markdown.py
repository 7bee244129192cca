"""Performance-page blocks for the bench scripts: the same markers and the same rewrite rule as
`mirror bench --markdown` / `--update-readme` (src/bench/markdown.rs).

A block is the lines between `<!-- bench:begin NAME -->` and `<!-- bench:end NAME -->`. A
script's block is its template (scripts/templates/NAME.md) with the `{placeholders}`
filled; `tests/readme_bench.rs` checks that the block in docs/performance.md has the template's format
(numbers masked), so the table's rows and columns live in the template alone.
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def begin(name):
    return f"<!-- bench:begin {name} -->"


def end(name):
    return f"<!-- bench:end {name} -->"


def with_markers(name, content):
    return f"{begin(name)}\n{content.rstrip()}\n{end(name)}"


def verdict(ok):
    return "**yes**" if ok else "**no**"


def render(template, values):
    with open(os.path.join(ROOT, template)) as f:
        return f.read().rstrip().format(**values)


def _span(lines, name):
    b = [i for i, l in enumerate(lines) if l.strip() == begin(name)]
    e = [i for i, l in enumerate(lines) if l.strip() == end(name)]
    if len(b) != 1 or len(e) != 1 or e[0] <= b[0]:
        return None
    return b[0], e[0]


def check_block(path, name):
    """Exits with status 2 unless `path` has exactly one block `name` (checked before the
    measurements start)."""
    try:
        with open(path) as f:
            lines = f.read().split("\n")
    except OSError as e:
        print(f"error: cannot read {path}: {e}", file=sys.stderr)
        sys.exit(2)
    if _span(lines, name) is None:
        print(f"error: {path}: no single block `{name}` ({begin(name)} … {end(name)})",
              file=sys.stderr)
        sys.exit(2)


def update(path, name, content):
    """Rewrites block `name` of `path` in place (a new file renamed over the old one)."""
    with open(path) as f:
        lines = f.read().split("\n")
    span = _span(lines, name)
    if span is None:
        print(f"error: {path}: no single block `{name}`", file=sys.stderr)
        sys.exit(2)
    b, e = span
    out = lines[: b + 1] + content.rstrip().split("\n") + lines[e:]
    tmp = f"{path}.bench-{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(out))
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    print(f"rewrote block `{name}` of {path}", file=sys.stderr)


def load_text():
    """`, load average X at the start` (the 1-minute load average), or nothing where the
    system has none; for the provenance line."""
    try:
        return f", load average {os.getloadavg()[0]:.2f} at the start"
    except (AttributeError, OSError):
        return ""


def cpu():
    """The CPU model from /proc/cpuinfo, else platform's name for it."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform
    return platform.processor() or "unknown CPU"
