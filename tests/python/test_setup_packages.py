"""Every command and Python module the repository calls comes from scripts/setup.sh.

A fresh Debian machine has only the essential packages; `make test` must
install everything else itself. This test reads the repository's own code,
so the next command or import that setup does not provide fails here, on any
machine, not only on a new one:

- commands: the words in command position of the shell scripts and the
  Makefile's recipes, the argument lists of `subprocess` calls in Python,
  the nodes and tests of the launch and rostest files (and `roslaunch`,
  `rostest` that run them);
- modules: every absolute import of the project's Python files (packages,
  node scripts, tests, scripts, and the Python heredocs of shell scripts).

Each is resolved the way a fresh machine would: commands on PATH limited to
the venv and the Debian directories (never /usr/local or a pyenv shim),
modules by the venv's Python with the catkin devel space on its path. What
resolves into the repository (catkin workspace, devel space) or into the
venv's own site-packages (pip, pinned in requirements.txt or pulled in by a
pinned package) is provided by setup. Everything else must be owned
(`dpkg -S`) by a package that is certain to be installed after setup:
setup's apt list, the essential packages and apt (the smallest Debian
system, debootstrap's minbase), and their dependencies. Only hard
dependencies count (Depends and Pre-Depends with a single alternative):
setup installs with --no-install-recommends, and which alternative of `a | b`
a machine has is not certain, so neither counts.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parents[2]
VENV = TOP / ".venv"
SRC = TOP / "catkin_ws" / "src"
DEVEL = TOP / "catkin_ws" / "devel"
SYSTEM_PATH = ("/usr/sbin", "/usr/bin", "/sbin", "/bin")

pytestmark = pytest.mark.skipif(not Path("/usr/bin/dpkg-query").exists(), reason="needs a Debian system (dpkg)")

# The smallest Debian system (debootstrap's minbase) has the essential packages and apt; setup needs apt.
BASE_PACKAGES = ["apt"]

# Words that put the next word in command position, and wrappers whose first argument is a command.
_SEPARATORS = {";", "&&", "||", "|", "&", "(", ")", "{", "}", "then", "do", "else", "elif", "if", "while",
               "until", "!", "|&", ";;", "\n", "time"}
_WRAPPERS = {"exec", "nice", "env", "time", "command", "nohup", "timeout", "sudo"}


# --------------------------------------------------------------------------- Debian side


def setup_apt_packages() -> list[str]:
    """The `apt_packages=( ... )` list of scripts/setup.sh."""
    text = (TOP / "scripts" / "setup.sh").read_text()
    match = re.search(r"^apt_packages=\((.*?)^\)", text, re.S | re.M)
    assert match, "scripts/setup.sh has no apt_packages=( ... ) list"
    return [w for line in match.group(1).splitlines() for w in line.split("#")[0].split()]


def _dependency_names(field: str) -> list[str]:
    """Package names of the single-alternative groups of a Depends field."""
    names = []
    for group in filter(None, (g.strip() for g in field.split(","))):
        if "|" in group:
            continue
        names.append(re.split(r"[\s(:]", group, maxsplit=1)[0])
    return names


def closure(start, neighbours) -> set[str]:
    """Every name reachable from `start` through `neighbours(name)`, the starts included."""
    todo = list(start)
    seen: set[str] = set()
    while todo:
        name = todo.pop()
        if name not in seen:
            seen.add(name)
            todo.extend(neighbours(name))
    return seen


@lru_cache(maxsize=1)
def certain_packages() -> frozenset[str]:
    """Installed packages certain to be on any machine after setup (see the module docstring)."""
    out = subprocess.run(["dpkg-query", "-W", "-f", "${Package}\t${Essential}\t${Pre-Depends}\t${Depends}\n"],
                         check=True, capture_output=True, text=True).stdout
    deps: dict[str, list[str]] = {}
    essential = []
    for line in out.splitlines():
        name, ess, pre, dep = (line.split("\t") + ["", "", ""])[:4]
        deps[name] = _dependency_names(pre) + _dependency_names(dep)
        if ess == "yes":
            essential.append(name)
    return frozenset(closure(essential + BASE_PACKAGES + setup_apt_packages(), lambda name: deps.get(name, ())))


def _path_variants(path: str) -> set[str]:
    """A file's path as given and resolved, with and without the /usr merge (dpkg knows one of them)."""
    candidates = {path, os.path.realpath(path)}
    for c in list(candidates):
        candidates.add(c[4:] if c.startswith("/usr/") else "/usr" + c)
    return candidates


