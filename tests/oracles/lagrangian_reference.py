"""An independent derivation of the hopper's equations of motion, eqs. (6)-(19).

Built with sympy by the Lagrange method from the paper's kinematics written out
by hand, never from Pinocchio:

* position vectors of eq. (6), with the contact points read as
  ``0p_Hi = [d_i, 0, s_i]`` (the paper prints ``c3`` where the table's ``s_i``
  is meant),
* rotations ``R_y`` of eq. (9), chained as in eq. (8),
* kinetic energy of eq. (14) with the planar inertia ``I_yy`` of each link
  about its centre of mass and the angular velocities of eq. (10); the CoM
  velocities are the time derivatives of the eq. (6) positions in {O_b}
  (the same speeds as the body-frame recursion of eqs. (11)-(13), without
  its typos), potential energy of eq. (15) with the gravity of eq. (17),
* generalized contact forces by virtual work, eq. (18).

All parameters are plain numbers (:class:`PaperParameters`); the derivation is
cached per parameter set, so it runs once per test session.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import sympy as sp

#: The parameter table of Section IV (SI units). ``com`` holds (a_i, c_i) and
#: ``contacts`` holds (d_i, s_i) for the heel H1 and the toe H2.
PAPER_TABLE: dict[str, float] = {
    "m0": 0.3,
    "m1": 0.3,
    "m2": 0.3,
    "m3": 10.0,
    "l0": 0.05,
    "l1": 0.3,
    "l2": 0.3,
    "a0": 0.0,
    "c0": 0.05 / 2,
    "a1": 0.0,
    "c1": 0.3 / 2,
    "a2": 0.0,
    "c2": 0.3 / 2,
    "a3": 0.0,
    "c3": 0.0,
    "d1": -0.1,
    "s1": -0.05,
    "d2": 0.1,
    "s2": -0.05,
    "g": 9.81,
    "L0": 0.5196,
}

#: URDF link of each paper link 0..3.
LINK_NAMES: tuple[str, str, str, str] = ("foot", "shank", "thigh", "body")


@dataclass(frozen=True)
class PaperParameters:
    """Numbers the derivation needs (hashable, so the derivation can be cached).

    Attributes:
        masses: m_0 .. m_3 [kg].
        lengths: l_1, l_2 [m] (0p1 = 0, so l_0 only enters through s_i).
        com: (a_i, c_i) of links 0..3 in their own frames [m].
        iyy: I_yy of links 0..3 about their centres of mass [kg m^2].
        contacts: (d_i, s_i) of H1 and H2 in the foot frame [m].
        g: Gravity acceleration magnitude [m/s^2].
    """

    masses: tuple[float, float, float, float]
    lengths: tuple[float, float]
    com: tuple[tuple[float, float], ...]
    iyy: tuple[float, float, float, float]
    contacts: tuple[tuple[float, float], tuple[float, float]]
    g: float


def urdf_iyy(urdf_path: str | Path) -> tuple[float, float, float, float]:
    """I_yy of foot, shank, thigh and body read from the URDF with xml.etree.

    The paper gives no inertias; this is the only number taken from the URDF.
    """
    root = ET.parse(urdf_path).getroot()
    values: dict[str, float] = {}
    for link in root.iter("link"):
        inertia = link.find("inertial/inertia")
        if inertia is not None:
            values[link.attrib["name"]] = float(inertia.attrib["iyy"])
    return tuple(values[name] for name in LINK_NAMES)  # type: ignore[return-value]


def paper_parameters(urdf_path: str | Path) -> PaperParameters:
    """The Section IV table, completed with the URDF's I_yy."""
    t = PAPER_TABLE
    return PaperParameters(
        masses=(t["m0"], t["m1"], t["m2"], t["m3"]),
        lengths=(t["l1"], t["l2"]),
        com=tuple((t[f"a{i}"], t[f"c{i}"]) for i in range(4)),
        iyy=urdf_iyy(urdf_path),
        contacts=((t["d1"], t["s1"]), (t["d2"], t["s2"])),
        g=t["g"],
    )


