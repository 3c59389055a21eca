"""What a benchmark prints, also written to a file when asked: ``--write FILE`` anywhere on
its command line (docs show the lines a script wrote, never typed ones)."""

import os
import platform
import re
import sys
from pathlib import Path

#: A section of a doc that one benchmark writes inside a page another writes whole
#: (docs/performance.md: end_to_end.py the page, fleet_scale.py its scale section).
SECTION = re.compile(r"<!-- section (?P<name>[\w.]+) -->\n.*?<!-- end of section (?P=name) -->\n", re.S)


def machine():
    """The machine, as a benchmark's report names it: cores, processor, system, Python."""
    model = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                  if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() \
        else platform.processor()
    return f"{os.cpu_count()} cores ({model}), {platform.system()} {platform.release()}, Python {platform.python_version()}"


class Printed:
    """``arguments`` without ``--write FILE``; ``say(line)`` prints a line and keeps it;
    ``save()`` writes the lines kept (the command line first) to FILE, if one was given."""

    def __init__(self, script, argv=None):
        given = list(sys.argv[1:] if argv is None else argv)
        argv = list(given)
        self.target = None
        if "--write" in argv:
            at = argv.index("--write")
            self.target = Path(argv[at + 1])
            del argv[at:at + 2]
        self.arguments = argv
        self.lines = []
        self.say(f"python benchmarks/{script} {' '.join(given)}".rstrip())

    def say(self, line):
        print(line, flush=True)
        self.lines.append(line)

    def save(self):
        if self.target is not None:
            self.target.parent.mkdir(parents=True, exist_ok=True)
            self.target.write_text("\n".join(self.lines) + "\n", encoding="utf-8")


def write_section(path, name, text):
    """Put ``text`` as the section ``name`` of the doc ``path``, in place of the section's
    earlier text, else at the end."""
    path = Path(path)
    page = path.read_text(encoding="utf-8") if path.is_file() else ""
    section = f"<!-- section {name} -->\n{text.rstrip()}\n<!-- end of section {name} -->\n"
    earlier = [match for match in SECTION.finditer(page) if match["name"] == name]
    if earlier:
        page = page[:earlier[0].start()] + section + page[earlier[0].end():]
    else:
        page = page.rstrip("\n") + ("\n\n" if page else "") + section
    path.write_text(page, encoding="utf-8")


def kept_sections(path):
    """The sections (write_section) of the doc ``path``, for a script that rewrites the page
    whole and must keep what others wrote in it."""
    path = Path(path)
    page = path.read_text(encoding="utf-8") if path.is_file() else ""
    return "".join("\n" + match[0] for match in SECTION.finditer(page))
