"""The kernel borrows only arrays its caller owns.

``kernel._borrow`` makes a view that owns nothing. numba frees a variable after its last
use, so a view of an array the function made itself points into freed memory as soon as
nothing else uses the array: the next allocation is given that memory, and writes through
the view corrupt it (once the lockstep loop's scratch room, and malloc aborted the process
now and then). These tests show the hazard with numba itself and check the kernel's source:
every ``_borrow(name)`` must name a parameter of its function, or an element unpacked
from one.
"""

from __future__ import annotations

import ast
import inspect

import numpy as np
from numba import njit

from ma2k_bus.search import kernel


@njit
def _borrow_own_array_then_allocate():  # the hazard the kernel avoids
    own = np.empty(60, dtype=np.int64)
    view = kernel._borrow(own)  # own's last use: numba frees it here
    other = np.zeros(60, dtype=np.int64)  # the next allocation of that size
    view[0] = 12345
    return other[0]


def test_a_view_of_a_functions_own_array_outlives_it() -> None:
    assert _borrow_own_array_then_allocate() == 12345  # the write landed in another array


def _caller_owned(fn: ast.FunctionDef) -> set[str]:
    """The function's parameters and the names unpacked from them (``a, b = param``)."""
    owned = {a.arg for a in fn.args.args}
    for node in ast.walk(fn):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in owned
                and all(isinstance(t, ast.Tuple) for t in node.targets)):
            owned |= {e.id for t in node.targets for e in t.elts if isinstance(e, ast.Name)}
    return owned


def _borrows(fn: ast.FunctionDef) -> list[ast.expr]:
    return [node.args[0] for node in ast.walk(fn) if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name) and node.func.id == "_borrow"]


def test_every_borrow_in_the_kernel_is_of_an_array_its_caller_owns() -> None:
    tree = ast.parse(inspect.getsource(kernel))
    functions = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name != "_borrow"]
    checked, wrong = 0, []
    for fn in functions:
        owned = _caller_owned(fn)
        for arg in _borrows(fn):
            checked += 1
            if not (isinstance(arg, ast.Name) and arg.id in owned):
                wrong.append(f"{fn.name}: _borrow({ast.unparse(arg)})")
    assert checked > 20  # the loops' borrows were found
    assert wrong == []


def test_the_check_finds_a_borrow_of_an_own_array() -> None:
    bad = ast.parse("def f(t):\n    a, b = t\n    w = np.empty(3)\n    x = _borrow(a)\n    y = _borrow(w)\n")
    fn = bad.body[0]
    assert isinstance(fn, ast.FunctionDef)
    owned = _caller_owned(fn)
    assert [ast.unparse(a) for a in _borrows(fn) if not (isinstance(a, ast.Name) and a.id in owned)] == ["w"]
