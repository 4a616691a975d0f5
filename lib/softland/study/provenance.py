"""Provenance: which code and values a stored result was computed by (one policy).

Three stores hold computed results: the design cache (``design.json``'s ``input_hash``),
the notebooks' input-hash cache (:mod:`softland.study.cache`) and the atlas rows
(:mod:`softland.study.atlas.runner`). All three key a result by the values it was computed
from and by :func:`code_version` of the modules that compute it, so that

- an edit that changes what runs (a statement, a constant such as the atlas's
  ``HORIZON_S``, a ledger number, a tolerance, an error message that ends up in a row)
  changes the version, and
- an edit that changes only prose (a docstring, a comment, the formatting, a dimension's
  ``why``, a ledger entry's ``reason``) does not.

The code of a module is its abstract syntax tree (comments and layout are not in it)
with docstrings removed and with its *prose arguments* removed: an argument passed to a
parameter named in :data:`PROSE` (by keyword, or by position to a function or dataclass
of the same module whose parameter or field of that name fixes the position), and a
module-level string constant that is read only inside such arguments (the ledger's
shared ``_FEASIBLE`` sentence). Prose never feeds a computation: the tests check that the
version survives a reworded reason and changes with a constant.

The modules of a version are given ones and every ``softland`` module they import,
directly or not (:func:`code_files`). The package ``__init__`` files only re-export: they
are not part of a version, but a name imported from a package (``from softland.mpc import
QuantizedMPC``) is followed to the module its ``__init__`` takes it from. The modules
that key results (:data:`KEYING`) are not followed.
``softland.__version__`` is recorded beside a result, not hashed: a release bump alone
does not recompute anything.

The tree is compared through :func:`ast.dump`, whose form belongs to the Python minor
version: the versions here are those of the project's Python, 3.11 (every nox session's).
On another Python every store sees other versions: the design is recomputed and the
atlas rows stand as rows of another version, within the tolerances of
:mod:`softland.study.atlas.agreement`.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import hashlib
import inspect
from pathlib import Path

import numpy as np

import softland

#: Parameter and field names whose arguments are prose (reasons and explanations).
PROSE = frozenset({"why", "reason"})

_PACKAGE = Path(softland.__file__).resolve().parent

#: Never part of a version: the modules that key and store results (this one and the
#: input-hash cache) compute none; an edit to them changes no result.
KEYING = ("softland.study.provenance", "softland.study.cache")


def module_file(module: str) -> Path | None:
    """The source file of a ``softland`` module (None for a non-softland or missing one)."""
    if module != "softland" and not module.startswith("softland."):
        return None
    parts = module.split(".")[1:]
    path = _PACKAGE.joinpath(*parts)
    if path.with_suffix(".py").is_file():
        return path.with_suffix(".py")
    return None  # a package (its __init__ only re-exports) or a name, not a module


def _imports(path: Path) -> tuple[str, ...]:
    """Absolute and relative imports anywhere in the file (candidates: modules or names)."""
    return _imports_of(path, path.stat().st_mtime_ns)


def _base(node: ast.ImportFrom, package: str) -> str:
    """The absolute module a ``from ... import`` in ``package`` imports from."""
    base = node.module or ""
    if node.level:
        anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
        base = f"{anchor}.{base}" if base else anchor
    return base


def _package_of(path: Path) -> str:
    return ".".join(["softland", *path.relative_to(_PACKAGE).parent.parts])


@functools.cache
def _imports_of(path: Path, mtime_ns: int) -> tuple[str, ...]:
    del mtime_ns  # part of the cache key only: an edited file is parsed again
    tree = ast.parse(path.read_text(), filename=str(path))
    package = _package_of(path)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = _base(node, package)
            out += [base] + [f"{base}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names]
    return tuple(out)


def _reexport(name: str) -> tuple[str, ...]:
    """For a name imported from a softland package (``softland.mpc.Tuning``), the module
    its ``__init__`` imports it from and that module's name (``softland.mpc.tuning``,
    ``softland.mpc.tuning.Tuning``); () for anything else."""
    package, _, attr = name.rpartition(".")
    if package != "softland" and not package.startswith("softland."):
        return ()
    init = _PACKAGE.joinpath(*package.split(".")[1:], "__init__.py")
    if not init.is_file():
        return ()
    return _reexports_of(init, init.stat().st_mtime_ns).get(attr, ())


@functools.cache
def _reexports_of(init: Path, mtime_ns: int) -> dict[str, tuple[str, ...]]:
    del mtime_ns  # part of the cache key only: an edited file is parsed again
    tree = ast.parse(init.read_text(), filename=str(init))
    package = _package_of(init)
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = _base(node, package)
            out |= {a.asname or a.name: (base, f"{base}.{a.name}") for a in node.names}
    return out


def code_files(modules: tuple[str, ...] | list[str],
               exclude: tuple[str, ...] | list[str] = ()) -> list[Path]:
    """Source files of ``modules`` and of every softland module they import (transitively),
    but the modules in ``exclude`` (not followed either)."""
    for name, names in (("modules", modules), ("exclude", exclude)):
        if isinstance(names, str):  # list("softland.mpc") would be its letters
            raise TypeError(f"{name}: a sequence of module names, not the string {names!r}")
    todo, seen = list(modules), {}
    while todo:
        module = todo.pop()
        if module in seen or module in exclude or module in KEYING:
            continue
        path = module_file(module)
        seen[module] = path
        # A module's imports; for a name of a package, the module it is re-exported from.
        todo += _imports(path) if path is not None else _reexport(module)
    files = sorted({p for p in seen.values() if p is not None})
    missing = [m for m in modules if seen.get(m) is None]
    if missing:
        raise ValueError(f"modules: {missing} name no softland source file")
    return files


def _prose_positions(tree: ast.Module) -> dict[str, set[int]]:
    """For each function or dataclass of the module with a prose parameter or field: the
    positions at which a call passes it."""
    out: dict[str, set[int]] = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            names = [a.arg for a in node.args.posonlyargs + node.args.args]
        elif isinstance(node, ast.ClassDef):
            names = [s.target.id for s in node.body
                     if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)]
        else:
            continue
        pos = {i for i, n in enumerate(names) if n in PROSE}
        if pos:
            out[node.name] = pos
    return out


def _is_text(node: ast.AST) -> bool:
    """A string constant, or a concatenation or parenthesized join of them."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, str)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _is_text(node.left) and _is_text(node.right)
    return False


