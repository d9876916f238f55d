"""Sensitivity studies behind the findings of §5.2, §5.7-5.8, detumbling and faults.

Each part varies one unstated choice at a time, with short trials, and writes its numbers into
``reexam_objects.json`` (read by ``analysis/findings/objects.py``) and one figure per part into
``reexam_objects.png`` (the paper's number, ours and the spread).

* **Detumbling torque ratio** (a measurement, not an inference): every control step of a detumble
  trial, the commanded dipole (the driver's own ``drive_outputs``) is applied once to the world's
  wrench model (``ObjectWrenchModel`` with the scenario's truth, as ``EddyWrenchPlant`` does) and
  once to the controller's model (the same class on the controller's Table-1 set, at the true r and
  sigma the known-object controller uses).  Ratio = tau_world . tau_model / |tau_model|^2 over the
  steps of the decay (|omega| above 10 % of its start).  If the world gives k times the modelled
  torque, |omega| decays as exp(-k K_w t): 90 % gone in ln 10 / (k K_w); the trials check that.
  Factors: the controller's set (experiment, the scenario's; fea) and K_w (0.1, 0.2, 0.4).
* **§5.2 orientation result vs the controller's model set**: a subset of Fig. 6's poses (4 sources,
  the exact world, 300 s trials: the 4-source trials settle in ~110 s), the controller on
  "experiment" (the scenarios') or "fea"; share of poses whose orientation path is shorter with the
  continuous model, and the paired Wilcoxon p.
* **§5.6 six sources not negligible**: Fig. 13's trial with 2 and 6 sources, adaptive (as Fig. 13)
  or the object known (estimator off at the true r, sigma), one seed: is the residual error the
  estimator's (the radius estimate wanders) or the sources' authority?
* **§5.7 copper scrap**: what would make it fail as in the paper (95 % saturation, the wall): a
  weaker supply (``sources.max_dipole``; force ~ m^2, so halving m is a 4x weaker object) or a
  faster square (``trajectory.time_scale``), one factor at a time, one seed, 900 s (the approach,
  where the paper's scrap was farthest from the sources, and the first edge).
* **Iron-insert boxes** (a measurement, no trials): the FEM world's time-averaged force on each
  iron box minus that on the same box without iron, for the full dipole of each source about 40
  axes, at the trial's start and at the square's first corner: the iron's own pull, against the
  box's whole eddy force.
* **The object findings against the raft's mass, the sensing noise and the PD gains**
  (``choices``): one factor at a time around the shipped scenarios (raft mass x0.5 / x2, sensing
  noise x0.1 / x3, the PD gains a quarter / four times the stiffness at critical damping, i.e.
  half / twice the bandwidth), one seed, 900 s tank trials (the approach and the first edge) and
  the scenarios' 600 s 6-DOF trials: the copper scrap and the aluminium structure (§5.7) beside
  the copper sphere at every level (the "other objects" of the paper's comparison), the 12 g iron
  box (§5.7-5.8; it floats without the raft, so no raft levels), the known titanium sphere
  (low X), and Fig. 13's 2- and 6-source trials (§5.6; no raft in 6-DOF).  Each finding's test
  (``CHOICE_FINDINGS``) is applied at every level: does it survive?
* **Camera blackouts**: recovery redefined robustly from ``faults.json``'s stored error series (no
  new trials): the time after the burst until the centred moving-window mean of the position
  error is back inside the same trial's pre-fault band (the largest moving-window mean over the
  300 s before the burst) and stays there for a hold time; window 10/30/60 s and hold 30/60 s.
  The same definition applied to the fault-free trial of the same seed (same times, same band)
  gives its noise floor: what it reports when nothing happened.

Usage: ``python -m analysis.sensitivity.reexam_objects [--quick] [--out DIR] [--only PART ...]``.
"""

from __future__ import annotations

import gc
import json
import math
from pathlib import Path

import numpy as np

from analysis.beyond import detumble
from analysis.common.figures import plt, save_figure
from analysis.common.results import committed_path
from analysis.common.runner import (
    Trial,
    closed_loop,
    experiment_parser,
    module_trial,
    run_trials,
    trial_function,
)
from analysis.findings.objects import IMPROVED
from analysis.paper import (
    fig6_model_comparison,
    fig13_sources_6dof,
    fig14_nonspherical,
    fig21_slower,
)
from analysis.sensitivity import reexamine_identification
from eddy_drake.common.atomic_io import atomic_write_json

NAME = "reexam_objects"
PARTS = (
    "detumble_torque",
    "fig6_model_sets",
    "fig13_known",
    "scrap",
    "iron_pull",
    "blackout_recovery",
    "choices",
)
DECAY_FRACTION = 0.1  # the decay phase: |omega| above this share of its start

# Detumbling: (controller set, K_w, tumbles) of the full run; the quick run keeps one tumble each.
DETUMBLE_LEVELS = (
    ("experiment", 0.2, 8),
    ("fea", 0.2, 8),
    ("experiment", 0.1, 4),
    ("experiment", 0.4, 4),
)
DETUMBLE_DURATION_S = 60.0  # t90 <= ~25 s at K_w = 0.1 with either set; 30 s residual window
DETUMBLE_SEED = 7  # detumble.py's default: the same tumbles as detumble.json

FIG6_POSES = 20
FIG6_SOURCES = 4
FIG6_DURATION_S = 300.0
FIG6_SETS = ("experiment", "fea")

SCRAP_DURATION_S = 900.0
SCRAP_LEVELS = (  # (label, overrides) one factor at a time
    ("as Fig. 14 (m_max 40 A m^2)", {}),
    ("m_max 20 A m^2 (1/4 the force)", {"sources": {"max_dipole": 20.0}}),
    ("m_max 10 A m^2 (1/16)", {"sources": {"max_dipole": 10.0}}),
    ("m_max 6 A m^2 (1/44)", {"sources": {"max_dipole": 6.0}}),
    ("square 2x faster", {"trajectory": {"time_scale": 0.5}}),
    ("square 4x faster", {"trajectory": {"time_scale": 0.25}}),
)
PAPER_SCRAP_SATURATION = 0.95  # §5.8: "saturated at full power 95% of the time"

RECOVERY_WINDOWS_S = (10.0, 30.0, 60.0)
RECOVERY_HOLDS_S = (30.0, 60.0)
PRE_FAULT_S = 300.0
MAIN_WINDOW_S, MAIN_HOLD_S = 30.0, 60.0


# ------------------------------------------------------------------------------------------
# Detumbling: the world's torque over the controller's, step by step.


