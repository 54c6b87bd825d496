"""The reality emulator as an OpenMDAO component: every mission and sample for a gain set."""

from __future__ import annotations

import hashlib
from typing import Sequence

import numpy as np
import openmdao.api as om

from daimyo_mdao.components.aero.prop_wash import PropWash
from daimyo_mdao.components.constants import RHO
from daimyo_mdao.components.flight.disturbances import (
    Disturbances,
)
from daimyo_mdao.components.flight.emulator import Emulator, build_emulator
from daimyo_mdao.components.flight.emulator_types import (
    Airframe,
    CrashBounds,
    EmulatorSettings,
    FlightResult,
    Slipstream,
)
from daimyo_mdao.components.trajectory.lf_model import COEFF_NAMES, MODEL_NAMES, LFCoefficients
from daimyo_mdao.errors import BadInputError

#: Keys of a reference trajectory's arrays passed through OpenMDAO.
REFERENCE_KEYS: tuple[str, ...] = ("t", "xi", "u", "acc", "omega_dot", "T")

#: Aero-block scalars the flown slipstream needs besides the trim (:func:`slipstream_for`).
PROP_WASH_INPUTS: tuple[str, ...] = ("CL_delta",)


def slipstream_for(c: LFCoefficients, prop_wash: PropWash, aero: str = "hf",
                   delta_star: float = 0.0, CL_delta: float = 0.0,
                   S: float = 0.0) -> Slipstream | None:
    """Build the flown vehicle's slipstream over the elevons, as the flight blocks do.

    Parameters
    ----------
    c : LFCoefficients
        The design's low-fidelity model; without prop wash (``kappa = 0``) there is
        no slipstream (None).
    prop_wash : PropWash
        Propeller disk and wake factor (momentum theory).
    aero : {"hf", "lf"}
        ``"hf"``: the reality emulator's momentum theory with AVL's control
        derivatives (the phi-theory moments are AVL's, made dimensional; the elevon
        lift ``rho S CL_delta / 4`` per elevon) about the trim ``delta_star``;
        ``"lf"``: the low-fidelity plant's own ``kappa T`` term.
    delta_star, CL_delta : float
        The aero block's trim [rad] and ``dCL / dsym`` [1/rad] (``"hf"``).
    S : float
        Reference area [m^2] (``"hf"``).

    Returns
    -------
    Slipstream or None
    """
    if not c.kappa > 0.0:
        return None
    if aero == "lf":
        return Slipstream.low_fidelity(c)
    z_delta = 0.25 * RHO * float(S) * float(CL_delta)
    return Slipstream(kappa=c.kappa, derivatives=Slipstream.phi_derivatives(c, z_delta),
                      K_muT=c.K_muT, delta_ref=float(delta_star),
                      wake_factor=prop_wash.wake_factor, disk_area=prop_wash.disk_area,
                      momentum=True)


def _reference_shapes(n_nodes: int) -> dict[str, tuple[int, ...]]:
    return {"t": (n_nodes,), "xi": (n_nodes, 12), "u": (n_nodes, 4), "acc": (n_nodes, 3),
            "omega_dot": (n_nodes, 3), "T": (1,)}


