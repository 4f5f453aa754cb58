# One-command setup, tests, benchmarks for mrfdct_ros. Everything installs into .venv.
SHELL := /bin/bash
.DEFAULT_GOAL := test

PYTHON_BOOTSTRAP ?= python3.11
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
STAMPS := $(VENV)/.stamps
COLCON_WORK := $(VENV)/colcon

# DDS discovery never leaves this machine. Each make run gets its own domain id; the test
# session and the demo then reserve a free one through domain_coordinator starting there.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 100) + 1 )))
export ROS_DOMAIN_ID
export RMW_IMPLEMENTATION := rmw_fastrtps_cpp
# ament_index_python and the CMake build look for packages in the venv prefix.
export AMENT_PREFIX_PATH := $(VENV)
export CMAKE_PREFIX_PATH := $(VENV)
# Ninja builds in parallel by itself (a recursive make under colcon gets no jobserver and runs
# one job) and with less overhead: the interface build took 34 s instead of 66 s. CMake reads
# the generator from here, so the ros2 CLI's installer uses it too.
export CMAKE_GENERATOR := Ninja
# colcon hands ninja `-j<cores> -l<cores>`; the load limit held the interface build to one step
# at a time while the dependencies and the ros2 CLI installed beside it (137 s, no two of its
# 166 steps overlapping in .ninja_log). Any -j in MAKEFLAGS makes colcon pass no job
# arguments, and ninja then runs its default, cores + 2, whatever the load: a fresh clone's
# set-up took 196 s instead of 247 s (one run each, 2 cores).
COLCON_JOBS := env MAKEFLAGS=-j

