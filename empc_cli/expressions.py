"""Safe evaluation of the numeric expressions allowed in problem files.

A problem file may write a number as a string such as ``"1 - K2*Ts"`` or
``"-pi/2"``. :func:`evaluate` parses it with :mod:`ast` and walks the tree
itself; it never calls :func:`eval`. Allowed:

* numeric literals (``3``, ``0.5``, ``1e-3``; not booleans, not complex),
* ``+ - * / **``, unary ``+``/``-`` and parentheses,
* names present in the ``names`` mapping (the loader passes ``pi``, ``e``,
  ``inf``, ``N`` and the user's ``constants``).

Everything is computed in floating point, so ``9**9**9`` overflows (an error)
instead of building a huge integer. Anything else (calls, attributes,
subscripts, comparisons, strings, lambdas ...) is rejected with
:class:`ExpressionError`, whose message is one line and says why.
"""

from __future__ import annotations

import ast
import difflib
import math
import operator

MAX_EXPRESSION_LENGTH = 1000

_BINOPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}
_OP_SYMBOL = {
    ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
    ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>", ast.Not: "not", ast.Invert: "~",
}

#: Names every expression may use (the loader adds ``N`` and user constants).
BUILTIN_NAMES = {"pi": math.pi, "e": math.e, "inf": math.inf}


class ExpressionError(ValueError):
    """An expression is malformed, uses something not allowed, or fails to evaluate."""


def evaluate(text: str, names: dict) -> float:
    """Evaluate ``text`` to a float using only ``names`` as variables.

    Raises
    ------
    ExpressionError
        with a one-line reason (``unknown name 'K3'; did you mean 'K2'?``,
        ``'import' is not allowed``, ``division by zero`` ...).
    """
    if not isinstance(text, str):
        raise ExpressionError("not a string")
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_EXPRESSION_LENGTH} characters")
    src = text.strip()
    if not src:
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"invalid expression ({exc.msg})") from None
    except (ValueError, RecursionError, MemoryError, OverflowError):
        raise ExpressionError("invalid expression") from None
    try:
        value = _eval(tree.body, names)
    except ExpressionError:
        raise
    except ZeroDivisionError:
        raise ExpressionError("division by zero") from None
    except OverflowError:
        raise ExpressionError("numeric overflow") from None
    except RecursionError:
        raise ExpressionError("expression nested too deeply") from None
    except (ValueError, TypeError, ArithmeticError) as exc:
        raise ExpressionError(f"cannot evaluate ({exc})") from None
    if isinstance(value, complex):
        raise ExpressionError("the result is not a real number")
    return float(value)


def _eval(node: ast.AST, names: dict) -> float:
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ExpressionError(f"literal {v!r} is not allowed (only numbers)")
        return float(v)
    if isinstance(node, ast.Name):
        if node.id in names:
            return float(names[node.id])
        msg = f"unknown name {node.id!r}"
        close = difflib.get_close_matches(node.id, [str(k) for k in names], n=1)
        if close:
            msg += f"; did you mean {close[0]!r}?"
        else:
            msg += f" (known: {', '.join(sorted(str(k) for k in names))})"
        raise ExpressionError(msg)
    if isinstance(node, ast.BinOp):
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise ExpressionError(f"operator {_OP_SYMBOL.get(type(node.op), type(node.op).__name__)!r} is not allowed")
        left = _eval(node.left, names)
        right = _eval(node.right, names)
        result = op(left, right)
        if isinstance(result, complex):
            raise ExpressionError("the result is not a real number")
        return result
    if isinstance(node, ast.UnaryOp):
        op = _UNARY.get(type(node.op))
        if op is None:
            raise ExpressionError(f"operator {_OP_SYMBOL.get(type(node.op), type(node.op).__name__)!r} is not allowed")
        return op(_eval(node.operand, names))
    what = {
        ast.Call: "function calls", ast.Attribute: "attribute access", ast.Subscript: "indexing",
        ast.Compare: "comparisons", ast.BoolOp: "'and'/'or'", ast.Lambda: "lambda",
        ast.IfExp: "'if' expressions",
    }.get(type(node), type(node).__name__)
    raise ExpressionError(f"{what} not allowed (only numbers, + - * / **, parentheses and names)")
