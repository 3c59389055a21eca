# The two commands a newcomer runs on a fresh machine (see README.md):
#   make run    sets up and runs the default system (orchestrate run)
#   make test   sets up and runs the test suite
# and the contributors' loop, once `make test` has set up: make test-fast, every package's
# tests but those marked slow (tests/conftest.py says which are).
PYTHON ?= python3
PIP = $(PYTHON) -m pip install --quiet --disable-pip-version-check

.PHONY: run test test-fast setup setup-test system-packages

run: setup
	orchestrate run

test: setup-test
	$(PYTHON) -m pytest -q

test-fast:
	$(PYTHON) -m pytest -q -m "not slow"

setup:
	@echo "setup: pip install -e . (a first install downloads numpy, scipy, matplotlib, fmpy and lxml: a minute or more)"
	$(PIP) -e .

setup-test: system-packages
	@echo "setup: pip install -e '.[test,interop,sweep]' (a first install downloads the test, interop and sweep packages too)"
	$(PIP) -e '.[test,interop,sweep]'

# Debian packages the tests need (root on Debian, as in CI): Ecos's shared library needs
# libtbb12; the pythonfmu exit-guard tests run valgrind; the native FMUs' Windows and ARM
# binaries need the cross compilers (and the arm64 C library), the C test host runs them
# under wine64 and qemu-user; the Maestro test needs Java and Maven (to fetch Maestro); the
# FMU-state fuzzing runs valgrind and AddressSanitizer (libasan8: gcc 12's runtime of it).
SYSTEM_PACKAGES = libtbb12 valgrind gcc-mingw-w64-x86-64 gcc-aarch64-linux-gnu libc6-dev-arm64-cross \
                  wine64 qemu-user openjdk-17-jre-headless maven libasan8
system-packages:
	@if [ -n "$(SYSTEM_PACKAGES)" ]; then \
	  missing=$$(for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	  if [ -z "$$missing" ]; then :; \
	  elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "setup: installing the Debian packages the tests need with apt-get (as root): $$missing"; \
	    apt-get update -qq && apt-get install -y -qq --no-install-recommends $$missing; \
	  else echo "note: install the Debian packages $$missing (as root) for the tests that need them"; fi; \
	fi