def torque_ratios(scenario, logs) -> dict:
    """World / controller-model torque (and force) for every valid command of a trial."""
    from eddy_drake.common.layouts import COMMAND_TIME, COMMAND_VALID
    from eddy_drake.common.rotations import quaternion_to_matrix
    from eddy_drake.physics.world import ObjectWrenchModel
    from eddy_drake.rig.omnimagnet import drive_outputs
    from eddy_drake.scenario import build as scenario_build

    layout = scenario_build.source_layout(scenario)
    limits = scenario_build.omnimagnet_limits(scenario)
    body = scenario_build.rigid_object(scenario)
    world = scenario_build.world_wrench_model(scenario, body, layout.positions)
    model = ObjectWrenchModel(body, layout.positions, scenario.controller.coefficients)
    states, commands, t = logs["true_state"], logs["command"], logs["time"]
    spin = np.linalg.norm(states[:, 10:13], axis=1)
    torque, force, along_spin, times = [], [], [], []
    for k in range(len(t)):
        command = commands[k]
        if not (np.all(np.isfinite(command)) and command[COMMAND_VALID] > 0.5):
            continue
        dipoles = drive_outputs(
            command, command[COMMAND_TIME], layout, limits, scenario.sources.watchdog_timeout_s
        )[0].reshape(-1)
        rotation = quaternion_to_matrix(states[k, 3:7])
        w = world.wrench(states[k, 0:3], rotation, dipoles)
        c = model.wrench(states[k, 0:3], rotation, dipoles)
        if not np.any(c[3:]):
            continue
        torque.append(float(w[3:] @ c[3:] / (c[3:] @ c[3:])))
        force.append(float(w[:3] @ c[:3] / (c[:3] @ c[:3])) if np.any(c[:3]) else math.nan)
        omega = states[k, 10:13]
        along = c[3:] @ omega
        along_spin.append(float(w[3:] @ omega / along) if abs(along) > 0 else math.nan)
        times.append(float(t[k]))
    times = np.array(times)
    decay = np.interp(times, t, spin) > DECAY_FRACTION * spin[0]
    out = {}
    for key, values in (("torque", torque), ("force", force), ("torque_along_spin", along_spin)):
        v = np.array(values)[decay]
        v = v[np.isfinite(v)]
        out[key] = _quartiles(v)
    out["decay_steps"] = int(decay.sum())
    return out


def _quartiles(values) -> dict:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return {"n": 0, "median": None, "q1": None, "q3": None}
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"n": int(values.size), "median": float(median), "q1": float(q1), "q3": float(q3)}


def detumble_trial(scenario) -> dict:
    """One detumble trial: decay metrics and the torque ratios (sweep trial function)."""
    run, logs = closed_loop(scenario)
    result = detumble.detumble_metrics(logs["time"], logs["true_state"])
    result["ratios"] = torque_ratios(scenario, logs)
    result["wall_s"] = run.wall_time_s
    del run, logs
    gc.collect()
    return result


def detumble_study(args) -> dict:
    levels = [(s, k, 1) for s, k, _ in DETUMBLE_LEVELS[:2]] if args.quick else DETUMBLE_LEVELS
    duration = 20.0 if args.quick else DETUMBLE_DURATION_S
    spins = detumble.sample_spins(max(n for *_, n in levels), DETUMBLE_SEED)
    trials = []
    for coefficients, gain, count in levels:
        for k in range(count):
            text = detumble.scenario_text("6_sources", spins[k], duration, k)
            text += f"controller: {{coefficients: {coefficients}, orientation_damping: {gain}}}\n"
            trials.append(
                Trial(
                    detumble.SCENARIO,
                    text,
                    seed=k,
                    function=trial_function(__name__, "detumble_trial"),
                    labels={"coefficients": coefficients, "gain": gain, "tumble": k},
                )
            )
    results = run_trials(f"{NAME}_detumble", trials, args)
    levels_out = {}
    for coefficients, gain, _ in levels:
        rows = [r for r in results if r["coefficients"] == coefficients and r["gain"] == gain]
        ratio = [r["ratios"]["torque"]["median"] for r in rows if r["ratios"]["torque"]["n"]]
        t90 = [r["time_to_90_percent_s"] for r in rows if r["time_to_90_percent_s"] is not None]
        k = float(np.median(ratio)) if ratio else None
        levels_out[f"{coefficients}, K_w {gain}"] = {
            "controller_coefficients": coefficients,
            "orientation_damping": gain,
            "tumbles": len(rows),
            "torque_ratio_median_per_tumble": ratio,
            "torque_ratio": k,
            "torque_ratio_range": [min(ratio), max(ratio)] if ratio else None,
            "force_ratio": float(np.median([r["ratios"]["force"]["median"] for r in rows])),
            "torque_along_spin_ratio": float(
                np.median([r["ratios"]["torque_along_spin"]["median"] for r in rows])
            ),
            "ideal_t90_s": math.log(10.0) / gain,
            "predicted_t90_s": math.log(10.0) / (gain * k) if k else None,
            "measured_t90_s": float(np.mean(t90)) if t90 else None,
            "measured_t90_range_s": [min(t90), max(t90)] if t90 else None,
            "never_reached_90_percent": len(rows) - len(t90),
        }
    base = levels_out.get("experiment, K_w 0.2")
    fea = levels_out.get("fea, K_w 0.2")
    text = (
        f"measured world/controller torque ratio {base['torque_ratio']:.2f} "
        f"(tumbles {base['torque_ratio_range'][0]:.2f}–{base['torque_ratio_range'][1]:.2f}) with the "
        f"controller on experiment, predicting 90 % in {base['predicted_t90_s']:.1f} s "
        f"(measured {base['measured_t90_s']:.1f} s, {base['tumbles']} tumbles × {duration:.0f} s); "
        f"controller on fea: ratio {fea['torque_ratio']:.2f}, {fea['measured_t90_s']:.1f} s"
    )
    others = [v for key, v in levels_out.items() if v["orientation_damping"] != 0.2]
    if others:
        text += "; K_w " + ", ".join(
            f"{v['orientation_damping']}: ratio {v['torque_ratio']:.2f}, "
            f"{v['measured_t90_s']:.1f} s (law {v['ideal_t90_s']:.1f} s)"
            for v in others
        )
    return {
        "duration_s": duration,
        "decay_fraction": DECAY_FRACTION,
        "levels": levels_out,
        "summary_text": text,
        "why": "measured: for the commands it sends, the exact world gives the torque the "
        "controller's Table-1 set predicts times the ratio shown, so the spin decays at ratio × K_ω; "
        "which set the controller holds decides whether detumbling beats the damping law",
    }


# ------------------------------------------------------------------------------------------
# §5.2: the orientation result under the controller's other Table-1 set.


def fig6_trials(poses: int, duration: float, sets) -> list[Trial]:
    positions, rotation_vectors = fig6_model_comparison.sample_poses(poses, 2024)
    hold = min(fig6_model_comparison.SETTLED_HOLD_S, duration / 3.0)
    trials = []
    for k in range(poses):
        for coefficients in sets:
            for model in fig6_model_comparison.MODELS:
                text = fig6_model_comparison.scenario_text(
                    FIG6_SOURCES, model, positions[k], rotation_vectors[k], duration, "exact"
                )
                marker = f"  model: {model}\n"
                if marker not in text:
                    raise RuntimeError(f"fig6 scenario text lacks {marker!r}")
                text = text.replace(marker, marker + f"  coefficients: {coefficients}\n", 1)
                trials.append(
                    Trial(
                        "regulate_6dof_4_sources",
                        text,
                        seed=0,
                        function=trial_function(fig6_model_comparison.__name__, "trial"),
                        kwargs={"hold_s": hold},
                        labels={
                            "count": FIG6_SOURCES,
                            "model": model,
                            "pose_index": k,
                            "coefficients": coefficients,
                        },
                    )
                )
    return trials


