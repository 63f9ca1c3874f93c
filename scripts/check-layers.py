#!/usr/bin/env python3
"""Checks every #include of vsfc's own headers (and of toml++) against the module layering.

    python3 scripts/check-layers.py [--root DIR]

Reads include/, src/ and cli/ under DIR (default: this checkout) and prints each violation as
`file:line: module X may not include Y (allowed: ...)`. Exit status: 0 when every violation is
in KNOWN below, 1 otherwise (or when a KNOWN entry no longer occurs: delete it), 2 on bad usage.
tests/ and examples/ are free to include anything. Run by ctest as the test LayerRules.

The rules:
- The modules, bottom to top, are MODULES; a file in module X (include/vsfc/X/, src/X/, or
  cli/) may include vsfc/Y/... only if Y is X or lies below X. vsfc/version.hpp is util's.
- No public header under include/vsfc/ other than io's includes vsfc/io/: the case reader's
  types stay out of the other modules' interfaces (their sources may include it).
- toml++ is private to io: only src/io/ includes it.
The CMake targets (cmake/VsfcModule.cmake) enforce the same order at build time; this script
names every slip at once, with its line, before anything is compiled.
"""
import argparse
import re
import sys
from pathlib import Path

# Bottom to top; must match the order of vsfc_add_module() in CMakeLists.txt (checked below).
MODULES = ["util", "model", "dynamics", "plant", "control", "case", "sim", "run", "io",
           "verify", "optimize", "cli"]

# Today's violations, exact (file, include) pairs: reported as "known, to be removed", not
# failing. The refactor on main removes them; delete each entry with the include it names (an
# entry that no longer occurs fails the check, so the list only shrinks).
KNOWN = [
    # Empty: the architecture work removed every slip. Keep it empty; an entry here is a debt
    # with a file, an include and a reason.
]

SCANNED = ("include", "src", "cli")
SUFFIXES = {".hpp", ".h", ".cpp", ".cc", ".in"}
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]')


def module_of_file(rel):
    """The module a file belongs to, from its path relative to the root (None: unknown)."""
    parts = rel.split("/")
    if parts[0] == "cli":
        return "cli"
    if parts[0] == "include" and len(parts) >= 3 and parts[1] == "vsfc":
        return "util" if len(parts) == 3 else parts[2]  # include/vsfc/version.hpp.in: util
    if parts[0] == "src" and len(parts) >= 3:
        return parts[1]
    return None


def module_of_include(path):
    parts = path.split("/")
    if len(parts) == 2:  # vsfc/version.hpp
        return "util"
    return parts[1]


def violations(root):
    """Yields (file, line, include, message) for every include that breaks a rule."""
    for top in SCANNED:
        base = root / top
        if not base.is_dir():
            continue
        for f in sorted(base.rglob("*")):
            if not f.is_file() or f.suffix not in SUFFIXES:
                continue
            rel = f.relative_to(root).as_posix()
            mod = module_of_file(rel)
            if mod not in MODULES:
                yield rel, 1, "", (f"file in unknown module '{mod or rel}' (modules: "
                                   f"{', '.join(MODULES)}; add new ones to check-layers.py)")
                continue
            rank = MODULES.index(mod)
            allowed = ", ".join(MODULES[:rank + 1])
            is_public_header = rel.startswith("include/")
            text = f.read_text(encoding="utf-8", errors="replace")
            for n, line in enumerate(text.splitlines(), 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                inc = m.group(1)
                if inc.startswith("toml++/"):
                    if not rel.startswith("src/io/"):
                        yield rel, n, inc, (f"module {mod} may not include {inc} "
                                            "(allowed: toml++ in src/io/ only)")
                    continue
                if not inc.startswith("vsfc/"):
                    continue
                target = module_of_include(inc)
                if target not in MODULES:
                    yield rel, n, inc, f"module {mod} includes {inc} of unknown module '{target}'"
                elif MODULES.index(target) > rank:
                    yield rel, n, inc, f"module {mod} may not include {inc} (allowed: {allowed})"
                elif is_public_header and target == "io" and mod != "io":
                    yield rel, n, inc, (f"module {mod} may not include {inc} (allowed: vsfc/io/ "
                                        "in io's headers only; include it from src/)")


def cmake_order(root):
    """The module names in the order CMakeLists.txt declares them (None: no such file)."""
    cmake = root / "CMakeLists.txt"
    if not cmake.is_file():
        return None
    return re.findall(r"vsfc_add_module\(\s*NAME\s+(\w+)", cmake.read_text(encoding="utf-8"))


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parent.parent)
    ap.add_argument("--known", action="append", metavar="FILE=INCLUDE",
                    help="replace the built-in KNOWN list (for the script's own test)")
    args = ap.parse_args(argv)
    if not args.root.is_dir():
        print(f"check-layers: no such folder {args.root}", file=sys.stderr)
        return 2
    known = KNOWN
    if args.known is not None:
        known = [tuple(k.split("=", 1)) for k in args.known if k]

    failed = 0
    order = cmake_order(args.root)
    if order and order != MODULES[:-1]:
        print(f"CMakeLists.txt: vsfc_add_module order {order} differs from check-layers.py's "
              f"MODULES {MODULES[:-1]}: keep the two in step")
        failed += 1

    seen = set()
    for rel, n, inc, msg in violations(args.root):
        if (rel, inc) in known:
            seen.add((rel, inc))
            print(f"{rel}:{n}: known, to be removed: {msg}")
        else:
            print(f"{rel}:{n}: {msg}")
            failed += 1
    for rel, inc in known:
        if (rel, inc) not in seen:
            print(f"{rel}: KNOWN entry no longer occurs ({inc}): delete it from KNOWN in "
                  "scripts/check-layers.py")
            failed += 1
    print(f"check-layers: {failed} violation(s), {len(seen)} known", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
