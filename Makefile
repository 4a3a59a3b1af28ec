# dualgrasp: `make demo` runs the simulated demo, `make test` runs every test.
# Both install what is missing (Debian packages) and build the catkin workspace in .ws/ first.
SHELL := /bin/bash
export PATH := /usr/bin:/bin:/usr/sbin:/sbin:$(PATH)

.PHONY: all setup setup-hands build demo demo-perception screenshot test lint clean

all: test

setup:
	@bash tools/setup.sh

build: setup

# The optional hand detector (mediapipe 0.10.21 in .venv; `make setup` runs it too).
setup-hands:
	@bash tools/setup-venv.sh

# ERRORS=baxter (or harsh, or a YAML file): the true robot's error profile (config/sim_errors/).
demo: setup
	@ERRORS="$(ERRORS)" bash tools/demo.sh

# The perception library alone on synthetic marker corners (no ROS master).
demo-perception: setup
	@source tools/env.sh && rosrun dualgrasp perception_demo

# Optional (needs rviz and Xvfb, not installed by setup: apt-get install -y --no-install-recommends rviz xvfb):
# an rviz screenshot of a simulated grasp at its pre-grasp poses -> docs/images/rviz_grasp.png
# (tools/rviz_screenshot.sh; ERRORS as for demo, default baxter).
screenshot: setup
	@ERRORS="$(ERRORS)" bash tools/rviz_screenshot.sh

test: setup
	@bash tools/run_tests.sh

# flake8 (config in .flake8) over the library, tests, benchmarks, tools and every script, and
# catkin_lint on the package: zero findings (`.ci/run` runs it before the tests).
lint: setup
	@bash tools/lint.sh

clean:
	rm -rf .ws
