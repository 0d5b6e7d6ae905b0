"""Student's t distribution in plain math (no scipy), for the intervals of `intervals.py`.

`t_cdf` and `t_tail` from the regularised incomplete beta by its continued fraction (Numerical
Recipes 6.4, modified Lentz), with the normal and its 1/df correction at very large df;
`t_quantile` by safeguarded Halley steps from Hill's approximation, memoised per (p, df).
"""

from __future__ import annotations

import functools
import math

_CF_EPS = 1e-16  # the continued fraction stops when a step changes it by less than this
_CF_TINY = 1e-300  # modified Lentz: stands in for an exact zero in a denominator
_CF_MAX_STEPS = 10_000
_LARGE_DF = 1e7  # above it the t is a normal with its 1/df correction (error ~1/df^2)
_QUANTILE_STEP = 1e-7  # Halley's last step, relative: the error left is of its cube


def _check_df(df: float) -> None:
    if not df > 0:  # also refuses NaN
        raise ValueError(f"degrees of freedom must be > 0, got {df}")


def _betacf(a: float, b: float, x: float) -> float:
    """The continued fraction of I_x(a, b) (Numerical Recipes 6.4, modified Lentz): each step
    m applies the fraction's even term m (b - m) x / ((a + 2m - 1)(a + 2m)) and its odd term
    -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1))."""
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > _CF_TINY else _CF_TINY)
    fraction = d
    for m in range(1, _CF_MAX_STEPS):
        even = m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m))
        d, c = 1.0 + even * d, 1.0 + even / c
        d = 1.0 / (d if abs(d) > _CF_TINY else _CF_TINY)
        c = c if abs(c) > _CF_TINY else _CF_TINY
        fraction *= c * d
        odd = -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))
        d, c = 1.0 + odd * d, 1.0 + odd / c
        d = 1.0 / (d if abs(d) > _CF_TINY else _CF_TINY)
        c = c if abs(c) > _CF_TINY else _CF_TINY
        step = c * d
        fraction *= step
        if abs(step - 1.0) < _CF_EPS:
            return fraction
    raise ArithmeticError(f"incomplete beta did not converge (a={a}, b={b}, x={x})")


def _normal_tail(x: float) -> float:
    return 0.5 * math.erfc(x / math.sqrt(2.0))


def _log_gamma_ratio_half(a: float) -> float:
    """log(Gamma(a + 1/2) / Gamma(a)). For large a the two lgammas are huge and nearly equal, so
    their difference would lose ~1e-9 of precision at a = 5e5: the asymptotic series does not."""
    if a < 20.0:
        return math.lgamma(a + 0.5) - math.lgamma(a)
    inverse = 1.0 / a
    square = inverse * inverse
    return 0.5 * math.log(a) + inverse * (-1 / 8 + square * (1 / 192 + square * (-1 / 640 + square * 17 / 14336)))


def t_tail(x: float, df: float) -> float:
    """P(T > x) for x >= 0: I_z(df/2, 1/2) / 2 with z = df / (df + x^2)."""
    if math.isinf(df):
        return _normal_tail(x)
    if df > _LARGE_DF:  # the normal with the 1/df term of the t's expansion
        if x > 40.0:  # both terms underflow (e^-800)
            return 0.0
        density = math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)
        return _normal_tail(x) + density * (x ** 3 + x) / (4.0 * df)
    if x == 0.0:
        return 0.5
    if math.isinf(x):
        return 0.0
    a, log_beta = 0.5 * df, 0.5 * math.log(math.pi) - _log_gamma_ratio_half(0.5 * df)  # log B(a, 1/2)
    if x > 1e150:  # x^2 would overflow: z = df / x^2 to within 1e-300, w = 1
        log_z = math.log(df) - 2.0 * math.log(x)
        return 0.5 * math.exp(a * log_z - log_beta) * _betacf(a, 0.5, math.exp(log_z)) / a
    square = x * x
    z, w = df / (df + square), square / (df + square)  # w = 1 - z, without the cancellation
    log_front = -a * math.log1p(square / df) + 0.5 * math.log(w) - log_beta  # z^a w^(1/2) / B
    if z < (a + 1.0) / (a + 2.5):  # where the fraction converges fast; else by symmetry
        return 0.5 * math.exp(log_front) * _betacf(a, 0.5, z) / a
    return 0.5 - math.exp(log_front) * _betacf(0.5, a, w)


def _t_density(x: float, df: float) -> float:
    if math.isinf(df) or df > _LARGE_DF:
        return math.exp(-0.5 * x * x) / math.sqrt(2.0 * math.pi)
    log_norm = _log_gamma_ratio_half(0.5 * df) - 0.5 * math.log(df * math.pi)
    return math.exp(log_norm - 0.5 * (df + 1.0) * math.log1p(x * x / df))


def t_cdf(x: float, df: float) -> float:
    """Student t CDF with `df` > 0 degrees of freedom (any real; math.inf is the normal)."""
    _check_df(df)
    if math.isnan(x):
        return math.nan
    tail = t_tail(abs(x), df)
    return 1.0 - tail if x > 0 else tail


