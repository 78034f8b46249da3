"""General linear lateral multibody assembly of a rail vehicle standing on a roller rig.

Bodies (wheelsets, bogie frames, carbody) carry a configurable subset of the DOFs
``lateral`` (y, m), ``yaw`` (psi, rad) and ``roll`` (phi, rad). Suspension elements join
attachment points on two bodies (or one body and the fixed rig frame). Wheel–roller
contact elements add linear Kalker creep forces (1/V dependence), gravitational stiffness
and the roller-rig correction of the effective conicity. The assembly returns

    M q'' + C(V) q' + K(V) q - Gm^T Ks zm = -D^T F_damper + E_q(V) u_exc
    zm' = Cd^-1 Ks (Gm q - zm)                       (Maxwell series elements)

and the first-order state matrix A(V) for x = [q, q', zm].

Conventions (REP 103): x forward, y left, z up; yaw positive counter-clockwise seen
from above; roll positive about +x (left side up). A point with offsets (dx, dy, dz)
from a body's centre of gravity moves by (small angles)

    u_x = -psi*dy,   u_y = y + psi*dx - phi*dz,   u_z = phi*dy.

Sources: transformation-matrix assembly as in seed 000 §2.3 ("[M], [C], [K] obtained by
the transformation matrix method"); contact terms seed 000 Eq. 2.8–2.15 / seed 001 Eq. 1–2
and REFERENCE.md §2 (Wickens' linear wheelset); roller-rig correction see ``docs/physics.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg

from rig_common.config_files import DOF_KINDS as VEHICLE_DOF_KINDS

GRAVITY_MPS2 = 9.81
DOF_KINDS = VEHICLE_DOF_KINDS  # the names a vehicle file accepts (config_files)


@dataclass(frozen=True)
class Body:
    """A rigid body: centre of gravity at (x_m, 0, z_m) in the vehicle frame (z above rail)."""

    name: str
    kind: str  # "wheelset" | "bogie" | "carbody"
    label: str  # human-readable, e.g. "rear bogie frame"
    x_m: float
    z_m: float
    mass_kg: float
    roll_inertia_kgm2: float
    yaw_inertia_kgm2: float
    dofs: tuple[str, ...]


@dataclass(frozen=True)
class SuspensionElement:
    """Linear spring and/or viscous damper between two bodies (None = fixed rig frame).

    ``direction`` is "x", "y", "z" (translational, acting at ``point_m``) or "roll"/"yaw"
    (torsional, relative rotation; ``point_m`` unused). Stiffness in N/m or N·m/rad,
    damping in N·s/m or N·m·s/rad.
    """

    name: str
    body_a: str | None
    body_b: str | None
    point_m: tuple[float, float, float]
    direction: str
    stiffness: float = 0.0
    damping: float = 0.0
    group: str = ""


@dataclass(frozen=True)
class MaxwellElement:
    """Series spring–dashpot (seed 002 §3.2, linearised): F = k_s (d - z_d) = c ż_d."""

    name: str
    body_a: str | None
    body_b: str | None
    point_m: tuple[float, float, float]
    direction: str
    series_stiffness_n_per_m: float
    damping_ns_per_m: float


#: Default nominal contact angle delta0 (rad) of the centred wheelset. Assumed: the contact
#: sits at the crown apex of a rail-head profile inclined 1:40 (the rail inclination of
#: Chinese and European main lines; seed 000 does not give its rig's roller profile).
DEFAULT_NOMINAL_CONTACT_ANGLE_RAD = 0.025


@dataclass(frozen=True)
class ContactElement:
    """Wheel–roller contact of one wheelset (both wheels), linear Kalker creep.

    f11/f22 per wheel (N), f23 per wheel (N·m); ``axle_load_n`` is the vertical load on the
    wheelset (both wheels). ``roller_radius_m`` = inf is tangent track. ``conicity`` is the
    wheelset's equivalent conicity lambda_e (wheel rolling-radius difference per unit
    lateral displacement); ``nominal_contact_angle_rad`` is the contact angle delta0 of the
    centred wheelset (tan delta0 ~ lambda_e for pure cones). Rig terms: docs/physics.md §3.1.
    """

    wheelset: str
    conicity: float
    rolling_radius_m: float
    semi_contact_distance_m: float
    longitudinal_creep_n: float  # f11
    lateral_creep_n: float  # f22
    spin_creep_nm: float  # f23
    roller_radius_m: float
    axle_load_n: float
    gravitational_stiffness_factor: float = 1.0
    nominal_contact_angle_rad: float = DEFAULT_NOMINAL_CONTACT_ANGLE_RAD

    @property
    def on_track(self) -> bool:
        """True for tangent track (roller radius infinite)."""
        return math.isinf(self.roller_radius_m)

    @property
    def roller_conicity(self) -> float:
        """lambda_R = lambda_e - t*b/(b - t*r0), t = tan(delta0): roller radius change per y.

        Derivation in docs/physics.md §3.1 (no published form was reachable): both
        surfaces have slope t at the contact; the contact-point shifts on the wheel and on
        the roller add up to the lateral motion of the wheel's contact point, y + r0*phi,
        with the wheelset roll phi = t*y/(b - t*r0). So the wheel's rolling radius changes
        by lambda_e*y and the roller's at the contact by -lambda_R*y. Circular arcs
        without roll: lambda_R/lambda_e = rho_r/rho_w (crown over tread radius); a contact
        point fixed on the roller (knife edge): 0.
        """
        t = math.tan(self.nominal_contact_angle_rad)
        b, r0 = self.semi_contact_distance_m, self.rolling_radius_m
        return self.conicity - t * b / (b - t * r0)

    @property
    def effective_conicity(self) -> float:
        """Conicity seen by the longitudinal creepage: lambda_e + (r0/R)*lambda_R.

        xi_x = (lambda_e/r0 + lambda_R/R)*y (docs/physics.md §3.1, derivation; the
        textbook lambda*(1 + r0/R) is the limit tan(delta0) << lambda_e). R = inf is track.
        """
        if self.on_track:
            return self.conicity
        return self.conicity + self.rolling_radius_m / self.roller_radius_m * self.roller_conicity

    @property
    def lateral_gravitational_stiffness_n_per_m(self) -> float:
        """k_gy = W*lambda/b (conical wheels, Wickens; Garg & Dukkipati 1984 §5), times factor."""
        return (
            self.gravitational_stiffness_factor
            * self.axle_load_n
            * self.conicity
            / self.semi_contact_distance_m
        )

    @property
    def yaw_gravitational_stiffness_nm_per_rad(self) -> float:
        """k_gpsi = -W (b - t r0)(b + t R)/(R + r0), t = tan(delta0); track: -W t (b - t r0).

        Derivation in docs/physics.md §3.1 (normal forces at the contact points that a yaw
        psi moves off the roller crests; energy check: -W b²/(R + r0) for t = 0). Negative
        (destabilising); times ``gravitational_stiffness_factor``.
        """
        W, b, r0 = self.axle_load_n, self.semi_contact_distance_m, self.rolling_radius_m
        t = math.tan(self.nominal_contact_angle_rad)
        if self.on_track:
            k = W * t * (b - t * r0)
        else:
            R = self.roller_radius_m
            k = W * (b - t * r0) * (b + t * R) / (R + r0)
        return -self.gravitational_stiffness_factor * k


@dataclass(frozen=True)
class DamperInput:
    """A force-input damper (MR secondary lateral damper) between bogie (a) and carbody (b)."""

    name: str
    body_a: str | None
    body_b: str | None
    point_m: tuple[float, float, float]


@dataclass
class LateralModel:
    """Assembled lateral model. Build it with :func:`rig_sim.core.vehicle.build_model`."""

    bodies: tuple[Body, ...]
    elements: tuple[SuspensionElement, ...]
    maxwell_elements: tuple[MaxwellElement, ...]
    contacts: tuple[ContactElement, ...]
    dampers: tuple[DamperInput, ...]
    name: str = "vehicle"
    equivalent_damper_damping_ns_per_m: float = 0.0
    equivalent_damper_stiffness_n_per_m: float = 0.0
    _cache: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        names = [b.name for b in self.bodies]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate body names: {names}")
        self._body = {b.name: b for b in self.bodies}
        self.dof_names: tuple[str, ...] = tuple(
            f"{b.name}.{d}" for b in self.bodies for d in DOF_KINDS if d in b.dofs
        )
        self.dof_index: dict[str, int] = {n: i for i, n in enumerate(self.dof_names)}
        self.dof_labels: tuple[str, ...] = tuple(
            f"{b.label} {d}" for b in self.bodies for d in DOF_KINDS if d in b.dofs
        )
        for c in self.contacts:
            b = self._body.get(c.wheelset)
            if b is None or "lateral" not in b.dofs or "yaw" not in b.dofs:
                raise ValueError(f"contact on {c.wheelset!r} needs a wheelset with lateral+yaw")
        self._static = self._assemble_static()

    # ----------------------------------------------------------------- sizes
    @property
    def n_dof(self) -> int:
        """Number of mechanical DOFs n."""
        return len(self.dof_names)

    @property
    def n_internal(self) -> int:
        """Number of first-order internal states (one per Maxwell element)."""
        return len(self.maxwell_elements)

    @property
    def n_state(self) -> int:
        """State size 2n + m of x = [q, q', zm]."""
        return 2 * self.n_dof + self.n_internal

    @property
    def damper_names(self) -> tuple[str, ...]:
        """Names of the force-input dampers, in input order."""
        return tuple(d.name for d in self.dampers)

    @property
    def wheelset_names(self) -> tuple[str, ...]:
        """Wheelset body names in contact order (front to rear)."""
        return tuple(c.wheelset for c in self.contacts)

    def body(self, name: str) -> Body:
        """The body called ``name``."""
        return self._body[name]

    # ------------------------------------------------------------ kinematics
    def point_jacobian(self, body: str | None, point_m: tuple[float, float, float], direction: str):
        """Row vector g (n,) with displacement of ``point_m`` on ``body`` along ``direction`` = g·q.

        Small-angle kinematics in the module docstring; "roll"/"yaw" give the body rotation.
        """
        g = np.zeros(self.n_dof)
        if body is None:
            return g
        b = self._body[body]
        dx = point_m[0] - b.x_m
        dy = point_m[1]
        dz = point_m[2] - b.z_m
        idx = self.dof_index

        def put(dof: str, value: float) -> None:
            key = f"{body}.{dof}"
            if key in idx:
                g[idx[key]] += value

        if direction == "x":
            put("yaw", -dy)
        elif direction == "y":
            put("lateral", 1.0)
            put("yaw", dx)
            put("roll", -dz)
        elif direction == "z":
            put("roll", dy)
        elif direction in ("roll", "yaw"):
            put(direction, 1.0)
        else:
            raise ValueError(f"unknown element direction {direction!r}")
        return g

    def relative_jacobian(self, body_a, body_b, point_m, direction) -> np.ndarray:
        """g_b - g_a: relative displacement (b minus a) of the attachment point."""
        return self.point_jacobian(body_b, point_m, direction) - self.point_jacobian(
            body_a, point_m, direction
        )

    # --------------------------------------------------------------- matrices
    def _assemble_static(self) -> dict[str, np.ndarray]:
        n = self.n_dof
        mass = np.zeros(n)
        for b in self.bodies:
            for d in b.dofs:
                i = self.dof_index[f"{b.name}.{d}"]
                mass[i] = {
                    "lateral": b.mass_kg,
                    "yaw": b.yaw_inertia_kgm2,
                    "roll": b.roll_inertia_kgm2,
                }[d]
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        for e in self.elements:
            g = self.relative_jacobian(e.body_a, e.body_b, e.point_m, e.direction)
            gg = np.outer(g, g)
            K += e.stiffness * gg
            C += e.damping * gg
        m = self.n_internal
        Gm = np.zeros((m, n))
        ks = np.zeros(m)
        cd = np.zeros(m)
        for j, e in enumerate(self.maxwell_elements):
            Gm[j] = self.relative_jacobian(e.body_a, e.body_b, e.point_m, e.direction)
            ks[j] = e.series_stiffness_n_per_m
            cd[j] = e.damping_ns_per_m
        D = np.zeros((len(self.dampers), n))
        for j, d in enumerate(self.dampers):
            D[j] = self.relative_jacobian(d.body_a, d.body_b, d.point_m, "y")
        # a linear equivalent of the force-input dampers acts at their own attachment points
        if self.equivalent_damper_damping_ns_per_m:
            C = C + self.equivalent_damper_damping_ns_per_m * D.T @ D
        if self.equivalent_damper_stiffness_n_per_m:
            K = K + self.equivalent_damper_stiffness_n_per_m * D.T @ D
        nw = len(self.contacts)
        iy = np.array([self.dof_index[f"{c.wheelset}.lateral"] for c in self.contacts], dtype=int)
        ipsi = np.array([self.dof_index[f"{c.wheelset}.yaw"] for c in self.contacts], dtype=int)
        return {
            "mass": mass,
            "K_susp": K,
            "C_susp": C,
            "Gm": Gm,
            "ks": ks,
            "cd": cd,
            "D": D,
            "iy": iy.reshape(nw),
            "ipsi": ipsi.reshape(nw),
        }

    def mass_matrix(self) -> np.ndarray:
        """M (n×n), diagonal: mass for lateral, I_zz for yaw, I_xx for roll (kg, kg·m²)."""
        return np.diag(self._static["mass"])

    def suspension_stiffness(self, include_maxwell_static: bool = False) -> np.ndarray:
        """K of the suspension only (N/m …); optionally + Gm^T Ks Gm (Maxwell at zero rate)."""
        K = self._static["K_susp"].copy()
        if include_maxwell_static and self.n_internal:
            Gm, ks = self._static["Gm"], self._static["ks"]
            K += Gm.T @ (ks[:, None] * Gm)
        return K

    def suspension_damping(self) -> np.ndarray:
        """C of the passive viscous suspension (incl. any equivalent MR damping), N·s/m …."""
        return self._static["C_susp"].copy()

    def contact_matrices(self, speed_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """(C_contact, K_contact) of the linear creep + gravitational terms at speed V.

        Per wheelset (seed 000 Eq. 2.8–2.15, REFERENCE §2, Garg & Dukkipati spin terms):
          F_y  = -2 f22 (y'/V - psi) - 2 f23 psi'/V - k_gy y
          M_z  = -2 f11 b (b psi'/V + lambda_eff y/r0) + 2 f23 (y'/V - psi) - k_gpsi psi
        with lambda_eff and k_gpsi (rig terms) as in docs/physics.md §3.1 (derivation).
        """
        V = _check_speed(speed_mps)
        n = self.n_dof
        Cc = np.zeros((n, n))
        Kc = np.zeros((n, n))
        for c, iy, ip in zip(self.contacts, self._static["iy"], self._static["ipsi"], strict=True):
            f11, f22, f23 = c.longitudinal_creep_n, c.lateral_creep_n, c.spin_creep_nm
            b, r0 = c.semi_contact_distance_m, c.rolling_radius_m
            # lateral equation
            Cc[iy, iy] += 2 * f22 / V
            Kc[iy, ip] += -2 * f22
            Cc[iy, ip] += 2 * f23 / V
            Kc[iy, iy] += c.lateral_gravitational_stiffness_n_per_m
            # yaw equation
            Cc[ip, ip] += 2 * f11 * b * b / V
            Kc[ip, iy] += 2 * f11 * b * c.effective_conicity / r0
            Cc[ip, iy] += -2 * f23 / V
            Kc[ip, ip] += 2 * f23 + c.yaw_gravitational_stiffness_nm_per_rad
        return Cc, Kc

    def damping_matrix(self, speed_mps: float, include_creep: bool = True) -> np.ndarray:
        """C(V) = suspension + creep damping (creep terms ∝ 1/V)."""
        C = self.suspension_damping()
        if include_creep:
            C += self.contact_matrices(speed_mps)[0]
        return C

    def stiffness_matrix(self, speed_mps: float, include_creep: bool = True) -> np.ndarray:
        """K(V) = suspension + Maxwell static + gravitational + creep (non-symmetric) terms.

        With ``include_creep=False`` only suspension, Maxwell and gravitational stiffness
        remain, which is symmetric.
        """
        K = self.suspension_stiffness(include_maxwell_static=True)
        if include_creep:
            K += self.contact_matrices(speed_mps)[1]
        else:
            for c, iy, ip in zip(
                self.contacts, self._static["iy"], self._static["ipsi"], strict=True
            ):
                K[iy, iy] += c.lateral_gravitational_stiffness_n_per_m
                K[ip, ip] += c.yaw_gravitational_stiffness_nm_per_rad
        return K

    def state_matrix(self, speed_mps: float) -> np.ndarray:
        """First-order A(V) for x = [q, q', zm] (seed 000 Eq. 2.17–2.19 plus Maxwell states)."""
        key = ("A", float(speed_mps))
        cached = self._cache.get(key)  # (one lookup: another thread may clear the cache)
        if cached is not None:
            return cached
        n, m = self.n_dof, self.n_internal
        minv = 1.0 / self._static["mass"]
        K = self.stiffness_matrix(speed_mps)
        C = self.damping_matrix(speed_mps)
        A = np.zeros((2 * n + m, 2 * n + m))
        A[:n, n : 2 * n] = np.eye(n)
        A[n : 2 * n, :n] = -minv[:, None] * K
        A[n : 2 * n, n : 2 * n] = -minv[:, None] * C
        if m:
            Gm, ks, cd = self._static["Gm"], self._static["ks"], self._static["cd"]
            A[n : 2 * n, 2 * n :] = minv[:, None] * (Gm.T * ks[None, :])
            A[2 * n :, :n] = (ks / cd)[:, None] * Gm
            A[2 * n :, 2 * n :] = -np.diag(ks / cd)
        if len(self._cache) > 512:
            self._cache.clear()
        self._cache[key] = A
        return A

    def state_matrices(self, speeds_mps: Sequence[float]) -> np.ndarray:
        """:meth:`state_matrix` at each speed, stacked (n_speeds, n_state, n_state), built
        at once: only the creep damping depends on V, as C_creep(1 m/s)/V. With one
        contact per wheelset each entry of it is a single term c/V, so the matrices equal
        state_matrix's bit for bit (every shipped vehicle; test_physics_stability);
        otherwise they agree to rounding."""
        speeds = np.array([_check_speed(V) for V in speeds_mps])
        n = self.n_dof
        stack = np.repeat(self.state_matrix(speeds[0])[None], len(speeds), axis=0)
        minv = 1.0 / self._static["mass"]
        creep_damping_per_mps = self.contact_matrices(1.0)[0]
        damping = self._static["C_susp"][None] + creep_damping_per_mps[None] / speeds[:, None, None]
        stack[:, n : 2 * n, n : 2 * n] = -minv[None, :, None] * damping
        return stack

    def force_input_matrix(self) -> np.ndarray:
        """B_g (n_state×n): maps a generalised force vector g (N, N·m) to x'."""
        n = self.n_dof
        B = np.zeros((self.n_state, n))
        B[n : 2 * n, :] = np.diag(1.0 / self._static["mass"])
        return B

    def damper_stroke_matrix(self) -> np.ndarray:
        """D (n_dampers×n): stroke = D q = y(carbody point) - y(bogie point), m."""
        return self._static["D"].copy()

    def damper_input_matrix(self) -> np.ndarray:
        """B_d (n_state×n_dampers): x' += B_d F; F > 0 resists positive stroke rate (-D^T F)."""
        return self.force_input_matrix() @ (-self._static["D"].T)

    def excitation_force_matrix(self, speed_mps: float) -> np.ndarray:
        """E_q (n×3nw): generalised force from u = [y_r, y_r', cross_level] per wheelset.

        Creepages use wheelset motion relative to the roller (y - y_r, y' - y_r');
        cross-level theta (rad, left up) adds the weight component -W*theta laterally.
        """
        V = _check_speed(speed_mps)
        nw = len(self.contacts)
        E = np.zeros((self.n_dof, 3 * nw))
        for k, (c, iy, ip) in enumerate(
            zip(self.contacts, self._static["iy"], self._static["ipsi"], strict=True)
        ):
            f11, f22, f23 = c.longitudinal_creep_n, c.lateral_creep_n, c.spin_creep_nm
            b, r0 = c.semi_contact_distance_m, c.rolling_radius_m
            E[iy, k] += c.lateral_gravitational_stiffness_n_per_m
            E[iy, nw + k] += 2 * f22 / V
            E[ip, k] += 2 * f11 * b * c.effective_conicity / r0
            E[ip, nw + k] += -2 * f23 / V
            E[iy, 2 * nw + k] += -c.axle_load_n
        return E

    def excitation_input_matrix(self, speed_mps: float) -> np.ndarray:
        """B_e (n_state×3nw) = B_g E_q: state input of the roller excitation."""
        return self.force_input_matrix() @ self.excitation_force_matrix(speed_mps)

    def static_arrays(self) -> dict[str, np.ndarray]:
        """Precomputed arrays (mass vector, index arrays, Gm, ks, cd, D) for the simulator."""
        return self._static


def _check_speed(speed_mps: float) -> float:
    V = float(speed_mps)
    if not math.isfinite(V) or V <= 0.0:
        raise ValueError(f"speed_mps must be finite and > 0, got {speed_mps!r}")
    return V


def eigen(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and right eigenvectors of A (thin wrapper, scipy.linalg.eig)."""
    w, v = linalg.eig(A, check_finite=False)
    return w, v