@dataclass(frozen=True)
class ReferenceDynamics:
    """Numeric functions of the reference model (numpy arrays in and out).

    Attributes:
        M: q -> (6, 6) inertia matrix of eq. (19).
        C: (q, qd) -> (6,) Coriolis and centrifugal vector of eq. (19).
        G: q -> (6,) gravity vector of eq. (19).
        Q: (q, f) -> (6,) generalized force of the contact forces, eq. (18);
            ``f`` has shape (2, 2): rows H1, H2; columns world x, z.
        T: (q, qd) -> kinetic energy of eq. (14).
        V: q -> potential energy of eq. (15), zero at z = 0.
        com_positions: q -> (4, 2) world (x, z) of the link centres of mass.
        com_jacobians: q -> (4, 2, 6) d(x, z)/dq of the link centres of mass.
        contact_positions: q -> (2, 2) world (x, z) of H1, H2.
    """

    M: Callable[[np.ndarray], np.ndarray]
    C: Callable[[np.ndarray, np.ndarray], np.ndarray]
    G: Callable[[np.ndarray], np.ndarray]
    Q: Callable[[np.ndarray, np.ndarray], np.ndarray]
    T: Callable[[np.ndarray, np.ndarray], float]
    V: Callable[[np.ndarray], float]
    com_positions: Callable[[np.ndarray], np.ndarray]
    com_jacobians: Callable[[np.ndarray], np.ndarray]
    contact_positions: Callable[[np.ndarray], np.ndarray]


def R_y(alpha: sp.Expr) -> sp.Matrix:
    """Rotation about +y, eq. (9)."""
    c, s = sp.cos(alpha), sp.sin(alpha)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _vec(a: float, b: float, c: float) -> sp.Matrix:
    return sp.Matrix([sp.Float(a), sp.Float(b), sp.Float(c)])


def _time_derivative(
    expr: sp.Expr, q: list[sp.Symbol], qd: list[sp.Symbol], qdd: list[sp.Symbol]
) -> sp.Expr:
    """d/dt of expr(q, qd) along a trajectory, by the chain rule."""
    return sum(
        (
            sp.diff(expr, qi) * qdi + sp.diff(expr, qdi) * qddi
            for qi, qdi, qddi in zip(q, qd, qdd, strict=True)
        ),
        sp.Integer(0),
    )