class _StripProse(ast.NodeTransformer):
    def __init__(self, positions: dict[str, set[int]]):
        self.positions = positions
        self.prose_names: set[str] = set()

    def visit_Call(self, node: ast.Call) -> ast.AST:
        self.generic_visit(node)
        callee = node.func.id if isinstance(node.func, ast.Name) else None
        pos = self.positions.get(callee, set())
        dropped = [a for i, a in enumerate(node.args) if i in pos]
        dropped += [k.value for k in node.keywords if k.arg in PROSE]
        for d in dropped:
            self.prose_names |= {n.id for n in ast.walk(d) if isinstance(n, ast.Name)}
        node.args = [ast.Constant("<prose>") if i in pos else a for i, a in
                     enumerate(node.args)]
        node.keywords = [ast.keyword(k.arg, ast.Constant("<prose>")) if k.arg in PROSE else k
                         for k in node.keywords]
        return node


def _strip_docstrings(tree: ast.AST) -> None:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value,
                                                                     ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]


def normalized(source: str) -> str:
    """The code of a module's source, without its prose (see the module docstring).

    >>> normalized('x = 1  # one') == normalized('"A module."\\nx = 1')
    True
    >>> normalized('f(1, why="a")') == normalized('f(1, why="b")')
    True
    >>> normalized('x = 1') == normalized('x = 2')
    False
    """
    tree = ast.parse(source)
    _strip_docstrings(tree)
    stripper = _StripProse(_prose_positions(tree))
    tree = stripper.visit(tree)
    # A module-level text constant read only inside prose arguments is prose too.
    loads: dict[str, int] = {}
    for n in ast.walk(tree):
        if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load):
            loads[n.id] = loads.get(n.id, 0) + 1
    tree.body = [s for s in tree.body if not (
        isinstance(s, ast.Assign) and len(s.targets) == 1 and isinstance(s.targets[0], ast.Name)
        and s.targets[0].id in stripper.prose_names and not loads.get(s.targets[0].id)
        and _is_text(s.value))]
    return ast.dump(tree, annotate_fields=False)


