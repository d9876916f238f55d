"""The shipped mission scenario (servicer_detumble.yaml), a few seconds of it: both bodies logged
with named columns, the summary's servicer numbers against hand values and physical bounds."""

import json

import numpy as np
import pytest
from pydrake.geometry import Role

from eddy_drake.diagrams.simulation import make_simulation, run_simulation, simulator_for
from eddy_drake.diagrams.visualization import new_meshcat
from eddy_drake.physics.thrusters import STANDARD_GRAVITY
from eddy_drake.runs.files import write_outputs
from eddy_drake.scenario.loading import load_scenario

STATE_COLUMNS = ["x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz", "wx", "wy", "wz"]


@pytest.mark.slow
def test_mission_scenario_logs_both_bodies_and_reports_the_servicer(tmp_path):
    scenario = load_scenario("servicer_detumble", scenario_text="simulation:\n  duration_s: 6.0\n")
    summary = write_outputs(scenario, run_simulation(scenario), tmp_path)
    log = np.load(tmp_path / "log.npz")
    for name in ("true_state", "servicer_state"):
        assert log[name].shape[1] == 13
        assert list(log[f"{name}__columns"]) == STATE_COLUMNS
    for name in ("thruster_command", "thruster_wrench", "delta_v", "propellant_used"):
        assert name in log
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    servicer = summary["servicer"]
    assert servicer["servicer_mass_kg"] == 12.0
    # The aluminium sphere: 2700 kg/m^3 * 4/3 pi (0.025 m)^3.
    assert np.isclose(servicer["debris_mass_kg"], 2700.0 * 4.0 / 3.0 * np.pi * 0.025**3)
    assert np.isclose(servicer["initial_spin_rad_s"], np.linalg.norm([0.08, -0.06, 0.09]))
    # Propellant >= m dV / (Isp g0): the per-axis thrusters burn at least |f| (sum |f_k| >= |f|).
    thrusters = scenario.servicer.thrusters
    floor = 12.0 * servicer["delta_v_m_s"] / (thrusters.specific_impulse * STANDARD_GRAVITY)
    assert servicer["propellant_kg"] >= floor * (1.0 - 1e-9)
    # The field worked (the sources were on) and the servicer was held within a millimetre.
    assert servicer["coil_energy_j"] > 0.0
    assert servicer["max_servicer_drift_m"] < 1e-3
    assert servicer["final_spin_rad_s"] < servicer["initial_spin_rad_s"]


def test_the_sources_and_the_bus_ride_on_the_servicer_and_the_thrust_is_drawn():
    scenario = load_scenario("servicer_detumble", scenario_text="simulation:\n  duration_s: 2.0\n")
    meshcat = new_meshcat()
    sim = make_simulation(scenario, meshcat)
    context = sim.station.CreateDefaultContext()
    inspector = sim.station.GetOutputPort("query_object").Eval(context).inspector()
    servicer_frame = sim.plant.GetBodyFrameIdOrThrow(sim.plant.GetBodyByName("servicer").index())
    on_servicer = {
        inspector.GetName(g).split("::")[-1]
        for g in inspector.GetGeometries(servicer_frame, Role.kIllustration)
    }
    assert on_servicer == {"servicer_bus"} | {f"source_{k}" for k in range(6)}
    simulator = simulator_for(scenario, sim.diagram)
    simulator.AdvanceTo(1.0)
    assert meshcat.HasPath("/overlay/thrust/shaft/body")
    assert meshcat.HasPath("/overlay/thrust/head")