INTERFACE_SOURCES := $(wildcard msg_defs/msg/*.msg msg_defs/srv/*.srv msg_defs/action/*.action) \
	msg_defs/CMakeLists.txt msg_defs/package.xml
PACKAGE_SOURCES := $(shell find mrfdct_ros -name '*.py' 2>/dev/null) setup.py setup.cfg package.xml \
	$(wildcard config/*.yaml config/data/*.yaml config/*.xml launch/*.py resource/*) $(INTERFACE_SOURCES)

.PHONY: setup ros2-cli test lint bench demo bags mutation clean

setup: $(STAMPS)/package

# uv installs the pinned sets several times faster than pip (parallel downloads, unpacking
# and byte-compiling): on a fresh clone the two sets took 19 s instead of 94 s.
$(STAMPS)/venv: requirements/constraints.txt
	$(PYTHON_BOOTSTRAP) -m venv $(VENV)
	$(PY) -m pip install --quiet -c requirements/constraints.txt uv
	mkdir -p $(STAMPS) && touch $@

# Byte-compiled at install: with PYTHONDONTWRITEBYTECODE set, as on this machine, nothing is
# cached later, and without it every process compiled its imports (the suite took 100 s
# longer and a stalled first capture lost samples).
# The ROS wheels and build tools come first, as the two CMake builds need them; the rest
# installs beside the builds (the two package sets are disjoint).
UV_INSTALL_PLAIN = $(VENV)/bin/uv pip install --quiet --python $(PY) -c requirements/constraints.txt
UV_INSTALL = $(UV_INSTALL_PLAIN) --compile-bytecode
$(STAMPS)/deps-ros: $(STAMPS)/venv requirements/ros-jazzy.txt requirements/constraints.txt
	$(UV_INSTALL) -r requirements/ros-jazzy.txt
	touch $@

$(STAMPS)/deps: $(STAMPS)/deps-ros requirements/python.txt requirements/reference.txt
	$(UV_INSTALL) -r requirements/python.txt
	$(UV_INSTALL_PLAIN) -r requirements/reference.txt
	touch $@

# The wheels' shared libraries live in site-packages/ros_*.libs; the build's helper programs
# need them on LD_LIBRARY_PATH (the Python side finds them by itself on import).
ROS_LIBS = $(VENV)/lib:$$(ls -d $(VENV)/lib/python3.11/site-packages/ros_*.libs | paste -sd:)

# The nodes are Python: the C and Python interfaces only (MRFDCT_SKIP_CPP_INTERFACES, see
# msg_defs/CMakeLists.txt). The C++ generators took half of this build: 84 s -> 40 s alone.
$(STAMPS)/interfaces: $(STAMPS)/deps-ros $(INTERFACE_SOURCES)
	source $(VENV)/bin/activate && LD_LIBRARY_PATH=$(ROS_LIBS) \
	$(COLCON_JOBS) colcon --log-base $(COLCON_WORK)/log build --merge-install \
		--install-base $(VENV) --build-base $(COLCON_WORK)/build \
		--base-paths msg_defs --packages-select mrfdct_interfaces \
		--cmake-args -DMRFDCT_PRUNE_MISSING_INCLUDE_DIRS=ON -DBUILD_TESTING=OFF \
		-DMRFDCT_SKIP_CPP_INTERFACES=ON
	touch $@

$(STAMPS)/package: $(STAMPS)/interfaces $(STAMPS)/deps $(PACKAGE_SOURCES)
	source $(VENV)/bin/activate && \
	colcon --log-base $(COLCON_WORK)/log build --merge-install \
		--install-base $(VENV) --build-base $(COLCON_WORK)/build \
		--base-paths . msg_defs --packages-select mrfdct_ros
	# `ros2 run mrfdct_ros mrfdct-identify` (and mrfdct-demo) on a ROS install; on PATH in the venv too
	ln -sf ../lib/mrfdct_ros/mrfdct-identify $(VENV)/bin/mrfdct-identify
	ln -sf ../lib/mrfdct_ros/mrfdct-demo $(VENV)/bin/mrfdct-demo
	ln -sf ../lib/mrfdct_ros/mrfdct-bag-repair $(VENV)/bin/mrfdct-bag-repair
	touch $@

# The real ros2 CLI and ros2 launch (not on PyPI): installed from the vendored sources where
# they are beside this checkout, as on the developers' machines and in CI; the tests that need
# them skip with a reason elsewhere.
ROS2_CLI_VENDOR := $(CURDIR)/../shared/vendor/ros2-jazzy-cli

# It needs only the venv's dependencies, so `make test` builds it beside the interfaces.
# Its pip builds fifteen pure-Python packages; without build isolation (the venv has
# setuptools and wheel) pip does not set up a fresh build environment for each: 18 s, not 54.
ros2-cli: $(STAMPS)/deps-ros
	@if [ -f "$(ROS2_CLI_VENDOR)/install.sh" ]; then $(COLCON_JOBS) PIP_NO_BUILD_ISOLATION=0 \
		bash "$(ROS2_CLI_VENDOR)/install.sh" $(VENV); \
	else echo "no $(ROS2_CLI_VENDOR): the tests that need the ros2 CLI skip"; fi

# The two builds and the rest of the Python dependencies run side by side. Then three pytest
# sessions side by side, each with ROS domains of its own: the quick demo pair (233 s alone,
# 1.4 cores), most of the multi-process tests, and the tests without a ROS graph (one core,
# 100 s alone) followed by the rest of the multi-process ones. Those wait on their nodes more
# than they compute: alone, the 79 of them took 464 s at about half a core. Fresh clones, idle,
# 2026-12-21: one session after another beside the unit tests took 799-1085 s; side by side,
# with test_control_loop.py in the second group, 596 s (the unit tests 207 s niced and then
# that group 267 s; the first group 324 s, the demo pair 403 s), so it moved to the first.
# --durations names the slow tests.
NODE_TESTS := test/nodes test/test_interfaces_dds.py
GRAPH_TESTS_B := test/nodes/test_identifier.py test/nodes/test_launch.py
GRAPH_TESTS_A := $(NODE_TESTS) $(addprefix --ignore=,$(GRAPH_TESTS_B))
UNIT_TESTS := test $(addprefix --ignore=,$(NODE_TESTS) test/demo)
test:
	$(MAKE) -j3 --output-sync=target setup ros2-cli
	$(MAKE) -j3 --output-sync=target test-demo test-graph-a test-unit-then-graph-b

.PHONY: test-demo test-graph-a test-unit-then-graph-b test-unit
# The demo pair runs in lockstep, so its figures do not depend on its pace: niced, it takes the
# CPU the timing-bound tests leave, as do the unit tests (one busy process, no ROS graph). At
# the same priority beside them, a fresh-clone run failed two of them (a realtime plant 8 s
# behind the wall clock; the flood's sender starved).
test-demo:
	nice -n 5 $(PY) -m pytest --durations=5 test/demo
test-graph-a:
	$(PY) -m pytest --durations=10 $(GRAPH_TESTS_A)
# both run, so that a unit failure does not hide the other half's result
test-unit-then-graph-b:
	rc=0; nice -n 5 $(PY) -m pytest --durations=10 $(UNIT_TESTS) || rc=$$?; \
	$(PY) -m pytest --durations=10 $(GRAPH_TESTS_B) || rc=$$?; exit $$rc
test-unit:
	$(PY) -m pytest --durations=10 $(UNIT_TESTS)

# The paper's study end to end over DDS; DEMO_ARGS=--quick for the short version,
# DEMO_ARGS=--realtime for the wall-clock plant.
demo: setup
	$(VENV)/bin/mrfdct-demo $(DEMO_ARGS)

# Regenerate the sample bags in bags/ through the real nodes (bags/README.md).
bags: setup
	$(VENV)/bin/mrfdct-demo --sample-bags bags --out out/sample-bags

lint: setup
	$(VENV)/bin/ruff check .

bench: setup
	mkdir -p out/bench
	for b in bench/bench_*.py; do $(PY) $$b || exit 1; done

# Mutation testing (#17), a routine check outside `make test`: mutmut over driver/, control/
# and ident/dmdc.py with their unit tests (setup.cfg [mutmut]), then the score per module.
mutation: setup
	$(VENV)/bin/uv pip install --quiet --python $(PY) -r requirements/mutation.txt
	rm -rf mutants && mkdir -p out
	$(VENV)/bin/mutmut run --max-children 2 > out/mutmut.log 2>&1 || { tail -20 out/mutmut.log; exit 1; }
	$(PY) bench/mutation_report.py

clean:
	rm -rf $(VENV) out mutants