def fig6_study(args) -> dict:
    poses = 2 if args.quick else FIG6_POSES
    duration = 100.0 if args.quick else FIG6_DURATION_S
    sets = FIG6_SETS[:1] if args.quick else FIG6_SETS
    results = run_trials(f"{NAME}_fig6", fig6_trials(poses, duration, sets), args)
    by_set = {}
    for coefficients in sets:
        rows = [r for r in results if r["coefficients"] == coefficients]
        orientation = fig6_model_comparison._paired(rows, FIG6_SOURCES, "orientation_path_length")
        position = fig6_model_comparison._paired(rows, FIG6_SOURCES, "position_path_length")
        by_set[coefficients] = {
            "pairs": orientation["n_pairs"],
            "share_continuous_shorter": orientation["share_continuous_shorter"],
            "orientation_p": orientation["p_value"],
            "position_share_continuous_shorter": position["share_continuous_shorter"],
            "position_p": position["p_value"],
            "never_settled": sum(not r["settled"] for r in rows),
        }
    return {
        "poses": poses,
        "sources": FIG6_SOURCES,
        "duration_s": duration,
        "world": "exact",
        "by_controller_set": by_set,
    }


# ------------------------------------------------------------------------------------------
# §5.6: adaptive vs known object with 2 and 6 sources.

FIG13_COUNTS = (2, 6)
KNOWN_ESTIMATOR = "estimator: {enabled: false, initial_radius: 0.02, initial_conductivity: 5.8e7}\n"
#: With 6 sources, the known object again with one more factor changed at a time.
FIG13_EXTRA = {
    "known, controller on fea": KNOWN_ESTIMATOR + "controller: {coefficients: fea}\n",
    "known, 10x less sensing noise": KNOWN_ESTIMATOR
    + "sensing: {sensor: {position_noise_m: 5.0e-5, orientation_noise_rad: 5.0e-4}}\n",
}


def fig13_study(args) -> dict:
    duration = 60.0 if args.quick else None  # None: the scenarios' 600 s
    counts = FIG13_COUNTS[:1] if args.quick else FIG13_COUNTS
    trials = []
    for count in counts:
        for variant in ("adaptive", "known"):
            base, text = fig13_sources_6dof.base_and_text(count, 0, duration)
            if variant == "known":
                text += KNOWN_ESTIMATOR
            trials.append(
                module_trial(
                    fig13_sources_6dof.__name__, base, text, 0, {"count": count, "variant": variant}
                )
            )
    if not args.quick:
        for variant, extra in FIG13_EXTRA.items():
            base, text = fig13_sources_6dof.base_and_text(6, 0, duration)
            trials.append(
                module_trial(
                    fig13_sources_6dof.__name__,
                    base,
                    text + extra,
                    0,
                    {"count": 6, "variant": variant},
                )
            )
    results = run_trials(f"{NAME}_fig13", trials, args)
    rows = {}
    for r in results:
        rows[f"{r['count']}_sources/{r['variant']}"] = {
            "trajectory_position_error_mm": 1e3
            * fig13_sources_6dof._time_mean(r["time"], r["trajectory_position_error_m"]),
            "trajectory_orientation_error_deg": math.degrees(
                fig13_sources_6dof._time_mean(r["time"], r["trajectory_orientation_error_rad"])
            ),
            "final_radius_m": r["final_parameters"][0],
        }
    parts = [
        f"{key.replace('_sources/', ' sources, ')}: {v['trajectory_position_error_mm']:.1f} mm / "
        f"{v['trajectory_orientation_error_deg']:.1f}°"
        for key, v in rows.items()
    ]
    return {
        "seed": 0,
        "duration_s": duration or 600.0,
        "known_estimator": KNOWN_ESTIMATOR.strip(),
        "cases": rows,
        "summary_text": "sensitivity (seed 0, trajectory error): " + "; ".join(parts),
    }


# ------------------------------------------------------------------------------------------
# §5.7: what would make the copper scrap fail as the paper's did.


def scrap_study(args) -> dict:
    duration = 60.0 if args.quick else SCRAP_DURATION_S
    levels = SCRAP_LEVELS[:1] if args.quick else SCRAP_LEVELS
    trials = [
        module_trial(
            fig14_nonspherical.__name__,
            fig14_nonspherical.BASE_SCENARIO,
            json.dumps(
                fig14_nonspherical.merged(
                    fig14_nonspherical.trial_overrides("copper_scrap", 0, duration), extra
                )
            ),
            0,
            {"level": label},
        )
        for label, extra in levels
    ]
    results = run_trials(f"{NAME}_scrap", trials, args)
    rows = {}
    for r in results:
        rows[r["level"]] = {
            "completed": r["completed"],
            "failure_reason": r["failure_reason"],
            "end_time_s": r["end_time_s"],
            "mean_position_error_mm": 1e3 * r["mean_position_error_m"],
            "saturation_fraction": r["saturation_fraction"],
        }
    parts = [
        f"{label}: {v['mean_position_error_mm']:.1f} mm at {100 * v['saturation_fraction']:.0f} %"
        + ("" if v["completed"] else f", wall at {v['end_time_s']:.0f} s")
        for label, v in rows.items()
    ]
    failing = [label for label, v in rows.items() if not v["completed"]]
    saturated = [label for label, v in rows.items() if v["saturation_fraction"] >= 0.8]
    faster = [v["saturation_fraction"] for label, v in rows.items() if "faster" in label]
    why = "our FEM scrap (ten isolated copper pieces) has the authority to track"
    if saturated:
        errors = [rows[label]["mean_position_error_mm"] for label in saturated]
        why += (
            f"; saturation near the paper's 95 % returns only with {', '.join(saturated)}, and "
            + (
                f"then it hits the wall ({', '.join(failing)})"
                if failing
                else f"even then it lags ({min(errors):.0f}–{max(errors):.0f} mm) rather than "
                "hitting the wall"
            )
        )
    if faster:
        why += f"; faster squares leave saturation at {100 * min(faster):.0f}–{100 * max(faster):.0f} %"
    return {
        "duration_s": duration,
        "seed": 0,
        "paper_saturation_fraction": PAPER_SCRAP_SATURATION,
        "levels": rows,
        "summary_text": f"sensitivity (1 seed × {duration:.0f} s): " + "; ".join(parts),
        "why": why,
    }


# ------------------------------------------------------------------------------------------
# §5.7-5.8: the iron inserts' pull in the FEM world.

