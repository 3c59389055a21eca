"""The binary platforms an FMU's shared library can be built for on this (Debian x86-64) machine,
with Debian's cross compilers, and where each one's library goes in the archive.

- ``x86_64-linux``: the machine's own C compiler (``CC``, else ``cc``);
- ``x86_64-windows``: MinGW-w64 (Debian ``gcc-mingw-w64-x86-64``), the GCC runtime linked
  statically, so the DLL needs nothing but Windows' own ``KERNEL32.dll`` and ``msvcrt.dll``;
- ``aarch64-linux``: ``aarch64-linux-gnu-gcc`` (Debian ``gcc-aarch64-linux-gnu`` with the
  arm64 C library ``libc6-dev-arm64-cross``).

Folder names: FMI 3.0's platform tuples; FMI 2.0 standardizes win32, win64, linux32, linux64,
darwin32 and darwin64 only (FMI 2.0.4, section 2.3 "FMU Distribution"; FMI 3.0's table of
platform tuples lists no FMI 2.0 name for Linux or Windows on ARM64), so an FMI 2.0 FMU has
no standard folder for aarch64 Linux and does not get one here. ELF libraries get
``RPATH=$ORIGIN``, as both standards ask. A platform whose compiler is missing or cannot link
a shared library is not available; ``unavailable_platforms`` says why, in one line each.

Knows nothing of any model: callers pass the sources and flags.
"""

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import OrchestrateError
from ..overwrite import check_target
from ..paths import build_dir
from ..scratch import scratch_folder


class CompileError(OrchestrateError):
    """A compiler failed or warned. One line; the compiler's full output is in ``diagnostics``."""

    def __init__(self, message, diagnostics=""):
        super().__init__(message)
        self.diagnostics = diagnostics


@dataclass(frozen=True)
class Platform:
    name: str  # the FMI 3.0 platform tuple, which is also the FMI 3.0 folder
    fmi2_folder: str | None  # FMI 2.0's standard folder; None: FMI 2.0 names none
    compiler_command: str  # the cross compiler (when this is not the machine's platform)
    packages: str  # the Debian packages that provide it
    library_suffix: str
    executable_suffix: str
    compile_flags: tuple  # for shared libraries
    link_flags: tuple  # for shared libraries

    def folder(self, fmi_version):
        """The platform's folder under binaries/ in an FMI ``fmi_version`` FMU (None: none)."""
        return self.fmi2_folder if fmi_version == 2 else self.name

    def compiler(self):
        if self.name == machine_platform():
            return os.environ.get("CC") or shutil.which("cc") or "gcc"
        return self.compiler_command

    @property
    def windows(self):
        return self.name.endswith("-windows")


_ELF_LIBRARY = dict(library_suffix=".so", executable_suffix="", compile_flags=("-fPIC",),
                    # a missing symbol is a build error, not a load error; dependencies beside the library
                    link_flags=("-Wl,-z,defs", "-Wl,-rpath,$ORIGIN"))
PLATFORMS = {
    "x86_64-linux": Platform("x86_64-linux", "linux64", "x86_64-linux-gnu-gcc", "gcc", **_ELF_LIBRARY),
    # MinGW DLLs export only what is declared dllexport (the FMI headers do that on _WIN32)
    "x86_64-windows": Platform("x86_64-windows", "win64", "x86_64-w64-mingw32-gcc", "gcc-mingw-w64-x86-64",
                               ".dll", ".exe", (), ("-static-libgcc", "-Wl,--no-undefined")),
    "aarch64-linux": Platform("aarch64-linux", None, "aarch64-linux-gnu-gcc",
                              "gcc-aarch64-linux-gnu libc6-dev-arm64-cross", **_ELF_LIBRARY),
}


def machine_platform():
    """This machine's platform tuple, e.g. 'x86_64-linux'."""
    import fmpy
    return fmpy.platform_tuple


