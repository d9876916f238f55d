"""Bounded input: scenario files and texts are read with a size limit, a bound on nesting and
aliases, strict numbers, no echo of the file; a missing path is never a shipped scenario; every
range is checked at load (seeds, the path inside the tank, overlapping parts, the emulator's start)."""

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from eddy_drake.cli import main as cli
from eddy_drake.diagrams import rig_emulator
from eddy_drake.scenario import bounded_yaml
from eddy_drake.scenario.loading import SCENARIO_DIR, load_scenario
from eddy_drake.scenario.schema import ScenarioError

#: The classic "billion laughs": 9 levels of 9 aliases, 9^9 (387 million) strings from ~340 bytes.
ALIAS_BOMB = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]\n"
    for previous, name in zip("abcdefgh", "bcdefghi", strict=True)
)


def _refused(text: str, expected: str) -> str:
    with pytest.raises(ScenarioError) as error:
        load_scenario("square_copper_tank", scenario_text=text)
    message = str(error.value)
    assert expected in message and "\n" not in message, message
    return message


def _cli_error(argv, capsys) -> str:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("eddy-drake: "), err
    return err


def test_a_file_over_the_size_limit_is_refused_without_reading_it_all(tmp_path, capsys):
    big = tmp_path / "big.yaml"
    with open(big, "wb") as handle:  # 50 MB, sparse: a file of zeros the reader must not take in
        handle.truncate(50 * 2**20)
    err = _cli_error(["simulate", str(big), "--out", str(tmp_path / "out")], capsys)
    assert "big.yaml" in err and f"{bounded_yaml.MAX_BYTES // 1024} KiB" in err
    # One byte over the limit is refused, the limit itself is read (and then parsed).
    over = tmp_path / "over.yaml"
    over.write_text("#" * bounded_yaml.MAX_BYTES + "\n")
    with pytest.raises(ScenarioError, match="larger than"):
        load_scenario(over)
    exact = tmp_path / "exact.yaml"
    exact.write_text("name: limit\n" + "#" * (bounded_yaml.MAX_BYTES - 13) + "\n")
    assert load_scenario(exact).name == "limit"


def test_devices_and_fifos_are_refused_not_read(tmp_path, capsys):
    err = _cli_error(["simulate", "/dev/zero", "--out", str(tmp_path / "out")], capsys)
    assert "'/dev/zero' is not a regular file" in err
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # no writer: opening it for reading would block for ever
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario(fifo)


def test_an_alias_bomb_is_refused_before_the_tree_is_expanded():
    assert len(ALIAS_BOMB) < 410
    message = _refused(ALIAS_BOMB, f"more than {bounded_yaml.MAX_NODES} values")
    assert "lol" not in message
    # Aliases within the limit are ordinary YAML (anchors as templates).
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text="_period: &period 0.25\ncontroller: {period_s: *period}\n",
    )
    assert scenario.controller.period_s == 0.25


@pytest.mark.parametrize(
    "text",
    [
        "name: " + "[" * 500 + "]" * 500,
        "".join(" " * k + f"k{k}:\n" for k in range(500)),
        "name:\n" + "- " * 500 + "x",
    ],
    ids=["flow", "block", "compact"],
)
def test_500_deep_nesting_is_a_clear_error_not_a_recursion_error(text):
    _refused(text, f"nested deeper than {bounded_yaml.MAX_DEPTH} levels")


def test_an_alias_inside_its_own_anchor_is_refused():
    _refused("sources: &s {failed: *s}", "the alias *s is inside its own anchor")


def test_a_missing_path_is_an_error_never_the_shipped_scenario_of_its_stem(tmp_path, capsys):
    assert (SCENARIO_DIR / "square_copper_tank.yaml").is_file()
    out = str(tmp_path / "out")
    for missing in ("mycnof/square_copper_tank.yaml", "square_copper_tank.yaml"):
        err = _cli_error(["simulate", missing, "--out", out], capsys)
        assert f"no file '{missing}'" in err and "without folder or suffix" in err
    # The bare name is the shipped scenario; an existing file of that name wins over it.
    assert load_scenario("square_copper_tank").name == "square_copper_tank"
    own = tmp_path / "square_copper_tank.yaml"
    own.write_text("name: mine\n")
    assert load_scenario(own).name == "mine"


