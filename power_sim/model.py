"""The DAE of section II of the paper, vectorised over a batch of scenarios.

Contract (stated once, as in andes): with the unknown vector ``z = (x, y)``::

    T_i * dz_i/dt = f_i(z)      for differential rows with T_i > 0
    0             = f_i(z)      for algebraic rows (T_i = 0)

``f`` and its analytic Jacobian ``df/dz`` are :meth:`DaeModel.rhs` and
:meth:`DaeModel.jacobian`; both take a batch ``z`` of shape ``(B, n)``.

Layout of ``z`` (M machines, G governors, N buses; slices in :attr:`DaeModel.idx`):
``delta, omega, Ed (E'd), Eq (E'q), VC, VR, Efd, Vf`` (M each), ``u0, u2, u3, Pm`` (G each),
``Vre, Vim`` (N each: bus voltages in rectangular coordinates, system base).

Equations and modelling decisions
---------------------------------
* Machines, eqs. (1)-(4): ``T=1: f = omega0 (omega - 1)`` with omega0 = 2 pi f_n (60 Hz);
  ``T=2H: f = Pm - (E'd Id + E'q Iq) - D (omega - 1)``;
  ``T=T'q0: f = -E'd + (Xq - X'q) Iq``; ``T=T'd0: f = Efd - E'q - (Xd - X'd) Id``.
  All on the system base (conversion in :func:`power_sim.case_data._machine_arrays`).
* Stator, eq. (17) as written (saliency neglected, X'd on both axes):
  ``Id + j Iq = (E'd + j E'q - V e^{j(pi/2 - delta)}) / (ra + j X'd)``.
  The swing equation uses the internal power E'd Id + E'q Iq (eq. (15)); the network
  sees the terminal current ``I = (Id + j Iq) e^{j(delta - pi/2)}``, i.e. the terminal power
  V I* (which differs from (15) by the stator loss ra |I|^2).
* AVR DC1A, eqs. (5)-(8): ``T=TR: f = Vt - VC`` (TR = 0: algebraic, VC = Vt);
  ``T=TA: f = KA (VREF - VC - Vf) - VR``; ``T=TE: f = VR - KE Efd``;
  ``T=TF: f = KF (VR - KE Efd)/TE - Vf`` (the derivative of Efd substituted, so no
  division by a zero time constant ever happens). Windup limiter of (6): VR is a
  hybrid state; while ``status = +1`` (-1) its row is the algebraic ``VR = VRmax`` (VRmin);
  the integrator switches the status (see :mod:`power_sim.integrator`).
* Governor BPA_GG, eqs. (9)-(13), generators only: ``T=T1: f = (omega - 1)/R +
  T2/R * domega/dt - u0`` with domega/dt = f_omega / 2H (T2 = 0: no derivative term);
  ``u1 = clip(Pm0 - u0, 0, Pmax)`` (eq. (10)); ``T=T3: f = u1 - u2``; ``T=T4: f = u2 - u3``;
  ``T=T5: f = u3 - Pm + F T5 (u2 - u3)/T4`` (T5 = 0: algebraic Pm = u3).
  R is on the system base here (``R<bus> * R_scale``, by the case's ``droop_base``);
  a governor out of service has 1/R = 0 (constant Pm = Pm0).
* Condensers have no governor; their mechanical power is the constant ``Pmc`` (0 in the
  "absorb_losses" mode, the initial electrical power in "hold_initial", see the case file).
* Network, eq. (14), written as the equivalent current balance at every bus
  ``sum_k Y_ik V_k - I_gen,i + conj(S_Li / V_i) = 0`` (real and imaginary rows); multiplied
  by conj(V_i) this is exactly the power balance (14) with P_G + jQ_G = V I*.
  Loads follow the case's voltage exponents (``load_p_exponent``, ``load_q_exponent``;
  default 0): ``P = P_d (|V| / V0)^e_p``, ``Q = Q_d (|V| / V0)^e_q`` with P_d, Q_d the
  demand (the stochastic input) and V0 the bus's initial (power-flow) voltage, so the
  initial point stays an equilibrium; 0 is constant power (the paper's loads), 1 constant
  current, 2 constant impedance. Down to the case's ``pq_vmin`` (default 0.7 pu, as
  PSS/E's PQBRAK); below it a load is the constant impedance it has at pq_vmin (for
  exponent 0 the current conj(S) V / pq_vmin^2, continuous at the threshold), so that a
  fault has a solution. Never active in normal operation. In the current-balance rows the
  load current is ``(P_d k_p - j Q_d k_q) V / m2`` with ``m2 = max(|V|^2, pq_vmin^2)`` and
  ``k = (m2 / V0^2)^(e/2)``.

The initial point and each scenario's parameter arrays are :mod:`power_sim.equilibrium`;
the residual's constant index maps and matrices, and its numpy path,
:mod:`power_sim.residual_maps`; the Jacobian :mod:`power_sim.jacobian`.
"""