@functools.cache
def _file_digest(path: Path, mtime_ns: int) -> str:
    del mtime_ns  # part of the cache key only: an edited file is read again
    return hashlib.sha256(normalized(path.read_text()).encode()).hexdigest()


def file_digest(path: Path) -> str:
    """sha256 of :func:`normalized` source of one file."""
    return _file_digest(Path(path), Path(path).stat().st_mtime_ns)


def code_version(modules: tuple[str, ...] | list[str],
                 exclude: tuple[str, ...] | list[str] = (), values=None) -> str:
    """The version of the code that ``modules`` run (16 hex digits): a hash over
    :func:`code_files` (without ``exclude``), each by its path in the package and
    :func:`file_digest`, and over ``values`` by :func:`digest` (what the code reads from an
    excluded module, hashed as values)."""
    h = hashlib.sha256()
    for path in code_files(modules, exclude):
        h.update(str(path.relative_to(_PACKAGE)).encode() + b"\0")
        h.update(file_digest(path).encode() + b"\0")
    h.update(digest(values).encode())
    return h.hexdigest()[:16]


def _feed(h, obj) -> None:
    """Write a stable, type-tagged serialization of ``obj`` into the hash ``h``."""
    if obj is None or isinstance(obj, (bool, str)):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, (int, np.integer)):
        h.update(f"int:{int(obj)};".encode())
    elif isinstance(obj, (float, np.floating)):
        h.update(f"float:{float(obj).hex()};".encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        if a.dtype == object:
            raise TypeError("object arrays have no stable serialization")
        h.update(f"ndarray:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        h.update(f"dataclass:{cls.__module__}.{cls.__qualname__}(".encode())
        for f in dataclasses.fields(obj):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(obj, f.name))
        h.update(b");")
    elif isinstance(obj, (list, tuple)):
        h.update(f"{type(obj).__name__}[{len(obj)}](".encode())
        for item in obj:
            _feed(h, item)
        h.update(b");")
    elif isinstance(obj, dict):
        items = sorted(((digest(k), k, v) for k, v in obj.items()), key=lambda t: t[0])
        h.update(f"dict[{len(obj)}](".encode())
        for _, k, v in items:
            _feed(h, k)
            _feed(h, v)
        h.update(b");")
    elif inspect.isfunction(obj) or inspect.isclass(obj) or inspect.isbuiltin(obj):
        h.update(f"callable:{obj.__module__}.{obj.__qualname__};".encode())
    else:
        raise TypeError(f"cannot key an argument of type {type(obj).__qualname__}: "
                        "pass arrays, numbers, strings, dataclasses or containers of them")


def digest(obj) -> str:
    """sha256 hex digest of a value: numbers exactly (floats by their hex form), arrays by
    dtype, shape and bytes, dataclasses by class and fields, containers item by item,
    functions by module and qualified name; any other type raises TypeError rather than
    being keyed by a guess."""
    h = hashlib.sha256()
    _feed(h, obj)
    return h.hexdigest()


def function_version(fn) -> str:
    """The code version of a function: :func:`code_version` of its module if it is
    softland's, else the digest of its own module's code (a user's module: its softland
    imports are not followed)."""
    module = getattr(fn, "__module__", None)
    if module_file(module or "") is not None:
        return code_version([module])
    mod = inspect.getmodule(fn)
    try:
        source = inspect.getsource(mod)
    except (TypeError, OSError) as err:  # a builtin or a function typed into a REPL
        raise ValueError(f"fn: {fn!r} has no source to version") from err
    return hashlib.sha256(normalized(source).encode()).hexdigest()[:16]
