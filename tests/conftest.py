"""Shared fixtures: the project's FMUs (every model of the registry) and the toy test FMUs,
each built once per session, and a writer of small SSDs. The package is installed
(``pip install -e .``): nothing here puts the checkout's folders on sys.path but tests/."""

import os
import shutil
import signal
import stat
import sys
import zipfile
from pathlib import Path

import pytest

from auv_cosim.build import build_python_fmus
from auv_cosim.native_build import build_native_fmus, build_native_ssps
from orchestrate.cli import main as orchestrate_main
from orchestrate.fmi.platforms import machine_platform
from orchestrate.fmi.pythonfmu_build import build_python_fmu

TESTS = Path(__file__).resolve().parent
REPOSITORY = TESTS.parent
if str(TESTS) not in sys.path:  # the tests' helper modules (fmpy_loop, c_fmus, ...)
    sys.path.insert(0, str(TESTS))
TOY_FMUS = ("Gain", "Accumulator", "Ramp", "AngleSink")

# The tests load pythonfmu FMUs with fmpy directly, too; none may abort pytest as it exits.
from orchestrate.python_fmu import exit_guard  # noqa: E402

exit_guard.install()

# Ctrl-C as in a terminal, however pytest was started: a shell without job control starts a
# background job (`make test &` in a script) with SIGINT ignored, and every process the tests
# start would inherit that (orchestrate, as Python itself, then leaves SIGINT ignored, as under
# nohup), so the tests of what SIGINT does would fail. A handler set here is reset to the
# default in each program the tests execute.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# The tiers. `make test` runs every test; `make test-fast` (pytest -m "not slow") leaves out
# those marked slow: a test that takes more than a few seconds on an unloaded 2-core machine
# gets @pytest.mark.slow (a module of such tests, `pytestmark = pytest.mark.slow`), and so does,
# here, every test that uses one of these fixtures, directly or through another: the FMUs of
# every platform (their cross-compiled build alone takes tens of seconds; host_native_fmus is
# the fast tier's) and the modules' systems of such FMUs (test_sweep, test_outcomes,
# test_hostile_interrupts), test_backstepping's run to 400 s and the compliance check of the
# whole Reference FMU corpus (minutes, where the corpus is). An unmarked test is fast; a fast
# run names those of its tests that took long.
SLOW_FIXTURES = {"native_fmus", "native_ssps", "sp_ssp", "sp_ssps", "native_ssp", "helix_run", "corpus_reports"}
#: A test of the fast tier that takes longer than this (s: setup and call) is named at the end
#: of the run, with the load average, as one to mark slow.
FAST_TEST_LIMIT = 5.0


def pytest_collection_modifyitems(config, items):
    for item in items:
        if SLOW_FIXTURES.intersection(item.fixturenames):
            item.add_marker(pytest.mark.slow)


def pytest_terminal_summary(terminalreporter, config):
    if "not slow" not in (config.getoption("markexpr") or ""):
        return
    durations = {}
    for reports in terminalreporter.stats.values():
        for report in reports:
            if getattr(report, "when", None) in ("setup", "call"):
                durations[report.nodeid] = durations.get(report.nodeid, 0.0) + report.duration
    long = sorted(((seconds, name) for name, seconds in durations.items() if seconds > FAST_TEST_LIMIT), reverse=True)
    if long:
        terminalreporter.write_sep("-", f"{len(long)} fast-tier tests over {FAST_TEST_LIMIT:g} s "
                                        f"(load average {os.getloadavg()[0]:.1f}): mark them slow if they "
                                        "are so on an unloaded machine")
        for seconds, name in long:
            terminalreporter.write_line(f"{seconds:6.1f} s  {name}")


