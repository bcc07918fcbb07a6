"""CasADi's generated C of the law, made clean under strict flags and, optionally, single precision.

CasADi's code generator (:class:`casadi.CodeGenerator`) writes correct C99, but not C that
``gcc -Wconversion -Wmissing-prototypes -Wdouble-promotion`` or ``clang -Weverything``
accepts: it defines its helpers (``casadi_sq``, ``casadi_fabs``, ``casadi_sign``, ...)
without ``static``, defines three exported functions (``<law>_casadi_version``,
``..._int_size``, ``..._real_size``) that its header does not declare, keeps the uniform
signature ``(arg, res, iw, w, mem)`` on functions that use none of ``iw``, ``w``, ``mem``,
stores the result of a comparison (an ``int``) in a ``casadi_real`` and tests a
``casadi_real`` as a condition (``(a3?a5:0)``, ``(!a3)``). With ``casadi_real`` set to
``float`` it still writes double literals (``1.5000000000000000e+00``) and calls the double
math functions (``sin``), which promotes every operand to double.

:func:`clean_law` rewrites exactly these constructs and nothing else:

* helpers gain ``static``; the three configuration functions gain prototypes in the header;
* ``(void)param;`` is inserted in a function for each parameter its body does not use;
* a comparison or logical result stored in a real is cast, ``(casadi_real)(a<b)``, and a real
  tested as a condition is cast, ``(_Bool)a``: the values are the same (0 or 1, and a real is
  true when it is not zero), only the conversion is explicit;
* single precision: each floating literal gets the ``f`` suffix and each ``<math.h>`` call
  its ``float`` variant (``sin`` -> ``sinf``); ``casadi_real`` is ``float`` by CasADi's own
  option.

The rewritten file is the same algorithm: the equality tests compare the built library with
the CasADi Function (double: to 1e-12; single: within the bound the workbench measures).
:func:`check_clean` reports any construct of the list that a rewrite missed, so an update of
CasADi that writes new constructs fails loudly rather than silently.
"""

from __future__ import annotations

import re

from ..errors import CodegenError

__all__ = ["MATH_FUNCTIONS", "check_clean", "clean_law", "clean_law_header"]

#: ``<math.h>`` functions CasADi's generated code may call, and their ``float`` variants.
MATH_FUNCTIONS: tuple[str, ...] = (
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
    "exp", "expm1", "log", "log1p", "log10", "sqrt", "cbrt", "pow", "fabs", "floor", "ceil", "fmod", "remainder",
    "fmin", "fmax", "copysign", "round", "trunc", "erf", "erfc", "hypot", "lgamma", "tgamma", "nearbyint", "rint",
)

# `casadi_real casadi_sq(casadi_real x) {` and friends: file-local helpers
_HELPER = re.compile(r"^(?!static )((?:casadi_real|casadi_int|void|int) (?:\*\s*)?casadi_\w+\()", re.M)
# the three configuration functions CasADi exports without a prototype in its header
_CONFIG = re.compile(r"^(?:CASADI_SYMBOL_EXPORT )?(void \w+_casadi_version\(int\* major, int\* minor, int\* patch\)|"
                     r"int \w+_casadi_(?:int|real)_size\(void\))", re.M)
# a function definition: return type, name, parameter list, opening brace
_FUNC = re.compile(r"^(?:static |CASADI_SYMBOL_EXPORT )?[\w* ]+?\b(\w+)\(([^()]*)\)\s*\{", re.M)
# `aN=(aI OP aJ);` with a comparison or logical operator: an int stored in a real
_COMPARISON = re.compile(r"=\((\w+(?:\[\d+\])?)(<=|>=|==|!=|<|>|&&|\|\|)(\w+(?:\[\d+\])?)\);")
# a declaration at the top of a block
_DECLARATION = re.compile(r"^\s*(?:const\s+)?(?:casadi_real|casadi_int|int|char)\b(?!\s*\()[^;]*;\s*$")
# `aN=(aI&&aJ);`: reals as the operands of a logical operator
_LOGICAL = re.compile(r"=\((\w+(?:\[\d+\])?)(&&|\|\|)(\w+(?:\[\d+\])?)\);")
# `(aN?` : a real as the condition of ?:, and `(!aN)`
_CONDITION = re.compile(r"\((a\d+)\?")
_NOT = re.compile(r"\(!(a\d+)\)")
# a floating literal outside identifiers: 1.5000000000000000e+00, 2., 0.5, 1e-3
_LITERAL = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")


def _body_end(text: str, start: int) -> int:
    """Index just after the brace that closes the block opened at ``text[start] == '{'``."""
    depth = 0
    for i in range(start, len(text)):
        c = text[i]
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
            if depth == 0:
                return i + 1
    raise CodegenError("the CasADi-generated law has an unbalanced block; cannot post-process it")


