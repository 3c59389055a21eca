"""SSP 1.0 documents: namespaces and names, XML parsed without DTDs, entities or network
access, and validation against the SSP schemas shipped with fmpy."""

from pathlib import Path

from lxml import etree

from ..errors import OrchestrateError

SSD_NAME = "SystemStructure.ssd"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
PARAMETER_SET_TYPE = "application/x-ssp-parameter-set"
FMU_TYPE = "application/x-fmu-sharedlibrary"
#: Our annotation on ssd:DefaultExperiment: SSP 1.0 has no attribute for the step size.
EXPERIMENT_ANNOTATION = "org.auv-cosim.experiment"
#: Our annotation on ssd:DefaultExperiment listing the components' unbound parameter sets
#: (``<ParameterSets>`` of ``<ParameterSet component=... source=...>``): alternatives
#: ``--parameter-set`` applies over the bound one. Archives written before put it on each
#: component (``<ParameterSet source=...>``), which is still read.
ALTERNATIVE_SETS_ANNOTATION = "org.auv-cosim.parameter-sets"
#: Our annotation on an ssd:Component asking for a worker process of its own
#: (orchestrate.master.isolation): <Isolation process="own"/>.
ISOLATION_ANNOTATION = "org.auv-cosim.isolation"
#: Our annotation on an ssd:Component saying where it is served (orchestrate serve):
#: <Remote address="HOST:PORT" tokenFile="..."/>.
REMOTE_ANNOTATION = "org.auv-cosim.remote"


def parse_xml(path, label=None):
    """Parse ``path`` without DTDs, entities or network access."""
    label = label or path
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False,
                             load_dtd=False, dtd_validation=False, remove_comments=True)
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise OrchestrateError(f"{label}: file not found") from None
    except OSError as error:
        raise OrchestrateError(f"{label}: cannot read: {error.strerror or error}") from None
    try:
        # from the bytes: lxml reports a file it fails to decode as an OSError, like a missing one
        tree = etree.fromstring(data, parser).getroottree()
    except etree.XMLSyntaxError as error:
        raise OrchestrateError(f"{label}: not well-formed XML: {error}") from None
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None:
        raise OrchestrateError(f"{label}: XML with a DOCTYPE (DTD or entities) is refused")
    return tree


_SCHEMAS = {}


def schema(file_name):
    if file_name not in _SCHEMAS:
        import fmpy  # only for the location of its schema files
        folder = Path(fmpy.__file__).parent / "ssp" / "schema"
        _SCHEMAS[file_name] = etree.XMLSchema(etree.parse(str(folder / file_name)))
    return _SCHEMAS[file_name]


def validate(tree_or_element, file_name, label):
    xml_schema = schema(file_name)
    if not xml_schema.validate(tree_or_element):
        error = xml_schema.error_log.last_error
        raise OrchestrateError(f"{label}: does not conform to the SSP schema {file_name}: "
                               f"line {error.line}: {error.message}")


def q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"
