"""Code metrics of a checkout: the longest function, the widest compiled (numba) kernel
signature and the largest module of the package.

Usage: ``python tools/code_metrics.py [TREE]`` (default: this checkout).  Issue #8 asks
for these before and after a redesign; compare with a ref through ``git worktree add``.
"""
import ast
import os
import sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
pkg = os.path.join(root, "castor_tsypkin")
longest = (0, "")
widest = (0, "")
largest = (0, "")
for d, _, fs in os.walk(pkg):
    for f in fs:
        if not f.endswith(".py"):
            continue
        p = os.path.join(d, f)
        with open(p) as fh:
            src = fh.read()
        rel = os.path.relpath(p, root)
        n = src.count("\n")
        if n > largest[0]:
            largest = (n, rel)
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                ln = node.end_lineno - node.lineno + 1
                if ln > longest[0]:
                    longest = (ln, f"{rel}:{node.name}")
                decs = [ast.unparse(x) for x in node.decorator_list]
                if any("jit" in x or "njit" in x for x in decs):
                    a = node.args
                    na = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs)
                    if na > widest[0]:
                        widest = (na, f"{rel}:{node.name}")
print(f"longest function: {longest[0]} lines ({longest[1]})")
print(f"widest compiled kernel: {widest[0]} arguments ({widest[1]})")
print(f"largest module: {largest[0]} lines ({largest[1]})")