IRON_AXES = 40
IRON_BOXES = ("aluminum_box_iron_12g", "aluminum_box_iron_40g")


def iron_pull_study(names=IRON_BOXES) -> dict:
    """The extra force of each iron box ``names`` over the plain box's, per source and axis."""
    from eddy_drake.common.rotations import quaternion_to_matrix
    from eddy_drake.control.inverse import fibonacci_sphere
    from eddy_drake.physics import fem
    from eddy_drake.scenario import build as scenario_build

    axes = fibonacci_sphere(IRON_AXES)
    plain = fem.WorldObject(*fem.library_conductor("aluminum_box"))
    boxes = {}
    for name in names:
        scenario = fig14_nonspherical.load(fig14_nonspherical.trial_overrides(name, 0, 2400.0))
        pose = scenario_build.initial_pose(scenario)
        half = scenario.trajectory.half_size
        poses = {"start": pose[:3], "first corner": np.array([-half, -half, pose[2]])}
        rotation = quaternion_to_matrix(pose[3:7])
        sources = scenario_build.source_layout(scenario).positions
        iron = fem.WorldObject(*fem.library_conductor(name))
        phasors = fem.phasors_from_rotating(axes, scenario.sources.max_dipole)
        frequency = scenario.sources.frequency_hz
        out = {}
        for where, position in poses.items():
            ratio, toward_share, pull = [], [], []
            for s in range(len(sources)):
                toward = (sources[s] - position) / np.linalg.norm(sources[s] - position)
                for k in range(len(axes)):
                    args = (position, rotation, sources[s : s + 1], phasors[k : k + 1], frequency)
                    f_iron = iron.wrench(*args)[:3]
                    f_box = plain.wrench(*args)[:3]
                    extra = f_iron - f_box
                    ratio.append(np.linalg.norm(extra) / np.linalg.norm(f_box))
                    toward_share.append(float(extra @ toward > 0.0))
                    pull.append(float(extra @ toward))
            out[where] = {
                "position_m": [round(float(x), 4) for x in position],
                "iron_over_eddy_force": _quartiles(ratio),
                "share_of_commands_pulling_toward_the_source": float(np.mean(toward_share)),
                "pull_toward_source_N": _quartiles(pull),
            }
        boxes[name] = out
    parts = [
        f"{name.split('_')[-1]} iron: its pull {v['start']['iron_over_eddy_force']['median']:.2f}× "
        f"the box's eddy force at the start, {v['first corner']['iron_over_eddy_force']['median']:.2f}× "
        f"at the first corner (toward the active source for "
        f"{100 * v['start']['share_of_commands_pulling_toward_the_source']:.0f} % of commands)"
        for name, v in boxes.items()
    ]
    return {
        "axes": IRON_AXES,
        "world": "FEM responses of the shipped shapes (iron mu_r 200; non-conducting, or "
        "sigma 1e7 S/m for the names ending _conducting)",
        "boxes": boxes,
        "summary_text": "measured in the FEM world (full dipole, every source, "
        f"{IRON_AXES} axes): " + "; ".join(parts),
    }


# ------------------------------------------------------------------------------------------
# The object findings against the raft's mass, the sensing noise and the PD gains.

CHOICE_DURATION_S = 900.0
CHOICE_QUICK_DURATION_S = 30.0
#: The shipped scenarios' sensing noise (tank and 6-DOF alike): position m, orientation rad.
DEFAULT_NOISE = (0.0005, 0.005)
GAINS = reexamine_identification.GAINS  # soft / default / stiff: (stiffness, damping)


def _gains(pair) -> dict:
    k, d = pair
    return {
        "controller": {
            "position_stiffness": k,
            "position_damping": d,
            "orientation_stiffness": k,
            "orientation_damping": d,
        }
    }


def _noise(factor: float) -> dict:
    return {
        "sensing": {
            "sensor": {
                "position_noise_m": factor * DEFAULT_NOISE[0],
                "orientation_noise_rad": factor * DEFAULT_NOISE[1],
            }
        }
    }


#: (label, choice, the scenario overrides of the level); "raft" levels apply to the raft only.
CHOICE_LEVELS = (
    ("default", "default", {}),
    ("raft mass x0.5", "raft", {"object": {"raft_mass_scale": 0.5}}),
    ("raft mass x2", "raft", {"object": {"raft_mass_scale": 2.0}}),
    ("sensing noise x0.1", "noise", _noise(0.1)),
    ("sensing noise x3", "noise", _noise(3.0)),
    ("gains soft (k/4, d/2)", "gains", _gains(GAINS["soft"])),
    ("gains stiff (4k, 2d)", "gains", _gains(GAINS["stiff"])),
)
#: The tank objects of the study (fig14's trials; the titanium sphere is reexamine_identification's).
CHOICE_TANK_OBJECTS = (
    "copper_sphere",
    "copper_scrap",
    "aluminum_structure",
    "aluminum_box_iron_12g",
)
NO_RAFT = ("aluminum_box_iron_12g",)  # floats without the raft (fig14.object_overrides)
CHOICE_SIX_DOF_COUNTS = (2, 6)
#: §5.8's pairs (the §5.7 square, 2400 s, and the slower one, 4080 s): full length, so only these
#: objects and levels (not in --quick).
CHOICE_SLOW_OBJECTS = ("copper_cuboid", "aluminum_structure")
CHOICE_SLOW_LEVELS = ("default", "raft mass x2", "sensing noise x0.1", "gains stiff (4k, 2d)")
SQUARE_S = fig21_slower.SQUARE_DURATION_S


CHOICE_QUICK_TANK_OBJECTS = ("copper_sphere", "copper_scrap")  # --quick: two levels of these,
# the default of the titanium sphere and of the 6-DOF trials, all 30 s


def choice_levels(quick: bool, raft: bool = True, count: int = 2) -> list[tuple[str, str, dict]]:
    levels = [level for level in CHOICE_LEVELS if raft or level[1] != "raft"]
    return levels[:count] if quick else levels


def _titanium_text(duration_s: float, level: dict) -> str:
    """The low-X study's trial (a known titanium sphere, inverse dynamics) at ``level``."""
    options = {}
    if "object" in level:
        options["raft_mass_scale"] = level["object"]["raft_mass_scale"]
    if "controller" in level:
        c = level["controller"]
        options["gains"] = (c["position_stiffness"], c["position_damping"])
    text = reexamine_identification.tank_text(
        duration_s=duration_s, policy="inverse_dynamics", material_name="titanium", **options
    )
    if "sensing" in level:
        sensor = level["sensing"]["sensor"]
        text += (
            f"sensing: {{sensor: {{position_noise_m: {sensor['position_noise_m']!r}, "
            f"orientation_noise_rad: {sensor['orientation_noise_rad']!r}}}}}\n"
        )
    return text


