#!/usr/bin/env python3
"""Tests of scripts/check-layers.py on tiny fake trees (ctest: LayerRulesSelfTest).

    python3 scripts/test_check_layers.py
"""
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

SCRIPT = Path(__file__).resolve().parent / "check-layers.py"


class CheckLayers(unittest.TestCase):
    def tree(self, files):
        """A temporary root holding files {relative path: text}."""
        tmp = tempfile.TemporaryDirectory()
        self.addCleanup(tmp.cleanup)
        root = Path(tmp.name)
        for rel, text in files.items():
            (root / rel).parent.mkdir(parents=True, exist_ok=True)
            (root / rel).write_text(text)
        return root

    def run_check(self, root, known=()):
        # --known replaces the script's own list, which names files this tree does not have.
        args = [sys.executable, str(SCRIPT), "--root", str(root)]
        args += [f"--known={k}" for k in known] or ["--known="]
        p = subprocess.run(args, capture_output=True, text=True)
        return p.returncode, p.stdout

    def test_clean_tree_passes(self):
        root = self.tree({
            "include/vsfc/control/c.hpp": '#include "vsfc/dynamics/d.hpp"\n',
            "src/control/c.cpp": '#include "vsfc/control/c.hpp"\n#include "vsfc/plant/p.hpp"\n',
            "src/verify/v.cpp": '#include "vsfc/io/case.hpp"\n',
            "src/io/r.cpp": "#include <toml++/toml.h>\n",
            "cli/main.cpp": '#include "vsfc/optimize/o.hpp"\n#include "vsfc/version.hpp"\n',
        })
        self.assertEqual(self.run_check(root), (0, ""))

    def test_upward_include_fails_and_is_named(self):
        root = self.tree({
            "src/control/c.cpp": '#include "vsfc/control/c.hpp"\n#include "vsfc/io/case.hpp"\n',
        })
        rc, out = self.run_check(root)
        self.assertEqual(rc, 1)
        self.assertEqual(out.splitlines(), [
            "src/control/c.cpp:2: module control may not include vsfc/io/case.hpp "
            "(allowed: util, model, dynamics, plant, control)"])

    def test_known_violation_is_reported_but_passes(self):
        files = {"include/vsfc/plant/p.hpp": '#include "vsfc/case/assemble.hpp"\n'}
        rc, out = self.run_check(self.tree(files), ["include/vsfc/plant/p.hpp=vsfc/case/assemble.hpp"])
        self.assertEqual(rc, 0)
        self.assertIn("include/vsfc/plant/p.hpp:1: known, to be removed: module plant", out)

    def test_known_entry_that_no_longer_occurs_fails(self):
        rc, out = self.run_check(self.tree({"src/plant/p.cpp": "\n"}),
                                 ["include/vsfc/plant/p.hpp=vsfc/case/assemble.hpp"])
        self.assertEqual(rc, 1)
        self.assertIn("KNOWN entry no longer occurs", out)

    def test_toml_outside_src_io_fails(self):
        for rel in ("cli/case_cmd.cpp", "include/vsfc/io/schema.hpp", "src/verify/v.cpp"):
            rc, out = self.run_check(self.tree({rel: "#include <toml++/toml.h>\n"}))
            self.assertEqual(rc, 1, rel)
            self.assertIn(f"{rel}:1: ", out)
            self.assertIn("toml++/toml.h (allowed: toml++ in src/io/ only)", out)

    def test_public_header_above_io_may_not_include_io(self):
        rc, out = self.run_check(self.tree({
            "include/vsfc/verify/v.hpp": '#include "vsfc/io/case.hpp"\n'}))
        self.assertEqual(rc, 1)
        self.assertIn("include/vsfc/verify/v.hpp:1: module verify may not include vsfc/io/case.hpp",
                      out)

    def test_unknown_module_fails(self):
        rc, out = self.run_check(self.tree({"src/gui/w.cpp": "\n"}))
        self.assertEqual(rc, 1)
        self.assertIn("unknown module 'gui'", out)

    def test_cmake_order_must_match(self):
        order = ["util", "model", "dynamics", "plant", "control", "case", "sim", "run", "io",
                 "verify", "optimize"]
        good = "".join(f"vsfc_add_module(NAME {m}\n  SOURCES x)\n" for m in order)
        self.assertEqual(self.run_check(self.tree({"CMakeLists.txt": good}))[0], 0)
        order[3], order[4] = order[4], order[3]
        bad = "".join(f"vsfc_add_module(NAME {m}\n  SOURCES x)\n" for m in order)
        rc, out = self.run_check(self.tree({"CMakeLists.txt": bad}))
        self.assertEqual(rc, 1)
        self.assertIn("differs from check-layers.py's MODULES", out)

    def test_tests_and_examples_are_free(self):
        root = self.tree({"tests/x_test.cpp": "#include <toml++/toml.h>\n",
                          "examples/e.cpp": '#include "vsfc/io/case.hpp"\n'})
        self.assertEqual(self.run_check(root), (0, ""))


if __name__ == "__main__":
    unittest.main()
