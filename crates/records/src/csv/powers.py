#!/usr/bin/env python3
"""Writes powers.rs: 10^q for q in [-342, 308] as 128-bit significands, top bit set,
rounded down (truncated), as (high, low) u64 pairs."""
import sys
LO, HI = -342, 308
rows = []
for q in range(LO, HI + 1):
    if q >= 0:
        v = 10 ** q
        b = v.bit_length()
        m = v >> (b - 128) if b > 128 else v << (128 - b)
    else:
        d = 10 ** (-q)
        k = d.bit_length() + 127
        m = (1 << k) // d
        if m.bit_length() > 128:
            m >>= m.bit_length() - 128
        elif m.bit_length() < 128:
            k += 128 - m.bit_length()
            m = (1 << k) // d
    assert m.bit_length() == 128, q
    rows.append((q, m >> 64, m & (2**64 - 1)))
out = sys.stdout
print("//! `10^q` for `q` in", f"[{LO}, {HI}]", "as 128-bit significands (the top bit set, the rest", file=out)
print("//! rounded down), for the Eisel–Lemire step of the number reader. Written by", file=out)
print("//! `powers.py` beside this file (`python3 powers.py > powers.rs`); do not edit.", file=out)
print(file=out)
print("/// The smallest decimal exponent in [`POWERS_OF_TEN`].", file=out)
print(f"pub(super) const SMALLEST_POWER: i32 = {LO};", file=out)
print("/// The largest decimal exponent in [`POWERS_OF_TEN`].", file=out)
print(f"pub(super) const LARGEST_POWER: i32 = {HI};", file=out)
print(file=out)
print("/// `(high, low)` 64-bit halves of the truncated 128-bit significand of `10^q`, at", file=out)
print("/// index `q − SMALLEST_POWER`.", file=out)
print(f"pub(super) static POWERS_OF_TEN: [(u64, u64); {HI - LO + 1}] = [", file=out)
for q, h, l in rows:
    print(f"    (0x{h:016x}, 0x{l:016x}), // 1e{q}", file=out)
print("];", file=out)
