"""Vibration modes of the geometry primitives a part can be: their frequencies and point-force gains.

Each primitive gives its undamped angular mode frequencies (from the primitive's physics, scaling with
sqrt(E / rho), thickness and size) and, for a hit at a point with a contact normal, the gain of every
mode: the mode shape at the hit point times how well the normal drives the mode's direction of motion.
Mode shapes are normalised to unit mean square over the part, so every modal mass is the part's mass
and the gains alone carry the position dependence. Degenerate pairs of axisymmetric parts (shells,
circular plates, membranes, spheres) are aligned with the hit, as a point force excites them.

Primitives (physics and references in ``docs/acoustics.md``):

- ``FreeBar``: Euler-Bernoulli free-free bending in both transverse directions, torsion (boxes),
  longitudinal modes (a box or a long cylinder).
- ``FreePlate``: a thin rectangular Kirchhoff plate with free edges (Warburton's beam-function method).
- ``CircularPlate``: a thin free circular Kirchhoff plate (exact roots of the frequency equation).
- ``CylindricalShell``: a thin-walled open cylinder: inextensional ring modes and Donnell-Mushtari modes.
- ``HollowBox``: a thin-walled box: its faces as free plates of the wall thickness.
- ``SphericalShell``: a thin hollow sphere: membrane and bending branches of degree-n modes.
- ``SolidBlock``: a compact solid (box, cylinder, sphere): shear-wave modes of the stress-free solid.
- ``Membrane``: an ideal circular membrane under tension (Bessel zeros).
- ``TunedBar``: a ``FreeBar`` whose bending modes are tuned like an undercut xylophone or marimba bar.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from caver_cli.sim.materials import Material

OMEGA_MAX = 2.0 * math.pi * 20_500.0
"""Candidate modes are generated up to here (the audible cut at 20 kHz applies to damped frequencies)."""

CROSS_COUPLING = 0.1
"""Gain floor of a mode whose direction of motion is perpendicular to the contact normal: a real tool
meets a surface slightly off-normal and with friction, so no mode is driven exactly not at all."""

MAX_INDEX = 40
"""Per-index cap when enumerating 2-D/3-D mode families: bounds the candidate count of huge or soft parts
(the highest of those modes are far too damped or too weakly driven to be kept anyway)."""

QUADRATURE_NODES = 96
"""Gauss-Legendre nodes for radial normalisation integrals (exact for the ~12 oscillations of 20 kHz modes)."""

GainFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Family:
    """Modes with one formula: frequencies (K,) and the gains (K,) of a hit at (point, normal)."""

    omega: np.ndarray
    gain: GainFn


class Primitive:
    """Base of the primitives: families of modes, the part's mass, surface and volume, and its extent.

    ``hit`` and ``normal`` are in the part's own frame (metres, origin at the part's centre, the shape's
    axes): what the simulator's contact query reports.
    """

    kind = "primitive"

    point_impedance: float | None = None
    """Local point impedance (N s/m) a striker meets besides the Hertz contact: thin plates yield under the
    tool (their waves carry the push away), which lengthens the contact. None: locally rigid."""

    def __init__(self, families: list[Family], *, mass: float, area: float, volume: float) -> None:
        families = [f for f in families if f.omega.size]
        self.families = families
        self.omega = np.concatenate([f.omega for f in families]) if families else np.zeros(0)
        self.mass = mass
        self.area = area
        self.volume = volume

    def gains(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Gains (K,) of every mode for a unit point force at ``hit`` along ``normal``."""
        hit = self.clamp(np.asarray(hit, dtype=np.float64))
        normal = np.asarray(normal, dtype=np.float64)
        norm = float(np.linalg.norm(normal))
        normal = normal / norm if norm > 0 else np.array([0.0, 0.0, 1.0])
        if not self.families:
            return np.zeros(0)
        return np.concatenate([f.gain(hit, normal) for f in self.families])

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        """``hit`` moved onto or into the part (strike jitter may push it just past an edge)."""
        return hit


def coupling(component: np.ndarray | float) -> np.ndarray | float:
    """How much a normal with this component along a mode's motion drives it (see ``CROSS_COUPLING``)."""
    return np.maximum(np.abs(component), CROSS_COUPLING)


# ---------------------------------------------------------------- beam functions

@lru_cache(maxsize=64)
def free_beam_roots(count: int) -> np.ndarray:
    """beta_n L of the first ``count`` free-free Euler-Bernoulli modes: roots of cos(x) cosh(x) = 1
    (read-only: cached)."""
    n = np.arange(1, count + 1, dtype=np.float64)
    x = (n + 0.5) * math.pi
    for _ in range(8):  # Newton on f = cos x - 1/cosh x (well conditioned for every n)
        f = np.cos(x) - 1.0 / np.cosh(x)
        df = -np.sin(x) + np.tanh(x) / np.cosh(x)
        x = x - f / df
    x.flags.writeable = False
    return x


