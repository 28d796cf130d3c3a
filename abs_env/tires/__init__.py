"""Tire models: STI (default), PAC2002 subset, Burckhardt, Dugoff.

Conventions (ISO 8855 wheel axes): kappa = (R omega - v)/|v| (braking: -1 <= kappa < 0),
tan_alpha = tan of the ISO slip angle (positive gives positive Fy), Fx forward and Fy left in N,
fz wheel load in N, mu the peak friction coefficient of the road under the wheel, surface an
index into ``SURFACE_NAMES``. Compiled code calls ``kernels.tire_force(model_id, params, ...)``;
``TireModel`` offers the same physics as batched numpy helpers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from . import burckhardt, dugoff, pac2002, sti
from .kernels import (
    BURCKHARDT, DUGOFF, PAC2002, STI, forces_batch, peak_batch, stiffness_batch, tire_force, tire_stiffness,
)
from .surfaces import BURCKHARDT_COEFFS, SURFACE_NAMES, burckhardt_peak

__all__ = [
    "BURCKHARDT_COEFFS",
    "PAPER_FRONT_WHEEL_LOAD",
    "SURFACE_NAMES",
    "TIRE_MODELS",
    "TireModel",
    "burckhardt_peak",
    "get_tire",
    "surface_table",
    "tire_force",
    "tire_stiffness",
]

TIRE_MODELS: tuple[str, ...] = ("sti", "pac2002", "burckhardt", "dugoff")

_BUILDERS: dict[str, tuple[int, Callable[..., np.ndarray]]] = {
    "sti": (STI, sti.make_params),
    "pac2002": (PAC2002, pac2002.make_params),
    "burckhardt": (BURCKHARDT, burckhardt.make_params),
    "dugoff": (DUGOFF, dugoff.make_params),
}

# Static front-wheel load of the paper car [N]: m g (Lr / L) / 2 with m = 1301 kg,
# Lf = 1.00 m, Lr = 1.45 m.
PAPER_FRONT_WHEEL_LOAD: float = 1301.0 * 9.81 * 1.45 / 2.45 / 2.0


def _flat(shape: tuple[int, ...], value: ArrayLike, dtype: type) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=dtype), shape)).ravel()


def _shaped(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Reshape a kernel result; a 0-d shape gives a numpy scalar."""
    return a.reshape(shape)[()]


@dataclass(frozen=True, eq=False)
class TireModel:
    """A tire model with its parameter array.

    ``model_id`` and ``params`` are what compiled code passes to ``kernels.tire_force``.
    Array arguments of the helpers broadcast against each other.
    """

    name: str
    model_id: int
    params: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        tp = np.array(self.params, dtype=np.float64)
        tp.setflags(write=False)
        object.__setattr__(self, "params", tp)

    def forces(
        self, kappa: ArrayLike, tan_alpha: ArrayLike, fz: ArrayLike, mu: ArrayLike, surface: ArrayLike = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """(Fx, Fy) in N, ISO wheel axes; arguments as in ``kernels.tire_force``."""
        shape = np.broadcast_shapes(*(np.shape(a) for a in (kappa, tan_alpha, fz, mu, surface)))
        fx, fy = forces_batch(
            self.model_id, self.params, _flat(shape, kappa, np.float64), _flat(shape, tan_alpha, np.float64),
            _flat(shape, fz, np.float64), _flat(shape, mu, np.float64), _flat(shape, surface, np.int64),
        )
        return _shaped(fx, shape), _shaped(fy, shape)

    def stiffness(
        self, fz: ArrayLike, mu: ArrayLike = 1.17, surface: ArrayLike = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """(C_kappa [N per unit slip], C_alpha [N/rad]): dFx/dkappa and dFy/dalpha at zero slip."""
        shape = np.broadcast_shapes(np.shape(fz), np.shape(mu), np.shape(surface))
        ck, ca = stiffness_batch(
            self.model_id, self.params, _flat(shape, fz, np.float64), _flat(shape, mu, np.float64),
            _flat(shape, surface, np.int64),
        )
        return _shaped(ck, shape), _shaped(ca, shape)

    def peak(
        self, fz: ArrayLike, mu: ArrayLike = 1.17, surface: ArrayLike = 0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Pure-braking peak: (kappa_peak <= 0, mu_peak = max |Fx|/fz over kappa in [-1, 0]).

        Grid plus golden-section search; kappa_peak is accurate to 1e-4 (typically 1e-8).
        fz must be > 0 N.
        """
        shape = np.broadcast_shapes(np.shape(fz), np.shape(mu), np.shape(surface))
        fz_flat = _flat(shape, fz, np.float64)
        if not np.all(fz_flat > 0.0):
            raise ValueError("peak: fz must be > 0")
        s_peak, mu_peak = peak_batch(
            self.model_id, self.params, fz_flat, _flat(shape, mu, np.float64), _flat(shape, surface, np.int64)
        )
        return _shaped(-s_peak, shape), _shaped(mu_peak, shape)

    def slide_mu(self, fz: ArrayLike, mu: ArrayLike = 1.17, surface: ArrayLike = 0) -> np.ndarray:
        """Locked-wheel friction |Fx|/fz at kappa = -1, alpha = 0; fz must be > 0 N."""
        if not np.all(np.asarray(fz) > 0.0):
            raise ValueError("slide_mu: fz must be > 0")
        fx, _ = self.forces(-1.0, 0.0, fz, mu, surface)
        return -fx / np.asarray(fz, dtype=np.float64)


def get_tire(name: str, **params: float) -> TireModel:
    """Tire model by name (one of ``TIRE_MODELS``), with its default parameters.

    Keyword arguments override single coefficients (see each model module's ``DEFAULTS``).
    Raises ValueError for an unknown name or an invalid parameter.
    """
    if name not in _BUILDERS:
        raise ValueError(f"unknown tire model {name!r}; valid names: {', '.join(TIRE_MODELS)}")
    model_id, make_params = _BUILDERS[name]
    return TireModel(name=name, model_id=model_id, params=make_params(**params))


def surface_table(fz: float = PAPER_FRONT_WHEEL_LOAD) -> list[dict]:
    """Characteristics of every tire model on every surface at wheel load ``fz`` [N].

    The road mu of a surface is its Burckhardt peak. Keys: tire, surface, mu_road, peak_mu,
    peak_slip (positive braking slip), slide_mu (locked wheel), c_kappa_per_fz [1/unit slip],
    c_alpha_per_fz [1/rad].
    """
    rows = []
    for name in TIRE_MODELS:
        tire = get_tire(name)
        for index, surface in enumerate(SURFACE_NAMES):
            mu = burckhardt_peak(index)[1]
            kappa_peak, mu_peak = tire.peak(fz, mu, index)
            c_kappa, c_alpha = tire.stiffness(fz, mu, index)
            rows.append(
                {
                    "tire": name,
                    "surface": surface,
                    "mu_road": mu,
                    "peak_mu": float(mu_peak),
                    "peak_slip": float(-kappa_peak),
                    "slide_mu": float(tire.slide_mu(fz, mu, index)),
                    "c_kappa_per_fz": float(c_kappa) / fz,
                    "c_alpha_per_fz": float(c_alpha) / fz,
                }
            )
    return rows