SSD_HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="{name}"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
"""


@pytest.fixture(scope="session", autouse=True)
def compiled_libraries():
    """The package's compiled helpers built before any test starts a process: a process
    killed by a test must not be the one compiling them (the compiler's temporary files
    would be left in the test's TMPDIR, and the next test would compile again)."""
    from orchestrate.master import kernel, last_words
    from orchestrate.results import csv_format
    for library in (kernel.LIBRARY, last_words.LIBRARY, csv_format.LIBRARY):
        library.get()


@pytest.fixture(scope="session")
def project_fmus(tmp_path_factory):
    """{model name: path} of the Python FMU of every model of the registry, freshly built
    for this test session."""
    return build_python_fmus(dest_dir=tmp_path_factory.mktemp("fmu"))


@pytest.fixture(scope="session")
def native_fmus(tmp_path_factory):
    """{'AuvPlant_native': path, 'AuvPlant_fmi3': path, ...}: the native FMUs with binaries
    for every platform this machine can build, freshly built for this session."""
    return build_native_fmus(tmp_path_factory.mktemp("native_fmu"))


@pytest.fixture(scope="session")
def host_native_fmus(tmp_path_factory):
    """The same native FMUs with the binary of this machine's platform only: a few seconds
    to build where every platform's take tens, for the tests that load them here (well under
    one where `orchestrate build` or an earlier session compiled the same sources: their
    binaries are copied from build/binaries/, see fmi.platforms.reused_shared_library)."""
    return build_native_fmus(tmp_path_factory.mktemp("host_native_fmu"), platforms=[machine_platform()])


@pytest.fixture(scope="session")
def native_ssps(native_fmus, tmp_path_factory):
    """{'auv_sp_native': path, 'auv_sp_fmi3': path, ...}: the AUV systems of the session's native FMUs."""
    folder = Path(next(iter(native_fmus.values()))).parent
    return build_native_ssps(fmu_dir=folder, ssp_dir=tmp_path_factory.mktemp("native_ssp"))


@pytest.fixture(scope="session")
def toy_fmus(tmp_path_factory):
    """{name: path} of the toy FMUs in tests/fmus, plus the C FMUs of tests/fmus/c: 'Failing'
    (FMI 2), 'Gain3' (FMI 3), 'Texts' (FMI 2, String variables) and 'Hostile' / 'Hostile3'
    (FMI 2 / 3, a doStep that ends the process, hangs or is slow)."""
    build_c_fmu = c_fmu_builder()
    from c_fmus import FMI_VERSIONS
    folder = tmp_path_factory.mktemp("toy_fmus")
    fmus = {name: build_python_fmu(TESTS / "fmus" / f"{name}.py", folder) for name in TOY_FMUS}
    fmus.update({name: build_c_fmu(name, folder) for name in FMI_VERSIONS})
    return fmus


@pytest.fixture(scope="session")
def texts_fmu(tmp_path_factory):
    """The C FMU 'Texts' of tests/fmus/c alone (String variables, terminate requests), built
    in a second, for tests that need no pythonfmu FMU."""
    return c_fmu_builder()("Texts", tmp_path_factory.mktemp("texts_fmu"))


@pytest.fixture(scope="session")
def hostile_fmus(tmp_path_factory):
    """{FMI version: path} of the hostile C FMUs of tests/fmus/c, 'Hostile' ("2.0") and
    'Hostile3' ("3.0"): misbehaving (exit, abort, a null write, a spin, a refusal) in doStep,
    a get or a set from a time on, by their parameters (misbehave.h)."""
    folder = tmp_path_factory.mktemp("hostile_fmus")
    build = c_fmu_builder()
    return {"2.0": build("Hostile", folder), "3.0": build("Hostile3", folder)}


def c_fmu_builder():
    if str(TESTS / "fmus" / "c") not in sys.path:
        sys.path.insert(0, str(TESTS / "fmus" / "c"))
    from c_fmus import build_c_fmu
    return build_c_fmu


def connector_xml(name, kind, unit=None, type_name="Real"):
    unit_attribute = f' unit="{unit}"' if unit else ""
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:{type_name}{unit_attribute}/></ssd:Connector>'


#: The connectors of the toy FMUs as write_ssd takes them: Gain (y = k u + b) and Failing
#: (its y in s).
GAIN = [("u", "input"), ("y", "output")]
FAILING = [("y", "output", "s")]


def run_cli(capsys, *arguments):
    """``orchestrate`` run in this process with ``arguments``: (exit code, stdout, stderr)."""
    code = orchestrate_main([str(a) for a in arguments])
    out, err = capsys.readouterr()
    return code, out, err


def write_ssd(folder, fmus, components, connections, name="test", experiment=None,
              system_bindings="", units="", extra_component_xml=None, implementations=None):
    """Write ``folder``/SystemStructure.ssd and copy the FMUs under ``folder``/resources.

    components: {element: (fmu name, [(connector, kind, unit), ...])};
    connections: [(start "element.connector", end "element.connector", factor, offset)] or
    shorter tuples; experiment: (start, stop, step) or None; system_bindings: the XML of
    ssd:ParameterBindings (see ``parameter_bindings_xml``); implementations: {element: SSP 1.0's
    implementation attribute, "ModelExchange" or "CoSimulation"}."""
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    parts = [SSD_HEAD.format(name=name), f'<ssd:System name="{name}">', system_bindings]
    parts.append("<ssd:Elements>")
    for element, (fmu_name, connectors) in components.items():
        shutil.copy(fmus[fmu_name], folder / "resources" / f"{fmu_name}.fmu")
        implementation = (implementations or {}).get(element)
        implementation = f' implementation="{implementation}"' if implementation else ""
        parts.append(f'<ssd:Component name="{element}" type="application/x-fmu-sharedlibrary" '
                     f'source="resources/{fmu_name}.fmu"{implementation}><ssd:Connectors>')
        parts += [connector_xml(*c) for c in connectors]
        parts.append("</ssd:Connectors>")
        if extra_component_xml and element in extra_component_xml:
            parts.append(extra_component_xml[element])
        parts.append("</ssd:Component>")
    parts.append("</ssd:Elements>")
    if connections:
        parts.append("<ssd:Connections>")
        for connection in connections:
            start, end = connection[0].split("."), connection[1].split(".")
            transformation = ""
            if len(connection) > 2:
                transformation = (f'<ssc:LinearTransformation factor="{connection[2]}" '
                                  f'offset="{connection[3]}"/>')
            parts.append(f'<ssd:Connection startElement="{start[0]}" startConnector="{start[1]}" '
                         f'endElement="{end[0]}" endConnector="{end[1]}">{transformation}</ssd:Connection>')
        parts.append("</ssd:Connections>")
    parts.append("</ssd:System>")
    parts.append(units)
    if experiment:
        start, stop, step = experiment
        parts.append(f'<ssd:DefaultExperiment startTime="{start}" stopTime="{stop}"><ssd:Annotations>'
                     f'<ssc:Annotation type="org.auv-cosim.experiment"><Experiment stepSize="{step}"/>'
                     f'</ssc:Annotation></ssd:Annotations></ssd:DefaultExperiment>')
    parts.append("</ssd:SystemStructureDescription>")
    (folder / "SystemStructure.ssd").write_text("\n".join(parts), encoding="utf-8")
    return folder


def pack_folder(folder, target):
    """The SSD folder as an .ssp archive, every entry deflated."""
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(Path(folder).rglob("*")):
            if path.is_file():
                archive.write(path, path.relative_to(folder).as_posix())
    return target


def gain_system(folder, fmus, name="test"):
    """The smallest system: one toy Gain FMU "a" (y = k u + b), 0 .. 1 s in steps of 0.5 s."""
    return write_ssd(folder, fmus, {"a": ("Gain", GAIN)}, [], name=name, experiment=(0.0, 1.0, 0.5))


@pytest.fixture
def gain_study(tmp_path, toy_fmus):
    """write(name, text): the one-gain system and a study file ``name``.toml of ``text`` for
    it, for sweeps (skipped without dask.distributed and pyarrow)."""
    pytest.importorskip("dask.distributed")
    pytest.importorskip("pyarrow")
    folder = gain_system(tmp_path / "gain", toy_fmus)

    def write(name, text):
        study = tmp_path / f"{name}.toml"
        study.write_text(text, encoding="utf-8")
        return folder, study
    return write


def ssp_with_extra_entry(path, folder, entry, symlink=False):
    """Pack the system in ``folder`` (its SSD and every file under resources/) as the .ssp
    ``path``, plus one more ``entry``: a file, or with ``symlink`` a symbolic link to a path
    outside. The hostile archives of the SSP reader's tests."""
    with zipfile.ZipFile(path, "w") as archive:
        archive.write(folder / "SystemStructure.ssd", "SystemStructure.ssd")
        for member in sorted((folder / "resources").iterdir()):
            archive.write(member, f"resources/{member.name}")
        info = zipfile.ZipInfo(entry)
        if symlink:
            info.external_attr = (stat.S_IFLNK | 0o777) << 16
        archive.writestr(info, "../../outside.txt" if symlink else "payload")
    return path


def parameter_set_xml(name, values):
    """An ssv:ParameterSet; values: {parameter name: float, int or bool}."""
    def value_xml(value):
        if isinstance(value, bool):
            return f'<ssv:Boolean value="{str(value).lower()}"/>'
        if isinstance(value, int):
            return f'<ssv:Integer value="{value}"/>'
        return f'<ssv:Real value="{value!r}"/>'
    parameters = "".join(f'<ssv:Parameter name="{key}">{value_xml(value)}</ssv:Parameter>'
                         for key, value in values.items())
    return (f'<ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>{parameters}'
            f'</ssv:Parameters></ssv:ParameterSet>')


def parameter_bindings_xml(inline=(), sources=()):
    """ssd:ParameterBindings: inline sets [(name, values)] and .ssv files [source]."""
    bindings = [f"<ssd:ParameterBinding><ssd:ParameterValues>{parameter_set_xml(name, values)}"
                f"</ssd:ParameterValues></ssd:ParameterBinding>" for name, values in inline]
    bindings += [f'<ssd:ParameterBinding source="{source}"/>' for source in sources]
    return f"<ssd:ParameterBindings>{''.join(bindings)}</ssd:ParameterBindings>"


def write_ssv(path, name, values):
    """A standalone .ssv file holding one parameter set."""
    Path(path).write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + parameter_set_xml(name, values)
                          .replace("<ssv:ParameterSet ", '<ssv:ParameterSet xmlns:ssv='
                                   '"http://ssp-standard.org/SSP1/SystemStructureParameterValues" ', 1),
                          encoding="utf-8")
    return Path(path)


def alternative_sets_xml(sources):
    """A component's ssd:Annotations listing unbound parameter sets (.ssv sources) that
    ``--parameter-set`` may apply: what orchestrate's SSP writer writes beside the binding."""
    listed = "".join(f'<ParameterSet source="{source}"/>' for source in sources)
    return (f'<ssd:Annotations><ssc:Annotation type="org.auv-cosim.parameter-sets"><ParameterSets>'
            f'{listed}</ParameterSets></ssc:Annotation></ssd:Annotations>')