def free_beam_shape(beta: np.ndarray, u: float) -> np.ndarray:
    """Free-free beam mode shapes at ``u`` in [0, 1] (position / length), unit mean square.

    phi = cosh + cos - sigma (sinh + sin), written with exponentials that never overflow or cancel:
    cosh(x) - sigma sinh(x) = ((1 - sigma) e^x + (1 + sigma) e^-x) / 2 with 1 - sigma in closed form.
    """
    b = np.asarray(beta, dtype=np.float64)
    e = np.exp(-b)
    den = 0.5 * (1.0 - e * e) - np.sin(b) * e          # (sinh b - sin b) e^-b
    sigma = (0.5 * (1.0 + e * e) - np.cos(b) * e) / den
    one_minus = (np.cos(b) - np.sin(b) - e) / den       # (1 - sigma) e^b
    bu = b * u
    return (np.cos(bu) - sigma * np.sin(bu)
            + 0.5 * (one_minus * np.exp(b * (u - 1.0)) + (1.0 + sigma) * np.exp(-bu)))


def _cos_shape(index: np.ndarray, u: np.ndarray | float) -> np.ndarray:
    """cos(n pi u) normalised to unit mean square on [0, 1] (1 for n = 0)."""
    index = np.asarray(index)
    return np.where(index == 0, 1.0, math.sqrt(2.0)) * np.cos(index * math.pi * u)


def _unit(x: float, extent: float) -> float:
    """Centred coordinate -> [0, 1] along an extent."""
    return min(max(x / extent + 0.5, 0.0), 1.0)


# ---------------------------------------------------------------- bars

class FreeBar(Primitive):
    """A free-free bar: a box (length = longest side) or a cylinder along its axis (local z).

    Bending: w_n = (beta_n L)^2 / L^2 sqrt(E I / (rho A)) with I / A = t^2 / 12 for a rectangular section
    bent across its thickness t (and its width), r^2 / 4 for a round rod. Torsion (box):
    w_n = n pi / L sqrt(G K / (rho I_p)) (Saint-Venant constant K of a rectangle). Longitudinal:
    w_n = n pi / L sqrt(E / rho).
    """

    kind = "bar"

    def __init__(self, shape: str, size: tuple[float, ...], material: Material) -> None:
        self.shape = shape
        if shape == "box":
            order = np.argsort(size)
            self.axes = (int(order[0]), int(order[1]), int(order[2]))  # thickness, width, length
            t, w, length = (float(size[i]) for i in self.axes)
            area_section = t * w
            area = 2.0 * (t * w + t * length + w * length)
        else:  # cylinder along z
            radius, length = float(size[0]), float(size[1])
            self.axes = (0, 1, 2)
            t = w = 2.0 * radius
            area_section = math.pi * radius ** 2
            area = 2.0 * math.pi * radius * (radius + length)
        self.size = tuple(float(s) for s in size)
        self.length = length
        rho, young = material.density, material.youngs_modulus
        speed = math.sqrt(young / rho)
        families = []
        if shape == "box":
            for axis_index, depth in ((0, t), (1, w)):
                families.append(self._bending(speed * depth / math.sqrt(12.0), axis_index))
            families.append(self._torsion(material, t, w))
        else:
            families.append(self._bending(speed * radius / 2.0, None))
        families.append(self._longitudinal(speed))
        super().__init__(families, mass=rho * area_section * length, area=area, volume=area_section * length)

    def _bending(self, stiffness: float, axis_index: int | None) -> Family:
        """Bending modes across one section axis (``None``: a round rod, both planes at once)."""
        count = _count_until(lambda n: (free_beam_roots(n)[-1] / self.length) ** 2 * stiffness)
        beta = free_beam_roots(count)
        return Family(omega=(beta / self.length) ** 2 * stiffness,
                      gain=self._bending_gain(beta, axis_index))

    def _bending_gain(self, beta: np.ndarray, axis_index: int | None) -> GainFn:
        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            u = _unit(hit[self.axes[2]], self.length)
            if axis_index is None:
                drive = coupling(math.hypot(normal[0], normal[1]))
            else:
                drive = coupling(normal[self.axes[axis_index]])
            return free_beam_shape(beta, u) * drive
        return gain

    def _torsion(self, material: Material, t: float, w: float) -> Family:
        ratio = t / w
        k_section = w * t ** 3 * (1.0 / 3.0 - 0.21 * ratio * (1.0 - ratio ** 4 / 12.0))  # Roark, table 10.7
        polar = w * t * (w * w + t * t) / 12.0
        speed = math.sqrt(material.shear_modulus * k_section / (material.density * polar))
        n = np.arange(1, _count_linear(math.pi * speed / self.length) + 1)
        gyration = math.sqrt((w * w + t * t) / 12.0)
        it, iw, il = self.axes

        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            arm = hit[iw] * normal[it] - hit[it] * normal[iw]  # torque about the bar axis per unit force
            return _cos_shape(n, _unit(hit[il], self.length)) * arm / gyration
        return Family(omega=n * math.pi * speed / self.length, gain=gain)

    def _longitudinal(self, speed: float) -> Family:
        n = np.arange(1, _count_linear(math.pi * speed / self.length) + 1)
        il = self.axes[2]

        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            return _cos_shape(n, _unit(hit[il], self.length)) * coupling(normal[il])
        return Family(omega=n * math.pi * speed / self.length, gain=gain)

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to(self.shape, self.size, hit)