def _six_dof_text(count: int, duration_s: float | None, level: dict) -> tuple[str, str]:
    base, text = fig13_sources_6dof.base_and_text(count, 0, duration_s)
    for block in ("sensing", "controller"):
        if block in level:
            text += f"{block}: {json.dumps(level[block])}\n"
    return base, text


def choice_trials(quick: bool) -> list[Trial]:
    duration = CHOICE_QUICK_DURATION_S if quick else CHOICE_DURATION_S
    trials = []
    for name in CHOICE_QUICK_TANK_OBJECTS if quick else CHOICE_TANK_OBJECTS:
        for label, choice, level in choice_levels(quick, raft=name not in NO_RAFT):
            overrides = fig14_nonspherical.merged(
                fig14_nonspherical.trial_overrides(name, 0, duration), level
            )
            trials.append(
                module_trial(
                    fig14_nonspherical.__name__,
                    fig14_nonspherical.BASE_SCENARIO,
                    json.dumps(overrides),
                    0,
                    {"case": name, "level": label, "choice": choice},
                )
            )
    for label, choice, level in choice_levels(quick, count=1):
        trials.append(
            Trial(
                reexamine_identification.TANK,
                _titanium_text(duration, level),
                seed=0,
                function=trial_function(reexamine_identification.__name__, "control_trial"),
                labels={"case": "titanium_sphere", "level": label, "choice": choice},
            )
        )
    if not quick:  # §5.8: the §5.7 square and the slower one, full length, at a few levels
        for name in CHOICE_SLOW_OBJECTS:
            for label, choice, level in CHOICE_LEVELS:
                if label not in CHOICE_SLOW_LEVELS:
                    continue
                for group, duration_s, extra in (
                    ("square", SQUARE_S, {}),
                    (
                        "slow",
                        fig21_slower.slow_duration(),
                        {"trajectory": fig21_slower.SLOW_TRAJECTORY},
                    ),
                ):
                    overrides = fig14_nonspherical.merged(
                        fig14_nonspherical.trial_overrides(name, 0, duration_s), extra, level
                    )
                    trials.append(
                        module_trial(
                            fig14_nonspherical.__name__,
                            fig14_nonspherical.BASE_SCENARIO,
                            json.dumps(overrides),
                            0,
                            {"case": f"{name}/{group}", "level": label, "choice": choice},
                        )
                    )
    six_dof_duration = CHOICE_QUICK_DURATION_S if quick else None  # None: the scenarios' 600 s
    for count in CHOICE_SIX_DOF_COUNTS:
        for label, choice, level in choice_levels(quick, raft=False, count=1):
            base, text = _six_dof_text(count, six_dof_duration, level)
            trials.append(
                module_trial(
                    fig13_sources_6dof.__name__,
                    base,
                    text,
                    0,
                    {"case": f"6dof_{count}_sources", "level": label, "choice": choice},
                )
            )
    return trials


def _tank_row(r: dict) -> dict:
    return {
        "completed": bool(r["completed"]),
        "end_time_s": float(r["end_time_s"]),
        "mean_position_error_mm": 1e3 * float(r["mean_position_error_m"]),
        "mean_orientation_error_deg": math.degrees(float(r["mean_orientation_error_rad"])),
        "saturation_fraction": float(r["saturation_fraction"]),
    }


def _six_dof_row(r: dict) -> dict:
    t = r["time"]
    return {
        "completed": True,
        "trajectory_position_error_mm": 1e3
        * fig13_sources_6dof._time_mean(t, r["trajectory_position_error_m"]),
        "trajectory_orientation_error_deg": math.degrees(
            fig13_sources_6dof._time_mean(t, r["trajectory_orientation_error_rad"])
        ),
    }


PAPER_STRUCTURE_SATURATION = 0.75  # §5.7: "saturated at full power 75% of the time"
PAPER_STRUCTURE_ERROR_RATIO = 2.0  # §5.7: "the position error is only double"
#: Our structure finding's line: 5x the sphere's error lies between the paper's 2x and the ~16x of
#: our default (log middle), so a level that brings it near the paper's fails the finding.
STRUCTURE_RATIO_LINE = 5.0
NEGLIGIBLE_MM = 0.5  # "negligible": below half a millimetre (the default sensing noise)
TWO_SOURCES_RATIO = 3.0  # "two sources ... very similar": within 3x the six sources' error

#: Each finding as a test applied at every level: (case, reference case at the same level or None,
#: the test in words).  The numbers are the study's own trials.
CHOICE_FINDINGS = {
    "scrap": (
        "copper_scrap",
        "copper_sphere",
        "the copper scrap tracks: no wall hit, saturation under half the paper's 95 %, position "
        "error within 3x the copper sphere's at the same level",
    ),
    "structure": (
        "aluminum_structure",
        "copper_sphere",
        f"the aluminium structure's position error is at least {STRUCTURE_RATIO_LINE:g}x the "
        "copper sphere's at the same level, or it hits the wall (the paper: 'double')",
    ),
    "iron_12g": (
        "aluminum_box_iron_12g",
        None,
        "the 12 g iron box is pulled into the wall (the paper: no major effect)",
    ),
    "titanium": (
        "titanium_sphere",
        None,
        "the known titanium sphere saturates more than 90 % of the time yet tracks (no wall, "
        "position error under 5 mm) on the exact world",
    ),
    "six_sources": (
        "6dof_6_sources",
        "6dof_2_sources",
        f"six sources are not negligible: the 6-source trajectory error is above {NEGLIGIBLE_MM} "
        "mm and below the 2-source error",
    ),
    "two_sources": (
        "6dof_2_sources",
        "6dof_6_sources",
        f"two sources complete the 6-DOF task: trajectory error within {TWO_SOURCES_RATIO:g}x the "
        "six sources' (the paper: 'very similar')",
    ),
    **{
        f"slower_{name}": (
            f"{name}/slow",
            f"{name}/square",
            f"the slower square (§5.8) does not drastically improve the {name.replace('_', ' ')}:"
            f" it hits the wall, or its error stays above {IMPROVED:.0%} of the §5.7 square's at "
            "the same level",
        )
        for name in ("copper_cuboid", "aluminum_structure")
    },
}


def _survives(finding: str, row: dict, ref: dict | None) -> bool:
    """Whether ``finding`` holds for the trial ``row`` given its reference trial ``ref``."""
    if finding == "scrap":
        return (
            row["completed"]
            and row["saturation_fraction"] < 0.5 * PAPER_SCRAP_SATURATION
            and row["mean_position_error_mm"] < 3.0 * ref["mean_position_error_mm"]
        )
    if finding == "structure":
        ratio = row["mean_position_error_mm"] / ref["mean_position_error_mm"]
        return (not row["completed"]) or ratio >= STRUCTURE_RATIO_LINE
    if finding == "iron_12g":
        return not row["completed"]
    if finding == "titanium":
        return (
            row["completed"]
            and row["saturation_fraction"] > 0.9
            and row["mean_position_error_mm"] < 5.0
        )
    if finding == "six_sources":
        six, two = row["trajectory_position_error_mm"], ref["trajectory_position_error_mm"]
        return NEGLIGIBLE_MM < six < two
    if finding == "two_sources":
        two, six = row["trajectory_position_error_mm"], ref["trajectory_position_error_mm"]
        return two <= TWO_SOURCES_RATIO * six
    if finding.startswith("slower_"):
        improved = row["completed"] and (
            not ref["completed"]
            or row["mean_position_error_mm"] <= IMPROVED * ref["mean_position_error_mm"]
        )
        return not improved
    raise ValueError(f"unknown finding {finding!r}")


