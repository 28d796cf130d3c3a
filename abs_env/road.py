"""Road surfaces and friction maps.

A surface is a name from :data:`SURFACES` (peak friction coefficient after Burckhardt's
table) or a number, the peak friction coefficient of a custom surface, which then takes
the curve shape of the named surface with the nearest peak. A :class:`FrictionMap` says
which surface lies under each wheel as a function of world position (x, y) and time:
a base surface plus rules applied in order (a later rule wins where rules overlap).

The road may slope: the base and each rule carry a grade and a bank (rad). The rule under the
car's CG sets the direction of gravity in the road plane, in which the plant moves; the road's
elevation itself is not modelled (no vertical profile, no bump at a change of slope).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np
from numba import njit

from abs_env.checks import is_real, real
from abs_env.tires.surfaces import SURFACE_NAMES, burckhardt_peak

SURFACES: dict[str, float] = {
    name: float(burckhardt_peak(i)[1]) for i, name in enumerate(SURFACE_NAMES)
}
"""Peak friction coefficient of each named surface (Burckhardt curve maximum)."""

Surface = Union[str, float]

# rows of FrictionMap.to_array(): kind, a, b, c, d, surface shape index, peak mu, then gravity in
# the road plane per unit g (along world x, along world y, along the road's normal): slope_gravity
RULE_BASE, RULE_X_GE, RULE_Y_LT, RULE_T_GE, RULE_RECT = -1, 0, 1, 2, 3
RULE_GRAVITY = 7
RULE_WIDTH = 10
MAX_SLOPE = 0.5
"""rad: the largest |grade| and |bank| (a 55 % grade)."""


def slope_gravity(grade: float, bank: float) -> tuple[float, float, float]:
    """Gravity per unit g in the frame of a road plane that rises by ``grade`` (rad) along world
    +x and then by ``bank`` (rad) to world +y (the plane rotated first about y, then about its new
    x axis): (along x, along y, into the road) = (-sin grade, -cos grade sin bank, cos grade cos bank)."""
    return -math.sin(grade), -math.cos(grade) * math.sin(bank), math.cos(grade) * math.cos(bank)


def _slope(what: str, value) -> float:
    return real(f"{what} (rad)", value, -MAX_SLOPE, MAX_SLOPE)


def resolve_surface(surface: Surface, what: str = "surface") -> tuple[int, float]:
    """(shape index, peak mu) of a surface name or a custom peak friction coefficient (any real
    number, numpy scalars included, in [0.01, 2.0]; a bool, None or another type is a ValueError)."""
    if isinstance(surface, str):
        if surface not in SURFACES:
            raise ValueError(f"unknown {what} {surface!r}; valid surfaces: {', '.join(SURFACES)}")
        return SURFACE_NAMES.index(surface), SURFACES[surface]
    if not is_real(surface):
        raise ValueError(f"{what} must be a surface name ({', '.join(SURFACES)}) or a peak friction coefficient "
                         f"in [0.01, 2.0], got {surface!r}")
    mu = float(surface)
    if not np.isfinite(mu) or not 0.01 <= mu <= 2.0:
        raise ValueError(f"{what} friction coefficient must be in [0.01, 2.0], got {surface!r}")
    peaks = np.array(list(SURFACES.values()))
    return int(np.argmin(np.abs(peaks - mu))), mu


@dataclass(frozen=True)
class FrictionMap:
    """Base surface plus ordered rules ``(kind, (a, b, c, d), surface)``, or
    ``(kind, (a, b, c, d), surface, grade, bank)`` for a rule with a slope of its own.

    kinds: ``x_ge`` (world x >= a), ``y_lt`` (world y < a), ``t_ge`` (time >= a),
    ``rect`` (a <= x < b and c <= y < d; a < b and c < d, an empty or inverted patch is a ValueError).
    rules: a sequence of such tuples (stored as a tuple); each of a, b, c, d a finite real number.
    grade, bank (rad, |value| <= MAX_SLOPE): the base's slope, > 0 where the road rises along world
    +x (uphill for a car heading 0) and to world +y (:func:`slope_gravity`); a rule without a slope
    of its own has the base's.
    """

    base: Surface
    rules: tuple[tuple, ...] = ()
    grade: float = 0.0
    bank: float = 0.0

    _KINDS = {"x_ge": RULE_X_GE, "y_lt": RULE_Y_LT, "t_ge": RULE_T_GE, "rect": RULE_RECT}

    def __post_init__(self) -> None:
        resolve_surface(self.base, "base surface")
        if isinstance(self.rules, (str, bytes)) or not isinstance(self.rules, (tuple, list)):
            raise ValueError(f"FrictionMap rules must be a sequence of (kind, (a, b, c, d), surface), got {self.rules!r}")
        object.__setattr__(self, "grade", _slope("FrictionMap grade", self.grade))
        object.__setattr__(self, "bank", _slope("FrictionMap bank", self.bank))
        rules = []
        for rule in self.rules:
            if not isinstance(rule, (tuple, list)) or len(rule) not in (3, 5):
                raise ValueError(f"FrictionMap rules: each rule must be (kind, (a, b, c, d), surface) or "
                                 f"(kind, (a, b, c, d), surface, grade, bank), got {rule!r}")
            kind, args, surface = rule[:3]
            if not isinstance(kind, str) or kind not in self._KINDS:
                raise ValueError(f"unknown friction-map rule {kind!r}; valid: {', '.join(self._KINDS)}")
            if (not isinstance(args, (tuple, list, np.ndarray)) or len(args) != 4
                    or not all(is_real(a) and np.isfinite(a) for a in args)):
                raise ValueError(f"friction-map rule {kind!r} needs 4 finite numbers (a, b, c, d), got {args!r}")
            if kind == "rect" and not (args[0] < args[1] and args[2] < args[3]):
                raise ValueError(f"friction-map rule 'rect' needs x0 < x1 and y0 < y1 (an empty or inverted patch "
                                 f"never matches), got {tuple(args)!r}")
            resolve_surface(surface, f"surface of rule {kind!r}")
            slope = tuple(_slope(f"{name} of rule {kind!r}", v) for name, v in zip(("grade", "bank"), rule[3:]))
            rules.append((kind, tuple(args), surface, *slope))
        object.__setattr__(self, "rules", tuple(rules))

    @classmethod
    def uniform(cls, surface: Surface) -> "FrictionMap":
        return cls(surface)

    @classmethod
    def mu_jump(cls, before: Surface, after: Surface, at_x: float) -> "FrictionMap":
        """``before`` for world x < at_x, ``after`` from at_x on (m)."""
        return cls(before, (("x_ge", (at_x, 0.0, 0.0, 0.0), after),))

    @classmethod
    def split(cls, left: Surface, right: Surface, at_y: float = 0.0) -> "FrictionMap":
        """``left`` where world y >= at_y, ``right`` where y < at_y (m)."""
        return cls(left, (("y_lt", (at_y, 0.0, 0.0, 0.0), right),))

    @classmethod
    def time_change(cls, before: Surface, after: Surface, at_t: float) -> "FrictionMap":
        """``before`` until time at_t, ``after`` from at_t on (s)."""
        return cls(before, (("t_ge", (at_t, 0.0, 0.0, 0.0), after),))

    @classmethod
    def patches(cls, base: Surface, patches: Sequence[tuple[float, float, float, float, Surface]]) -> "FrictionMap":
        """``base`` with rectangles ``(x0, x1, y0, y1, surface)`` laid over it (m)."""
        return cls(base, tuple(("rect", (x0, x1, y0, y1), s) for x0, x1, y0, y1, s in patches))

    @property
    def has_slope(self) -> bool:
        """Whether the base slopes or any rule has a slope of its own."""
        return bool(self.grade or self.bank) or any(len(r) == 5 for r in self.rules)

    def slopes(self) -> list[tuple[float, float]]:
        """(grade, bank) of the base and of each rule (a rule without its own: the base's), rad."""
        return [(self.grade, self.bank)] + [tuple(r[3:]) if len(r) == 5 else (self.grade, self.bank) for r in self.rules]

    def to_array(self) -> np.ndarray:
        """Rows of :data:`RULE_WIDTH` floats read by :func:`surface_under` and the plant (its gravity columns)."""
        rows = [[RULE_BASE, 0, 0, 0, 0, *resolve_surface(self.base)]]
        rows += [[self._KINDS[r[0]], *r[1], *resolve_surface(r[2])] for r in self.rules]
        return np.array([row + list(slope_gravity(*sl)) for row, sl in zip(rows, self.slopes())], dtype=np.float64)

    def describe(self) -> str:
        """One line: the base surface, then each rule, e.g. ``dry_asphalt; snow where x >= 20 m``."""
        def name(surface: Surface) -> str:
            return surface if isinstance(surface, str) else f"mu {float(surface):g}"

        def slope(grade_bank: tuple[float, float]) -> str:
            words = [f"{w} {v:g} rad" for w, v in zip(("grade", "bank"), grade_bank) if v != 0.0]
            return f" ({', '.join(words)})" if words else ""

        where = {"x_ge": "x >= {0:g} m", "y_lt": "y < {0:g} m", "t_ge": "t >= {0:g} s",
                 "rect": "{0:g} <= x < {1:g} m, {2:g} <= y < {3:g} m"}
        slopes = self.slopes()
        return "; ".join([name(self.base) + slope(slopes[0])] + [
            f"{name(r[2])} where {where[r[0]].format(*r[1])}" + (slope(sl) if sl != slopes[0] else "")
            for r, sl in zip(self.rules, slopes[1:])])

    def surface_at(self, x: float, y: float, t: float = 0.0) -> tuple[int, float]:
        """(shape index, peak mu) under world point (x, y) at time t."""
        arr = self.to_array()
        return surface_under(arr, len(arr), t, x, y)


def as_friction_map(road: Union[Surface, FrictionMap]) -> FrictionMap:
    """Accept a surface name, a custom peak mu or a FrictionMap."""
    if isinstance(road, FrictionMap):
        return road
    if isinstance(road, str) or is_real(road):
        return FrictionMap.uniform(road)
    raise ValueError(f"road must be a surface name ({', '.join(SURFACES)}), a peak mu or a FrictionMap, got {road!r}")


def pack_roads(roads: Sequence[FrictionMap]) -> tuple[np.ndarray, np.ndarray]:
    """Stack N maps into a (N, K, RULE_WIDTH) array and a (N,) rule count."""
    arrays = [r.to_array() for r in roads]
    k = max(len(a) for a in arrays)
    out = np.zeros((len(arrays), k, RULE_WIDTH))
    for i, a in enumerate(arrays):
        out[i, : len(a)] = a
    return out, np.array([len(a) for a in arrays], dtype=np.int64)


@njit(cache=True)
def rule_under(rules: np.ndarray, count: int, t: float, x: float, y: float) -> int:
    """Index of the rule (0 = base) that sets the surface at world point (x, y) and time t."""
    last = 0
    for k in range(1, count):
        kind = int(rules[k, 0])
        a = rules[k, 1]
        hit = False
        if kind == RULE_X_GE:
            hit = x >= a
        elif kind == RULE_Y_LT:
            hit = y < a
        elif kind == RULE_T_GE:
            hit = t >= a
        elif kind == RULE_RECT:
            hit = a <= x < rules[k, 2] and rules[k, 3] <= y < rules[k, 4]
        if hit:
            last = k
    return last


@njit(cache=True)
def surface_under(rules: np.ndarray, count: int, t: float, x: float, y: float) -> tuple[int, float]:
    """Surface (shape index, peak mu) at world point (x, y) and time t; the last matching rule wins."""
    k = rule_under(rules, count, t, x, y)
    return int(rules[k, 5]), rules[k, 6]
