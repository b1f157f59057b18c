"""Every test's pytest timeout leaves room for the subprocess timeouts it sets: a slow machine must fail
with the subprocess's own message (its stderr), never with pytest-timeout killing the test first."""

import ast
import tomllib
from pathlib import Path

TESTS = Path(__file__).resolve().parent
MARGIN_S = 30
GLOBAL_S = tomllib.loads((TESTS.parent / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]["timeout"]


def _literal_timeout(call: ast.Call):
    for kw in call.keywords:
        if kw.arg == "timeout" and isinstance(kw.value, ast.Constant) and isinstance(kw.value.value, (int, float)):
            return kw.value.value
    return None


def _helper_defaults(tree: ast.Module) -> dict:
    """Module-level helpers with a `timeout=<number>` parameter: name -> default."""
    out = {}
    for fn in tree.body:
        if isinstance(fn, ast.FunctionDef):
            args = fn.args.args[len(fn.args.args) - len(fn.args.defaults):] + fn.args.kwonlyargs
            defaults = fn.args.defaults + [d for d in fn.args.kw_defaults if d is not None]
            for a, d in zip(args, defaults):
                if a.arg == "timeout" and isinstance(d, ast.Constant):
                    out[fn.name] = d.value
    return out


def _mark_timeout(fn: ast.FunctionDef):
    for dec in fn.decorator_list:
        if isinstance(dec, ast.Call) and ast.unparse(dec.func).endswith("mark.timeout"):
            return dec.args[0].value
    return None


def budgets():
    for path in sorted(TESTS.glob("test_*.py")):
        tree = ast.parse(path.read_text())
        helpers = _helper_defaults(tree)
        for fn in tree.body:
            if not (isinstance(fn, ast.FunctionDef) and fn.name.startswith("test_")):
                continue
            total = 0
            for node in ast.walk(fn):
                if isinstance(node, ast.Call):
                    t = _literal_timeout(node)
                    name = node.func.id if isinstance(node.func, ast.Name) else None
                    total += t if t is not None else helpers.get(name, 0)
            yield f"{path.name}::{fn.name}", total, _mark_timeout(fn) or GLOBAL_S


def test_each_tests_timeout_covers_its_subprocess_timeouts():
    found = list(budgets())
    assert len(found) > 50
    short = [f"{name}: subprocesses {sub} s, pytest timeout {limit} s" for name, sub, limit in found if limit < sub + MARGIN_S]
    assert not short, "\n".join(short)