from __future__ import annotations

import copy

import numpy as np

from . import kernel as rhs_backend
from .case import Case
from .equilibrium import Equilibrium, ScenarioParams, initial_point, scenario_arrays
from .jacobian import build_pattern, jacobian
from .powerflow import build_ybus, solve_power_flow
from .residual_maps import build_constants, machine_rows, pack_constants

__all__ = ["DaeModel", "Equilibrium", "ScenarioParams"]


class DaeModel:
    """Constant arrays, index maps, residual and Jacobian of the DAE for one case."""

    def __init__(self, case: Case, backend: str | None = None, newton: str | None = None):
        """``backend``: "c" or "numpy" for the residual, ``newton``: "c" or "numpy" for the
        Newton engine (:mod:`power_sim.kernel`); None takes the defaults
        (:data:`power_sim.kernel.BACKEND`, :data:`power_sim.kernel.NEWTON`)."""
        self.case = case
        self.backend = rhs_backend.resolve(backend)
        self.newton = rhs_backend.resolve_newton(newton, self.backend)
        ma = case.machine_arrays()
        self.ma = ma
        M = len(case.machines)
        G = ma["gov_machine"].size
        N = case.n_bus
        self.M, self.G, self.N = M, G, N
        self.gm = ma["gov_machine"]
        self.mpos = ma["bus_pos"]
        self.lpos = case.load_bus_index
        self.NL = self.lpos.size
        self.omega0 = case.omega0
        self.v2_min = case.pq_vmin ** 2
        # the initial power flow: the equilibrium, and V0 of the loads' voltage exponents
        self._pf = solve_power_flow(case, condenser_losses=(
            case.condenser_mechanical_power == "absorb_losses"))
        self.load_exp_p = np.full(self.NL, float(case.load_p_exponent))
        self.load_exp_q = np.full(self.NL, float(case.load_q_exponent))
        self.has_load_exponents = bool(np.any(self.load_exp_p != 0) or np.any(self.load_exp_q != 0))
        self.load_v0sq = np.abs(self._pf.v[self.lpos]) ** 2
        # slices
        names = ["delta", "omega", "Ed", "Eq", "VC", "VR", "Efd", "Vf"]
        idx = {}
        o = 0
        for nm in names:
            idx[nm] = np.arange(o, o + M)
            o += M
        for nm in ["u0", "u2", "u3", "Pm"]:
            idx[nm] = np.arange(o, o + G)
            o += G
        self.n_x = o
        idx["Vre"] = np.arange(o, o + N)
        o += N
        idx["Vim"] = np.arange(o, o + N)
        o += N
        self.n = o
        self.idx = idx
        self._vm_idx = np.concatenate([idx["Vre"][self.mpos], idx["Vim"][self.mpos]])
        self._vl_idx = np.concatenate([idx["Vre"][self.lpos], idx["Vim"][self.lpos]])
        self.sl = {k: slice(int(v[0]), int(v[-1]) + 1) if v.size else slice(0, 0)
                   for k, v in idx.items()}
        self._net_sl = slice(self.n_x, self.n)
        self._re_sl, self._im_sl = self.sl["Vre"], self.sl["Vim"]
        self._ed_sl, self._eq_sl = self.sl["Ed"], self.sl["Eq"]

        # machine constants (system base)
        ra, xd1 = ma["ra"], ma["xd1"]
        z2 = ra * ra + xd1 * xd1
        self.g = ra / z2
        self.bq = xd1 / z2
        self.xqd = ma["xq"] - ma["xq1"]
        self.xdd = ma["xd"] - ma["xd1"]
        self.D = ma["D"]
        self.H2 = 2.0 * ma["H"]
        self.KE = ma["KE"]
        self.KF_TE = ma["KF"] / ma["TE"]
        self.VRmax = ma["VRmax"]
        self.VRmin = ma["VRmin"]
        gm = self.gm
        self.T2_2H = ma["T2"] / self.H2[gm]
        self.Pmax = ma["Pmax"]
        self.FT5_T4 = ma["F"] * ma["T5"] / ma["T4"]
        self._has_T2 = bool(np.any(ma["T2"] != 0))
        self.y_stator = 1.0 / (ma["ra"] + 1j * ma["xd1"])
        self._jy_stator = 1j * self.y_stator
        gm = ma["gov_machine"]
        contiguous = gm.size > 0 and np.array_equal(gm, np.arange(gm[0], gm[0] + gm.size))
        self._gsel = slice(int(gm[0]), int(gm[0]) + gm.size) if contiguous else gm

        # time constants per differential row (0 -> algebraic)
        T = np.zeros(self.n)
        T[idx["delta"]] = 1.0
        T[idx["omega"]] = self.H2
        T[idx["Ed"]] = ma["Tq01"]
        T[idx["Eq"]] = ma["Td01"]
        T[idx["VC"]] = ma["TR"]
        T[idx["VR"]] = ma["TA"]
        T[idx["Efd"]] = ma["TE"]
        T[idx["Vf"]] = ma["TF"]
        T[idx["u0"]] = ma["T1"]
        T[idx["u2"]] = ma["T3"]
        T[idx["u3"]] = ma["T4"]
        T[idx["Pm"]] = ma["T5"]
        self.T = T
        build_constants(self)  # the residual's index maps and matrices (residual_maps)

        # network
        self._set_network(build_ybus(case))

    def _set_network(self, Y: np.ndarray) -> None:
        """Bus admittance matrix and everything built from it."""
        M, N = self.M, self.N
        self.Y = Y
        Gm, Bm = Y.real, Y.imag
        Sm = np.zeros((M, N))
        Sm[np.arange(M), self.mpos] = 1.0
        Sl = np.zeros((self.NL, N))
        Sl[np.arange(self.NL), self.lpos] = 1.0
        Z = np.zeros
        self.W = np.block([
            [Gm.T, Bm.T], [-Bm.T, Gm.T], [-Sm, Z((M, N))], [Z((M, N)), -Sm],
            [Sl, Z((self.NL, N))], [Z((self.NL, N)), Sl]])
        # complex current balance: [V, I e^{j delta}, I_load] @ Wc (-I_gen = +j I e^{j delta})
        # rhs_fast: [V, [Id s, Id c, Iq s, Iq c], [P a, Q b, -Q a, P b] / m2] @ Wn
        Wq = np.zeros((4 * M, 2 * N))  # [Id s, Id c, Iq s, Iq c]: Re I = 0 + 3, Im I = 2 - 1
        for k, col0, sign in ((0, 0, -1.0), (3, 0, -1.0), (2, N, -1.0), (1, N, 1.0)):
            Wq[k * M + np.arange(M), col0 + self.mpos] = sign  # - I_gen
        nl = self.NL
        Wl = np.zeros((4 * nl, 2 * N))
        for k, col0 in enumerate((0, 0, N, N)):
            Wl[k * nl + np.arange(nl), col0 + self.lpos] = 1.0  # + I_load
        self.Wn = np.concatenate([self.W[:2 * N], Wq, Wl], axis=0)
        if hasattr(self, "_rhs_gather"):
            pack_constants(self)
        build_pattern(self)  # J_const, j_flat
        self._compiled_rhs = rhs_backend.prepare(self)  # the compiled kernel (None: numpy serves)

    def load_factors(self, m2):
        """The voltage-exponent factors of the demand in the load currents, as the (B, 2, 2,
        n_load) multiplier [[k_p, k_q], [k_q, k_p]] of :meth:`load_terms` at m2 = max(|V|^2,
        vmin^2) (B, n_load); None for constant-power loads (all exponents 0)."""
        if not self.has_load_exponents:
            return None
        ratio = m2 / self.load_v0sq
        kp = np.power(ratio, 0.5 * self.load_exp_p)
        kq = np.power(ratio, 0.5 * self.load_exp_q)
        return np.stack([kp, kq, kq, kp], axis=1).reshape(m2.shape[0], 2, 2, self.NL)

    def with_shunts(self, shunts: dict[int, complex]) -> DaeModel:
        """A copy of the model with extra shunt admittances {bus position: y} (pu), e.g. a
        three-phase fault; everything else (data, equilibrium) is shared."""
        new = copy.copy(self)
        Y = self.Y.copy()
        for i, y in shunts.items():
            Y[i, i] += y
        new._set_network(Y)
        return new

    # ---------------------------------------------------------------------------------
    # ---------------------------------------------------------------------------------
    def equilibrium(self) -> Equilibrium:
        """Initial point at the base load from the power flow (:mod:`power_sim.equilibrium`)."""
        return initial_point(self)

    def scenario_params(self, eq: Equilibrium, params_list: list[dict[str, float]]
                        ) -> ScenarioParams:
        """Arrays for validated full parameter dicts; VREF and Pm0 give the equilibrium."""
        return scenario_arrays(self, eq, params_list)

    # ---------------------------------------------------------------------------------
    def _machine_terms(self, z):
        sl = self.sl
        a = z[:, sl["Vre"]]
        b = z[:, sl["Vim"]]
        vmb = z[:, self._vm_idx]
        am = vmb[:, : self.M]
        bm = vmb[:, self.M:]
        d = z[:, sl["delta"]]
        s = np.sin(d)
        c = np.cos(d)
        Ed = z[:, sl["Ed"]]
        Eq = z[:, sl["Eq"]]
        Vd = am * s - bm * c
        Vq = am * c + bm * s
        A = Ed - Vd
        Bq = Eq - Vq
        Id = self.g * A + self.bq * Bq
        Iq = self.g * Bq - self.bq * A
        return a, b, am, bm, s, c, Ed, Eq, Vd, Vq, Id, Iq

    def rhs(self, z, sp: ScenarioParams, P, Q, status):
        """f(z) of shape (B, n); ``status`` (B, M) int: 0 free, +1 VR at VRmax, -1 at VRmin,
        or None when no VR is clamped."""
        return self.rhs_fast(z, self.rhs_coefficients(sp, status), self.load_terms(P, Q))

    def load_terms(self, P, Q):
        """The demand in the form :meth:`rhs_fast` uses: [[P, Q], [-Q, P]] (B, 2, 2, n_load)."""
        return np.concatenate([P, Q, -Q, P], axis=1).reshape(P.shape[0], 2, 2, self.NL)

    def rhs_coefficients(self, sp: ScenarioParams, status):
        """Per-scenario constants of :meth:`rhs_fast` for the parameters ``sp`` and the
        limiter status (a clamped VR row is VR = VRmax or VRmin: gain 0, offset the limit),
        in the form the residual's backend reads (:mod:`power_sim.kernel`)."""
        ka, lim0 = sp.KA, None
        if status is not None:
            clamped = status != 0
            ka = np.where(clamped, 0.0, ka)
            lim0 = np.where(clamped, np.where(status > 0, self.VRmax, self.VRmin), 0.0)
        k2 = sp.Rinv * self.T2_2H if self._has_T2 else None
        coef = (sp.Pmc, ka, sp.VREF, lim0, sp.Rinv, k2, sp.Pm0)
        if self._compiled_rhs is not None:
            return rhs_backend.coefficients(*coef)
        return tuple(None if a is None else a[:, None, :] for a in coef)

    def rhs_fast(self, z, coef, pq4):
        """f(z) with the constants of :meth:`rhs_coefficients` and the demand of
        :meth:`load_terms`.

        The compiled kernel (:mod:`power_sim.kernel`) computes it when built; otherwise
        this numpy path, written for few numpy calls (at B = 1 their overhead is the
        cost): one gather of the inputs, and three stacked matmuls (stator currents, the
        machine rows as a linear map of the features (x, omega - 1, E'd Id, E'q Iq, Id, Iq,
        Vt, u1, KA (VREF - VC - Vf), (omega - 1)/R, Pmc), the network). Arrays are
        (B, 1, k) so that the matmuls stack over the scenarios; every operation is
        row-wise, so a scenario's result does not depend on the batch (in either backend)."""
        if self._compiled_rhs is not None:
            return rhs_backend.rhs(self._compiled_rhs, z, coef, pq4, self.n)
        z3 = z[:, None, :]
        fm, Q4, g = machine_rows(self, z3, coef)
        M, nx, nl, Wn, v2min = self._rc_net
        # loads: I = conj(S) V / max(|V|^2, vmin^2) as [P a, Q b, -Q a, P b] / m2
        B = z.shape[0]  # explicit: a case may have no load buses (nl = 0)
        vl = g[..., 4 * M:].reshape(B, 2, nl)
        sq = vl * vl
        m2 = np.maximum(sq[:, :1] + sq[:, 1:], v2min)  # constant Z below pq_vmin
        K = self.load_factors(m2[:, 0])
        IL = (pq4 if K is None else pq4 * K) * (vl / m2)[:, None]
        X = np.concatenate([z3[..., nx:], Q4.reshape(B, 1, 4 * M), IL.reshape(B, 1, 4 * nl)],
                           axis=-1)
        return np.concatenate([fm, np.matmul(X, Wn)], axis=-1)[:, 0]

    def rhs_machines(self, z, coef):
        """The machine rows (the first ``n_x``) of :meth:`rhs_fast`, bit for bit."""
        if self._compiled_rhs is not None:
            return rhs_backend.rhs(self._compiled_rhs, z, coef, None, self.n_x)
        return machine_rows(self, z[:, None, :], coef)[0][:, 0]

    def jacobian(self, z, sp: ScenarioParams, P, Q, status):
        """Analytic df/dz of shape (B, n, n) (:func:`power_sim.jacobian.jacobian`)."""
        return jacobian(self, z, sp, P, Q, status)

    # ---------------------------------------------------------------------------------
    def outputs(self, z):
        """Terminal voltages, speeds, bus magnitudes and angles (rad), Efd, Pm per machine."""
        sl = self.sl
        a = z[:, sl["Vre"]]
        b = z[:, sl["Vim"]]
        vm = np.sqrt(a * a + b * b)
        va = np.arctan2(b, a)
        return vm, va

    def terminal_voltages(self, z):
        """The machines' terminal voltage magnitudes (..., M): :meth:`outputs`' ``vm`` at
        the machine buses, the same arithmetic on those columns only."""
        a = z[..., self.sl["Vre"]][..., self.mpos]
        b = z[..., self.sl["Vim"]][..., self.mpos]
        return np.sqrt(a * a + b * b)

    def pm_machines(self, z, sp: ScenarioParams):
        Pmm = sp.Pmc.copy()
        Pmm[:, self.gm] += z[:, self.sl["Pm"]]
        return Pmm

    def electrical_power(self, z):
        """Internal electrical power E'd Id + E'q Iq per machine (B, M)."""
        *_, Ed, Eq, Vd, Vq, Id, Iq = self._machine_terms(z)
        return Ed * Id + Eq * Iq

    def stator_current(self, z):
        *_, Id, Iq = self._machine_terms(z)
        return Id, Iq
