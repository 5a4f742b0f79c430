"""Strict reading of the documents users write: the scenario and config models never see a coerced type, a
non-finite number, a duplicated key; any document gives a model or one clear error (fuzzed)."""

import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sarbot.core.documents import MAX_DEPTH, DocumentError, parse_yaml, read_yaml
from sarbot.mission.config import ConfigError, MissionConfig, load_config
from sarbot.world.scenario import ScenarioError, parse_scenario

SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
DOCS = st.recursive(
    SCALARS,
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=6), kids, max_size=4),
    max_leaves=20,
)
SCENARIO_KEYS = ["name", "size", "wall_thickness", "walls", "obstacles", "fires", "smoke", "victims", "robot"]


@given(st.dictionaries(st.sampled_from(SCENARIO_KEYS), DOCS, max_size=6))
@settings(max_examples=150, deadline=None)
def test_any_scenario_document_is_a_scenario_or_one_named_error(doc: dict[str, object]) -> None:
    try:
        s = parse_scenario(doc, "fuzz.yaml")
    except ScenarioError as exc:
        message = str(exc)
    else:
        assert all(math.isfinite(v) for v in (*s.size, *s.robot.start))
        return
    assert message.startswith("fuzz.yaml: ") and "\n" not in message


@given(st.dictionaries(st.sampled_from(["rates", "sim", "slam", "nav", "explore", "perception"]), DOCS, max_size=3))
@settings(max_examples=100, deadline=None)
def test_any_config_document_is_a_config_or_one_named_error(
    tmp_path_factory: pytest.TempPathFactory, doc: dict[str, object]
) -> None:
    import yaml

    f = tmp_path_factory.mktemp("c") / "fuzz.yaml"
    try:
        f.write_text(yaml.safe_dump(doc))
    except yaml.YAMLError:
        return
    try:
        cfg = load_config(f)
    except ConfigError as exc:
        message = str(exc)
    else:
        assert isinstance(cfg, MissionConfig)
        return
    assert message.startswith(f"{f}") and "Traceback" not in message


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("rates: {control_hz: .inf}", "rates.control_hz: Input should be a finite number"),
        ("slam: {resolution_m: .nan}", "slam.resolution_m: Input should be a finite number"),
        ("sim: {lidar: {beams: '16'}}", "sim.lidar.beams: Input should be a valid integer"),
        ("sim: {lidar: {beams: 16.0}}", "sim.lidar.beams: Input should be a valid integer"),
        ("scan_filter: {speckle: yes}", "scan_filter.speckle: Input should be a valid boolean"),
        ("scan_filter: {speckle: 1}", "scan_filter.speckle: Input should be a valid boolean"),
        ("slam: {max_range_m: true}", "slam.max_range_m: Input should be a valid number"),
        (
            "slam:\n  resolution_m: 0.05\n  resolution_m: 0.1\n",
            "line 3: not valid YAML: duplicated key 'resolution_m' (first on line 2)",
        ),
        ("sim: {lidar: {range_min_m: 4}}", "range_min_m (4) must be below range_max_m (3.5)"),
        ("sim: {camera: {near_m: 30}}", "near_m (30) must be below far_m (20)"),
        ("slam: {resolution_m: 100}", "slam.resolution_m: Input should be less than or equal to 0.5"),
        ("sim: {robot: {wheel_radius_m: -0.03}}", "sim.robot.wheel_radius_m: Input should be greater than 0"),
        ("sim: {robot: {footprint_x_m: [0.1, -0.2]}}", "rear edge"),
    ],
)
def test_bad_config_values_name_file_and_field(tmp_path: Path, text: str, needle: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(f)
    assert str(info.value).startswith(str(f)) and needle in str(info.value)


def test_the_defaults_and_a_saved_run_config_read_back_strictly(tmp_path: Path) -> None:
    import yaml

    from sarbot.mission.config import defaults_yaml, dump

    f = tmp_path / "c.yaml"
    f.write_text(defaults_yaml())
    assert load_config(f) == MissionConfig()
    f.write_text(yaml.safe_dump({"mission": dump(MissionConfig())}))
    assert load_config(f) == MissionConfig()


def test_depth_and_size_limits(tmp_path: Path) -> None:
    deep = "a: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5)
    with pytest.raises(DocumentError, match="nested too deeply"):
        parse_yaml(deep, "deep.yaml")
    with pytest.raises(DocumentError, match="nested too deeply"):
        parse_yaml("[" * 5000 + "]" * 5000, "deeper.yaml")  # deeper than the parser's own recursion
    big = tmp_path / "big.yaml"
    big.write_bytes(b"# " + b"x" * (5 * 1024 * 1024))
    with pytest.raises(DocumentError, match="larger than any document"):
        read_yaml(big)


def test_yaml_12_booleans_only() -> None:
    assert parse_yaml("a: true\nb: False\nc: yes\nd: off\n", "x.yaml") == {
        "a": True,
        "b": False,
        "c": "yes",
        "d": "off",
    }


def test_a_key_with_a_line_break_is_quoted_in_one_line() -> None:
    with pytest.raises(ScenarioError) as exc:
        parse_scenario({"walls": [{"\n": None}]}, "fuzz.yaml")
    message = str(exc.value)
    assert "\n" not in message and "walls.0.'\\n': unknown key" in message
