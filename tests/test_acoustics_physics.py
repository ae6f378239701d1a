"""Mode frequencies and shapes of the primitives against closed-form physics and published tables."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from caver_cli.sim import modal
from caver_cli.sim.excitation import Contact, Excitation
from caver_cli.sim.materials import load_materials
from caver_cli.sim.synthesis import pulse_integral, render


@pytest.fixture(scope="module")
def materials():
    return load_materials()


def test_free_beam_roots_and_shapes_are_the_textbook_ones():
    roots = modal.free_beam_roots(5)
    # Blevins, "Formulas for natural frequency and mode shape", table 8-1 (free-free)
    assert roots == pytest.approx([4.73004074, 7.85320462, 10.9956078, 14.1371655, 17.2787597], rel=1e-8)
    u = np.linspace(0.0, 1.0, 20001)
    shapes = np.array([modal.free_beam_shape(roots, x) for x in u])
    assert np.mean(shapes ** 2, axis=0) == pytest.approx(np.ones(5), abs=1e-3)  # unit mean square
    assert np.abs(shapes[0]) == pytest.approx(np.full(5, 2.0))  # free ends move twice the RMS
    # mode 1 has its nodes at 0.224 L and 0.776 L
    nodes = u[np.nonzero(np.diff(np.sign(shapes[:, 0])))[0]]
    assert nodes == pytest.approx([0.2242, 0.7758], abs=2e-4)


def test_bar_frequencies_follow_euler_bernoulli_scaling(materials):
    wood = materials["wood"]
    bar = modal.FreeBar("box", (0.3, 0.04, 0.02), wood)
    first = bar.families[0].omega[0] / (2 * math.pi)   # bending across the 2 cm thickness
    speed = math.sqrt(wood.youngs_modulus / wood.density)
    expected = 4.73004074 ** 2 / (2 * math.pi * 0.3 ** 2) * speed * 0.02 / math.sqrt(12)
    assert first == pytest.approx(expected, rel=1e-7)
    thicker = modal.FreeBar("box", (0.3, 0.04, 0.03), wood).families[0].omega[0] / (2 * math.pi)
    longer = modal.FreeBar("box", (0.6, 0.04, 0.02), wood).families[0].omega[0] / (2 * math.pi)
    stiffer = modal.FreeBar("box", (0.3, 0.04, 0.02), replace(wood, youngs_modulus=4 * wood.youngs_modulus))
    assert thicker / first == pytest.approx(1.5)                   # ~ thickness
    assert longer / first == pytest.approx(0.25)                   # ~ 1 / L^2
    assert stiffer.families[0].omega[0] / (2 * math.pi) / first == pytest.approx(2.0)  # ~ sqrt(E / rho)


def test_circular_plate_roots_match_leissa():
    # Leissa 1969 (NASA SP-160), free circular plate, nu = 0.33: lambda^2 for (n nodal diameters, s circles)
    n, x, _ = modal._circular_plate_roots(0.33, 7.0)
    table = {(2, 5.253), (0, 9.084), (3, 12.23), (1, 20.52), (4, 21.6), (5, 33.1), (2, 35.25), (0, 38.55)}
    found = sorted(zip(x ** 2, n))
    for (lam2, order), (expected_order, expected) in zip(found, sorted(table, key=lambda t: t[1])):
        assert order == expected_order
        assert lam2 == pytest.approx(expected, rel=5e-3)


def test_membrane_partials_are_bessel_zero_ratios():
    drum = modal.Membrane((0.15, 0.1), tension=2000.0, areal_density=0.26)
    f = np.sort(drum.omega) / drum.omega.min()
    assert f[:6] == pytest.approx([1.0, 1.593, 2.136, 2.295, 2.653, 2.917], rel=2e-3)  # j_mn / j_01
    assert drum.omega.min() == pytest.approx(2.404826 * math.sqrt(2000 / 0.26) / 0.15, rel=1e-6)


def test_ring_modes_of_a_shell(materials):
    ceramic = materials["ceramic"]
    shell = modal.CylindricalShell((0.04, 0.1), ceramic, thickness=0.004)
    radius, h, nu = 0.038, 0.004, ceramic.poisson
    c = math.sqrt(ceramic.youngs_modulus / (ceramic.density * (1 - nu * nu)))
    n = np.array([2.0, 3.0])
    expected = c * h / (math.sqrt(12) * radius ** 2) * n * (n * n - 1) / np.sqrt(n * n + 1)
    assert shell.families[0].omega[:2] == pytest.approx(expected)
    thinner = modal.CylindricalShell((0.04, 0.1), ceramic, thickness=0.002).families[0].omega[0]
    assert thinner < 0.55 * shell.families[0].omega[0]


def test_solid_block_and_sphere_modes(materials):
    steel = materials["steel"]
    shear = math.sqrt(steel.shear_modulus / steel.density)
    cube = modal.SolidBlock("box", (0.2, 0.2, 0.2), steel)
    assert cube.omega.min() == pytest.approx(math.pi * shear / 0.2)
    sphere = modal.SolidBlock("sphere", (0.1,), steel)
    assert sphere.omega.min() == pytest.approx(2.0816 * shear / 0.1, rel=1e-4)  # first zero of j_1'


def test_gains_depend_on_where_a_bar_is_hit(materials):
    bar = modal.FreeBar("box", (0.3, 0.04, 0.02), materials["wood"])
    up = np.array([0.0, 0.0, 1.0])
    centre = bar.families[0].gain(np.array([0.0, 0.0, 0.01]), up)
    node = bar.families[0].gain(np.array([0.3 * (0.2242 - 0.5), 0.0, 0.01]), up)
    end = bar.families[0].gain(np.array([-0.15, 0.0, 0.01]), up)
    assert abs(centre[1]) < 1e-9          # antisymmetric mode 2: silent at the centre
    assert abs(node[0]) < 1e-3 < abs(centre[0])  # mode 1's node
    assert np.all(np.abs(end[:5]) == pytest.approx(2.0))  # free end: every mode at twice its RMS
    side = bar.families[0].gain(np.array([0.0, 0.02, 0.0]), np.array([0.0, 1.0, 0.0]))
    assert np.abs(side).max() <= modal.CROSS_COUPLING * 2 + 1e-9  # a side hit barely drives thickness bending


def test_block_synthesis_is_the_exact_modal_response():
    rng = np.random.default_rng(0)
    omega = 2 * np.pi * rng.uniform(100, 15000, 30)
    lam = -0.5 * (300 + 8e-6 * omega ** 2) + 1j * omega
    weights = rng.normal(size=30) + 1j * rng.normal(size=30)
    for contact in (Contact(0.0027, 30.0), Contact(8e-5, 900.0)):
        y = render(lam, weights, contact, 3000)
        t = np.arange(3000) / 44100
        direct = (weights[:, None] * np.exp(np.outer(lam, t))
                  * pulse_integral(lam, contact, np.minimum(t, contact.duration_s))).sum(axis=0).imag
        assert np.max(np.abs(y - direct)) <= 1e-9 * np.max(np.abs(direct))


def test_pulse_integral_is_the_force_impulse_at_low_frequency():
    contact = Contact(0.001, 50.0)
    g = pulse_integral(np.array([-1e-3 + 1e-3j]), contact, contact.duration_s)
    assert abs(g[0]) == pytest.approx(2 * 50.0 * 0.001 / math.pi, rel=1e-4)  # int of a half-sine


def test_hertz_contact_is_longer_on_soft_materials(materials):
    tool = Excitation.impact_tool()
    durations = {name: tool.contact(surface_modulus=materials[name].contact_modulus, struck_mass=0.3,
                                    speed=1.0).duration_s for name in ("steel", "ceramic", "wood", "rubber")}
    assert durations["steel"] < durations["ceramic"] < durations["wood"] < durations["rubber"]
    assert 5e-5 < durations["steel"] < 2e-4 and 1e-3 < durations["rubber"] < 5e-3
    contact = tool.contact(surface_modulus=materials["wood"].contact_modulus, struck_mass=0.3, speed=1.0)
    impulse = 2 * contact.peak_force_n * contact.duration_s / math.pi
    reduced = tool.mass_kg * 0.3 / (tool.mass_kg + 0.3)
    assert impulse == pytest.approx(2 * reduced * 1.0)  # elastic rebound
    thin = tool.contact(surface_modulus=materials["steel"].contact_modulus, struck_mass=0.06, speed=1.0,
                        point_impedance=modal.plate_impedance(materials["steel"], 0.0004))
    assert thin.duration_s > 10 * durations["steel"]  # a thin sheet yields under the tool