_OWNERS: dict[str, set[str]] = {}


def prefetch_owners(paths) -> None:
    """Ask dpkg once for the owners of many files (one `dpkg -S` call instead of one per file)."""
    wanted = sorted({v for p in paths for v in _path_variants(p)} - _OWNERS.keys())
    if not wanted:
        return
    done = subprocess.run(["dpkg", "-S", *wanted], capture_output=True, text=True)
    for c in wanted:
        _OWNERS.setdefault(c, set())
    for line in done.stdout.splitlines():
        pkgs, _, owned = line.rpartition(": ")
        if owned in _OWNERS:
            _OWNERS[owned].update(p.strip().split(":")[0] for p in pkgs.split(","))


def dpkg_owners(path: str) -> set[str]:
    """Packages owning a file (under any of its path variants)."""
    prefetch_owners([path])
    return set().union(*(_OWNERS[c] for c in _path_variants(path)))


# --------------------------------------------------------------------------- what the repo calls


def _python_files() -> list[Path]:
    files = [p for p in (TOP / "scripts").glob("*.py")]
    files += [p for p in (TOP / "tests").rglob("*.py")]
    files += [p for p in SRC.rglob("*.py") if "build" not in p.parts]
    for scripts_dir in SRC.glob("*/scripts"):
        files += [p for p in scripts_dir.iterdir() if p.is_file() and p.read_text().startswith("#!")
                  and "python" in p.read_text().splitlines()[0]]
    return sorted(set(files))


def _shell_files() -> list[Path]:
    files = sorted((TOP / "scripts").glob("*.sh")) + [TOP / "env.sh"]
    ci = TOP / ".ci" / "run"
    return files + ([ci] if ci.exists() else [])


_HEREDOC = re.compile(r"<<-?\s*['\"]?(\w+)['\"]?[^\n]*\n(.*?)\n\s*\1\s*$", re.S | re.M)


def _split_heredocs(text: str) -> tuple[str, list[str]]:
    """Shell text without heredoc bodies, and the bodies fed to a `python` command."""
    python_bodies = []
    out = []
    pos = 0
    for m in _HEREDOC.finditer(text):
        line_start = text.rfind("\n", 0, m.start()) + 1
        command = text[line_start:m.start()]
        if re.search(r"\bpython3?\b", command):
            python_bodies.append(m.group(2))
        out.append(text[pos:m.start()])
        out.append("\n")
        pos = m.end()
    out.append(text[pos:])
    return "".join(out), python_bodies


def _substitutions(text: str) -> tuple[str, list[str]]:
    """Text with each outer `$( ... )` replaced by a plain word, and the bodies replaced."""
    bodies = []
    out = []
    pos = 0
    i = text.find("$(")
    while i != -1:
        depth, j = 1, i + 2
        while j < len(text) and depth:
            depth += {"(": 1, ")": -1}.get(text[j], 0)
            j += 1
        bodies.append(text[i + 2:j - 1])
        out.append(text[pos:i] + "SUBSTITUTED")
        pos = j
        i = text.find("$(", j)
    out.append(text[pos:])
    return "".join(out), bodies


def _shell_tokens(text: str) -> list[str]:
    """Words and control operators of shell text; quotes group, `#` starts a comment."""
    tokens: list[str] = []
    word: list[str] = []
    in_word = False
    i, n = 0, len(text)

    def flush():
        nonlocal in_word
        if in_word:
            tokens.append("".join(word))
        word.clear()
        in_word = False

    while i < n:
        c = text[i]
        if c == "'" or c == '"':
            j = i + 1
            while j < n and text[j] != c:
                j += 2 if c == '"' and text[j] == "\\" else 1
            word.append(text[i + 1:j])
            in_word = True
            i = j + 1
        elif c == "\\":
            if i + 1 < n and text[i + 1] != "\n":
                word.append(text[i + 1])
                in_word = True
            i += 2
        elif c == "$" and i + 1 < n and text[i + 1] == "{":
            j = text.find("}", i)
            j = n if j == -1 else j
            word.append(text[i:j + 1])
            in_word = True
            i = j + 1
        elif c == "#" and not in_word:
            j = text.find("\n", i)
            i = n if j == -1 else j
        elif c in " \t\r":
            flush()
            i += 1
        elif c == "&" and ((word and word[-1] in "<>") or text[i + 1:i + 2] == ">"):
            word.append(c)  # a redirection (2>&1, >&2, &>file), not an operator
            in_word = True
            i += 1
        elif c in "\n;&|()":
            flush()
            two = text[i:i + 2]
            op = two if two in ("&&", "||", ";;", "|&") else c
            tokens.append(op)
            i += len(op)
        else:
            word.append(c)
            in_word = True
            i += 1
    flush()
    return tokens


_ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\[[^]]*\])?\+?=")


def shell_commands(text: str) -> set[str]:
    """The words in command position of shell text (functions and builtins included)."""
    text, _ = _split_heredocs(text)
    words: set[str] = set()
    text, bodies = _substitutions(text)
    for body in bodies:
        words |= shell_commands(body)
    tokens = _shell_tokens(text)
    at_command, after_wrapper, case_depth, in_array = True, False, 0, False
    for i, tok in enumerate(tokens):
        if in_array:
            in_array = tok != ")"
            continue
        if tok == "case":
            case_depth += 1
        elif tok == "esac":
            case_depth -= 1
            at_command = False
            continue
        if tok == "!" and not at_command:
            continue
        if tok in _SEPARATORS or tok == "in" and case_depth:
            at_command, after_wrapper = True, False
            continue
        if case_depth and i + 1 < len(tokens) and tokens[i + 1] in (")", "|"):
            continue  # a case pattern
        if not at_command:
            continue
        if _ASSIGNMENT.match(tok):
            in_array = tok.endswith("=") and i + 1 < len(tokens) and tokens[i + 1] == "("
            continue  # an assignment before the command (or an array assignment)
        if re.fullmatch(r"\$\{\w+\[@\]\}", tok):
            continue  # an array that may hold a wrapper (sudo) or nothing: the next word runs too
        words.add(tok)
        if tok in _WRAPPERS:
            after_wrapper = True
            continue
        if after_wrapper and (tok.startswith("-") or tok.isdigit()):
            words.discard(tok)
            continue  # the wrapper's options (nice -n 5)
        at_command = after_wrapper = False
    return words


def makefile_commands() -> set[str]:
    """Commands of the Makefile's recipes, with its `NAME := value` variables expanded."""
    lines = (TOP / "Makefile").read_text().splitlines()
    variables = {"TOP": str(TOP)}
    for line in lines:
        m = re.match(r"^([A-Z_]+)\s*:?=\s*(.*)$", line)
        if m and m.group(1) != "TOP":
            variables[m.group(1)] = m.group(2)

    def expand(text: str) -> str:
        for _ in range(5):
            text = re.sub(r"\$\(([A-Z_]+)\)", lambda m: variables.get(m.group(1), m.group(0)), text)
        return text

    words: set[str] = set()
    for line in lines:
        if line.startswith("\t"):
            words |= shell_commands(expand(line.strip().lstrip("@-")))
    return words


