"""The laws of CASPR's stiff cable kinds, kept on the model: see :mod:`cablecap.stiffness`
for what each law says."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._errors import ModelError
from ._values import check_fields, finite, positive


def _broadcast(force: ArrayLike, length: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    f, ell = np.broadcast_arrays(np.asarray(force, dtype=float), np.asarray(length, dtype=float))
    return f, ell


@dataclass(frozen=True)
class SeriesSpring:
    """A cable that stretches linearly: ``k`` (N, > 0) per unit length, K = k / l."""

    k: float

    def __post_init__(self) -> None:
        check_fields(self, positive, "k")

    def stiffness(self, force: ArrayLike, length: ArrayLike) -> np.ndarray:
        """K (N/m) at forces and lengths (broadcast)."""
        _, ell = _broadcast(force, length)
        out: np.ndarray = self.k / ell
        return out


@dataclass(frozen=True)
class FlexureVSD:
    """A flexure VSD with the force-deformation law ``f = a x^2 + b x + c`` in series with
    the cable's ``k_cable`` (N/m, > 0)."""

    k_cable: float
    a: float
    b: float
    c: float

    def __post_init__(self) -> None:
        check_fields(self, positive, "k_cable")
        check_fields(self, finite, "a", "b", "c")

    def stiffness(self, force: ArrayLike, length: ArrayLike) -> np.ndarray:
        """K (N/m) at forces and lengths (broadcast); NaN where the law has no deformation
        for the force (4 a f + b^2 - 4 a c < 0)."""
        f, _ = _broadcast(force, length)
        with np.errstate(invalid="ignore", divide="ignore"):
            k_vsd = np.sqrt(4 * self.a * f + self.b**2 - 4 * self.a * self.c)
            out: np.ndarray = 1.0 / (1.0 / self.k_cable + 1.0 / k_vsd)
        return out


@dataclass(frozen=True)
class TorsionVSD:
    """A torsion-spring VSD: ``springs`` springs (a whole number, kept as an int) of
    stiffness ``spring_stiffness`` (N m/rad, > 0) and arm ``spring_length`` (m, > 0), in
    series with the cable ``k_cable / l`` (``k_cable`` in N, > 0)."""

    k_cable: float
    springs: float
    spring_stiffness: float
    spring_length: float

    def __post_init__(self) -> None:
        check_fields(self, positive, "k_cable", "springs", "spring_stiffness", "spring_length")
        if self.springs != int(self.springs):
            raise ModelError(f"TorsionVSD springs: must be a whole number, got {self.springs}")
        object.__setattr__(self, "springs", int(self.springs))

    def stiffness(self, force: ArrayLike, length: ArrayLike) -> np.ndarray:
        """K (N/m) at forces and lengths (broadcast), CASPR's law (module docstring)."""
        f, ell = _broadcast(force, length)
        n, k, d = self.springs, self.spring_stiffness, self.spring_length
        c = f * d / (2 * n * k)
        # CASPR's rational fit of the spring angle theta(C).
        theta = (1.571 * c**3 + 1.251 * c**2 + 0.696 * c - 0.0000158) / (
            c**3 + 1.793 * c**2 + 1.271 * c + 0.695
        )
        chord = 2 * d * np.sin(theta)
        with np.errstate(invalid="ignore", divide="ignore"):
            room = 4 * d**2 - chord**2
            k_vsd = 4 * n * k / room * (1 + chord * np.arcsin(chord / (2 * d)) / np.sqrt(room))
            out: np.ndarray = 1.0 / (ell / self.k_cable + 1.0 / k_vsd)
        return out


#: A cable's stiffness law.
CableStiffness = SeriesSpring | FlexureVSD | TorsionVSD

#: The law types, for isinstance checks and the model file's ``type`` names.
STIFFNESS_TYPES: dict[str, type] = {
    "series_spring": SeriesSpring,
    "vsd_flexure_linear": FlexureVSD,
    "vsd_torsion_spring": TorsionVSD,
}