class TunedBar(FreeBar):
    """A xylophone/marimba bar: a free bar whose bending modes (across its thickness) are tuned.

    Makers undercut the middle of the bar's underside until the first overtone is a harmonic of the
    fundamental (3:1 for xylophones, 4:1 for marimbas; Fletcher & Rossing 1998, section 19.2). The
    undercut lowers the low modes most, so we set mode 1 to the pitch, mode 2 to ``ratio`` times it and
    keep the uniform bar's spacing above mode 2; ``omega_1`` is the damped (heard) fundamental, in rad/s.
    Mode shapes stay those of the free-free bar; the
    width-bending, torsional and longitudinal modes follow the bar's actual dimensions.
    """

    kind = "xylophone_bar"

    def __init__(self, size: tuple[float, ...], material: Material, *, omega_1: float, ratio: float) -> None:
        super().__init__("box", size, material)
        beta = free_beam_roots(40)
        target = omega_1 * np.concatenate([[1.0], ratio * (beta[1:] / beta[1]) ** 2])
        omega = target
        for _ in range(4):  # undamped frequencies whose damped frequencies sqrt(w^2 - d^2) hit the targets
            omega = np.sqrt(target ** 2 + material.decay_rate(omega) ** 2)
        keep = omega <= OMEGA_MAX
        self.families[0] = Family(omega=omega[keep], gain=self._bending_gain(beta[keep], 0))
        self.omega = np.concatenate([f.omega for f in self.families])


# ---------------------------------------------------------------- plates

def plate_impedance(material: Material, thickness: float) -> float:
    """Point impedance 8 sqrt(D rho h) of an infinite thin plate (real, frequency independent; Cremer,
    Heckl & Petersson 2005, section 5.3): the striker pushes a thin sheet away instead of indenting it."""
    nu = material.poisson
    rigidity = material.youngs_modulus * thickness ** 3 / (12.0 * (1.0 - nu * nu))
    return 8.0 * math.sqrt(rigidity * material.density * thickness)


# Warburton (1954) coefficients of free-free beam functions; index 0 = rigid translation, 1 = rigid rocking
_WARBURTON_FIXED = {0: (0.0, 0.0, 0.0), 1: (0.0, 0.0, 12.0 / math.pi ** 2), 2: (1.506, 1.248, 5.017)}


