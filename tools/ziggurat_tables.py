"""Writes rust/crashmc-core/src/mc/ziggurat_tables.rs: the standard normal's ziggurat of N
layers of equal area (Marsaglia and Tsang 2000, "The Ziggurat Method for Generating Random
Variables"), solved with mpmath at 50 digits and printed as the nearest doubles.

    pip install mpmath && python tools/ziggurat_tables.py > rust/crashmc-core/src/mc/ziggurat_tables.rs

(a maintainer's script: the build and the tests read only the .rs file it writes).

With f(x) = exp(-x^2/2), R the base layer's right edge and V = R f(R) + int_R^inf f, the
edges are X[0] = V / f(R) (the base's virtual width), X[1] = R, X[i+1] = f^-1(f(X[i]) + V /
X[i]) and X[N] = 0; R is the root that makes the last layer close (f(X[N-1]) + V / X[N-1] =
1). F[i] = f(X[i]).
"""

import mpmath as mp

N = 1024
mp.mp.dps = 50


def f(x):
    return mp.exp(-x * x / 2)


def edges(r):
    v = r * f(r) + mp.sqrt(mp.pi / 2) * mp.erfc(r / mp.sqrt(2))
    x = [v / f(r), r]
    for _ in range(2, N):
        y = f(x[-1]) + v / x[-1]
        if y >= 1:
            return None, y, v
        x.append(mp.sqrt(-2 * mp.log(y)))
    return x + [mp.mpf(0)], f(x[-1]) + v / x[-1], v


def closure(r):
    x, y, _ = edges(r)
    return y - 1 if x else y


r = mp.findroot(closure, (mp.mpf(2), mp.mpf(5)), solver="bisect", tol=mp.mpf(10) ** -45)
x, _, v = edges(r)
fx = [f(e) for e in x[:-1]] + [mp.mpf(1)]


def table(name, values):
    rows = [", ".join(repr(float(e)) for e in values[k : k + 4]) for k in range(0, len(values), 4)]
    return f"pub(crate) static {name}: [f64; {len(values)}] = [\n    " + ",\n    ".join(rows) + ",\n];\n"


print(f"""//! The standard normal's ziggurat: {N} layers of equal area (Marsaglia and Tsang 2000),
//! written by `tools/ziggurat_tables.py` (mpmath at 50 digits, printed as the
//! nearest doubles). `ZIG_NORM_X[i]` is the right edge of layer `i` (`ZIG_NORM_X[0] = V /
//! f(R)`, the base's virtual width; `ZIG_NORM_X[{N}] = 0`), `ZIG_NORM_F[i]` is `exp(-x²/2)`
//! there, and every layer's area is `ZIG_NORM_V`.

/// Layers: the low {N.bit_length() - 1} bits of a word pick one.
pub(crate) const ZIG_LAYERS: usize = {N};
/// The base layer's right edge, where the tail begins.
pub(crate) const ZIG_NORM_R: f64 = {float(r)!r};
/// The area of a layer (the base's includes the tail); the tests check the tables by it.
#[cfg(test)]
pub(crate) const ZIG_NORM_V: f64 = {float(v)!r};
""")
print(table("ZIG_NORM_X", x))
print(table("ZIG_NORM_F", fx), end="")
