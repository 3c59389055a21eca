"""The unit of each column of a sweep's table, kept in the table itself: the Parquet field
metadata ``unit`` (runner.row_schema writes it; the summary figures read it). A varied
parameter has its FMU variable's unit (the rows hold its values in that unit); a metric
the unit its application declares (orchestrate.apps.Application.metric_units). A column
without one (an Integer seed, a ratio) has none; figures mark it ``[-]``."""

UNIT_KEY = b"unit"


def unit_metadata(unit):
    """The field metadata that says a column's unit ({} for none)."""
    return {UNIT_KEY: unit.encode("utf-8")} if unit else {}


def column_units(schema):
    """{column: unit} of a pyarrow schema, for the columns that have one."""
    return {field.name: field.metadata[UNIT_KEY].decode("utf-8") for field in schema
            if field.metadata and UNIT_KEY in field.metadata}
