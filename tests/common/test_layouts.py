"""The named views of the vector layouts describe the same entries as the index constants."""

import numpy as np

from eddy_drake.common import layouts


def _field_index(view, name):
    return view.get_fields().index(name)


def test_views_and_slices_name_the_same_entries():
    state = layouts.StateView
    assert len(state.get_fields()) == layouts.STATE_SIZE
    assert _field_index(state, "x") == layouts.POSITION.start
    assert _field_index(state, "qw") == layouts.QUATERNION.start
    assert _field_index(state, "vx") == layouts.LINEAR_VELOCITY.start
    assert _field_index(state, "wx") == layouts.ANGULAR_VELOCITY.start
    desired = layouts.DesiredStateView
    assert len(desired.get_fields()) == layouts.DESIRED_STATE_SIZE
    assert _field_index(desired, "ax") == layouts.DESIRED_ACCELERATION.start
    measurement = layouts.PoseMeasurementView
    assert len(measurement.get_fields()) == layouts.MEASUREMENT_SIZE
    assert _field_index(measurement, "time") == layouts.MEASUREMENT_TIME
    assert _field_index(measurement, "valid") == layouts.MEASUREMENT_VALID
    assert _field_index(measurement, "x") == layouts.MEASUREMENT_POSITION.start
    assert _field_index(measurement, "qw") == layouts.MEASUREMENT_QUATERNION.start
    command = layouts.CommandView
    assert len(command.get_fields()) == layouts.COMMAND_SIZE
    for name, index in [
        ("source_index", layouts.COMMAND_SOURCE),
        ("dipole_strength", layouts.COMMAND_DIPOLE),
        ("psi", layouts.COMMAND_PSI),
        ("xi", layouts.COMMAND_XI),
        ("valid", layouts.COMMAND_VALID),
        ("time", layouts.COMMAND_TIME),
    ]:
        assert _field_index(command, name) == index
    assert len(layouts.DipoleCommandView.get_fields()) == layouts.DIPOLE_COMMAND_WIDTH
    assert _field_index(layouts.ParametersView, "conductivity") == layouts.PARAMETER_CONDUCTIVITY


def test_views_read_and_write_in_place():
    vector = np.zeros(3 * layouts.DIPOLE_COMMAND_WIDTH)
    views = layouts.dipole_command_views(vector)
    assert len(views) == 3
    views[2].dipole_strength = 40.0
    views[2].axis_z = 1.0
    assert vector[10] == 40.0 and vector[13] == 1.0
    measurement = np.arange(9.0)
    assert layouts.PoseMeasurementView(measurement).qz == 8.0