@lru_cache(maxsize=4)
def derive(params: PaperParameters) -> ReferenceDynamics:
    """Derive eqs. (6)-(19) symbolically and lambdify them (cached per params)."""
    q = list(sp.symbols("x z beta theta1 theta2 theta3", real=True))
    qd = list(sp.symbols("xd zd betad theta1d theta2d theta3d", real=True))
    qdd = list(sp.symbols("xdd zdd betadd theta1dd theta2dd theta3dd", real=True))
    x, z, beta, th1, th2, th3 = q
    l1, l2 = params.lengths

    # Eq. (8): orientation of each link frame in {O_b}.
    R0 = R_y(beta)
    R1 = R0 * R_y(th1)
    R2 = R1 * R_y(th2)
    R3 = R2 * R_y(th3)
    rotations = (R0, R1, R2, R3)

    # Eq. (6): origins of {O_i} in {O_b}.
    p0 = sp.Matrix([x, 0, z])
    p1 = p0 + R0 * _vec(0.0, 0.0, 0.0)
    p2 = p1 + R1 * _vec(0.0, 0.0, l1)
    p3 = p2 + R2 * _vec(0.0, 0.0, l2)
    origins = (p0, p1, p2, p3)

    # Eq. (6): centres of mass and contact points (H_i = [d_i, 0, s_i]).
    coms = [
        o + R * _vec(a, 0.0, c) for o, R, (a, c) in zip(origins, rotations, params.com, strict=True)
    ]
    contacts = [p0 + R0 * _vec(d, 0.0, s) for d, s in params.contacts]

    # Eq. (10): planar angular velocities about y.
    omegas = [qd[2], qd[2] + qd[3], qd[2] + qd[3] + qd[4], qd[2] + qd[3] + qd[4] + qd[5]]

    # Eq. (14): kinetic energy; world velocities of the CoMs by differentiation.
    qv = sp.Matrix(q)
    qdv = sp.Matrix(qd)
    T = sp.Integer(0)
    for m, c, w, iyy in zip(params.masses, coms, omegas, params.iyy, strict=True):
        v = c.jacobian(qv) * qdv
        T += sp.Rational(1, 2) * sp.Float(m) * (v.T * v)[0, 0]
        T += sp.Rational(1, 2) * sp.Float(iyy) * w**2

    # Eqs. (15), (17): g = [0, 0, -g], V = -sum m_i g^T p_Ci.
    g_vec = _vec(0.0, 0.0, -params.g)
    V = -sum(
        ((sp.Float(m) * (g_vec.T * c)[0, 0]) for m, c in zip(params.masses, coms, strict=True)), 0
    )

    # Eq. (16) and Lagrange's equations: d/dt dL/dqd - dL/dq = Q.
    L = T - V
    eom = [
        _time_derivative(sp.diff(L, qdi), q, qd, qdd) - sp.diff(L, qi)
        for qi, qdi in zip(q, qd, strict=True)
    ]
    eom_v = sp.Matrix(eom)
    M = eom_v.jacobian(sp.Matrix(qdd))
    zero_acc = dict.fromkeys(qdd, sp.Integer(0))
    zero_vel = dict.fromkeys(qd, sp.Integer(0))
    C_plus_G = eom_v.xreplace(zero_acc)
    G = C_plus_G.xreplace(zero_vel)
    C = C_plus_G - G

    # Eq. (18) by virtual work: Q = sum_i (d p_Hi / d q)^T f_i, f_i = (f_cxi, f_czi).
    f = sp.symbols("fcx1 fcz1 fcx2 fcz2", real=True)
    Q = sp.zeros(6, 1)
    for h, (fx, fz) in zip(contacts, (f[0:2], f[2:4]), strict=True):
        Jh = h.jacobian(qv)
        Q += Jh.row(0).T * fx + Jh.row(2).T * fz

    com_xz = sp.Matrix([[c[0], c[2]] for c in coms])
    com_jac = [sp.Matrix([c[0], c[2]]).jacobian(qv) for c in coms]
    contact_xz = sp.Matrix([[h[0], h[2]] for h in contacts])

    def lam(args: list, expr: sp.Basic) -> Callable:
        return sp.lambdify(args, expr, modules="numpy", cse=True)

    M_f = lam([q], M)
    C_f = lam([q, qd], C)
    G_f = lam([q], G)
    Q_f = lam([q, list(f)], Q)
    T_f = lam([q, qd], T)
    V_f = lam([q], V)
    com_f = lam([q], com_xz)
    com_jac_f = lam([q], com_jac)
    contact_f = lam([q], contact_xz)

    return ReferenceDynamics(
        M=lambda qn: np.asarray(M_f(list(qn)), dtype=float),
        C=lambda qn, vn: np.asarray(C_f(list(qn), list(vn)), dtype=float).reshape(6),
        G=lambda qn: np.asarray(G_f(list(qn)), dtype=float).reshape(6),
        Q=lambda qn, fn: np.asarray(
            Q_f(list(qn), list(np.asarray(fn, dtype=float).reshape(4))), dtype=float
        ).reshape(6),
        T=lambda qn, vn: float(T_f(list(qn), list(vn))),
        V=lambda qn: float(V_f(list(qn))),
        com_positions=lambda qn: np.asarray(com_f(list(qn)), dtype=float),
        com_jacobians=lambda qn: np.asarray(com_jac_f(list(qn)), dtype=float),
        contact_positions=lambda qn: np.asarray(contact_f(list(qn)), dtype=float),
    )