def run_compiler(command, what):
    """Run a compiler ``command`` making ``what``; any warning is an error."""
    try:
        result = subprocess.run(command, capture_output=True, text=True)
    except FileNotFoundError:
        raise CompileError(f"no C compiler '{command[0]}' to build {what}") from None
    if result.returncode != 0 or result.stderr.strip():
        diagnostics = [line for line in result.stderr.splitlines() if line.strip()]
        raise CompileError(f"{what}: {command[0]} {'failed' if result.returncode else 'warned'} "
                           f"({len(diagnostics)} lines, the first: {diagnostics[0] if diagnostics else ''})",
                           f"{' '.join(command)}\n{result.stderr}")


def compile_shared_library(platform, sources, output, flags=(), libraries=(), include_dirs=()):
    """Compile the C files ``sources`` into the shared library ``output`` for ``platform``."""
    run_compiler([platform.compiler(), *flags, "-shared", *platform.compile_flags,
                  *(f"-I{folder}" for folder in include_dirs), *map(str, sources), "-o", str(output),
                  *platform.link_flags, *(f"-l{library}" for library in libraries)], Path(output).name)


def reused_shared_library(platform, sources, output, flags=(), libraries=(), include_dirs=()):
    """``compile_shared_library``, unless an earlier call compiled the same files (``sources``
    and every file of ``include_dirs``) with the same options and compiler: then a copy of
    that library, kept in the build folder's ``binaries/<platform>/<hash>/`` (as the kernel's
    libraries are, orchestrate.compiled), so that ``orchestrate build`` and a test session
    compile a model's sources once. A failed or warning compile leaves nothing there."""
    compiler = shutil.which(platform.compiler())
    if compiler is None:  # compile_shared_library says so in its one line
        return compile_shared_library(platform, sources, output, flags, libraries, include_dirs)
    key = hashlib.sha256()
    stat = os.stat(compiler)  # another compiler, or this one upgraded, compiles afresh
    for part in (os.path.realpath(compiler), stat.st_size, stat.st_mtime_ns, *flags, "-shared",
                 *platform.compile_flags, *platform.link_flags, *libraries):
        key.update(f"{part}\0".encode())
    files = [Path(source) for source in sources]
    files += sorted(path for folder in include_dirs for path in Path(folder).rglob("*") if path.is_file())
    for path in files:
        key.update(f"{path.name}\0{path.stat().st_size}\0".encode() + path.read_bytes())
    cached = build_dir() / "binaries" / platform.name / key.hexdigest()[:20] / Path(output).name
    check_target(cached)  # a folder or a device there is refused, never replaced
    if not cached.is_file():
        cached.parent.mkdir(parents=True, exist_ok=True)
        # compiled beside it under its own name, then renamed: a concurrent build never copies half
        with tempfile.TemporaryDirectory(dir=cached.parent) as scratch:
            built = Path(scratch) / cached.name
            compile_shared_library(platform, sources, built, flags, libraries, include_dirs)
            os.replace(built, cached)
    shutil.copyfile(cached, output)
    return output


def compile_executable(platform, sources, output, flags=(), libraries=(), include_dirs=()):
    """Compile the C files ``sources`` into the program ``output`` (its suffix added) for
    ``platform``; returns the program's path. The GCC runtime is linked statically."""
    output = Path(str(output) + platform.executable_suffix)
    run_compiler([platform.compiler(), *flags, *(f"-I{folder}" for folder in include_dirs),
                  *map(str, sources), "-o", str(output), "-static-libgcc",
                  *(f"-l{library}" for library in libraries)], output.name)
    return output


@functools.lru_cache(maxsize=None)
def _probe(platform):
    """None if ``platform``'s compiler links a shared library here, else why not (one line)."""
    with scratch_folder("platform-probe") as scratch:
        source = scratch / "probe.c"
        source.write_text("#include <math.h>\ndouble probe(double x) { return sin(x); }\n")
        try:
            compile_shared_library(platform, [source], scratch / f"probe{platform.library_suffix}",
                                   libraries=("m",))
        except CompileError as error:
            if shutil.which(platform.compiler()) is None:
                return f"{platform.compiler()} is not installed (Debian: {platform.packages})"
            return f"{platform.compiler()} cannot link a shared library ({error}; Debian: {platform.packages})"
    return None


def available_platforms(names=None):
    """The platforms (of ``names``, default all) whose compiler works here, in PLATFORMS order."""
    return [PLATFORMS[name] for name in (names or PLATFORMS) if _probe(PLATFORMS[name]) is None]