def summarize_choices(results: list[dict], duration_s: float) -> dict:
    cases: dict[str, dict] = {}
    order = [label for label, _, _ in CHOICE_LEVELS]
    results = sorted(results, key=lambda r: order.index(r["level"]) if r["level"] in order else 99)
    for r in results:
        row = _six_dof_row(r) if r["case"].startswith("6dof") else _tank_row(r)
        row["choice"] = r["choice"]
        cases.setdefault(r["case"], {})[r["level"]] = row
    findings = {}
    for finding, (case, reference, test) in CHOICE_FINDINGS.items():
        if case not in cases:
            continue
        levels = {}
        for label, row in cases[case].items():
            ref = cases.get(reference, {}).get(label) if reference else None
            if reference and ref is None:
                continue  # its reference did not run at this level (quick)
            levels[label] = _survives(finding, row, ref)
        findings[finding] = {
            "test": test,
            "case": case,
            "reference": reference,
            "survives_at": levels,
            "survives_everywhere": all(levels.values()),
            "fails_at": [label for label, ok in levels.items() if not ok],
        }
    return {
        "duration_s": duration_s,
        "six_dof_duration_s": 600.0 if duration_s >= 600.0 else duration_s,
        "slow_durations_s": {"square": SQUARE_S, "slow": fig21_slower.slow_duration()},
        "seed": 0,
        "levels": {label: {"choice": c, "overrides": o} for label, c, o in CHOICE_LEVELS},
        "cases": cases,
        "findings": findings,
        "paper": {
            "scrap_saturation_fraction": PAPER_SCRAP_SATURATION,
            "structure_saturation_fraction": PAPER_STRUCTURE_SATURATION,
            "structure_error_over_others": PAPER_STRUCTURE_ERROR_RATIO,
        },
        "lines": {
            "structure_ratio": STRUCTURE_RATIO_LINE,
            "negligible_mm": NEGLIGIBLE_MM,
            "two_sources_ratio": TWO_SOURCES_RATIO,
            "improved_ratio": IMPROVED,
        },
    }


def choices_study(args) -> dict:
    duration = CHOICE_QUICK_DURATION_S if args.quick else CHOICE_DURATION_S
    results = run_trials(f"{NAME}_choices", choice_trials(args.quick), args)
    study = summarize_choices(results, duration)
    parts = []
    for finding, entry in study["findings"].items():
        fails = entry["fails_at"]
        parts.append(
            f"{finding.replace('_', ' ')}: "
            + ("survives every level" if not fails else f"fails at {', '.join(fails)}")
        )
    study["summary_text"] = (
        f"raft mass x0.5/x2, sensing noise x0.1/x3, PD gains soft/stiff (1 seed, {duration:.0f} s "
        f"tank trials, {study['six_dof_duration_s']:.0f} s 6-DOF): " + "; ".join(parts)
    )
    return study


# ------------------------------------------------------------------------------------------
# Camera blackouts: recovery, defined robustly, from the stored series.


def centred_mean(t: np.ndarray, values: np.ndarray, window_s: float) -> np.ndarray:
    """Mean of ``values`` over [t - window_s / 2, t + window_s / 2] at every sample."""
    cumulative = np.concatenate(([0.0], np.cumsum(values)))
    lo = np.searchsorted(t, t - 0.5 * window_s, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s, side="right")
    return (cumulative[hi] - cumulative[lo]) / (hi - lo)


def recovery_time(t, error, start_s, end_s, window_s, hold_s, band=None, pre_s=PRE_FAULT_S):
    """(seconds after ``end_s`` until the centred ``window_s`` mean of ``error`` is inside the
    band and stays there ``hold_s``, or None; the band; the post-burst peak over the band).

    The band (unless given): the largest windowed mean over the ``pre_s`` before the burst.
    """
    t, error = np.asarray(t, float), np.asarray(error, float)
    smooth = centred_mean(t, error, window_s)
    if band is None:
        pre = (t >= start_s - pre_s) & (t < start_s - 0.5 * window_s)
        band = float(smooth[pre].max())
    after = np.flatnonzero((t >= end_s) & (t <= end_s + PRE_FAULT_S))
    peak = float(smooth[after].max() / band) if after.size else None
    for k in after:
        if smooth[k] > band:
            continue
        if t[k] + hold_s > t[-1]:
            return None, band, peak
        stop = np.searchsorted(t, t[k] + hold_s, side="right")
        if np.all(smooth[k:stop] <= band):
            return float(t[k] - end_s), band, peak
    return None, band, peak


