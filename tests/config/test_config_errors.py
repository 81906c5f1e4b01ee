"""Config validation: every kind of mistake is one line naming the file and the key, exit 78."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fwid.config.loader import EX_CONFIG, ConfigError, load_file
from fwid.config.vehicle import CONFIG_DIR, VehicleConfig, load_vehicle
from fwid.daemon.settings import DaemonSettings

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_vehicle_matches_table_1_in_si():
    vehicle = load_vehicle()
    assert vehicle.body.mass == 2402.0
    assert vehicle.suspension.roll_stiffness == pytest.approx(2530 * 180 / 3.141592653589793)
    assert vehicle.suspension.roll_damping == pytest.approx(10313.2, abs=0.1)
    assert sum(vehicle.static_wheel_loads()) == pytest.approx(2402.0 * 9.80665)


def write_variant(tmp_path: Path, name: str, edit) -> Path:
    document = yaml.safe_load((CONFIG_DIR / name).read_text())
    edit(document)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(document))
    return path


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["body"].update(masss=1.0), "body.masss: unknown key"),
    (lambda d: d["body"].pop("mass"), "body.mass: missing key"),
    (lambda d: d["body"].update(mass="heavy"), "body.mass: expected a number"),
    (lambda d: d["body"].update(mass=-5), "body.mass: -5.0 is below the minimum"),
    (lambda d: d["tyre"].update(fnomin=float("nan")), "tyre.fnomin: expected a finite number"),
    (lambda d: d.update(road_friction=True), "road_friction: expected a number"),
])
def test_vehicle_errors_name_file_and_key(tmp_path, edit, message):
    path = write_variant(tmp_path, "vehicle.yaml", edit)
    with pytest.raises(ConfigError) as caught:
        load_file(path, VehicleConfig)
    text = str(caught.value)
    assert text.startswith(str(path)) and message in text and "\n" not in text


def test_enum_and_integer_errors(tmp_path):
    path = write_variant(tmp_path, "daemon.yaml",
                         lambda d: d["safety"].update(safe_command="coast"))
    with pytest.raises(ConfigError, match=r"safety\.safe_command: expected one of"):
        load_file(path, DaemonSettings)
    path = write_variant(tmp_path, "daemon.yaml",
                         lambda d: d["inputs"].update(error_threshold=2.5))
    with pytest.raises(ConfigError, match=r"inputs\.error_threshold: expected an integer"):
        load_file(path, DaemonSettings)


def test_not_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("body: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML at line"):
        load_file(bad, VehicleConfig)
    with pytest.raises(ConfigError, match="cannot read"):
        load_file(tmp_path / "absent.yaml", VehicleConfig)


@pytest.mark.parametrize("program", ["fwid.daemon.cli", "fwid.plant_emulator.cli"])
def test_programs_exit_78_with_one_line(tmp_path, program):
    path = write_variant(tmp_path, "vehicle.yaml", lambda d: d["body"].update(colour="red"))
    result = subprocess.run([sys.executable, "-m", program, "--vehicle", str(path),
                             "--channel", "does-not-exist0"],
                            capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert result.returncode == EX_CONFIG
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "body.colour: unknown key" in lines[0], result.stderr


@pytest.mark.parametrize(("edit", "message"), [
    (lambda d: d["supervisor"].update(ltr_exit=0.75),
     "supervisor.ltr_exit: must be below ltr_enter (hysteresis)"),
    (lambda d: d["supervisor"].update(ltr_full_intervention=0.70),
     "supervisor.ltr_full_intervention: must be above ltr_enter"),
])
def test_controller_thresholds_out_of_order_name_the_key(tmp_path, edit, message):
    """The rollover thresholds must be ordered exit < enter < full intervention: the
    intervention share (enter to full) and the hysteresis (exit to enter) divide by them."""
    from fwid.daemon.core.tuning import load_tuning

    path = write_variant(tmp_path, "controller.yaml", edit)
    with pytest.raises(ConfigError) as caught:
        load_tuning(path)
    text = str(caught.value)
    assert text.startswith(str(path)) and message in text and "\n" not in text