def unavailable_platforms(names=None):
    """{platform name: why it cannot be built here} for the platforms (of ``names``) left out."""
    return {name: _probe(PLATFORMS[name]) for name in (names or PLATFORMS) if _probe(PLATFORMS[name]) is not None}


def carried_platforms(member_names, model_identifier):
    """The folders under ``binaries/`` that hold the shared library ``model_identifier``
    .so/.dll/.dylib, in the order of ``member_names`` (an archive's namelist)."""
    found = []
    for member in member_names:
        parts = member.split("/")
        if (len(parts) == 3 and parts[0] == "binaries" and parts[1] not in found
                and parts[2] in {model_identifier + suffix for suffix in (".so", ".dll", ".dylib")}):
            found.append(parts[1])
    return found


def carries_c_sources(member_names):
    """Whether an archive's namelist ``member_names`` holds C files under ``sources/``."""
    return any(name.startswith("sources/") and name.endswith(".c") for name in member_names)


def missing_binary(member_names, model_identifier, fmi_version):
    """Why an FMU (its archive's namelist ``member_names``) cannot be loaded here for want
    of a shared library for this platform, naming the platforms it has and how to get one
    for this; None if it has one."""
    import fmpy
    folder = fmpy.platform_tuple if fmi_version == "3.0" else fmpy.platform
    library = f"binaries/{folder}/{model_identifier}{fmpy.sharedLibraryExtension}"
    if library in member_names:
        return None
    carried = carried_platforms(member_names, model_identifier)
    has = f"it has binaries for {', '.join(carried)} only" if carried else "it has no binaries at all"
    if carries_c_sources(member_names):
        fix = f"compile its C sources for {folder} ('fmpy compile' on the FMU) and use the FMU that writes"
    else:
        fix = f"run it on one of those platforms, or get a {folder} build from whoever made it"
    return f"no {library} for this platform ({fmpy.platform_tuple}): {has}; {fix}"


#: ELF e_machine codes -> the architecture's name, as platform tuples and uname spell it
ELF_MACHINES = {3: "x86", 8: "mips", 20: "ppc", 21: "ppc64", 22: "s390x", 40: "arm", 62: "x86_64",
                183: "aarch64", 243: "riscv64"}


def elf_header(path):
    """(ELF class: 32 or 64, byte order: "little" or "big", e_machine) of the file at ``path``;
    None if it is not an ELF file."""
    with open(path, "rb") as binary:
        head = binary.read(20)
    if len(head) < 20 or head[:4] != b"\x7fELF" or head[4] not in (1, 2) or head[5] not in (1, 2):
        return None
    order = "little" if head[5] == 1 else "big"
    return (32 if head[4] == 1 else 64), order, int.from_bytes(head[18:20], order)


def architecture(machine):
    return ELF_MACHINES.get(machine, f"machine {machine}")


def binary_mismatch(path):
    """Why the shared library at ``path`` cannot load into this process, from its first bytes
    (one phrase: "not an ELF file but a Windows DLL", "an ELF for aarch64, this machine is
    x86_64"); None when it is an ELF this process could load, or on a machine whose own
    binaries are not ELF (there the loader's message says more)."""
    own = elf_header("/proc/self/exe") if os.path.exists("/proc/self/exe") else None
    if own is None:
        return None
    header = elf_header(path)
    if header is None:
        with open(path, "rb") as binary:
            start = binary.read(4)
        kind = ("a Windows DLL" if start[:2] == b"MZ" else
                "a Mach-O (macOS) library" if start in (b"\xcf\xfa\xed\xfe", b"\xce\xfa\xed\xfe",
                                                        b"\xca\xfe\xba\xbe") else
                "empty" if not start else f"beginning {start!r}")
        return f"not an ELF file ({kind})"
    if header[2] != own[2]:
        return f"an ELF for {architecture(header[2])}, this machine is {architecture(own[2])}"
    if header[:2] != own[:2]:
        return (f"a {header[0]}-bit {header[1]}-endian ELF, this machine's are "
                f"{own[0]}-bit {own[1]}-endian")
    return None