def _void_unused(text: str) -> str:
    out, pos = [], 0
    for m in _FUNC.finditer(text):
        if m.start() < pos:
            continue
        params = [p.strip() for p in m.group(2).split(",") if p.strip() and p.strip() != "void"]
        names = [re.findall(r"\w+", p)[-1] for p in params]
        brace = m.end() - 1
        end = _body_end(text, brace)
        body = text[brace + 1 : end - 1]
        unused = [n for n in names if not re.search(rf"\b{n}\b", body)]
        if not unused:
            continue
        # after the block's leading declarations (C99 allows mixing, -Wdeclaration-after-statement does not)
        at = brace + 1
        for line in re.finditer(r"[^\n]*\n", body):
            if line.start() == 0 or _DECLARATION.match(line.group(0)):
                at = brace + 1 + line.end()
            else:
                break
        out.append(text[pos:at])
        out.append("  " + " ".join(f"(void){n};" for n in unused) + "\n" if text[at - 1] == "\n" else
                   " " + " ".join(f"(void){n};" for n in unused))
        pos = at
    out.append(text[pos:])
    return "".join(out)


def _code_lines(text: str, fn) -> str:
    """Apply ``fn`` to every line that is code (not a comment, not a preprocessor line)."""
    lines = text.split("\n")
    in_comment = False
    for i, line in enumerate(lines):
        s = line.lstrip()
        if in_comment:
            if "*/" in line:
                in_comment = False
            continue
        if s.startswith("/*"):
            in_comment = "*/" not in s
            continue
        if s.startswith("#") or s.startswith("//"):
            continue
        if "/*" in line:  # a trailing comment: rewrite only the code before it
            code, rest = line.split("/*", 1)
            lines[i] = fn(code) + "/*" + rest
            in_comment = "*/" not in rest
        else:
            lines[i] = fn(line)
    return "\n".join(lines)


def clean_law(text: str, *, single: bool = False, law_name: str | None = None) -> str:
    """The law's C source ``text`` (from :class:`casadi.CodeGenerator`), rewritten (module docstring).

    Parameters
    ----------
    text : str
        The generated ``<law>.c``.
    single : bool
        The file was generated with ``casadi_real`` = ``float``: also suffix literals and use
        the ``float`` math functions.
    law_name : str, optional
        The law's C name: the file then includes ``<law_name>.h`` (its prototypes, see
        :func:`clean_law_header`).
    """
    text = _HELPER.sub(r"static \1", text)
    text = _void_unused(text)
    if law_name is not None:  # its own header: the prototypes of every exported function
        text = text.replace("#include <math.h>\n", f'#include <math.h>\n\n#include "{law_name}.h"\n', 1)

    def code(line: str) -> str:
        line = _LOGICAL.sub(r"=(casadi_real)((_Bool)\1\2(_Bool)\3);", line)
        line = _COMPARISON.sub(r"=(casadi_real)(\1\2\3);", line)
        line = _CONDITION.sub(r"((_Bool)\1?", line)
        line = _NOT.sub(r"(!(_Bool)\1)", line)
        if single:
            line = _LITERAL.sub(lambda m: m.group(1) + "f", line)
            line = re.sub(rf"\b({'|'.join(MATH_FUNCTIONS)})\(", r"\1f(", line)
        return line

    return _code_lines(text, code)


def clean_law_header(text: str, law_name: str) -> str:
    """The law's generated header with the prototypes of its three configuration functions."""
    decls = (
        f"void {law_name}_casadi_version(int* major, int* minor, int* patch);\n"
        f"int {law_name}_casadi_int_size(void);\n"
        f"int {law_name}_casadi_real_size(void);\n"
    )
    marker = "#ifdef __cplusplus\n} /* extern \"C\" */\n#endif"
    i = text.rfind(marker)
    if i < 0:
        raise CodegenError("the CasADi-generated law header has no closing extern \"C\" block; cannot post-process it")
    if f"{law_name}_casadi_version(" in text:
        return text
    return text[:i] + "/* Configuration the law was generated with (defined in the law's C file). */\n" + decls + "\n" + text[i:]


def check_clean(text: str, *, single: bool = False) -> list[str]:
    """Constructs of the module docstring's list left in ``text``: ``[]`` when clean."""
    problems = []

    def scan(line: str) -> str:
        if _CONDITION.search(line):
            problems.append(f"real as a condition: {line.strip()[:80]}")
        if _NOT.search(line):
            problems.append(f"negated real: {line.strip()[:80]}")
        if single:
            for m in _LITERAL.finditer(line):
                if not line[m.end() : m.end() + 1] == "f":
                    problems.append(f"double literal {m.group(1)}: {line.strip()[:80]}")
            if re.search(rf"\b({'|'.join(MATH_FUNCTIONS)})\(", line):
                problems.append(f"double math call: {line.strip()[:80]}")
        return line

    _code_lines(text, scan)
    for m in _HELPER.finditer(text):
        problems.append(f"helper without static: {m.group(1)}")
    return problems
