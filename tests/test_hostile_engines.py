"""Archives another engine refuses (docs/drop-in.md): the SSDs the project ships validate
against the SSP 1.0 schema and hold nothing inside ``ssd:Component`` beyond Connectors,
ElementGeometry and ParameterBindings (OMSimulator's component parser refuses anything
else, "Wrong xml schema detected. Unexpected tag"), and still carry what the project needs:
every parameter set ``--parameter-set`` offers."""

import zipfile

import pytest
from lxml import etree

from orchestrate.ssp.reader import open_system
from orchestrate.ssp.schema import NS, SSD_NAME, q, validate

#: What OMSimulator 2.1.3's component parser accepts inside ssd:Component.
COMPONENT_CONTENT = {q("ssd", "Connectors"), q("ssd", "ElementGeometry"), q("ssd", "ParameterBindings")}
SYSTEMS = ("auv_sp", "auv_backstepping")


@pytest.fixture(scope="module")
def shipped_ssps(project_fmus, native_ssps, tmp_path_factory):
    """{name: path} of every archive ``orchestrate build`` ships: the Python FMUs' and the
    native FMI 2.0 and 3.0 ones."""
    from auv_cosim.systems import write_auv_ssp
    folder = tmp_path_factory.mktemp("shipped")
    python = {name: write_auv_ssp(name, project_fmus, folder / f"{name}.ssp") for name in SYSTEMS}
    assert set(native_ssps) >= {f"{name}_{kind}" for name in SYSTEMS for kind in ("native", "fmi3")}
    return {**python, **native_ssps}


def test_every_shipped_ssd_validates_and_its_components_hold_only_what_every_engine_reads(shipped_ssps):
    for name, ssp in shipped_ssps.items():
        with zipfile.ZipFile(ssp) as archive:
            tree = etree.ElementTree(etree.fromstring(archive.read(SSD_NAME)))
        validate(tree, "SystemStructureDescription.xsd", f"{name}: {SSD_NAME}")
        components = tree.getroot().findall(f".//{q('ssd', 'Component')}")
        assert len(components) == 2, name
        for component in components:
            foreign = [etree.QName(child).localname for child in component if child.tag not in COMPONENT_CONTENT]
            assert foreign == [], f"{name}: component '{component.get('name')}' holds {foreign}"
            assert component.find(q("ssd", "ParameterBindings")) is not None, name
        # nor an ssd:Annotations anywhere below the components
        assert tree.getroot().findall(f".//ssd:Component//ssd:Annotations", NS) == [], name


def test_the_shipped_archives_still_offer_every_parameter_set(shipped_ssps):
    for name, ssp in shipped_ssps.items():
        with open_system(ssp) as system:
            offered = system.parameter_set_names()
            alternatives = {(s.element, s.name) for s in system.alternative_sets}
        # the bound default, and the paper's and the others as alternatives of each component
        assert "paper" in offered and len(offered) >= 2, (name, offered)
        assert {element for element, _ in alternatives} == set(system.components), (name, alternatives)
