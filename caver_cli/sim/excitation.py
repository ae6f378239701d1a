"""What strikes the part: the robot's spring-loaded impact tool, or a person's mallet, drumstick or knuckle.

A strike is a Hertz contact (K. L. Johnson, "Contact Mechanics", Cambridge 1985, section 11.4): a
striker of mass m and tip radius R meeting a surface at speed v with the combined modulus
1/E* = 1/E*_tip + 1/E*_surface stays in contact for T = 2.94 delta / v, where the largest indentation
is delta = (15 m* v^2 / (16 E* sqrt(R)))^(2/5) and m* is the reduced mass of striker and part. The force
is a half-sine of that duration whose impulse returns the striker elastically (2 m* v). A hard
surface gives a short pulse whose spectrum reaches high frequencies (a bright click); rubber keeps the
tool in contact for milliseconds, so only the low modes are driven (a dull thud). A drum head adds its
own, much softer, tension stiffness in series.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

HERTZ_DURATION = 2.94
"""T v / delta_max of a Hertz impact (Johnson 1985, eq. 11.24)."""


@dataclass(frozen=True)
class Contact:
    """One strike's force pulse: F(t) = peak_force sin(pi t / duration) for 0 <= t <= duration."""

    duration_s: float
    peak_force_n: float


@dataclass(frozen=True)
class Excitation:
    """A striker: its mass, tip and speed, and how much one strike differs from the next.

    ``speed_jitter`` is the relative (log-normal) spread of the strike speed, hence of force and contact
    duration; ``position_jitter_m`` the spread of the hit point in the surface's tangent plane.
    """

    name: str
    mass_kg: float
    tip_radius_m: float
    tip_modulus_pa: float
    """E / (1 - nu^2) of the tip material."""
    speed_m_s: float
    speed_jitter: float
    position_jitter_m: float

    @classmethod
    def impact_tool(cls) -> Excitation:
        """The robot's impact tool: a spring-driven steel rod with a rounded tip (paper, section 3.1).

        The paper gives the design (a 2 mm printed spring releasing a metal rod), not the dynamics: we
        take a 30 g rod (7 mm radius, ~10 cm of steel), a 5 mm tip radius and 1 m/s, with the small
        spread of a spring mechanism (3 % in speed, 1 mm in position).
        """
        return cls(name="tool", mass_kg=0.030, tip_radius_m=0.005, tip_modulus_pa=_modulus(2.0e11, 0.29),
                   speed_m_s=1.0, speed_jitter=0.03, position_jitter_m=0.001)

    @classmethod
    def mallet(cls) -> Excitation:
        """A person's xylophone mallet: a hard plastic head (~1.2 cm radius, 25 g), struck harder and less
        evenly than the tool."""
        return cls(name="mallet", mass_kg=0.025, tip_radius_m=0.012, tip_modulus_pa=_modulus(2.4e9, 0.37),
                   speed_m_s=2.0, speed_jitter=0.15, position_jitter_m=0.004)

    @classmethod
    def drumstick(cls) -> Excitation:
        """A person's hickory drumstick tip (~6 mm radius, ~50 g effective mass at the tip)."""
        return cls(name="drumstick", mass_kg=0.050, tip_radius_m=0.006, tip_modulus_pa=_modulus(1.2e9, 0.3),
                   speed_m_s=3.0, speed_jitter=0.15, position_jitter_m=0.006)

    @classmethod
    def hand(cls) -> Excitation:
        """A knuckle tap: soft tissue over bone (E ~ 1 MPa, 1 cm radius, ~60 g of finger and hand)."""
        return cls(name="hand", mass_kg=0.060, tip_radius_m=0.010, tip_modulus_pa=_modulus(1.0e6, 0.45),
                   speed_m_s=0.8, speed_jitter=0.2, position_jitter_m=0.005)

    def draw_speed(self, rng: np.random.Generator) -> float:
        """This strike's speed (log-normal around ``speed_m_s``)."""
        return self.speed_m_s * float(np.exp(self.speed_jitter * rng.standard_normal()))

    def jitter_point(self, hit: np.ndarray, normal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``hit`` moved by this striker's spread within the plane perpendicular to ``normal``."""
        offset = rng.normal(0.0, self.position_jitter_m, 3)
        n = np.asarray(normal, dtype=np.float64)
        norm = float(np.linalg.norm(n))
        if norm > 0:
            n = n / norm
            offset -= n * float(offset @ n)
        return np.asarray(hit, dtype=np.float64) + offset

    def contact(self, *, surface_modulus: float, struck_mass: float, speed: float,
                extra_stiffness: float | None = None, point_impedance: float | None = None) -> Contact:
        """The force pulse on a surface of indentation modulus ``surface_modulus`` (Pa) of a part of
        ``struck_mass`` (kg). In series with the Hertz contact: ``extra_stiffness`` (N/m), a linear spring
        (a drum head), and ``point_impedance`` (N s/m), a thin plate's local yielding, which alone would
        stop the striker within ~m/Z (a half-sine of the same impulse and peak lasts pi m / (2 Z))."""
        effective = 1.0 / (1.0 / self.tip_modulus_pa + 1.0 / surface_modulus)
        mass = self.mass_kg * struck_mass / (self.mass_kg + struck_mass)
        delta = (15.0 * mass * speed ** 2 / (16.0 * effective * math.sqrt(self.tip_radius_m))) ** 0.4
        duration = HERTZ_DURATION * delta / speed
        # series compliances: squared durations add (exact for linear springs; a first-order blend otherwise)
        if extra_stiffness is not None:
            duration = math.hypot(duration, math.pi * math.sqrt(mass / extra_stiffness))
        if point_impedance is not None:
            duration = math.hypot(duration, math.pi * mass / (2.0 * point_impedance))
        return Contact(duration_s=duration, peak_force_n=math.pi * mass * speed / duration)


def _modulus(young: float, poisson: float) -> float:
    return young / (1.0 - poisson ** 2)
