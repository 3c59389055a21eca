"""The quoting of a results CSV, written and read by one rule (RFC 4180): a field holding a
comma, a double quote, a carriage return or a line feed is written in double quotes with its
quotes doubled. A column name is quoted only where it needs it (``quoted``), so a component
named "a,b" or "line 1\\nline 2" reads back as the same columns and an ordinary header is
plain names. A String value is always quoted (``text_cell``), so that a text reads back as
a text even when it looks like a number: numbers and true / false are never quoted, and a
reader tells a String column by its quotes (``records``)."""

import csv
import re

SPECIAL = (",", '"', "\r", "\n")
#: One field of a record: quoted (its quotes doubled inside) or plain.
FIELD = re.compile(r'"((?:[^"]|"")*)"|([^,"\r\n]*)')


def quoted(name):
    """``name`` as one field of the header."""
    if any(character in name for character in SPECIAL):
        return '"' + name.replace('"', '""') + '"'
    return name


def text_cell(text):
    """A String value as one field of a row: always in quotes."""
    return '"' + text.replace('"', '""') + '"'


def header_line(columns):
    return ",".join(quoted(name) for name in columns) + "\n"


def read_header(file):
    """The column names of the header at the start of ``file`` (text, opened with
    newline="" so that a quoted line break stays inside its name); the file is left at the
    first row. [] for an empty file; a malformed header raises csv.Error."""
    return next(csv.reader(file, delimiter=",", quotechar='"', doublequote=True, strict=True), [])


def records(text):
    """The records of ``text`` (the rows after the header), each a list of (value, whether it
    was quoted); a record ends at CR LF, LF or CR outside quotes. A quote inside a plain
    field or text after a closing quote raises ValueError."""
    position, end = 0, len(text)
    while position < end:
        fields = []
        while True:
            match = FIELD.match(text, position)
            if match.group(1) is not None:
                fields.append((match.group(1).replace('""', '"'), True))
            else:
                fields.append((match.group(2), False))
            position = match.end()
            if position >= end:
                break
            separator = text[position]
            if separator == ",":
                position += 1
                continue
            if separator not in "\r\n":
                raise ValueError(f"a stray quote or text after a closing quote at character {position}")
            position += 2 if text.startswith("\r\n", position) else 1
            break
        yield fields
