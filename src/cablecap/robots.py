"""Built-in robots, defined from the paper's numbers (see docs/reproduction.md).

- :func:`paper_planar`: the 2-link, 4-cable planar robot of Section 5.2 (Table 1).
- :func:`paper_spatial`: the 6-DoF, 7-cable spatial robot of Section 5.3.
"""

from __future__ import annotations

from collections.abc import Callable

from .model import Attachment, Cable, Link, Robot


def paper_planar() -> Robot:
    """The paper's planar 2-link, 4-cable robot (Section 5.2, Table 1).

    Modelled in the XZ plane as CASPR does: revolute joints ``R_Y``, link frames along
    +z, gravity -z. Links are 1 m, 1 kg uniform rods (centre of mass at 0.5 m, inertia
    1/12 kg m^2 about the joint axis). Cable i runs from base point A_i on the base line to
    B_i, given relative to the link's centre of mass as in Table 1: (+-0.1 across, +0.3
    along). Forces 0..250 N. Coordinates q1, q2 in rad.
    """
    rod = ((1 / 12, 0.0, 0.0), (0.0, 1 / 12, 0.0), (0.0, 0.0, 0.0))
    links = (
        Link("link 1", "R_Y", parent=0, location=(0, 0, 0), mass=1.0, com=(0, 0, 0.5), inertia=rod),
        Link(
            "link 2", "R_Y", parent=1, location=(0, 0, 1.0), mass=1.0, com=(0, 0, 0.5), inertia=rod
        ),
    )
    # Table 1: r_OA_i and r_G_jB_i (across the link, along the link).
    table = (
        ("cable 1", -0.5, 1, -0.1),
        ("cable 2", -1.5, 2, -0.1),
        ("cable 3", 0.5, 1, 0.1),
        ("cable 4", 1.5, 2, 0.1),
    )
    cables = tuple(
        Cable(
            name,
            (
                Attachment(0, (ax, 0.0, 0.0)),
                Attachment(link, (bx, 0.0, 0.3), reference="com"),
            ),
            f_min=0.0,
            f_max=250.0,
        )
        for name, ax, link, bx in table
    )
    return Robot("paper-planar", links, cables, gravity=(0.0, 0.0, -9.81))


def paper_spatial() -> Robot:
    """The paper's 6-DoF, 7-cable spatial robot (Section 5.3).

    One rigid body with a ``SPATIAL_EULER_XYZ`` joint, q = (x, y, z, a, b, c) in m and rad,
    R = Rx(a) Ry(b) Rz(c). 1 kg spread uniformly over a 0.3 x 0.2 x 0.1 m box (centre of
    mass at the body origin). Base points on the 1 m cube frame, platform points at the
    box's corners and an edge midpoint (the CASPR ``spatial7cable`` geometry), forces
    0..1000 N on all seven cables, gravity -Z.
    """
    m, a, b, c = 1.0, 0.3, 0.2, 0.1
    inertia = (
        (m * (b * b + c * c) / 12, 0.0, 0.0),
        (0.0, m * (a * a + c * c) / 12, 0.0),
        (0.0, 0.0, m * (a * a + b * b) / 12),
    )
    body = Link(
        "platform",
        "SPATIAL_EULER_XYZ",
        mass=m,
        inertia=inertia,
        q_min=(0.0, 0.0, 0.0, -1.5707963267948966, -1.5707963267948966, -1.5707963267948966),
        q_max=(1.0, 1.0, 1.0, 1.5707963267948966, 1.5707963267948966, 1.5707963267948966),
    )
    geometry = (
        ((0.0, 0.0, 1.0), (-0.15, -0.10, 0.05)),
        ((1.0, 0.0, 1.0), (0.15, -0.10, 0.05)),
        ((1.0, 1.0, 1.0), (0.15, 0.10, 0.05)),
        ((0.0, 1.0, 1.0), (-0.15, 0.10, 0.05)),
        ((0.5, 0.0, 0.0), (0.0, -0.10, -0.05)),
        ((1.0, 1.0, 0.0), (0.15, 0.10, -0.05)),
        ((0.0, 1.0, 0.0), (-0.15, 0.10, -0.05)),
    )
    cables = tuple(
        Cable(f"cable {i}", (Attachment(0, base), Attachment(1, plat)), 0.0, 1000.0)
        for i, (base, plat) in enumerate(geometry, start=1)
    )
    return Robot("paper-spatial", (body,), cables, gravity=(0.0, 0.0, -9.81))


#: Built-in robots by CLI name.
BUILTIN: dict[str, Callable[[], Robot]] = {
    "paper-planar": paper_planar,
    "paper-spatial": paper_spatial,
}
