"""Compiled (numba) loops of the fixed-width frame JSON (:mod:`rigdaq.record.canjson`).

A template is the JSON of one frame with every variable field blank: ``tmpl`` the bytes,
``const`` True where a byte never changes, ``num_at``/``num_w`` the start and width of the
number fields (sec, nsec, id, dlc), ``bool_at`` the six 5-byte flag fields, ``data_at`` the
first byte of the data slots (4 bytes per data byte: three digits and a separator).
"""

import numpy as np
from numba import njit


@njit(cache=True)
def _put_number(row: np.ndarray, at: int, width: int, value: int) -> None:
    v = value
    for k in range(width - 1, -1, -1):
        d = v % 10
        v //= 10
        if k < width - 1 and v == 0 and d == 0:
            row[at + k] = 32
        else:
            row[at + k] = 48 + d


@njit(cache=True)
def encode_kernel(
    tmpl: np.ndarray,
    num_at: np.ndarray,
    num_w: np.ndarray,
    bool_at: np.ndarray,
    data_at: int,
    numbers: np.ndarray,
    flags: np.ndarray,
    dlc: np.ndarray,
    data: np.ndarray,
    out: np.ndarray,
) -> None:
    """Fill ``out`` (n, L): numbers (n, 4) sec, nsec, id, dlc; flags bits 0..5; data bytes."""
    true_ = np.array([116, 114, 117, 101, 32], np.uint8)
    false_ = np.array([102, 97, 108, 115, 101], np.uint8)
    n = data.shape[0]
    for i in range(n):
        row = out[i]
        row[:] = tmpl
        for f in range(num_at.size):
            _put_number(row, num_at[f], num_w[f], numbers[i, f])
        for b in range(bool_at.size):
            src = true_ if (flags[i] >> b) & 1 else false_
            for k in range(5):
                row[bool_at[b] + k] = src[k]
        m = dlc[i]
        if m == 0:
            row[data_at] = 93
        for j in range(m):
            at = data_at + 4 * j
            v = data[i, j]
            row[at] = 48 + v // 100 if v >= 100 else 32
            row[at + 1] = 48 + (v // 10) % 10 if v >= 10 else 32
            row[at + 2] = 48 + v % 10
            row[at + 3] = 93 if j == m - 1 else 44


@njit(cache=True)
def decode_kernel(
    rows: np.ndarray,
    tmpl: np.ndarray,
    const: np.ndarray,
    num_at: np.ndarray,
    num_w: np.ndarray,
    bool_at: np.ndarray,
    data_at: int,
    numbers: np.ndarray,
    flags: np.ndarray,
    data: np.ndarray,
) -> int:
    """Parse rows into numbers (n, 4), flags and data; returns the first bad row or -1."""
    n, length = rows.shape
    width = data.shape[1]
    for i in range(n):
        row = rows[i]
        for k in range(length):
            if const[k] and row[k] != tmpl[k]:
                return i
        for f in range(num_at.size):
            v = 0
            for k in range(num_w[f]):
                c = row[num_at[f] + k]
                if c == 32:
                    continue
                if c < 48 or c > 57:
                    return i
                v = v * 10 + (c - 48)
            numbers[i, f] = v
        fl = 0
        for b in range(bool_at.size):
            c = row[bool_at[b]]
            if c == 116:
                fl |= 1 << b
            elif c != 102:
                return i
        flags[i] = fl
        m = numbers[i, 3]
        if m > width:
            return i
        for j in range(width):
            if j >= m:
                data[i, j] = 0
                continue
            v = 0
            for k in range(3):
                c = row[data_at + 4 * j + k]
                if c == 32:
                    continue
                if c < 48 or c > 57:
                    return i
                v = v * 10 + (c - 48)
            if v > 255:
                return i
            data[i, j] = v
    return -1
