"""One safe reader for every config file (common/yamlio.py): duplicate keys, non-UTF-8 text,
alias bombs and oversized files are refused with an error naming the file, by every loader."""
import tracemalloc

import pytest

from common.errors import ConfigError
from common.yamlio import load_config_file, load_yaml_text
from controller.measure.plan import load_measure_plan
from controller.plan_model import Plan as RunPlan
from controller.recipe import load_recipe
from drivers.cell_config import load_cell_config
from planner.structured_light import config as slc

LOADERS = {
    "recipe": load_recipe,
    "cell": load_cell_config,
    "run plan": RunPlan.load,
    "viper plan, no cell": lambda p: RunPlan.load(p, motion=False),
    "measure plan": load_measure_plan,
    "structured light": slc.load,
}


def bomb(levels: int = 9, width: int = 9) -> str:
    lines = [f"a0: &a0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_duplicate_key_is_refused_naming_key_and_both_lines(tmp_path, loader):
    p = tmp_path / "config.yaml"
    p.write_text("name: a\npose_tolerance:\n  translation_mm: 0.2\n  rotation_rad: 0.01\n"
                 "  translation_mm: 50\n")
    with pytest.raises(ConfigError) as ei:
        loader(p)
    e = ei.value
    assert e.file == str(p) and e.field == "pose_tolerance.translation_mm"
    assert "duplicate key 'translation_mm'" in e.reason and "lines 3 and 5" in e.reason


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
@pytest.mark.parametrize("data,why", [
    ("name: a\nx: 1\n".encode("utf-16"), "UTF-16"),
    ("name: a\nx: 1\n".encode("utf-16-le"), "NUL"),
    (bytes(range(256)) * 4, "not UTF-8"),
    ("name: caf\u00e9\n".encode("latin-1"), "not UTF-8"),
])
def test_non_utf8_is_refused_naming_the_file(tmp_path, loader, data, why):
    p = tmp_path / "config.yaml"
    p.write_bytes(data)
    with pytest.raises(ConfigError) as ei:
        loader(p)
    assert ei.value.file == str(p) and why in ei.value.reason


@pytest.mark.parametrize("loader", LOADERS.values(), ids=LOADERS.keys())
def test_alias_bomb_is_refused_with_bounded_memory(tmp_path, loader):
    p = tmp_path / "config.yaml"
    p.write_text(bomb())                 # ~1.6 KB, 9**9 = 387 million nodes when expanded
    assert p.stat().st_size < 2000
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError) as ei:
            loader(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert ei.value.file == str(p) and "alias" in ei.value.reason
    assert peak < 50e6


def test_recursive_alias_and_deep_nesting(tmp_path):
    with pytest.raises(ConfigError, match="recursive alias"):
        load_yaml_text("a: &x [1, *x]\n", "f.yaml")
    with pytest.raises(ConfigError, match="nested"):
        load_yaml_text("a: " + "[" * 5000 + "]" * 5000 + "\n", "f.yaml")


def test_size_bound(tmp_path):
    p = tmp_path / "big.yaml"
    p.write_text("a: " + "x" * 2000 + "\n")
    with pytest.raises(ConfigError, match="larger than the limit of 1000 bytes") as ei:
        load_config_file(p, max_bytes=1000)
    assert ei.value.file == str(p)
    assert load_config_file(p)["a"] == "x" * 2000


def test_ordinary_yaml_still_loads():
    doc = load_yaml_text("\ufeffbase: &b {x: 1, y: [1, 2]}\nd: {<<: *b, x: 2}\nm: [*b, *b]\n", "f.yaml")
    assert doc == {"base": {"x": 1, "y": [1, 2]}, "d": {"x": 2, "y": [1, 2]},
                   "m": [{"x": 1, "y": [1, 2]}] * 2}
    # keys equal as text but of other types are different keys
    assert load_yaml_text("1: a\n'1': b\n", "f.yaml") == {1: "a", "1": "b"}
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_yaml_text("!!python/object/apply:os.system ['true']\n", "f.yaml")


def test_json_duplicate_key(tmp_path):
    p = tmp_path / "plan.json"
    p.write_text('{"a": 1,\n "b": {"c": 1,\n  "c": 2}}\n')
    with pytest.raises(ConfigError) as ei:
        RunPlan.load(p)
    assert ei.value.file == str(p) and ei.value.field == "c" and "lines 2 and 3" in ei.value.reason


def test_keys_equal_after_construction_are_duplicates():
    """As the constructed dict compares them: yes/true, 1/0x1 are one key."""
    for text, key in (("a:\n  yes: 1\n  true: 2\n", "a.true"), ("1: a\n0x1: b\n", "0x1")):
        with pytest.raises(ConfigError) as ei:
            load_yaml_text(text, "f.yaml")
        assert ei.value.field == key and "duplicate key" in ei.value.reason
