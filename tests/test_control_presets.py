"""The control and MPC presets are the only source of their settings: every packaged preset
loads, a preset with a key missing or unknown fails with a one-line error naming it, and
the settings classes have no defaults of their own."""

from __future__ import annotations

import dataclasses
import typing

import pytest
import yaml

from quadretarget.config import PRESET_DIR, from_dict, load_preset, read_yaml
from quadretarget.control import settings as control_settings
from quadretarget.control.settings import ControlSettings, SwingSettings
from quadretarget.errors import QuadretargetError
from quadretarget.mpc import settings as mpc_settings
from quadretarget.mpc.settings import MPCSettings, Weights

KINDS = {"control": ControlSettings, "mpc": MPCSettings}
PACKAGED = sorted(
    (f.stem, KINDS[f.stem.split("_")[0]])
    for f in PRESET_DIR.glob("*.yaml")
    if f.stem.split("_")[0] in KINDS
)
# every settings class whose values come only from the control / MPC presets
PRESET_ONLY = [
    control_settings.StandSettings, control_settings.SwingSettings,
    control_settings.StanceSettings, control_settings.FallSettings, ControlSettings,
    mpc_settings.Weights, mpc_settings.Terminal, mpc_settings.Constraints, MPCSettings,
]


def _paths(cls: type, data: dict, prefix: str = "") -> list[str]:
    """Dotted paths of the keys in ``data`` of the fields of ``cls``, recursing into the
    PRESET_ONLY classes (other nested settings, e.g. the solver's, keep their defaults)."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in data:
            out.append(prefix + f.name)
            if hints[f.name] in PRESET_ONLY:
                out += _paths(hints[f.name], data[f.name], f"{prefix}{f.name}.")
    return out


def _write(tmp_path, data: dict):
    path = tmp_path / "variant.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_the_packaged_presets_are_found():
    names = [n for n, _ in PACKAGED]
    assert "control_default" in names and "mpc_default" in names


@pytest.mark.parametrize(("name", "cls"), PACKAGED)
def test_each_packaged_preset_loads(name, cls):
    s = load_preset(cls, name)
    assert isinstance(s, cls)


@pytest.mark.parametrize("cls", PRESET_ONLY, ids=lambda c: c.__name__)
def test_settings_classes_have_no_defaults(cls):
    for f in dataclasses.fields(cls):
        assert f.default is dataclasses.MISSING, f"{cls.__name__}.{f.name} has a default"
        assert f.default_factory is dataclasses.MISSING, f"{cls.__name__}.{f.name} has a default"


def test_settings_cannot_be_built_without_the_preset():
    with pytest.raises(TypeError):
        ControlSettings()  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        MPCSettings()  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        SwingSettings(height=0.04)  # type: ignore[call-arg]


@pytest.mark.parametrize(("name", "cls"), PACKAGED)
def test_a_missing_key_is_a_one_line_error_naming_it(tmp_path, name, cls):
    full = read_yaml(PRESET_DIR / f"{name}.yaml")
    paths = _paths(cls, full)
    assert len(paths) > 20
    for path in paths:
        data = read_yaml(PRESET_DIR / f"{name}.yaml")
        *parents, key = path.split(".")
        node = data
        for p in parents:
            node = node[p]
        del node[key]
        with pytest.raises(QuadretargetError) as err:
            load_preset(cls, _write(tmp_path, data))
        msg = str(err.value)
        assert "\n" not in msg
        assert f"missing key(s) {key} in" in msg, msg
        if parents:
            assert ".".join(parents) in msg, msg


@pytest.mark.parametrize(("name", "cls"), PACKAGED)
def test_an_unknown_key_is_a_one_line_error_naming_it(tmp_path, name, cls):
    data = read_yaml(PRESET_DIR / f"{name}.yaml")
    data["not_a_key"] = 1
    with pytest.raises(QuadretargetError, match="unknown key.*not_a_key") as err:
        load_preset(cls, _write(tmp_path, data))
    assert "\n" not in str(err.value)
    data = read_yaml(PRESET_DIR / f"{name}.yaml")
    section = "swing" if cls is ControlSettings else "weights"
    data[section]["not_a_key"] = 1
    with pytest.raises(QuadretargetError, match=f"unknown key.*not_a_key.*{section}"):
        load_preset(cls, _write(tmp_path, data))


def test_deleted_swing_knobs_are_unknown_keys(tmp_path):
    for knob in ("touchdown_lead", "reach_time", "reach_speed", "early_contact_phase"):
        data = read_yaml(PRESET_DIR / "control_default.yaml")
        data["swing"][knob] = 0.0
        with pytest.raises(QuadretargetError, match=f"unknown key.*{knob}"):
            load_preset(ControlSettings, _write(tmp_path, data))
    data = read_yaml(PRESET_DIR / "control_default.yaml")
    data["swing_joint_state"] = "planned"
    with pytest.raises(QuadretargetError, match="unknown key.*swing_joint_state"):
        load_preset(ControlSettings, _write(tmp_path, data))


def test_a_variant_is_the_preset_with_replace():
    base = load_preset(MPCSettings, "mpc_default")
    heavy = dataclasses.replace(base, weights=dataclasses.replace(base.weights, force=0.2))
    assert heavy.weights.force == 0.2 and base.weights.force == 0.005
    assert heavy.weights.eul == base.weights.eul and heavy.constraints == base.constraints
    assert isinstance(heavy.weights, Weights)
    # from_dict on a complete mapping gives the same object as the file
    assert from_dict(MPCSettings, read_yaml(PRESET_DIR / "mpc_default.yaml")) == base