def _warburton(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """G, H, J of Warburton's frequency formula for free edges, for beam-function indices ``m``."""
    g = m - 0.5
    safe = np.maximum(g, 0.5)
    big_h = safe ** 2 * (1.0 - 2.0 / (safe * math.pi))
    big_j = safe ** 2 * (1.0 + 6.0 / (safe * math.pi))
    g, big_h, big_j = g.astype(float), big_h.copy(), big_j.copy()
    for index, (gv, hv, jv) in _WARBURTON_FIXED.items():
        g[m == index], big_h[m == index], big_j[m == index] = gv, hv, jv
    return g, big_h, big_j


def _beam_function(m: np.ndarray, u: float) -> np.ndarray:
    """Free-free beam functions of index m at u: 1 (m = 0), rocking (m = 1), bending mode m - 1 (m >= 2)."""
    out = np.ones(m.shape)
    out[m == 1] = math.sqrt(3.0) * (2.0 * u - 1.0)
    bend = m >= 2
    if np.any(bend):
        beta = free_beam_roots(int(m.max()) - 1)
        out[bend] = free_beam_shape(beta[m[bend] - 2], u)
    return out


class FreePlate(Primitive):
    """A thin rectangular Kirchhoff plate with free edges (a box whose smallest side is the thickness).

    Warburton's approximation: w_mn^2 = pi^4 D / (rho h a^4) [G_x^4 + G_y^4 (a/b)^4
    + 2 (a/b)^2 (nu H_x H_y + (1 - nu) J_x J_y)], D = E h^3 / (12 (1 - nu^2)), with products of
    free-free beam functions as mode shapes. The three rigid-body modes are dropped.
    """

    kind = "plate"

    def __init__(self, size: tuple[float, ...], material: Material) -> None:
        order = np.argsort(size)
        self.size = tuple(float(s) for s in size)
        self.axes = (int(order[0]), int(order[2]), int(order[1]))  # thickness, a (long), b
        h, a, b = (float(size[i]) for i in self.axes)
        nu = material.poisson
        plate_speed = math.sqrt(material.youngs_modulus / (material.density * 12.0 * (1.0 - nu * nu))) * h
        scale = math.pi ** 2 * plate_speed / a ** 2  # pi^2 sqrt(D / (rho h)) / a^2
        mx = min(MAX_INDEX, 2 + int(math.sqrt(OMEGA_MAX / scale)) + 1)
        my = min(MAX_INDEX, 2 + int(math.sqrt(OMEGA_MAX / scale) * b / a) + 1)
        m, n = (g.ravel() for g in np.meshgrid(np.arange(mx), np.arange(my), indexing="ij"))
        gx, hx, jx = _warburton(m)
        gy, hy, jy = _warburton(n)
        r = a / b
        omega2 = scale ** 2 * (gx ** 4 + gy ** 4 * r ** 4 + 2.0 * r * r * (nu * hx * hy + (1 - nu) * jx * jy))
        omega = np.sqrt(np.maximum(omega2, 0.0))
        keep = (omega > 0) & (omega <= OMEGA_MAX)
        self._m, self._n = m[keep], n[keep]
        self.dims = (h, a, b)
        family = Family(omega=omega[keep], gain=self._gain)
        super().__init__([family], mass=material.density * h * a * b, area=2.0 * a * b, volume=h * a * b)
        self.point_impedance = plate_impedance(material, h)

    def _gain(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        ih, ia, ib = self.axes
        _, a, b = self.dims
        phi = _beam_function(self._m, _unit(hit[ia], a)) * _beam_function(self._n, _unit(hit[ib], b))
        return phi * coupling(normal[ih])

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to("box", self.size, hit)


class CircularPlate(Primitive):
    """A thin free circular Kirchhoff plate (a flat cylinder: radius a, thickness = its height).

    Modes W = [J_n(x r/a) + C I_n(x r/a)] cos(n theta), w = x^2 / a^2 sqrt(D / (rho h)); the roots x of
    the free-edge frequency equation (zero radial moment and Kirchhoff shear at r = a; Leissa 1969,
    "Vibration of Plates", NASA SP-160, section 2.1.3) are found numerically for the material's nu.
    """

    kind = "plate"

    def __init__(self, size: tuple[float, ...], material: Material) -> None:
        radius, h = float(size[0]), float(size[1])
        self.size = (radius, h)
        nu = material.poisson
        plate_speed = math.sqrt(material.youngs_modulus / (material.density * 12.0 * (1.0 - nu * nu))) * h
        x_max = radius * math.sqrt(OMEGA_MAX / plate_speed)
        orders, roots, coeffs = _circular_plate_roots(nu, x_max)
        self._n, self._x, self._c = orders, roots, coeffs
        self._norm = _circular_plate_norms(orders, roots, coeffs)
        family = Family(omega=roots ** 2 / radius ** 2 * plate_speed, gain=self._gain)
        area = math.pi * radius ** 2
        super().__init__([family], mass=material.density * area * h, area=2.0 * area, volume=area * h)
        self.point_impedance = plate_impedance(material, h)

    def _gain(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        from scipy import special

        rho = min(math.hypot(hit[0], hit[1]) / self.size[0], 1.0)
        w = special.jv(self._n, self._x * rho) + self._c * special.iv(self._n, self._x * rho)
        return w * self._norm * coupling(normal[2])

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to("cylinder", self.size, hit)


def _plate_edge_terms(n: np.ndarray, x: np.ndarray, nu: float) -> tuple[np.ndarray, ...]:
    """Radial moment and Kirchhoff shear at the edge of the J and I parts (I exponentially scaled)."""
    from scipy import special

    jn, i_n = special.jv(n, x), special.ive(n, x)
    jd = special.jv(n - 1, x) - n / x * jn    # J_n' = J_{n-1} - (n/x) J_n
    i_d = special.ive(n - 1, x) - n / x * i_n  # I_n' = I_{n-1} - (n/x) I_n (both scaled by e^-x)
    jdd = -jd / x - (1.0 - n * n / (x * x)) * jn
    idd = -i_d / x + (1.0 + n * n / (x * x)) * i_n
    m_j = jdd + nu * (jd / x - n * n * jn / (x * x))
    m_i = idd + nu * (i_d / x - n * n * i_n / (x * x))
    v_j = -jd - (1.0 - nu) * n * n * (jd / (x * x) - jn / x ** 3)
    v_i = i_d - (1.0 - nu) * n * n * (i_d / (x * x) - i_n / x ** 3)
    return m_j, m_i, v_j, v_i


def _circular_plate_roots(nu: float, x_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, x, C) of every free circular plate mode with x <= x_max (rigid modes excluded)."""
    def det(n: np.ndarray, x: np.ndarray) -> np.ndarray:
        m_j, m_i, v_j, v_i = _plate_edge_terms(n, x, nu)
        return m_j * v_i - m_i * v_j

    n, x = _grid_roots(det, min(MAX_INDEX, int(x_max) + 2), 0.3, x_max)
    m_j, m_i, _, _ = _plate_edge_terms(n.astype(float), x, nu)
    return n, x, -m_j / m_i * np.exp(-x)  # C for the unscaled I_n


def _grid_roots(f: Callable[[np.ndarray, np.ndarray], np.ndarray], orders: int, x_min: float,
                x_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Every root x in (x_min, x_max] of the continuous f(n, x) for n = 0 .. orders - 1.

    Sign changes on a grid of step 0.2 (roots of one order lie ~pi apart) bracket the roots; all brackets
    are then bisected together, vectorised.
    """
    grid = np.linspace(x_min, max(x_max, x_min + 1.0), max(50, int(5 * (x_max - x_min))))
    n_grid, x_grid = np.meshgrid(np.arange(orders, dtype=float), grid, indexing="ij")
    values = f(n_grid, x_grid)
    rows, cols = np.nonzero(np.sign(values[:, :-1]) * np.sign(values[:, 1:]) < 0)
    n = rows.astype(float)
    lo, hi = grid[cols], grid[cols + 1]
    f_lo = f(n, lo)
    for _ in range(38):  # bracket width 0.2 / 2^38 ~ 1e-12
        mid = 0.5 * (lo + hi)
        f_mid = f(n, mid)
        left = np.sign(f_mid) == np.sign(f_lo)
        lo, f_lo, hi = np.where(left, mid, lo), np.where(left, f_mid, f_lo), np.where(left, hi, mid)
    return rows, 0.5 * (lo + hi)


def _circular_plate_norms(n: np.ndarray, x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Factors that give the hit-aligned mode (pair) unit mean square over the disc."""
    from scipy import special

    rho, weights = _gauss_legendre(QUADRATURE_NODES)
    w = special.jv(n[:, None], x[:, None] * rho) + c[:, None] * special.iv(n[:, None], x[:, None] * rho)
    radial = (w * w * rho) @ weights  # int_0^1 W^2 rho d rho
    return 1.0 / np.sqrt(np.where(n == 0, 2.0, 1.0) * radial)


@lru_cache(maxsize=4)
def _gauss_legendre(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights on [0, 1]."""
    nodes, weights = np.polynomial.legendre.leggauss(count)
    return 0.5 * (nodes + 1.0), 0.5 * weights


# ---------------------------------------------------------------- shells

class CylindricalShell(Primitive):
    """A thin-walled cylinder (mug, glass, can, bottle, pipe): local z is its axis, open ends.

    Ring (inextensional) modes, n >= 2 (Love; Soedel 2004, "Vibrations of Shells and Plates", ch. 5):
    w_n = sqrt(E / (rho (1 - nu^2))) h / (sqrt(12) R^2) n (n^2 - 1) / sqrt(n^2 + 1).
    Modes with m axial half-waves (Donnell-Mushtari-Vlasov, lambda = m pi R / L):
    w^2 = E / (rho R^2 (1 - nu^2)) [(1 - nu^2) lambda^4 / (lambda^2 + n^2)^2 + h^2 (lambda^2 + n^2)^2 / (12 R^2)].
    R is the mid-surface radius. Free ends are approximated by axial shapes cos(m pi z / L).
    """

    kind = "shell"

    def __init__(self, size: tuple[float, ...], material: Material, *, thickness: float) -> None:
        outer, length = float(size[0]), float(size[1])
        self.size = (outer, length)
        h = thickness
        radius = outer - 0.5 * h
        nu = material.poisson
        c_plate = math.sqrt(material.youngs_modulus / (material.density * (1.0 - nu * nu)))
        ring_n = np.arange(2, MAX_INDEX + 1, dtype=float)
        ring = c_plate * h / (math.sqrt(12.0) * radius ** 2) * ring_n * (ring_n ** 2 - 1) / np.sqrt(ring_n ** 2 + 1)
        m, n = (g.ravel().astype(float) for g in np.meshgrid(np.arange(1, MAX_INDEX + 1), np.arange(0, MAX_INDEX + 1),
                                                             indexing="ij"))
        lam = m * math.pi * radius / length
        k2 = lam ** 2 + n ** 2
        omega_mn = c_plate / radius * np.sqrt((1 - nu * nu) * lam ** 4 / k2 ** 2 + h * h * k2 ** 2 / (12 * radius ** 2))
        ring_keep = ring <= OMEGA_MAX
        mn_keep = omega_mn <= OMEGA_MAX
        self.length = length
        self._ring_n = ring_n[ring_keep]
        self._m, self._n = m[mn_keep].astype(int), n[mn_keep].astype(int)
        families = [Family(omega=ring[ring_keep], gain=self._ring_gain),
                    Family(omega=omega_mn[mn_keep], gain=self._axial_gain)]
        wall = 2.0 * math.pi * radius * h * length
        super().__init__(families, mass=material.density * wall, area=2.0 * math.pi * outer * length,
                         volume=math.pi * outer ** 2 * length)

    def _ring_gain(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        return np.full(self._ring_n.shape, math.sqrt(2.0) * coupling(math.hypot(normal[0], normal[1])))

    def _axial_gain(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        angular = np.where(self._n == 0, 1.0, math.sqrt(2.0))
        axial = _cos_shape(self._m, _unit(hit[2], self.length))
        return angular * axial * coupling(math.hypot(normal[0], normal[1]))

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to("cylinder", self.size, hit)


class HollowBox(Primitive):
    """A thin-walled box (a toolbox, a toy, a plastic crate): six free plates of the wall thickness.

    Each pair of opposite faces contributes the modes of a free rectangular plate (``FreePlate``) of that
    face's size; a hit drives the face it lands on (by its normal) and the others only through the edges
    (``CROSS_COUPLING``). Gains are scaled by the part's wall mass over the face's, since each face
    vibrates with its own modal mass.
    """

    kind = "shell"

    def __init__(self, size: tuple[float, ...], material: Material, *, thickness: float) -> None:
        self.size = tuple(float(s) for s in size)
        faces = []
        for axis in range(3):
            sides = list(self.size)
            sides[axis] = thickness
            faces.append(FreePlate(tuple(sides), material))
        total = sum(2.0 * face.mass for face in faces)
        families = [Family(omega=face.omega, gain=self._face_gain(face, total / face.mass)) for face in faces]
        volume = float(np.prod(self.size))
        super().__init__(families, mass=total, area=2.0 * sum(face.area / 2.0 for face in faces), volume=volume)
        self.point_impedance = plate_impedance(material, thickness)

    @staticmethod
    def _face_gain(face: FreePlate, mass_ratio: float) -> GainFn:
        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            return face.gains(hit, normal) * mass_ratio
        return gain

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to("box", self.size, hit)


class SphericalShell(Primitive):
    """A thin hollow sphere (a ball): degree-n modes, all 2n + 1 orientations aligned with the hit.

    Omega = w a / c_p with c_p = sqrt(E / (rho (1 - nu^2))): the membrane (extensional) lower branch
    Omega_m^2 = [(1 + 3 nu + L) - sqrt((1 + 3 nu + L)^2 - 4 (1 - nu^2)(L - 2))] / 2, L = n (n + 1)
    (A. Kalnins, J. Acoust. Soc. Am. 36, 1964; Junger & Feit 1986, section 7.3), plus the bending term
    Omega_b^2 = h^2 / (12 a^2) (L - 2)^2, added as in Donnell's shell theory; n >= 2 (n = 1 is rigid).
    """

    kind = "shell"

    def __init__(self, size: tuple[float, ...], material: Material, *, thickness: float) -> None:
        outer = float(size[0])
        self.size = (outer,)
        radius = outer - 0.5 * thickness
        nu = material.poisson
        c_plate = math.sqrt(material.youngs_modulus / (material.density * (1.0 - nu * nu)))
        n = np.arange(2, 2 * MAX_INDEX, dtype=float)
        big_l = n * (n + 1)
        b = 1 + 3 * nu + big_l
        membrane = 0.5 * (b - np.sqrt(b * b - 4 * (1 - nu * nu) * (big_l - 2)))
        bending = thickness ** 2 / (12 * radius ** 2) * (big_l - 2) ** 2
        omega = c_plate / radius * np.sqrt(membrane + bending)
        keep = omega <= OMEGA_MAX
        self._n = n[keep]
        family = Family(omega=omega[keep], gain=self._gain)
        area = 4.0 * math.pi * outer ** 2
        super().__init__([family], mass=material.density * 4.0 * math.pi * radius ** 2 * thickness, area=area,
                         volume=4.0 / 3.0 * math.pi * outer ** 3)

    def _gain(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        radial = float(hit @ normal) / max(float(np.linalg.norm(hit)), 1e-12)
        return np.sqrt(2 * self._n + 1) * coupling(radial)

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to("sphere", self.size, hit)


# ---------------------------------------------------------------- compact solids

class SolidBlock(Primitive):
    """A compact solid (box, cylinder or sphere) with stress-free surfaces.

    Its modes are approximated by the Neumann eigenmodes of the shape (the scalar wave equation with
    zero normal derivative at the surface) travelling at the shear-wave speed sqrt(G / rho): the lowest
    modes of free elastic cubes, cylinders and spheres lie within ~20 % of this (resonant ultrasound
    spectroscopy; Visscher et al. 1991, J. Acoust. Soc. Am. 90, 2154). Box: k^2 = pi^2 sum (l_i / L_i)^2,
    shapes prod cos(l_i pi u_i). Cylinder: k^2 = (j'_ns / R)^2 + (p pi / H)^2. Sphere: k = z'_ls / R
    (zeros of the spherical Bessel derivative), all 2l + 1 orientations aligned with the hit.
    """

    kind = "block"

    def __init__(self, shape: str, size: tuple[float, ...], material: Material) -> None:
        self.shape = shape
        self.size = tuple(float(s) for s in size)
        speed = math.sqrt(material.shear_modulus / material.density)
        k_max = OMEGA_MAX / speed
        if shape == "box":
            family, volume, area = self._box(k_max)
        elif shape == "cylinder":
            family, volume, area = self._cylinder(k_max)
        else:
            family, volume, area = self._sphere(k_max)
        family = Family(omega=family.omega * speed, gain=family.gain)
        super().__init__([family], mass=material.density * volume, area=area, volume=volume)

    def _box(self, k_max: float) -> tuple[Family, float, float]:
        sx, sy, sz = self.size
        ranges = [np.arange(min(MAX_INDEX // 3, int(k_max * s / math.pi)) + 1) for s in self.size]
        lx, ly, lz = (g.ravel() for g in np.meshgrid(*ranges, indexing="ij"))
        k = math.pi * np.sqrt((lx / sx) ** 2 + (ly / sy) ** 2 + (lz / sz) ** 2)
        keep = (k > 0) & (k <= k_max)
        lx, ly, lz, k = lx[keep], ly[keep], lz[keep], k[keep]

        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            return (_cos_shape(lx, _unit(hit[0], sx)) * _cos_shape(ly, _unit(hit[1], sy))
                    * _cos_shape(lz, _unit(hit[2], sz)))
        return Family(omega=k, gain=gain), sx * sy * sz, 2.0 * (sx * sy + sx * sz + sy * sz)

    def _cylinder(self, k_max: float) -> tuple[Family, float, float]:
        from scipy import special

        radius, height = self.size
        rows = []
        for n in range(MAX_INDEX // 3 + 1):
            zeros = special.jnp_zeros(n, MAX_INDEX // 4)
            if n == 0:
                zeros = np.concatenate([[0.0], zeros])  # the radially uniform family
            for j in zeros[zeros / radius <= k_max]:
                for p in range(min(MAX_INDEX // 3, int(k_max * height / math.pi)) + 1):
                    rows.append((n, j, p))
        table = np.array(rows, dtype=float).reshape(-1, 3)
        n, j, p = table[:, 0].astype(int), table[:, 1], table[:, 2].astype(int)
        k = np.sqrt((j / radius) ** 2 + (p * math.pi / height) ** 2)
        keep = (k > 0) & (k <= k_max)
        n, j, p, k = n[keep], j[keep], p[keep], k[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            radial = np.where(j > 0, 0.5 * (1.0 - n * n / np.where(j > 0, j * j, 1.0)) * special.jv(n, j) ** 2, 0.5)
        norm = 1.0 / np.sqrt(np.where(n == 0, 2.0, 1.0) * radial)

        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            rho = min(math.hypot(hit[0], hit[1]) / radius, 1.0)
            return special.jv(n, j * rho) * norm * _cos_shape(p, _unit(hit[2], height))
        volume = math.pi * radius ** 2 * height
        return Family(omega=k, gain=gain), volume, 2.0 * math.pi * radius * (radius + height)

    def _sphere(self, k_max: float) -> tuple[Family, float, float]:
        from scipy import special

        (radius,) = self.size
        degrees, zeros = _spherical_neumann_zeros(k_max * radius)
        rho, weights = _gauss_legendre(QUADRATURE_NODES)
        j = special.spherical_jn(degrees[:, None], zeros[:, None] * rho)
        radial = (j * j * rho * rho) @ weights
        norm = np.sqrt((2 * degrees + 1) / (3.0 * radial))

        def gain(hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
            depth = min(float(np.linalg.norm(hit)) / radius, 1.0)
            return special.spherical_jn(degrees, zeros * depth) * norm
        volume = 4.0 / 3.0 * math.pi * radius ** 3
        return Family(omega=zeros / radius, gain=gain), volume, 4.0 * math.pi * radius ** 2

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to(self.shape, self.size, hit)


def _spherical_neumann_zeros(x_max: float) -> tuple[np.ndarray, np.ndarray]:
    """(l, z) with j_l'(z) = 0, 0 < z <= x_max, l < MAX_INDEX // 2."""
    from scipy import special

    def derivative(degree: np.ndarray, x: np.ndarray) -> np.ndarray:
        return special.spherical_jn(degree.astype(int), x, derivative=True)

    return _grid_roots(derivative, MAX_INDEX // 2, 0.5, x_max)


# ---------------------------------------------------------------- membranes

class Membrane(Primitive):
    """An ideal circular membrane (a drum head on top of a cylinder part: the face at local z = +h/2).

    w_mn = j_mn c / a with c = sqrt(T / sigma) (tension T in N/m, areal density sigma in kg/m^2) and
    j_mn the n-th zero of J_m; shapes J_m(j_mn r / a) cos(m theta) (Fletcher & Rossing 1998, ch. 3.5).
    """

    kind = "membrane"

    def __init__(self, size: tuple[float, ...], *, tension: float, areal_density: float) -> None:
        from scipy import special

        radius = float(size[0])
        self.size = (radius, float(size[1]))
        self.speed = math.sqrt(tension / areal_density)
        self.tension = tension
        rows = []
        for m in range(MAX_INDEX // 2):
            for s, j in enumerate(special.jn_zeros(m, MAX_INDEX // 2)):
                if j * self.speed / radius <= OMEGA_MAX:
                    rows.append((m, s, j))
        table = np.array(rows, dtype=float).reshape(-1, 3)
        self._m, self._j = table[:, 0].astype(int), table[:, 2]
        norm = np.abs(special.jv(self._m + 1, self._j))
        self._norm = np.where(self._m == 0, 1.0, math.sqrt(2.0)) / norm
        family = Family(omega=self._j * self.speed / radius, gain=self._gain)
        area = math.pi * radius ** 2
        super().__init__([family], mass=areal_density * area, area=area, volume=area * self.size[1])

    def _gain(self, hit: np.ndarray, normal: np.ndarray) -> np.ndarray:
        from scipy import special

        rho = min(math.hypot(hit[0], hit[1]) / self.size[0], 1.0)
        return special.jv(self._m, self._j * rho) * self._norm * coupling(normal[2])

    def point_stiffness(self, tip_radius: float) -> float:
        """Static stiffness (N/m) a small tip of this radius meets at the centre: 2 pi T / ln(a / r0)."""
        return 2.0 * math.pi * self.tension / math.log(max(self.size[0] / tip_radius, 1.5))

    def clamp(self, hit: np.ndarray) -> np.ndarray:
        return _clamp_to("cylinder", self.size, hit)


# ---------------------------------------------------------------- helpers

def _count_until(omega_of_count: Callable[[int], float]) -> int:
    """Smallest n whose n-th mode exceeds ``OMEGA_MAX`` (at least 1, at most 60)."""
    n = 1
    while n < 60 and omega_of_count(n) <= OMEGA_MAX:
        n += 1
    return n


def _count_linear(omega_1: float) -> int:
    """Modes n * omega_1 up to ``OMEGA_MAX`` (at most 60)."""
    return int(min(60, OMEGA_MAX // omega_1))


def _clamp_to(shape: str, size: tuple[float, ...], hit: np.ndarray) -> np.ndarray:
    hit = np.array(hit, dtype=np.float64)
    if shape == "box":
        half = 0.5 * np.asarray(size)
        return np.clip(hit, -half, half)
    if shape == "cylinder":
        radius, height = size
        r = math.hypot(hit[0], hit[1])
        if r > radius:
            hit[:2] *= radius / r
        hit[2] = min(max(hit[2], -0.5 * height), 0.5 * height)
        return hit
    r = float(np.linalg.norm(hit))
    return hit * (size[0] / r) if r > size[0] else hit