def blackout_study(out: Path) -> dict:
    path = out / "faults.json"
    if not path.is_file():
        path = committed_path("faults.json")
    with open(path) as f:
        data = json.load(f)
    twins = {t["seed"]: t for t in data["trials"] if t["case"]["kind"] == "none"}
    bursts = {}
    for trial in data["trials"]:
        case = trial["case"]
        if case["kind"] != "burst":
            continue
        start, end = case["start_s"], case["start_s"] + case["duration_s"]
        entry = bursts.setdefault(
            case["label"], {"seeds": [], "old_definition_s": [], "by_definition": {}}
        )
        entry["seeds"].append(trial["seed"])
        entry["old_definition_s"].append(trial.get("recovery_time_s"))
        twin = twins.get(trial["seed"])
        for window in RECOVERY_WINDOWS_S:
            for hold in RECOVERY_HOLDS_S:
                value, band, peak = recovery_time(
                    trial["time"], trial["position_error_m"], start, end, window, hold
                )
                key = f"window {window:.0f} s, hold {hold:.0f} s"
                row = entry["by_definition"].setdefault(
                    key,
                    {"recovery_s": [], "band_mm": [], "peak_over_band": [], "no_fault_twin_s": []},
                )
                row["recovery_s"].append(value)
                row["band_mm"].append(round(1e3 * band, 3))
                row["peak_over_band"].append(None if peak is None else round(peak, 3))
                # The same definition on the no-fault trial of the same seed, same times and band:
                # what the definition reports when nothing happened (its noise floor).
                if twin is not None:
                    row["no_fault_twin_s"].append(
                        recovery_time(
                            twin["time"], twin["position_error_m"], start, end, window, hold, band
                        )[0]
                    )
    main = f"window {MAIN_WINDOW_S:.0f} s, hold {MAIN_HOLD_S:.0f} s"
    parts = []
    for label, entry in bursts.items():
        row = entry["by_definition"][main]
        values = [v for v in row["recovery_s"] if v is not None]
        spread = [
            v for d in entry["by_definition"].values() for v in d["recovery_s"] if v is not None
        ]
        twin = [v for v in row["no_fault_twin_s"] if v is not None]
        entry["main"] = {
            "median_s": float(np.median(values)) if values else None,
            "range_s": [min(values), max(values)] if values else None,
            "never": len(entry["seeds"]) - len(values),
            "all_definitions_range_s": [min(spread), max(spread)] if spread else None,
            "peak_over_band_median": float(np.median(row["peak_over_band"])),
            "no_fault_twin_max_s": max(twin) if twin else None,
        }
        m = entry["main"]
        text = f"{label}: " + (
            f"median {m['median_s']:.0f} s (seeds {m['range_s'][0]:.0f}–{m['range_s'][1]:.0f} s; "
            f"every window/hold {m['all_definitions_range_s'][0]:.0f}–"
            f"{m['all_definitions_range_s'][1]:.0f} s)"
            if values
            else "not back in the band"
        )
        text += f", peak {m['peak_over_band_median']:.1f}× the band"
        if m["no_fault_twin_max_s"]:
            text += f", the fault-free twin itself {m['no_fault_twin_max_s']:.0f} s"
        parts.append(text)
    return {
        "source": str(path.name),
        "definition": f"time after the burst until the centred {MAIN_WINDOW_S:.0f} s mean of the "
        f"position error is inside the same trial's pre-fault band (its largest {MAIN_WINDOW_S:.0f} s "
        f"mean over the {PRE_FAULT_S:.0f} s before the burst) and stays there {MAIN_HOLD_S:.0f} s",
        "windows_s": list(RECOVERY_WINDOWS_S),
        "holds_s": list(RECOVERY_HOLDS_S),
        "bursts": bursts,
        "summary_text": f"recovery (centred {MAIN_WINDOW_S:.0f} s mean back in the pre-fault band "
        f"for {MAIN_HOLD_S:.0f} s, {len(next(iter(bursts.values()))['seeds'])} seeds) "
        + "; ".join(parts),
    }


# ------------------------------------------------------------------------------------------


def plot(study: dict, path: Path) -> None:
    panels = [p for p in PARTS if p in study and p not in ("iron_pull", "fig13_known", "choices")]
    if not panels:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), squeeze=False)
    for ax, part in zip(axes[0], panels, strict=True):
        s = study[part]
        if part == "detumble_torque":
            names = list(s["levels"])
            measured = [s["levels"][n]["measured_t90_s"] or np.nan for n in names]
            predicted = [s["levels"][n]["predicted_t90_s"] or np.nan for n in names]
            ideal = [s["levels"][n]["ideal_t90_s"] for n in names]
            x = np.arange(len(names))
            ax.bar(x - 0.25, ideal, 0.25, label="damping law ln10/K_ω (the design)")
            ax.bar(x, predicted, 0.25, label="law / measured torque ratio")
            ax.bar(x + 0.25, measured, 0.25, label="measured (ours)")
            ax.set_xticks(x, [n.replace(", ", "\n") for n in names], fontsize=7)
            ax.set_ylabel("time to 90 % spin reduction, s")
            ax.set_title("detumbling vs the controller's model", fontsize=9)
        elif part == "fig6_model_sets":
            names = list(s["by_controller_set"])
            rows = [s["by_controller_set"][n] for n in names]
            x = np.arange(len(names))
            for offset, key, colour, label in (
                (-0.2, "share_continuous_shorter", "tab:blue", "orientation"),
                (0.2, "position_share_continuous_shorter", "tab:orange", "position"),
            ):
                share = [r[key] if r[key] is not None else np.nan for r in rows]
                ax.bar(x + offset, share, 0.4, color=colour, label=f"ours: {label}")
            ax.axhline(0.5, color="k", ls=":", label="no difference")
            ax.set_xticks(x, [f"controller on {n}" for n in names], fontsize=8)
            ax.set_ylim(0, 1)
            ax.set_ylabel("share of poses, continuous path shorter")
            ax.set_title(
                f"§5.2: {s['poses']} poses, {s['sources']} sources, exact world\n"
                "(paper: continuous shorter, p < 0.05, both)",
                fontsize=9,
            )
        elif part == "scrap":
            names = list(s["levels"])
            sat = [s["levels"][n]["saturation_fraction"] for n in names]
            colours = ["tab:green" if s["levels"][n]["completed"] else "tab:red" for n in names]
            ax.bar(range(len(names)), sat, color=colours, label="ours (red: hit the wall)")
            ax.axhline(s["paper_saturation_fraction"], color="k", ls="--", label="paper 95 %")
            ax.set_xticks(range(len(names)), [n[:22] for n in names], rotation=20, fontsize=7)
            ax.set_ylim(0, 1)
            ax.set_ylabel("saturation fraction")
            ax.set_title("§5.7 copper scrap", fontsize=9)
        else:
            labels = list(s["bursts"])
            for i, label in enumerate(labels):
                entry = s["bursts"][label]
                spread = [
                    v
                    for d in entry["by_definition"].values()
                    for v in d["recovery_s"]
                    if v is not None
                ]
                ax.scatter([i] * len(spread), spread, color="0.6", s=10)
                old = [v for v in entry["old_definition_s"] if v is not None]
                ax.scatter([i + 0.15] * len(old), old, color="tab:red", marker="x")
                if entry["main"]["median_s"] is not None:
                    ax.scatter(
                        [i - 0.15], [entry["main"]["median_s"]], color="tab:blue", marker="D"
                    )
            ax.set_xticks(range(len(labels)), labels, rotation=15, fontsize=7)
            ax.set_ylabel("recovery time, s")
            ax.set_title("blackouts: grey all definitions, ◆ median, × faults.py", fontsize=8)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    save_figure(fig, path, dpi=110)


def _choice_panel(ax, finding: dict, labels: list[str], values: list, ylabel: str, rows=None):
    """One finding: its metric per level (large dot: the default), green where it survives; a
    black x marks a trial that hit the wall (``rows``: the trials, for their ``completed``)."""
    for i, (label, value) in enumerate(zip(labels, values, strict=True)):
        if value is None:
            continue
        ok = finding["survives_at"].get(label)
        colour = "0.6" if ok is None else ("tab:green" if ok else "tab:red")
        ax.scatter([i], [value], s=90 if label == "default" else 30, color=colour, zorder=3)
        if rows is not None and not rows[label].get("completed", True):
            ax.scatter([i], [value], marker="x", s=60, color="k", zorder=4)
    finite = [v for v in values if v is not None]
    if finite:
        ax.hlines(
            [min(finite), max(finite)], -0.4, len(labels) - 0.6, color="0.8", lw=0.8, zorder=1
        )
    ax.set_xticks(range(len(labels)), labels, rotation=35, ha="right", fontsize=6)
    ax.set_xlim(-0.5, len(labels) - 0.5)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(alpha=0.3)


