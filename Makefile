# Two commands do all set-up: `make demo` (set up, run the default scenario) and `make test`.
SHELL := /bin/bash
.PHONY: setup demo test lint bench clean

setup:
	@bash scripts/bootstrap.sh

demo: setup
	@scripts/rsw run example1

# ruff, then mypy over every package (strict for the ROS-free core; see mypy.ini).
LINT = python -m ruff check . && python -m mypy ros2_ws/src/rsw_*/rsw_*

test: setup
	@source scripts/env.sh && $(LINT) && python -m pytest -q tests

lint: setup
	@source scripts/env.sh && $(LINT)

bench: setup
	@scripts/rsw bench

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log ros2_ws/.rsw-build
