# The workspace's commands. `make run` and `make test` work from a clean clone:
# they create the venv from the pinned requirements and build with colcon first.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
PY ?= python3
VENV := .venv
STAMP_VENV := $(VENV)/.requirements-installed
STAMP_BUILD := install/.build-stamp
SOURCES := $(shell find src config -type f \( -name '*.py' -o -name '*.msg' -o -name '*.xml' -o -name '*.txt' -o -name '*.cfg' -o -name '*.yaml' -o -name '*.npz' -o -name '*.json' -o -name '*.md' \) -not -path '*/__pycache__/*' 2>/dev/null)
ENV := source ./env.sh >/dev/null &&
# src/tf2_msgs stands in for the tf2_msgs package the PyPI wheels lack; a ROS prefix that
# has its own is used instead.
SKIP_PKGS := $(if $(wildcard $(VENV)/share/tf2_msgs/msg/TFMessage.msg),--packages-skip tf2_msgs,)
PYTEST_ARGS ?=

.PHONY: build venv run test bench test-faults lock clean help
help:
	@echo "make build   venv + colcon workspace (idempotent)"
	@echo "make run     the paper's flight over the three nodes, recorded, with summary and figures"
	@echo "make test    every test (src/*/test and tests/)"
	@echo "make bench   real-time factors and rclpy round trip"

venv: $(STAMP_VENV)
$(STAMP_VENV): requirements.txt
	@test -x $(VENV)/bin/python || $(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements.txt
	$(VENV)/bin/python tools/fix_ros_wheel_paths.py $(VENV)
	@touch $@

build: $(STAMP_BUILD)
# --symlink-install: edits to Python sources need no rebuild. flock serializes
# concurrent builds in one tree.
$(STAMP_BUILD): $(STAMP_VENV) $(SOURCES)
	@mkdir -p build
	@export AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)" && source $(VENV)/bin/activate && \
	  flock build/.colcon.lock colcon --log-base log build --symlink-install $(SKIP_PKGS) \
	    --event-handlers console_cohesion- summary+ status- terminal_title- \
	    --cmake-args -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$(CURDIR)/$(VENV)/bin/python" \
	    2>&1 | tail -n 5
	@touch $@

run: build
	$(ENV) python -m cpg_bringup.main_job $(ARGS)

test: build
	$(ENV) python -m pytest $(PYTEST_ARGS) src/*/test tests

bench: build
	$(ENV) python -m cpg_bringup.bench $(ARGS)

# pip freeze would write the ROS wheels' metadata names (action_msgs), which
# PyPI does not serve; the dry-run report keeps the index names (ros-action-msgs).
lock:
	rm -rf build/lockenv && $(PY) -m venv build/lockenv
	build/lockenv/bin/pip install --quiet --dry-run --ignore-installed \
	  --report build/lock-report.json -r requirements.in
	$(PY) tools/lock_requirements.py build/lock-report.json > requirements.txt

clean:
	rm -rf build install log