def test_errors_name_the_file_and_never_echo_its_contents(tmp_path, capsys):
    lines = [f"user{k}:x:{1000 + k}:{1000 + k}:User {k}:/home/user{k}:/bin/sh" for k in range(40)]
    passwd = tmp_path / "passwd"
    passwd.write_text("\n".join(lines) + "\n")
    err = _cli_error(["simulate", str(passwd), "--out", str(tmp_path / "out")], capsys)
    assert str(passwd) in err and "expected a YAML mapping" in err
    assert not any(part in err for part in ("user0", "/bin/sh", "home"))
    # A long text given to a field is described, not printed.
    message = _refused("name: [" + ", ".join(lines) + "]", "name: expected text")
    assert "user1" not in message


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('trajectory: !Square {half_size: "0_05"}', "trajectory.half_size: expected a number"),
        ("trajectory: !Square {half_size: 0_05}", "trajectory.half_size: expected a number"),
        ("trajectory: !Square {duration_s: 1:30}", "trajectory.duration_s: expected a number"),
        ("trajectory: !Square {duration_s: 010}", "trajectory.duration_s: expected a number"),
        ("controller: {period_s: 0x1}", "controller.period_s: expected a number"),
        ("estimator: {batch_size: 1_0}", "estimator.batch_size: expected an integer"),
        ("estimator: {enabled: yes}", "estimator.enabled: expected true or false"),
        ("name: 2026-12-24\nestimator: {enabled: on}", "estimator.enabled: expected true or false"),
        ("controller: {period_s: !!float 0_5}", "'0_5' is not a decimal number"),
    ],
)
def test_numbers_are_plain_decimal_yaml_1_1_quirks_are_refused(text, field):
    _refused(text, field)


def test_plain_decimal_numbers_read_as_written():
    scenario = load_scenario(
        "square_copper_tank",
        scenario_text=(
            "name: 2026-12-24\n"  # a date is text
            "trajectory: !Square {half_size: 0.05, duration_s: 1.2e3}\n"
            "estimator: {initial_conductivity: 5.8e7, batch_size: 30, enabled: false}\n"
            'controller: {period_s: "0.25"}\n'
        ),
    )
    assert scenario.name == "2026-12-24"
    assert scenario.trajectory.half_size == 0.05 and scenario.trajectory.duration_s == 1200.0
    assert scenario.estimator.initial_conductivity == 58_000_000.0
    assert scenario.estimator.batch_size == 30 and scenario.controller.period_s == 0.25


@pytest.mark.parametrize("seed", ["-1", "1e20", "4294967296"])
def test_seeds_out_of_range_are_one_line_naming_the_field_and_the_range(seed, tmp_path, capsys):
    argv = ["simulate", "square_copper_tank", "--out", str(tmp_path / "out")]
    err = _cli_error([*argv, "--scenario-text", f"simulation: {{seed: {seed}}}"], capsys)
    assert "simulation.seed" in err and "[0, 4294967295]" in err


def test_the_largest_seed_is_accepted():
    scenario = load_scenario("square_copper_tank", scenario_text="simulation: {seed: 4294967295}")
    assert scenario.simulation.seed == 2**32 - 1


def test_a_path_outside_the_tank_is_refused_at_load_with_exit_2(tmp_path, capsys):
    # The default tank: walls at +-0.15 m, raft radius 0.04 m: the centre may reach +-0.11 m.
    argv = ["simulate", "square_copper_tank", "--out", str(tmp_path / "out"), "--scenario-text"]
    err = _cli_error([*argv, "trajectory: !Square {half_size: 1.0}"], capsys)
    assert "trajectory: the reference" in err and "+-0.11 m" in err
    _refused("trajectory: !BlockU {scale: 0.2}", "beyond the walls' limit")
    _refused("tank: {object_clearance: 0.2}", "tank.object_clearance: 0.2 m leaves the raft no")
    edge = load_scenario(
        "square_copper_tank", scenario_text="trajectory: !Square {half_size: 0.11}"
    )
    assert edge.trajectory.half_size == 0.11  # exactly at the limit: allowed


