"""The SSP commands: ``orchestrate pack`` (an .ssp of any FMUs, that orchestrate runs) and
``orchestrate build`` (the AUV archives)."""

import os
import subprocess
import sys
import zipfile

import pytest
from lxml import etree

from conftest import run_cli
from orchestrate.ssp.reader import open_system, select_parameter_sets
from orchestrate.ssp.schema import SSD_NAME, schema


def test_pack_writes_an_archive_that_runs(capsys, tmp_path, toy_fmus):
    target = tmp_path / "chain.ssp"
    code, out, err = run_cli(capsys, "pack", target, "--component", f"ramp={toy_fmus['Ramp']}",
                             "--component", f"gain={toy_fmus['Gain']}", "--connect", "ramp.s=gain.u",
                             "--parameter", "fast:ramp.slope=4", "--parameter", "fast:gain.k=0.5",
                             "--parameter", "slow:ramp.slope=0.5", "--stop-time", "2", "--step-size", "0.5")
    assert code == 0, err
    assert out.strip() == str(target)
    with zipfile.ZipFile(target) as archive:
        assert sorted(archive.namelist()) == sorted([
            SSD_NAME, "resources/Ramp.fmu", "resources/Gain.fmu", "resources/fast.ramp.ssv",
            "resources/fast.gain.ssv", "resources/slow.ramp.ssv"])
    with open_system(target) as system:
        assert system.name == "chain"
        assert (system.stop_time, system.step_size) == (2.0, 0.5)
        assert [(s.element, p.name, p.value) for s in select_parameter_sets(system, None) for p in s.values] == [
            ("ramp", "slope", 4.0), ("gain", "k", 0.5)]
    code, out, err = run_cli(capsys, "run", target, "--parameter-set", "slow", "--no-plot",
                             "--output", tmp_path / "results")
    assert code == 0, err

@pytest.mark.parametrize("options, message", [
    (["--connect", "ramp.s"], "--connect ramp.s: expected A.OUT=B.IN"),
    (["--connect", "gain.y=ramp.s"], "connection gain.y -> ramp.s: the end must be an input, 'ramp.s' is output"),
    (["--parameter", "fast:ramp.slope=steep"], "'slope' is Real; 'steep' is not a Real value"),
    (["--parameter", "fast:pump.speed=1"], "'pump.speed' does not name a variable of a component"),
    (["--parameter", "ramp.slope=1"], "expected SET:ELEMENT.VARIABLE=VALUE"),
    (["--step-size", "0"], "step size 0.0 must be > 0"),
    (["--stop-time", "-1"], "stop time -1.0 must be after the start time 0.0"),
], ids=["connection form", "direction", "value type", "unknown component", "no set", "step", "stop"])
def test_pack_refuses_bad_input_in_one_line_and_writes_nothing(capsys, tmp_path, toy_fmus, options, message):
    target = tmp_path / "bad.ssp"
    code, _, err = run_cli(capsys, "pack", target, "--component", f"ramp={toy_fmus['Ramp']}",
                           "--component", f"gain={toy_fmus['Gain']}", *options)
    assert code == 1
    assert err.startswith("orchestrate: error: ") and message in err and err.count("\n") == 1, err
    assert not target.exists()

@pytest.mark.slow
def test_build_in_a_fresh_process_writes_both_auv_archives_and_they_validate(tmp_path):
    """``orchestrate build`` with an empty build folder, as on a fresh clone."""
    environment = {**os.environ, "ORCHESTRATE_BUILD_DIR": str(tmp_path / "build")}
    result = subprocess.run([sys.executable, "-m", "orchestrate", "build"], cwd=tmp_path,
                            env=environment, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    archives = [tmp_path / "build" / "ssp" / f"{name}.ssp" for name in ("auv_sp", "auv_backstepping")]
    printed = result.stdout.splitlines()
    assert printed[0] == f"build folder {tmp_path / 'build'}"
    assert all(str(path) in printed for path in archives), printed
    for path in archives:
        with zipfile.ZipFile(path) as archive:
            for member in archive.namelist():
                if member.endswith((".ssd", ".ssv")):
                    schema_file = "SystemStructureDescription.xsd" if member.endswith(".ssd") \
                        else "SystemStructureParameterValues.xsd"
                    tree = etree.fromstring(archive.read(member)).getroottree()
                    assert schema(schema_file).validate(tree), (path.name, member)
