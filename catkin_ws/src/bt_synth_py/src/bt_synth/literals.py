"""Port literals read exactly as BehaviorTree.CPP 4.8's `convertFromString` reads them.

A tree file is meant to run the same in the engine and in BT.CPP, so a
literal must mean the same number in both, or be refused by both. BT.CPP's
conversions are not Python's, and the differences are easy to miss:

- integers (`int`, `unsigned`) use `std::from_chars` in base 10: an
  optional `-`, then digits, and whatever follows the digits is ignored.
  `"2_0"`, `"2.0"` and `"2abc"` read as 2, `"1e1"` as 1, `"0x10"` as 0;
  `" 2"`, `"+2"` and `""` are refused, and so is a value outside the C++
  type (`int`: 32-bit signed; `unsigned`: 32-bit unsigned, so `"-1"` is
  refused);
- doubles use `std::stod` (the C library's `strtod` in the "C" locale):
  leading blanks and a `+` are accepted, so are exponents and hexadecimal
  (`"0x10"` is 16), trailing text is ignored (`"2.5m"` is 2.5), and a value
  that overflows or underflows is refused. `strtod` is called through
  ctypes so every corner (hex floats, `infinity`, denormals) is the C
  library's own;
- bools accept exactly `0`, `1`, `true`, `TRUE`, `True`, `false`, `FALSE`,
  `False` — no blanks, no other casing;
- strings are taken verbatim, blanks included.

One deliberate difference: BT.CPP reads `inf` and `nan` as doubles; the
engine refuses them (with a message saying so), because no port of the
mission models has a meaning for them and a NaN would poison every
comparison silently.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math
import re

INT_BOUNDS = {"int": (-(1 << 31), (1 << 31) - 1), "unsigned": (0, (1 << 32) - 1)}
_LONG_MIN, _LONG_MAX = -(1 << 63), (1 << 63) - 1
_FROM_CHARS = re.compile(r"-?[0-9]+")
_BOOLS = {"0": False, "1": True, "true": True, "TRUE": True, "True": True,
          "false": False, "FALSE": False, "False": False}

_libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
_strtod = _libc.strtod
_strtod.restype = ctypes.c_double
_strtod.argtypes = (ctypes.c_char_p, ctypes.POINTER(ctypes.c_char_p))
_ERANGE = 34


class LiteralError(ValueError):
    """A literal BT.CPP would refuse; the message says why."""


def from_chars_long(text: str) -> tuple[int, str]:
    """`std::from_chars` into a C `long`: (value, the text it ignored); LiteralError if none."""
    match = _FROM_CHARS.match(text)
    if match is None:
        raise LiteralError("BT.CPP reads an integer as an optional '-' then decimal digits "
                           "(no blanks, no '+')")
    value = int(match.group(0))
    if not _LONG_MIN <= value <= _LONG_MAX:
        raise LiteralError("out of the range of a 64-bit integer")
    return value, text[match.end():]


def parse_int(text: str, type_name: str = "int") -> int:
    """`convertFromString<int>` / `<unsigned>`: from_chars, then the C++ type's bounds."""
    value, _ = from_chars_long(text)
    low, high = INT_BOUNDS[type_name]
    if not low <= value <= high:
        raise LiteralError(f"out of the range of a C++ {'unsigned' if low == 0 else 'int'} "
                           f"({low}..{high})")
    return value


def strtod(text: str) -> tuple[float, int, bool]:
    """The C library's strtod: (value, characters consumed, ERANGE set)."""
    data = text.encode("utf-8")
    buffer = ctypes.create_string_buffer(data)
    end = ctypes.c_char_p()
    ctypes.set_errno(0)
    value = _strtod(buffer, ctypes.byref(end))
    errno = ctypes.get_errno()
    end_address = ctypes.cast(end, ctypes.c_void_p).value
    assert end_address is not None, "strtod always sets its end pointer"
    consumed = end_address - ctypes.addressof(buffer)
    return value, consumed, errno == _ERANGE


def parse_double(text: str) -> float:
    """`convertFromString<double>` (std::stod); non-finite values are refused by the engine."""
    if "\x00" in text:
        raise LiteralError("the text holds a NUL character")
    value, consumed, out_of_range = strtod(text)
    if consumed == 0:
        raise LiteralError("BT.CPP (std::stod) finds no number at its start")
    if out_of_range:
        raise LiteralError("out of the range of a double (std::stod refuses it)")
    if not math.isfinite(value):
        raise LiteralError("BT.CPP reads it as a non-finite number, which the engine refuses")
    return float(value)


def parse_bool(text: str) -> bool:
    """`convertFromString<bool>`: exactly 0, 1, true, TRUE, True, false, FALSE, False."""
    try:
        return _BOOLS[text]
    except KeyError:
        raise LiteralError("BT.CPP accepts exactly 0, 1, true, TRUE, True, false, FALSE or "
                           "False") from None