ASSEMBLY = "object: {shape: !Assembly {parts: [%s, %s]}}"


@pytest.mark.parametrize(
    ("first", "second", "overlap"),
    [
        ("{shape: !Sphere {radius: 0.01}}", "{shape: !Sphere {radius: 0.01}}", True),
        (
            "{shape: !Sphere {radius: 0.01}, offset: [0.01, 0, 0]}",
            "{shape: !Sphere {radius: 0.01}, offset: [-0.01, 0, 0]}",
            False,  # touching
        ),
        (
            "{shape: !Sphere {radius: 0.01}, offset: [0.0099, 0, 0]}",
            "{shape: !Sphere {radius: 0.01}, offset: [-0.01, 0, 0]}",
            True,
        ),
        (
            "{shape: !Box {size: [0.02, 0.02, 0.02]}}",
            "{shape: !Sphere {radius: 0.01}, offset: [0.02, 0, 0]}",
            False,  # the sphere touches the face at x = 0.01
        ),
        (
            "{shape: !Box {size: [0.02, 0.02, 0.02]}}",
            # 0.017 from the box in x and y: 0.003 * sqrt(2) = 0.0042 from its edge, radius 0.005
            "{shape: !Sphere {radius: 0.005}, offset: [0.013, 0.013, 0]}",
            True,
        ),
        (
            "{shape: !Box {size: [0.02, 0.02, 0.02]}}",
            "{shape: !Sphere {radius: 0.004}, offset: [0.013, 0.013, 0]}",
            False,
        ),
        (
            "{shape: !Box {size: [0.02, 0.02, 0.02]}, offset: [0.01, 0, 0]}",
            "{shape: !Box {size: [0.02, 0.02, 0.02]}, offset: [-0.0099, 0, 0]}",
            True,
        ),
    ],
)
def test_overlapping_assembly_parts_are_refused(first, second, overlap):
    text = ASSEMBLY % (first, second)
    if overlap:
        with pytest.raises(ScenarioError, match=r"object\.shape\.parts\[1\]: overlaps parts\[0\]"):
            load_scenario("regulate_6dof_2_sources", scenario_text=text)
    else:
        load_scenario("regulate_6dof_2_sources", scenario_text=text)


def test_the_emulator_refuses_a_start_outside_the_tank(capsys):
    argv = ["square_copper_tank", "--duration", "1", "--offset", "10", "0"]
    assert rig_emulator.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--offset 10 0" in err and "walls' limit" in err


# Fuzzing: text built from YAML's own punctuation, tags, anchors and the schema's words.
TOKENS = list("[]{}:,-&*!|>'\"#?%@ \n\t0123456789.eE+_~") + [
    ": ",
    "\n  ",
    "- ",
    "&a ",
    "*a",
    "<<: ",
    "!Sphere ",
    "!!python/object:os.system ",
    "!!int ",
    "object",
    "shape",
    "radius",
    "simulation",
    "seed",
    "sources",
    "failed",
    "trajectory",
    "half_size",
    ".nan",
    ".inf",
    "1e400",
    "yes",
    "null",
    "\x00",
    "\ufeff",
]
YAMLISH = st.lists(st.sampled_from(TOKENS), max_size=60).map("".join)


@pytest.mark.slow  # seconds of CPU: the full suite runs it, the fast tier stays short
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=YAMLISH)
def test_fuzzed_scenario_texts_raise_only_scenario_errors(text):
    try:
        load_scenario("square_copper_tank", scenario_text=text)
    except ScenarioError as error:
        assert "\n" not in str(error), str(error)  # one line


@settings(max_examples=300, deadline=None)
@given(text=YAMLISH)
def test_fuzzed_texts_are_bounded_strict_data_or_one_error(text):
    try:
        data = bounded_yaml.load_text(text, "fuzz")
    except ScenarioError:
        return
    # What loads is plain data: no Python objects, no binary, no dates.
    stack = [data]
    while stack:
        value = stack.pop()
        if isinstance(value, dict):
            stack += list(value.keys()) + list(value.values())
        elif isinstance(value, list):
            stack += value
        else:
            assert value is None or isinstance(value, (bool, int, float, str)), type(value)