class EmulatorComp(om.ExplicitComponent):
    """Closed-loop flights of every mission and Monte Carlo sample for one gain set.

    Inputs: ``gains`` (6,); per mission ``ref_<mission>_<key>`` for the keys of
    :data:`REFERENCE_KEYS` (the arrays of ``flat_ocp.ReferenceTrajectory.to_arrays``
    on ``n_nodes`` nodes); the controller's model ``lf_coefficients`` (13,) in
    ``lf_model.MODEL_NAMES`` order and its elevon trim schedule ``delta_star``,
    ``alpha_star``, ``incidence``, ``trim_slope`` (the aero
    block's trimmed deflection; used with ``aero="hf"``, see
    ``controller.CascadedController``); the flown vehicle's ``mass``, ``inertia``
    (3, 3) and ``lT_y``; with ``aero="hf"`` the surrogate arrays ``surr_<name>`` of
    shapes ``surrogate_shapes`` (``aero_avl.surrogate_array_shapes``), evaluated by
    :class:`~daimyo_mdao.components.aero.kriging_model.KrigingAeroModel`, with
    ``aero="lf"`` the phi-theory model of ``lf_coefficients`` itself. Where the
    model has prop wash (``kappa > 0``) the flown vehicle has the slipstream of
    :func:`slipstream_for` (AVL's ``CL_delta`` for its elevon lift).

    Outputs (missions x samples): ``thrust_integral``, ``state_error_integral``,
    ``input_rate_integral``, ``fcp_integral`` (``w4 state + w5 input rate``),
    ``rms_position_error``, ``success``; and per sample the sums over the missions
    ``thrust_samples``, ``fcp_samples`` and ``sample_success`` (1 when all of the
    sample's missions flew), shaped ``(1, N)`` for
    :class:`~daimyo_mdao.uncertainty.MonteCarloUPComp`. A failed flight is not an
    error here (its integrals are 0 and its success 0): the propagation decides.
    No derivatives (gradient-free loops only).

    **Batched gain sets.** The emulator flies many gain sets in one vectorised
    call at a fraction of the cost of one call each (3x for 14 sets of 64
    flights, measured), with bit-identical results per gain set (flights are
    independent; common random numbers do not depend on the batch). A driver
    that knows several points ahead (the tuning BO's initial design) announces
    them with :meth:`prefetch`; the next :meth:`compute` flies all of them and
    the current one together and keeps the results, and the following computes
    at those gains only read them. The cache belongs to the current values of
    all other inputs (a digest of them) and is dropped when they change, so a
    reused inner problem never returns another design's flights.
    """

    def initialize(self):
        """Declare options."""
        self.options.declare("missions", types=tuple, desc="Mission names, in order")
        self.options.declare("mission_ids", default=None, types=(tuple, type(None)),
                             allow_none=True,
                             desc="Common-random-number key of each mission (default: 0..M-1)")
        self.options.declare("n_nodes", types=int, lower=2, desc="Reference nodes per mission")
        self.options.declare("n_samples", default=16, types=int, lower=1,
                             desc="Monte Carlo samples per mission")
        self.options.declare("seed", default=0, types=int, desc="Common-random-number seed")
        self.options.declare("aero", default="hf", values=("hf", "lf"),
                             desc="hf: kriging surrogates of AVL; lf: the phi-theory model")
        self.options.declare("surrogate_shapes", default=None, types=(dict, type(None)),
                             allow_none=True, desc="Shapes of the surrogate arrays (aero='hf')")
        self.options.declare("disturbances", default=Disturbances(), types=Disturbances,
                             desc="Stochasticity of the emulator")
        self.options.declare("settings", default=EmulatorSettings(), types=EmulatorSettings,
                             desc="Control rate, substeps, hold")
        self.options.declare("bounds", default=CrashBounds(), types=CrashBounds,
                             desc="Crash detection limits")
        self.options.declare("controller_settings", default=None, allow_none=True,
                             desc="controller.ControllerSettings (None: defaults)")
        self.options.declare("w4", default=0.1, types=float, desc="l_FCP state weight (paper)")
        self.options.declare("record", default=False, types=bool,
                             desc="Keep the flown trajectories in last_result (memory: "
                                  "missions x samples x steps x 19 floats)")
        self.options.declare("w5", default=1.0, types=float,
                             desc="l_FCP input-rate weight (paper)")
        self.options.declare("stop_failed_gain_sets", default=False, types=bool,
                             desc="Stop a gain set's flights at its first crash (tuning: the "
                                  "set has failed; its other flights report 'not flown')")
        self.options.declare("prop_wash", default=PropWash(), types=PropWash,
                             desc="Propeller disk and wake factor of the flown slipstream "
                                  "(flown where the model's kappa > 0)")
        self.last_result: FlightResult | None = None
        self._pending: list[np.ndarray] = []
        self._cache: dict[bytes, dict[str, np.ndarray]] = {}
        self._cache_key: bytes | None = None
        #: flights flown so far by this component: gain sets and emulator calls
        self.n_gain_sets_flown = 0
        self.n_fly_calls = 0

    def prefetch(self, gain_sets: Sequence[np.ndarray]) -> None:
        """Announce gain sets the next computes will ask for (flown together at the next one).

        Parameters
        ----------
        gain_sets : sequence of array_like
            ``(6,)`` gain vectors in the model's units.
        """
        self._pending = [np.asarray(g, dtype=float).reshape(6).copy() for g in gain_sets]

    def _inputs_digest(self, inputs) -> bytes:
        h = hashlib.blake2b(digest_size=16)
        for name in sorted(inputs.keys()):
            if name != "gains":
                h.update(name.encode())
                h.update(np.ascontiguousarray(inputs[name], dtype=float).tobytes())
        return h.digest()

    def setup(self):
        """Declare inputs and outputs."""
        missions = self.options["missions"]
        m, n = len(missions), self.options["n_samples"]
        self.add_input("gains", val=np.zeros(6), desc="kq_p kq_d kq_i kp_p kp_d kp_i")
        units = {"t": "s", "T": "s", "acc": "m/s**2", "omega_dot": "rad/s**2"}
        for name in missions:
            for key, shape in _reference_shapes(self.options["n_nodes"]).items():
                val = np.ones(shape) if key == "T" else np.zeros(shape)
                if key == "t":
                    val = np.linspace(0.0, 1.0, shape[0])
                self.add_input(f"ref_{name}_{key}", val=val, units=units.get(key),
                               desc=f"Reference {key} of mission {name}")
        self.add_input("lf_coefficients",
                       val=np.concatenate([np.ones(len(COEFF_NAMES)),
                                           np.zeros(len(MODEL_NAMES) - len(COEFF_NAMES))]),
                       desc="Controller model " + " ".join(MODEL_NAMES))
        self.add_input("mass", val=1.0, units="kg", desc="Flown vehicle mass")
        self.add_input("inertia", val=np.eye(3), units="kg*m**2", desc="Flown inertia tensor")
        self.add_input("lT_y", val=0.3, units="m", desc="Propeller lateral lever arm")
        self.add_input("delta_star", val=0.0, units="rad",
                       desc="Trim elevon of the design's operating point (controller trim)")
        self.add_input("alpha_star", val=0.0, units="rad",
                       desc="Wing angle of attack of that operating point (trim schedule)")
        self.add_input("incidence", val=0.0, units="rad",
                       desc="Wing incidence relative to the thrust axis (trim schedule)")
        self.add_input("trim_slope", val=0.0,
                       desc="d delta_trim / d alpha of the trim schedule (0: constant trim)")
        self.add_input("CL_delta", val=0.0, units="1/rad",
                       desc="Lift per symmetric elevon (the slipstream's elevon lift)")
        if self.options["aero"] == "hf":
            shapes = self.options["surrogate_shapes"]
            if not shapes:
                raise ValueError(f"{self.msginfo}: aero='hf' needs surrogate_shapes")
            for key, shape in shapes.items():
                self.add_input(f"surr_{key}", val=np.zeros(shape),
                               desc=f"HF surrogate array {key}")
        for key, units_, desc in (
            ("thrust_integral", "N*s", "int (T1 + T2) dt per mission and sample"),
            ("state_error_integral", None, "int |xi* - xi|^2 dt per mission and sample"),
            ("input_rate_integral", None, "int |du/dt|^2 dt per mission and sample"),
            ("fcp_integral", None, "int l_FCP dt per mission and sample"),
            ("rms_position_error", "m", "RMS position error per mission and sample"),
            ("success", None, "1 if the flight did not crash"),
        ):
            self.add_output(key, val=np.zeros((m, n)), units=units_, desc=desc)
        self.add_output("thrust_samples", val=np.zeros((1, n)), units="N*s",
                        desc="Thrust integral of each sample summed over the missions")
        self.add_output("fcp_samples", val=np.zeros((1, n)),
                        desc="l_FCP integral of each sample summed over the missions")
        self.add_output("sample_success", val=np.zeros((1, n)),
                        desc="1 if all missions of the sample flew")

    def _references(self, inputs) -> list:
        from daimyo_mdao.components.trajectory.reference import ReferenceTrajectory

        refs = []
        for name in self.options["missions"]:
            d = {key: np.asarray(inputs[f"ref_{name}_{key}"]) for key in REFERENCE_KEYS}
            d["thrust_integral"] = np.array([np.nan])
            refs.append(ReferenceTrajectory.from_arrays(d, name))
        return refs

    def emulator(self, inputs) -> Emulator:
        """Build the emulator for the current inputs (aero model, airframe, controller)."""
        surr = trim = None
        if self.options["aero"] == "hf":
            from daimyo_mdao.components.aero.surrogates import AeroSurrogates

            keys = self.options["surrogate_shapes"]
            surr = AeroSurrogates.from_arrays({k: np.asarray(inputs[f"surr_{k}"]) for k in keys})
            trim = inputs
        try:
            c = LFCoefficients.from_array(inputs["lf_coefficients"])
            wash = slipstream_for(c, self.options["prop_wash"], self.options["aero"],
                                  float(inputs["delta_star"][0]), float(inputs["CL_delta"][0]),
                                  surr.S if surr is not None else 0.0)
            airframe = Airframe(m=float(inputs["mass"][0]), inertia=inputs["inertia"].copy(),
                                lT_y=float(inputs["lT_y"][0]), prop_wash=wash)
        except BadInputError as exc:
            raise om.AnalysisError(f"{self.pathname}: {exc}") from None
        return build_emulator(c, airframe, surr, trim, self.options["disturbances"],
                              self.options["settings"], self.options["bounds"],
                              self.options["controller_settings"])

    def _outputs_of(self, res: FlightResult, g: int) -> dict[str, np.ndarray]:
        """Return the component outputs for gain set ``g`` of a flight result."""
        ok = res.success[:, :, g]
        w4, w5 = self.options["w4"], self.options["w5"]
        vals = {
            "thrust_integral": res.thrust_integral[:, :, g],
            "state_error_integral": res.state_error_integral[:, :, g],
            "input_rate_integral": res.input_rate_integral[:, :, g],
            "rms_position_error": res.rms_position_error[:, :, g],
        }
        vals["fcp_integral"] = w4 * vals["state_error_integral"] + w5 * vals["input_rate_integral"]
        out = {key: np.where(ok, v, 0.0) for key, v in vals.items()}
        out["success"] = ok.astype(float)
        out["thrust_samples"] = np.sum(out["thrust_integral"], axis=0)[None, :]
        out["fcp_samples"] = np.sum(out["fcp_integral"], axis=0)[None, :]
        out["sample_success"] = np.all(ok, axis=0).astype(float)[None, :]
        return out

    def compute(self, inputs, outputs):
        """Fly all missions and samples (or read the flights of a prefetched batch)."""
        gains = np.asarray(inputs["gains"], dtype=float).reshape(6)
        digest = self._inputs_digest(inputs)
        if digest != self._cache_key:
            self._cache, self._cache_key = {}, digest
        hit = self._cache.get(gains.tobytes())
        if hit is None:
            batch = [gains] + [g for g in self._pending
                               if g.tobytes() != gains.tobytes()
                               and g.tobytes() not in self._cache and np.all(np.isfinite(g))]
            self._pending = []
            try:
                refs = self._references(inputs)
                em = self.emulator(inputs)
                ids = self.options["mission_ids"]
                res = em.fly(refs, np.array(batch), self.options["n_samples"],
                             self.options["seed"], mission_ids=ids,
                             record=self.options["record"],
                             stop_failed_gain_sets=self.options["stop_failed_gain_sets"])
            except BadInputError as exc:
                raise om.AnalysisError(f"{self.pathname}: {exc}") from None
            self.n_fly_calls += 1
            self.n_gain_sets_flown += len(batch)
            self.last_result = res
            for g, vec in enumerate(batch):
                self._cache[vec.tobytes()] = self._outputs_of(res, g)
            hit = self._cache[gains.tobytes()]
        for key, v in hit.items():
            outputs[key] = v
