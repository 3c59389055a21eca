"""The master's end of a served FMU (``orchestrate serve``, the worker's listen mode: listen.h):
a TCP connection, its hello (protocol.h: the token, what the master wants; the reply: accepted
or why not, and the FMU's modelDescription.xml), then the isolation proxy's messages on it as
on a worker's socket pair. Only how the stream is had differs from isolation.

A component is remote when ``--remote NAME=HOST:PORT`` (``remote=`` in the API) or the SSD's
annotation ``org.auv-cosim.remote`` names its address; the plan reads the modelDescription.xml
the server sends (checked against the SSP's archive, when it has one, by GUID or
instantiationToken), and each run opens a connection of its own: a fresh FMU instance.
"""

import ipaddress
import os
import socket
import struct
from dataclasses import dataclass
from pathlib import Path

from ...errors import OrchestrateError

MAGIC, VERSION = b"orchestrate-remote", 1  # protocol.h: HELLO_MAGIC, HELLO_VERSION
DESCRIBE, SERVE = 1, 2                      # HELLO_DESCRIBE, HELLO_SERVE
NULL_TEXT = 0xFFFFFFFF
#: How long connecting and the hello may take (seconds).
HELLO_TIMEOUT = 10.0
#: The largest reply to a hello (a modelDescription.xml) the master takes.
MAX_HELLO_REPLY = 64 << 20


@dataclass(frozen=True)
class Remote:
    """Where a component is served: ``address`` "HOST:PORT" and the token it presents (or None)."""
    address: str
    token: str = None

    @property
    def host_port(self):
        return parsed_address(self.address, "remote address")


def parsed_address(text, what="address"):
    """(host, port) of "HOST:PORT" ("[::1]:PORT" for IPv6), refused in one line if malformed."""
    host, colon, port = str(text).rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not colon or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise OrchestrateError(f"{what} '{text}' is not HOST:PORT (e.g. 127.0.0.1:50626)")
    return host, int(port)


def is_loopback(host):
    """Whether ``host`` (a name or an address) is this machine's loopback only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def read_token(path, what="token file"):
    """The token of a token file: its first line, stripped; refused in one line if absent or empty."""
    try:
        text = Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as error:
        raise OrchestrateError(f"{what} {path}: {error.strerror or error}") from None
    token = text.split("\n")[0].split("\r")[0].strip(" \t")  # as the server reads it (listen.h)
    if not token:
        raise OrchestrateError(f"{what} {path} is empty: write the shared secret on its first line")
    return token


def parsed_remotes(items, token_file=None):
    """{component: Remote} of ``--remote NAME=HOST:PORT`` items (a list or a dict), each
    presenting the token of ``token_file`` (None: none)."""
    token = read_token(token_file, "--remote-token-file") if token_file else None
    pairs = items.items() if isinstance(items, dict) else [str(item).partition("=")[::2] for item in items or ()]
    found = {}
    for name, address in pairs:
        if not name or not address:
            raise OrchestrateError(f"--remote: '{name}={address}' is not NAME=HOST:PORT")
        parsed_address(address, f"--remote {name}")
        found[name] = address if isinstance(address, Remote) else Remote(address, token)
    return found


def text(value):
    if value is None:
        return struct.pack("<I", NULL_TEXT)
    data = value.encode()
    return struct.pack("<I", len(data)) + data + b"\0"


def hello(component, remote, purpose, timeout=HELLO_TIMEOUT):
    """Connect to ``remote`` (a Remote) for ``component`` (its name), say hello with
    ``purpose`` (DESCRIBE or SERVE): (the connected socket, the modelDescription.xml bytes).
    A refusal, an unreachable server or a malformed reply: one line naming both."""
    where = f"remote component '{component}' at {remote.address}"
    host, port = remote.host_port
    try:
        connection = socket.create_connection((host, port), timeout=timeout)
    except OSError as error:
        raise OrchestrateError(f"{where}: cannot connect: {error.strerror or error} "
                               f"(is `orchestrate serve` running there?)") from None
    try:
        connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        body = text(MAGIC.decode()) + struct.pack("<II", VERSION, purpose) + text(remote.token)
        connection.sendall(struct.pack("<I", len(body)) + body)
        reply = received(connection, where)
        accepted, = struct.unpack_from("<I", reply, 0)
        length, = struct.unpack_from("<I", reply, 4)
        why = reply[8:8 + length].decode("utf-8", "replace")
        at = 8 + length + 1
        size, = struct.unpack_from("<Q", reply, at)
        description = reply[at + 8:at + 8 + size]
    except (OSError, struct.error) as error:
        connection.close()
        raise OrchestrateError(f"{where}: the server's hello failed: "
                               f"{getattr(error, 'strerror', None) or error or 'no answer'}") from None
    except OrchestrateError:
        connection.close()
        raise
    if not accepted:
        connection.close()
        raise OrchestrateError(f"{where}: refused by the server: {why}")
    if len(description) != size:
        connection.close()
        raise OrchestrateError(f"{where}: the server's modelDescription.xml was cut short")
    connection.settimeout(None)
    return connection, description


def received(connection, where):
    """One message's body from ``connection`` (protocol.h's framing)."""
    header = exactly(connection, 4)
    size, = struct.unpack("<I", header)
    if size > MAX_HELLO_REPLY:
        raise OrchestrateError(f"{where}: the server's reply is too large ({size} bytes)")
    return exactly(connection, size)


def exactly(connection, size):
    data = bytearray()
    while len(data) < size:
        block = connection.recv(size - len(data))
        if not block:
            raise OSError("the server closed the connection")
        data += block
    return bytes(data)


def served_description(component, remote):
    """The modelDescription.xml (bytes) of the FMU served at ``remote`` for ``component``."""
    connection, description = hello(component, remote, DESCRIBE)
    connection.close()
    return description


def remote_components(system, remote=None, token_file=None):
    """{component: Remote} of the components of ``system`` served elsewhere: those its SSD's
    annotations place (their tokenFile, else ``token_file``), then those ``remote`` names
    (``--remote NAME=HOST:PORT`` items or a {name: "HOST:PORT"} dict), which win. An unknown
    name is refused in one line."""
    default_token = read_token(token_file, "--remote-token-file") if token_file else None
    found = {}
    for name, component in system.components.items():
        if component.remote:
            address, annotated_file = component.remote
            parsed_address(address, f"component '{name}': remote address")
            found[name] = Remote(address, read_token(annotated_file, f"component '{name}': tokenFile")
                                 if annotated_file else default_token)
    asked = parsed_remotes(remote, token_file)
    unknown = [name for name in asked if name not in system.components]
    if unknown:
        raise OrchestrateError(f"--remote: no component named {', '.join(map(repr, unknown))} "
                               f"(the system has {', '.join(system.components)})")
    return {**found, **asked}


def connected(component, remote, expected_description):
    """A connection to the served FMU for one instance (a fresh one): its file descriptor,
    which the caller hands to the proxy. Refused if the server now serves another FMU
    than the plan's (its modelDescription.xml differs)."""
    connection, description = hello(component, remote, SERVE)
    if expected_description is not None and description != expected_description:
        connection.close()
        raise OrchestrateError(f"remote component '{component}' at {remote.address}: the server serves "
                               f"another FMU than when the run was planned")
    return connection.detach()