def _tail_guess(q: float, df: float) -> float:
    """A starting point for the x with P(T > x) = q, q < 1/2: exact for df 1 and 2, Hill's
    approximation (CACM algorithm 396, 1970; the form R's qt uses) from df 1 up, within 1e-5 of
    the quantile from df 2.5 and 1e-7 from df 3; a Cornish-Fisher term below df 1."""
    if df == 1.0:
        return math.tan(math.pi * (0.5 - q))
    if df == 2.0:
        return (1.0 - 2.0 * q) / math.sqrt(2.0 * q * (1.0 - q))
    z = _normal_tail_quantile(q)
    if math.isinf(df):
        return z
    if df < 1.0:
        return z + (z ** 3 + z) / (4.0 * df)
    a = 1.0 / (df - 0.5)
    b = 48.0 / (a * a)
    c = ((20700.0 * a / b - 98.0) * a - 16.0) * a + 96.36
    d = ((94.5 / (b + c) - 3.0) / b + 1.0) * math.sqrt(a * math.pi / 2.0) * df
    y = (d * 2.0 * q) ** (2.0 / df)
    if y > 0.05 + a:  # the expansion about the normal
        x = -z
        y = x * x
        if df < 5.0:
            c += 0.3 * (df - 4.5) * (x + 0.6)
        c = (((0.05 * d * x - 5.0) * x - 7.0) * x - 2.0) * x + b + c
        y = (((((0.4 * y + 6.3) * y + 36.0) * y + 94.5) / c - y - 3.0) / b + 1.0) * x
        y = math.expm1(a * y * y)
    else:  # far in the tail
        y = ((1.0 / (((df + 6.0) / (df * y) - 0.089 * d - 0.822) * (df + 2.0) * 3.0) + 0.5 / (df + 4.0))
             * y - 1.0) * (df + 1.0) / (df + 2.0) + 1.0 / y
    return math.sqrt(df * y)


def _normal_tail_quantile(q: float) -> float:
    """The z with P(Z > z) = q, q < 1/2, to ~1e-7: Abramowitz-Stegun 26.2.23 (|error| < 5e-4)
    and one Newton step; a starting point, refined by the caller."""
    s = math.sqrt(-2.0 * math.log(q))
    z = s - (2.515517 + 0.802853 * s + 0.010328 * s * s) / (1.0 + 1.432788 * s + 0.189269 * s * s + 0.001308 * s ** 3)
    return z + (_normal_tail(z) - q) / (math.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi))


def _solve_tail(q: float, df: float) -> float:
    """The x >= 0 with P(T > x) = q (0 < q < 1/2).

    Halley's method on f(x) = log P(T > x) - log q (the log keeps the steps sane on heavy tails),
    kept inside a bracket [low, high] and bisecting whenever a step would leave it. With
    r = density / tail and g = -(log density)' = (df + 1) x / (df + x^2): f' = -r and
    f'' = r (g - r), so Halley's step is 2 f / (2 r - f (g - r)). Its error is cubic in the
    step: a step below 1e-7 leaves an error far below 1e-15.
    """
    low, high = 0.0, math.inf  # tail(low) > q and tail(high) < q throughout
    x = max(_tail_guess(q, df), 1e-300)
    for _ in range(200):
        tail = t_tail(x, df)
        if tail == q:
            return x
        low, high = (x, high) if tail > q else (low, x)
        candidate = step = math.nan  # underflowed tail or density: bisect
        if tail > 0.0 and _t_density(x, df) > 0.0:
            f, r = math.log(tail / q), _t_density(x, df) / tail
            g = (df + 1.0) * x / (df + x * x) if math.isfinite(df) else x
            denominator = 2.0 * r - f * (g - r)
            step = 2.0 * f / denominator if denominator > 0.0 else f / r
            candidate = x + step
        if math.isfinite(candidate) and low < candidate < high:
            if abs(step) <= _QUANTILE_STEP * max(1.0, x):
                return candidate
        else:
            candidate = 2.0 * x if math.isinf(high) else 0.5 * (low + high)
            if high - low <= 1e-15 * max(1.0, x):
                return candidate
        x = candidate
    raise ArithmeticError(f"t quantile did not converge (q={q}, df={df})")


@functools.lru_cache(maxsize=4096)
def _cached_quantile(p: float, df: float) -> float:
    """Memoised: the tables ask for the same (level, n - 1) for every cell with n seeds."""
    x = _solve_tail(min(p, 1.0 - p), df)
    return x if p > 0.5 else -x


def t_quantile(p: float, df: float) -> float:
    """The inverse of `t_cdf` in its first argument, 0 < p < 1."""
    _check_df(df)
    if not 0.0 < p < 1.0:
        raise ValueError(f"a quantile needs 0 < p < 1, got {p}")
    if p == 0.5:
        return 0.0
    return _cached_quantile(float(p), float(df))
