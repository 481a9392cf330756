"""The check of an ESRI ASCII grid (``.asc``) that GDAL's reader does not make: every cell a number, none missing."""

from __future__ import annotations

import re

import numpy as np

# The keywords of an ESRI ASCII grid's header lines.
_ASCII_GRID_KEYS = {b"ncols", b"nrows", b"xllcorner", b"yllcorner", b"xllcenter", b"yllcenter", b"cellsize", b"dx",
                    b"dy", b"nodata_value", b"nodata"}
# A token that is not wholly a number: GDAL's ASCII grid reader takes "1x1.555" as 1 and "1,5" as 1.
_NOT_A_NUMBER = re.compile(rb"(?<!\S)(?!(?:[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|(?i:[+-]?(?:nan|inf)))(?!\S))\S+")
_CHUNK = 1 << 22  # bytes of a text raster scanned at a time
_SPACE, _DIGITS = b" \t\r\n\v\f", b"0123456789"


def _plain_numbers(text: bytes) -> int | None:
    """How many whitespace-separated tokens ``text`` holds, only if each is a decimal number (``[+-]d[.d][e[+-]d]``).

    A vectorised proof, many times quicker than the regular expression: None
    (a character or a token of another form) leaves the verdict to it.
    """
    if text.translate(None, _SPACE + _DIGITS + b"+-.eE"):
        return None  # letters (nan, inf: the expression decides), commas, ...
    c = np.frombuffer(b" " + text + b"  ", dtype=np.uint8)  # spaces around: every shift below stays inside
    kind = _KINDS[c]
    space, digit, sign, dot, exp = (kind == k for k in range(5))
    starts = np.flatnonzero(~space[1:] & space[:-1]) + 1
    if not len(starts):
        return 0
    if np.any(sign[1:] & ~(space[:-1] | exp[:-1])):
        return None  # a sign inside a mantissa or an exponent
    # the exponent's digits: right after the e, or after its sign
    if np.any(exp[:-2] & ~(digit[1:-1] | (sign[1:-1] & digit[2:]))):
        return None
    # the mantissa's first character is a digit, or a dot before one (after an optional sign)
    first = starts + sign[starts]
    if not np.all(digit[first] | (dot[first] & digit[first + 1])):
        return None
    # at most one dot and one e per token, the dot before the e
    n = len(starts)
    dots, exps = np.flatnonzero(dot), np.flatnonzero(exp)
    dot_token, exp_token = np.searchsorted(starts, dots, "right") - 1, np.searchsorted(starts, exps, "right") - 1
    if np.any(np.bincount(dot_token, minlength=n) > 1) or np.any(np.bincount(exp_token, minlength=n) > 1):
        return None
    exp_at = np.full(n, len(c))
    exp_at[exp_token] = exps
    plain = not np.any(exp_at[dot_token] < dots)
    return n if plain else None


# Each byte's kind for _plain_numbers: 0 space, 1 digit, 2 sign, 3 dot, 4 exponent, 5 anything else.
_KINDS = np.full(256, 5, dtype=np.uint8)
_KINDS[list(_SPACE)], _KINDS[list(_DIGITS)], _KINDS[list(b"+-")], _KINDS[ord(".")], _KINDS[list(b"eE")] = 0, 1, 2, 3, 4


def check_ascii_grid(path, name) -> None:
    """Raise ``ValueError`` naming the first cell of an ESRI ASCII grid (``.asc``) that is not a number, or the
    cells missing from a short one."""
    with open(path, "rb") as stream:
        line, carry, header, count = 1, b"", {}, 0
        while True:  # the header: keyword lines
            start = stream.tell()
            text = stream.readline()
            words = text.split()
            if not (words and words[0].lower() in _ASCII_GRID_KEYS):
                stream.seek(start)
                break
            header[words[0].lower()] = words[1:]
            line += 1
        while True:
            chunk = stream.read(_CHUNK)
            data = carry + chunk
            # a token cut by the chunk's end waits for the next chunk
            cut = len(data) if not chunk else max(data.rfind(b" "), data.rfind(b"\n"), data.rfind(b"\t")) + 1
            body, carry = data[:cut], data[cut:]
            tokens = _plain_numbers(body)
            found = None if tokens is not None else _NOT_A_NUMBER.search(body)
            if found:
                where = line + body.count(b"\n", 0, found.start())
                token = found.group().decode("ascii", "replace")
                raise ValueError(f"raster {name!r}: {token!r} on line {where} is not a number")
            line += body.count(b"\n")
            count += len(body.split()) if tokens is None else tokens
            if not chunk:
                break
    try:
        cells = int(header[b"ncols"][0]) * int(header[b"nrows"][0])
    except (KeyError, IndexError, ValueError):
        return  # a header GDAL opened all the same
    if count < cells:
        raise ValueError(f"raster {name!r} holds {count:,} cells, fewer than its header's "
                         f"{int(header[b'ncols'][0])} x {int(header[b'nrows'][0])} (truncated file)")
