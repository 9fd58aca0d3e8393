#!/usr/bin/python3
"""Reports the longest functions of each module, as measured by universal-ctags.

A report tool for code reviews (issue 8's figures), not part of the build or of
`make test`. It needs universal-ctags (Debian package `universal-ctags`, 5.9 or later:
its `end` field gives the line of a function's closing brace); without it, it exits 2
saying so.

A function's length is its lines from the line of its name to its closing brace (or, in
Python, its last line), lambdas and local classes inside it included. C++ files
(`.h .hpp .cpp .cc`) under src/, include/active_mvs/ and bench/, and the Python files
under scripts/, are measured; tests are not. The module of a file is its folder:
src/<module>/ and include/active_mvs/<module>/ (common, sim, ..., eval, ros), src/nodes/,
bench/, scripts/.

Usage: /usr/bin/python3 scripts/longest_functions.py [--rev REV] [--top N] [--root DIR]
(not executable, so that catkin_lint does not ask to install it)
  --rev REV   measure the tree of commit REV (git archive) instead of the working tree
  --top N     the N longest functions of each module (default 1)
  --root DIR  the package root (default: the folder above this script)
Prints one line per function: module, lines, name (with its scope), file:line.
"""
import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

CXX_EXT = (".h", ".hpp", ".cpp", ".cc")
TREES = ("src", "include", "bench", "scripts")
# ctags names an anonymous namespace __anon<hash>.
ANON_RE = re.compile(r"__anon[0-9a-f]+")


def module_of(path):
    """The module of a file (a path relative to the package root), or None if not measured."""
    parts = path.split("/")
    if parts[0] == "src" and len(parts) > 2:
        return parts[1]
    if parts[:2] == ["include", "active_mvs"] and len(parts) > 3:
        return parts[2]
    if parts[0] == "bench" and path.endswith(CXX_EXT):
        return "bench"
    if parts[0] == "scripts" and path.endswith(".py"):
        return "scripts"
    return None


def measured_files(root):
    """The measured files below root, relative to it, sorted."""
    out = []
    for tree in TREES:
        for folder, _, names in os.walk(os.path.join(root, tree)):
            for name in names:
                rel = os.path.relpath(os.path.join(folder, name), root)
                if not (rel.endswith(CXX_EXT) or rel.endswith(".py")):
                    continue
                if module_of(rel) is not None:
                    out.append(rel)
    return sorted(out)


def functions(root, files):
    """(module, lines, name, file, line) of every function definition ctags finds."""
    if not files:
        return []
    cmd = ["ctags", "--output-format=json", "--fields=+neKZ", "--kinds-C++=f",
           "--kinds-Python=fm", "-f", "-"] + files
    run = subprocess.run(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         universal_newlines=True, check=False)
    if run.returncode != 0:
        sys.exit("longest_functions: ctags failed: " + run.stderr.strip())
    found = []
    for text in run.stdout.splitlines():
        tag = json.loads(text)
        if tag.get("_type") != "tag" or "end" not in tag:
            continue
        name = tag["name"]
        scope = tag.get("scope", "")
        if scope:
            name = ANON_RE.sub("(anonymous)", scope.replace(".", "::")) + "::" + name
        found.append((module_of(tag["path"]), tag["end"] - tag["line"] + 1, name, tag["path"],
                      tag["line"]))
    return found


def export_rev(root, rev, dest):
    """Writes the measured trees of commit rev into dest."""
    archive = subprocess.run(["git", "-C", root, "archive", rev, "--"] +
                             [t for t in TREES if tree_in_rev(root, rev, t)],
                             stdout=subprocess.PIPE, check=True)
    subprocess.run(["tar", "-x", "-C", dest], input=archive.stdout, check=True)


def tree_in_rev(root, rev, tree):
    return subprocess.run(["git", "-C", root, "cat-file", "-e", "%s:%s" % (rev, tree)],
                          stderr=subprocess.DEVNULL, check=False).returncode == 0


def report(found, top):
    """Lines of the report: the `top` longest functions of each module, modules by name."""
    by_module = {}
    for f in found:
        by_module.setdefault(f[0], []).append(f)
    lines = []
    for module in sorted(by_module):
        ranked = sorted(by_module[module], key=lambda f: (-f[1], f[3], f[4]))
        for _, length, name, path, line in ranked[:top]:
            lines.append("%-11s %4d  %s  %s:%d" % (module, length, name, path, line))
    return lines


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rev", help="commit to measure instead of the working tree")
    parser.add_argument("--top", type=int, default=1, help="functions per module (default 1)")
    parser.add_argument("--root", default=os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), help="package root")
    args = parser.parse_args(argv)
    if args.top < 1:
        parser.error("--top must be >= 1")
    if shutil.which("ctags") is None:
        print("longest_functions: needs universal-ctags (apt-get install universal-ctags)",
              file=sys.stderr)
        return 2
    if args.rev is None:
        found = functions(args.root, measured_files(args.root))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            export_rev(args.root, args.rev, tmp)
            found = functions(tmp, measured_files(tmp))
    for line in report(found, args.top):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
