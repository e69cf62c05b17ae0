"""The words of a replay: IEEE-754 values as hex (the drivers print them so, the golden models
predict them so) and their comparison, bit for bit with the distance in ULP."""

from __future__ import annotations

import numpy as np

_UINT = {np.dtype(np.float32): np.uint32, np.dtype(np.float64): np.uint64}


def word(v, dtype) -> str:
    """The IEEE-754 bits of v in dtype as hex (8 digits for float32, 16 for float64)."""
    dt = np.dtype(dtype)
    return f"{int(np.asarray(v, dtype=dt).view(_UINT[dt])):0{2 * dt.itemsize}x}"


def ulp_words(a: str, b: str) -> int:
    """Representable values between two IEEE-754 words of the same width (hex: 8 digits for
    float, 16 for double); 0 iff equal or +-0."""
    bits = 4 * len(a)

    def ordered(w: str) -> int:
        v = int(w, 16)
        return -(v - (1 << (bits - 1))) if v >> (bits - 1) else v
    return abs(ordered(a) - ordered(b))


def compare_answer_words(got: list[str], want: list[str], head: int) -> tuple[int, int, int, int]:
    """Answer lines ``S <status> ...`` compared word by word after their ``head`` fields:
    (words compared, words that differ, lines whose head differs, largest ULP distance). A
    line of another length counts all its words as different."""
    words = word_bad = status_bad = max_ulp = 0
    for a, b in zip(got, want):
        ta, tb = a.split(), b.split()
        status_bad += ta[:head] != tb[:head]
        if len(ta) != len(tb):
            word_bad += max(len(ta), len(tb)) - head
            continue
        for wa, wb in zip(ta[head:], tb[head:]):
            words += 1
            word_bad += wa != wb
            max_ulp = max(max_ulp, ulp_words(wa, wb))
    return words, word_bad, status_bad, max_ulp