def plot_choices(study: dict, path: Path, low_x: dict | None = None) -> None:
    """Per finding: the paper's number (dashed), ours at every level (green: the finding
    survives, red: it does not; large: the default) and the spread (grey lines)."""
    cases, findings = study["cases"], study["findings"]
    paper = study["paper"]
    order = ("scrap", "structure", "iron_12g", "titanium", "six_sources", "slower")
    shown = [f for f in order if f in findings]
    slower = [f for f in findings if f.startswith("slower_")]
    if slower:
        shown.append("slower")
    if not shown:
        return
    columns = min(3, len(shown))
    lines = -(-len(shown) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(4.6 * columns, 3.9 * lines), squeeze=False)
    for ax in axes.flat[len(shown) :]:
        ax.set_visible(False)
    for ax, name in zip(axes.flat, shown, strict=False):
        if name == "slower":
            for k, key in enumerate(slower):
                finding = findings[key]
                rows, square = cases[finding["case"]], cases[finding["reference"]]
                labels = list(rows)
                values = [
                    rows[k2]["mean_position_error_mm"] / square[k2]["mean_position_error_mm"]
                    for k2 in labels
                ]
                for i, (label, value) in enumerate(zip(labels, values, strict=True)):
                    ok = finding["survives_at"].get(label)
                    ax.scatter(
                        [i + 0.15 * k],
                        [value],
                        s=90 if label == "default" else 30,
                        marker="os"[k % 2],
                        color="tab:green" if ok else "tab:red",
                        label=key.removeprefix("slower_").replace("_", " ") if i == 0 else None,
                        zorder=3,
                    )
                ax.set_xticks(range(len(labels)), labels, rotation=35, ha="right", fontsize=6)
            ax.axhline(study["lines"]["improved_ratio"], color="k", ls="--", label="'drastic': 0.8")
            ax.axhline(1.0, color="0.7", ls=":")
            ax.set_ylabel("slower square / §5.7 square error", fontsize=8)
            ax.set_title("§5.8 slower square (paper: drastically better)", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
            continue
        finding = findings[name]
        rows = cases[finding["case"]]
        labels = list(rows)
        if name == "scrap":
            values = [rows[k]["saturation_fraction"] for k in labels]
            _choice_panel(ax, finding, labels, values, "saturation fraction", rows)
            ax.axhline(paper["scrap_saturation_fraction"], color="k", ls="--", label="paper 95 %")
            ax.set_ylim(0, 1)
            ax.set_title("§5.7 Cu scrap: tracks?", fontsize=9)
        elif name == "structure":
            sphere = cases.get("copper_sphere", {})
            values = [
                rows[k]["mean_position_error_mm"] / sphere[k]["mean_position_error_mm"]
                if k in sphere
                else None
                for k in labels
            ]
            _choice_panel(ax, finding, labels, values, "position error / Cu sphere's", rows)
            ax.axhline(
                study["lines"]["structure_ratio"], color="tab:green", ls=":", label="finding's line"
            )
            ax.axhline(
                paper["structure_error_over_others"], color="k", ls="--", label="paper: double"
            )
            ax.set_yscale("log")
            ax.set_title("§5.7 Al structure: error ratio", fontsize=9)
        elif name == "iron_12g":
            values = [rows[k]["end_time_s"] for k in labels]
            _choice_panel(ax, finding, labels, values, "time to the wall (s; = trial: none)")
            ax.axhline(study["duration_s"], color="k", ls="--", label="paper: tracked")
            ax.set_yscale("log")
            ax.set_title("§5.7–5.8 box + 12 g iron", fontsize=9)
        elif name == "titanium":
            values = [rows[k]["mean_position_error_mm"] for k in labels]
            _choice_panel(ax, finding, labels, values, "position error (mm)", rows)
            if low_x and "world_fea" in low_x.get("cases", {}):
                ax.axhline(
                    low_x["cases"]["world_fea"]["mean_position_error_mm"],
                    color="tab:purple",
                    ls=":",
                    label="fea world (reexam_low_x)",
                )
            ax.set_title("low X: known Ti sphere (paper: none)", fontsize=9)
        else:
            two = cases.get("6dof_2_sources", {})
            values = [rows[k]["trajectory_position_error_mm"] for k in labels]
            _choice_panel(ax, finding, labels, values, "trajectory position error (mm)")
            two_ok = findings.get("two_sources", {}).get("survives_at", {})
            ax.scatter(
                [i for i, k in enumerate(labels) if k in two],
                [two[k]["trajectory_position_error_mm"] for k in labels if k in two],
                marker="x",
                color=["k" if two_ok.get(k, True) else "tab:red" for k in labels if k in two],
                label="2 sources (red: not within 3x)",
            )
            ax.axhline(study["lines"]["negligible_mm"], color="k", ls="--", label="'negligible'")
            ax.set_yscale("log")
            ax.set_title("§5.6: 6 sources (dots) vs 2 (x)", fontsize=9)
        ax.legend(fontsize=6)
    fig.suptitle(
        f"object findings vs raft mass, sensing noise, PD gains (1 seed, "
        f"{study['duration_s']:.0f} s tank / {study['six_dof_duration_s']:.0f} s 6-DOF; green: "
        "the finding survives)",
        fontsize=9,
    )
    save_figure(fig, path, dpi=110)


def main(argv=None) -> dict:
    parser = experiment_parser(
        __file__, __doc__, "one tumble, two poses, one scrap trial, all short"
    )
    parser.add_argument("--only", nargs="+", choices=PARTS, default=None)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    target = args.out / f"{NAME}.json"
    study = {}
    if target.is_file() and args.only:  # keep the other parts of an earlier run
        with open(target) as f:
            study = json.load(f)
    parts = args.only or PARTS
    runners = {
        "detumble_torque": lambda: detumble_study(args),
        "fig6_model_sets": lambda: fig6_study(args),
        "fig13_known": lambda: fig13_study(args),
        "scrap": lambda: scrap_study(args),
        "iron_pull": iron_pull_study,
        "blackout_recovery": lambda: blackout_study(args.out),
        "choices": lambda: choices_study(args),
    }
    for part in parts:
        print(f"{NAME}: {part}", flush=True)
        study[part] = runners[part]()
        if "summary_text" in study[part]:
            print(f"  {study[part]['summary_text']}", flush=True)
    study["quick"] = args.quick
    atomic_write_json(target, study)
    plot(study, args.out / f"{NAME}.png")
    if "choices" in study:
        low_x = args.out / "reexam_low_x.json"
        low_x = low_x if low_x.is_file() else committed_path("reexam_low_x.json")
        plot_choices(
            study["choices"],
            args.out / f"{NAME}_choices.png",
            json.loads(low_x.read_text()) if low_x.is_file() else None,
        )
    print(f"{NAME}: wrote {target}", flush=True)
    return study


if __name__ == "__main__":
    main()