def _python_call_commands(tree: ast.AST) -> set[str]:
    """First words of the argument lists given to subprocess (and os.exec*): literal lists, or
    names bound to a literal list in the same file."""
    lists: dict[str, list[ast.expr]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and isinstance(node.value, (ast.List, ast.Tuple)):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    lists.setdefault(target.id, []).append(node.value)
    words = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call) or not node.args:
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
        owner = getattr(func.value, "id", "") if isinstance(func, ast.Attribute) else ""
        if owner not in ("subprocess", "os") or name not in ("run", "Popen", "call", "check_call",
                                                             "check_output", "execvp", "execv"):
            continue
        first = node.args[0]
        candidates = lists.get(first.id, []) if isinstance(first, ast.Name) else [first]
        for arg in candidates:
            if isinstance(arg, (ast.List, ast.Tuple)) and arg.elts:
                arg = arg.elts[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                words.add(arg.value.split()[0])
    return words


def _imports(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def launch_files() -> list[Path]:
    return sorted((TOP / "launch").glob("*.launch")) + sorted((TOP / "tests" / "rostest").glob("*.test"))


def launch_nodes() -> set[tuple[str, str]]:
    """(pkg, type) of every <node> and <test> of the launch and rostest files, conditional ones included."""
    found = set()
    for path in launch_files():
        for element in ET.parse(path).iter():
            if element.tag in ("node", "test"):
                found.add((element.get("pkg"), element.get("type")))
    return found


def repo_commands() -> dict[str, set[str]]:
    """Command word -> the files that call it."""
    calls: dict[str, set[str]] = {}

    def add(words, where):
        for w in words:
            calls.setdefault(w, set()).add(str(where.relative_to(TOP)))

    for path in _shell_files():
        add(shell_commands(path.read_text()), path)
    add(makefile_commands(), TOP / "Makefile")
    for path in _python_files():
        add(_python_call_commands(ast.parse(path.read_text())), path)
    for path in (TOP / "launch").glob("*.launch"):
        add({"roslaunch"}, path)
    for path in (TOP / "tests" / "rostest").glob("*.test"):
        add({"rostest"}, path)
    return calls


def repo_imports() -> dict[str, set[str]]:
    """Top-level module name -> the files importing it (modules next to the importer excluded)."""
    found: dict[str, set[str]] = {}
    sources = [(p, p.read_text()) for p in _python_files()]
    for path in _shell_files():
        sources += [(path, body) for body in _split_heredocs(path.read_text())[1]]
    for path, text in sources:
        for name in _imports(ast.parse(text)):
            if (path.parent / f"{name}.py").exists() or (path.parent / name / "__init__.py").exists():
                continue  # a module next to its importer
            if f'"{name}.py"' in text:
                continue  # a module the file writes itself (a test's stand-in)
            found.setdefault(name, set()).add(str(path.relative_to(TOP)))
    return found


# --------------------------------------------------------------------------- resolution


@lru_cache(maxsize=1)
def shell_builtins() -> frozenset[str]:
    out = subprocess.run(["/bin/bash", "-c", "compgen -b; compgen -k"], capture_output=True, text=True).stdout
    return frozenset(out.split())


def shell_functions() -> set[str]:
    names = set()
    for path in _shell_files():
        names.update(re.findall(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*\(\)", path.read_text(), re.M))
    return names


def resolve_command(word: str) -> str | None:
    """The file a command word runs on a fresh machine after setup, or None."""
    if "/" in word:
        candidate = Path(word.replace("$top", str(TOP)).replace("$(TOP)", str(TOP)))
        candidate = candidate if candidate.is_absolute() else TOP / candidate
        return str(candidate) if candidate.exists() else None
    for directory in (str(VENV / "bin"), *SYSTEM_PATH):
        candidate = Path(directory) / word
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    return None


def provided_by_setup(path: str) -> str | None:
    """'repository' or 'venv' when a file comes from the checkout or the project venv."""
    real = os.path.realpath(path)
    if path.startswith(str(VENV)) and not real.startswith(str(VENV)):
        return None  # a venv link to a system file (.venv/bin/python3): dpkg decides
    if real.startswith(str(VENV)) or path.startswith(str(VENV) + "/lib"):
        return "venv"
    if real.startswith(str(TOP)):
        return "repository"
    return None


_RESOLVE_MODULES = r"""
import importlib.util, json, sys
out = {}
for name in sys.argv[1:]:
    try:
        spec = importlib.util.find_spec(name)
    except Exception as err:
        out[name] = "error: " + str(err); continue
    if spec is None:
        out[name] = None
    elif spec.origin and spec.origin not in ("built-in", "frozen"):
        out[name] = spec.origin
    elif spec.submodule_search_locations:
        out[name] = list(spec.submodule_search_locations)[0]
    else:
        out[name] = sys.executable
print(json.dumps(out))
"""


def resolve_modules(names: list[str]) -> dict[str, str | None]:
    """Where the venv's Python (with the devel space on its path, as env.sh sets) finds each module."""
    env = dict(os.environ)
    devel_python = DEVEL / "lib" / "python3" / "dist-packages"
    env["PYTHONPATH"] = os.pathsep.join([str(devel_python), "/usr/lib/python3/dist-packages"])
    env.pop("PYTHONHOME", None)
    done = subprocess.run([str(VENV / "bin" / "python"), "-c", _RESOLVE_MODULES, *names], env=env,
                          capture_output=True, text=True, check=True, cwd="/")
    found = json.loads(done.stdout)
    for name, where in found.items():
        if where == sys.executable or (where and where.endswith("/bin/python")):
            found[name] = os.path.realpath(where)
    return found


def requirement_distributions() -> set[str]:
    """Distributions pinned in requirements.txt and everything they require (installed metadata)."""
    from importlib import metadata

    def norm(name: str) -> str:
        return re.sub(r"[-_.]+", "-", name).lower()

    def requires(name: str) -> list[str]:
        try:
            found = metadata.distribution(name).requires or []
        except metadata.PackageNotFoundError:
            return []
        return [norm(re.split(r"[\s;<>=!~\[(]", req, maxsplit=1)[0]) for req in found if "extra ==" not in req]

    pinned = [norm(line.split("==")[0]) for line in (TOP / "requirements.txt").read_text().splitlines()
              if line.strip() and not line.startswith("#")]
    return closure(pinned, requires)


# --------------------------------------------------------------------------- the tests


def test_shell_parser_finds_commands_in_pipelines_substitutions_and_wrappers():
    text = 'x=$(cat a | sha256sum)\nnice -n 5 rosrun p t && { foo=1 bar "$x"; }\ncase $1 in -h) sed -n 1p;; esac\n'
    assert shell_commands(text) >= {"cat", "sha256sum", "rosrun", "bar", "sed"}
    assert not shell_commands(text) & {"-n", "5", "foo=1", "x", "-h"}


def test_dependency_closure_ignores_alternatives_and_keeps_hard_dependencies():
    assert _dependency_names("libc6 (>= 2.34), python3:any, a | b, pre-dep") == ["libc6", "python3", "pre-dep"]


def test_every_command_the_repository_calls_is_installed_by_setup():
    certain = certain_packages()
    skip = shell_builtins() | shell_functions()
    problems = []
    calls = repo_commands()
    prefetch_owners(p for p in map(resolve_command, calls) if p and not provided_by_setup(p))
    for word, where in sorted(calls.items()):
        if word in skip or word.startswith(("$", "\"$")) or "$" in word and "/" not in word:
            continue
        path = resolve_command(word)
        if path is None:
            problems.append(f"{word} (called in {', '.join(sorted(where))}): not found in the venv or Debian's "
                            "directories")
            continue
        if provided_by_setup(path):
            continue
        owners = dpkg_owners(path)
        if not owners & certain:
            problems.append(f"{word} -> {path} (called in {', '.join(sorted(where))}): owned by "
                            f"{', '.join(sorted(owners)) or 'no package'}, which scripts/setup.sh does not install")
    assert not problems, "\n".join(problems)


def test_every_node_of_the_launch_and_rostest_files_is_installed_by_setup():
    env = dict(os.environ)
    certain = certain_packages()
    problems = []
    workspace_packages = {p.parent.name for p in SRC.glob("*/package.xml")}
    for pkg, node_type in sorted(launch_nodes()):
        if pkg in workspace_packages:
            continue  # built by setup's catkin_make (the rostests fail if a node is missing)
        done = subprocess.run(["catkin_find", "--libexec", pkg], env=env, capture_output=True, text=True)
        paths = [Path(d) / node_type for d in done.stdout.split() if (Path(d) / node_type).exists()]
        if not paths:
            problems.append(f"{pkg}/{node_type}: no such node installed")
        elif not dpkg_owners(str(paths[0])) & certain:
            problems.append(f"{pkg}/{node_type} ({paths[0]}): its package is not installed by scripts/setup.sh")
    assert not problems, "\n".join(problems)


def test_every_module_the_repository_imports_is_installed_by_setup():
    imports = repo_imports()
    where_found = resolve_modules(sorted(imports))
    certain = certain_packages()
    pinned = requirement_distributions()
    from importlib import metadata

    distributions_of = metadata.packages_distributions()
    prefetch_owners(w for w in where_found.values() if w and not w.startswith("error") and not provided_by_setup(w))
    problems = []
    for name, where in sorted(where_found.items()):
        users = ", ".join(sorted(imports[name]))
        if where is None or where.startswith("error"):
            problems.append(f"{name} (imported by {users}): not importable ({where})")
            continue
        source = provided_by_setup(where)
        if source == "repository":
            continue
        if source == "venv":
            dists = {re.sub(r"[-_.]+", "-", d).lower() for d in distributions_of.get(name, [])}
            if not dists & pinned:
                problems.append(f"{name} (imported by {users}): in the venv, but from "
                                f"{', '.join(sorted(dists)) or 'an unknown distribution'}, which requirements.txt "
                                "does not pin (nor requires through a pinned package)")
            continue
        owners = dpkg_owners(where)
        if not owners & certain:
            problems.append(f"{name} -> {where} (imported by {users}): owned by "
                            f"{', '.join(sorted(owners)) or 'no package'}, which scripts/setup.sh does not install")
    assert not problems, "\n".join(problems)
